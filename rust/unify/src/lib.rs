//! Feature unification of the workspace; no code (see this crate's Cargo.toml).
//!
//! `quadgain-deploy` and `quadgain-py` depend on this crate so that the binary, the Python
//! extension and `cargo test --workspace` compile every shared dependency with one feature set
//! and reuse one another's release artifacts.
