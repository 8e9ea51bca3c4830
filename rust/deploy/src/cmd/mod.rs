//! One module per subcommand (`path` now; `scenario`, `fly`, `compare`, `step`, `bench` follow
//! the same shape: an `Args`/subcommand type deriving clap and a `run` returning `CliError`).
pub mod path;
pub mod bench;
pub mod certify;
pub mod common;
pub mod compare;
pub mod evaluate;
pub mod fly;
pub mod scenario;
pub mod step;
pub mod tune;
