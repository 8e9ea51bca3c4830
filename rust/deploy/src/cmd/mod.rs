//! One module per subcommand (`path` now; `scenario`, `fly`, `compare`, `step`, `bench` follow
//! the same shape: an `Args`/subcommand type deriving clap and a `run` returning `CliError`).
pub mod path;
