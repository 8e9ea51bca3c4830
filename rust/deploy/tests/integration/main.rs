//! The integration tests of the `quadgain` binary.
//!
//! One binary (one compile, one link) for the crate's integration tests: each module was its
//! own `tests/*.rs` binary. A new test file goes here as a module (`mod name;`); a
//! `tests/*.rs` file of its own is only for tests that need a process of their own.
mod common;
mod cli_adaptive;
mod cli_bad_input;
mod cli_evaluate;
mod cli_no_data_loss;
mod cli_pareto;
mod cli_se3;
