//! The integration tests of quadgain-control, but for those that count allocations (`tests/alloc`,
//! a binary of their own: it installs a counting global allocator).
//!
//! One binary (one compile, one link) for the crate's integration tests: each module was its
//! own `tests/*.rs` binary. A new test file goes here as a module (`mod name;`); a
//! `tests/*.rs` file of its own is only for tests that need a process of their own.
mod adaptive_baselines;
mod features;
mod flight;
mod loop_correctness;
mod metrics;
mod mpc;
mod mpc_dual_active_set;
mod pid;
mod se3;
mod smdob;
