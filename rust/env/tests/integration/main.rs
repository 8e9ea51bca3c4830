//! The integration tests of quadgain-env.
//!
//! One binary (one compile, one link) for the crate's integration tests: each module was its
//! own `tests/*.rs` binary. A new test file goes here as a module (`mod name;`); a
//! `tests/*.rs` file of its own is only for tests that need a process of their own.
mod closed_loop_regression;
mod distribution_env;
mod divergence;
mod prop_outputs;
mod se3_env;
mod snapshot;
mod tune;
