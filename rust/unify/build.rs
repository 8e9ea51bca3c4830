//! No build step: the build-dependencies exist only to unify the features of the host-side
//! `syn` builds (see Cargo.toml).
fn main() {}
