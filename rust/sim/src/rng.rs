//! Seeding policy: one master seed per simulation, one independent stream per component.
//!
//! Every random draw in the simulator comes from a [`ChaCha8Rng`]. A simulation has one
//! master seed `s` (u64). Component `c` draws from
//!
//! ```text
//! rng_c = ChaCha8Rng::seed_from_u64(s);  rng_c.set_stream(c)
//! ```
//!
//! i.e. the same 256-bit key (expanded from `s` by `rand_core`'s PCG32-based
//! `seed_from_u64`) and a distinct 64-bit `ChaCha` stream id (nonce). Distinct stream ids give
//! independent, non-overlapping keystreams, so adding draws to one component never shifts
//! another's numbers. Stream ids: [`STREAM_SENSORS`], [`STREAM_FAULTS`], and
//! `STREAM_DISTURBANCE_BASE + i` for the `i`-th disturbance component.
//! The generators are serialised with the state (`rand_chacha`'s `serde` feature), so a
//! restored snapshot continues bit-identically.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Stream id of the sensor noise.
pub const STREAM_SENSORS: u64 = 1;
/// Stream id of the actuator faults.
pub const STREAM_FAULTS: u64 = 2;
/// Stream id of disturbance component 0; component `i` uses `STREAM_DISTURBANCE_BASE + i`.
pub const STREAM_DISTURBANCE_BASE: u64 = 0x100;

/// The generator of stream `stream` under master seed `seed`.
#[must_use]
pub fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The generator of disturbance component `index` under master seed `seed`.
#[must_use]
pub fn disturbance_stream(seed: u64, index: usize) -> ChaCha8Rng {
    stream(seed, STREAM_DISTURBANCE_BASE + index as u64)
}
