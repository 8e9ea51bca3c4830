//! # quadgain-nn
//!
//! Pure-Rust inference of the Table-2 gain-scheduling Transformer.
#![deny(missing_docs)]
