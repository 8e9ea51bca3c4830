//! The integration tests of quadgain-nn.
//!
//! One binary (one compile, one link) for the crate's integration tests: each module was its
//! own `tests/*.rs` binary. A new test file goes here as a module (`mod name;`); a
//! `tests/*.rs` file of its own is only for tests that need a process of their own.
mod common;
mod basic_bad_input;
mod basic_parity;
mod export_files;
mod manifest_limits;
mod prop_manifest;
mod reference_bits;
mod output_bounds;
