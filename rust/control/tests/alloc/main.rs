//! The integration tests of quadgain-control that count allocations, in one binary of their own:
//! it installs a counting global allocator (process-wide), so it holds only these tests, and
//! every one of them holds [`SERIAL`] so that a count sees only its own test. The other tests
//! of the crate are in `tests/integration`.
use std::alloc::System;
use std::sync::{Mutex, MutexGuard};

use stats_alloc::{StatsAlloc, INSTRUMENTED_SYSTEM};

mod alloc_blocks;
mod mpc_api;

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

static SERIAL: Mutex<()> = Mutex::new(());

/// The binary's one lock: a test that counts allocations holds it for its whole run.
fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}
