//! The integration tests of quadgain-sim.
//!
//! One binary (one compile, one link) for the crate's integration tests: each module was its
//! own `tests/*.rs` binary. A new test file goes here as a module (`mod name;`); a
//! `tests/*.rs` file of its own is only for tests that need a process of their own.
mod limits;
mod path_errors;
mod paths;
mod plant;
mod prop_limits;
mod prop_parsers;
mod scenario;
mod wind;
mod world;
