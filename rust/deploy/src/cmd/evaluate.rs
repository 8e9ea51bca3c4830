//! `quadgain evaluate`: the paper's whole study in one command (tables, JSON rows, traces).
use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use quadgain_env::study::{self, StudySpec};
use quadgain_sim::Perturbation;

use super::common;
use super::compare::MAX_THREADS;
use crate::error::CliError;

/// Run the study: the scenario table, the intensity sweep, the parameter Monte Carlo, the
/// urban canyon and the position step, for every controller.
///
/// Writes into `--out`: `rows.json` (one row per flight), `summary.md`, one table per part
/// (`euroc.md`, `sweep.md`, `monte_carlo.md`, `urban_canyon.md`, `step.md`, `metrics.md`),
/// `report.md` (all tables), `spec.json` (the spec flown) and `traces/` (one flight per
/// controller of the scenario table's last scenario and of the step, as `fly --log` CSV).
/// `training/figures.py DIR` draws the figures from them. Flags override the spec (the
/// built-in default, `--quick`, `--full`, or `--spec FILE`).
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// output folder (created if missing)
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// the small preset (CI, a first look): 1 seed, a 4-point sweep, 10 full-length Monte Carlo draws, 20 urban-canyon seeds
    #[arg(long, conflicts_with_all = ["spec", "full"])]
    pub quick: bool,
    /// the full preset (issue 18's goals; hours on 2 cores): 1000 full-length Monte Carlo draws
    /// over the five EuRoC scenarios, 20 seeds per sweep intensity
    #[arg(long, conflicts_with = "spec")]
    pub full: bool,
    /// a study spec JSON file (fields in docs/CLI.md; unknown fields are refused)
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// controller names (comma list) or `all` (every controller kind)
    #[arg(long, default_value = "all")]
    pub controllers: String,
    /// seeds per scenario of the scenario table
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=study::MAX_SEEDS_PER_PART))]
    pub seeds: Option<u64>,
    /// seeds per sweep intensity
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=study::MAX_SEEDS_PER_PART))]
    pub sweep_seeds: Option<u64>,
    /// Monte Carlo draws (flights per controller)
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=study::MAX_SEEDS_PER_PART))]
    pub monte_carlo: Option<u64>,
    /// urban-canyon seeds
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=study::MAX_SEEDS_PER_PART))]
    pub urban_canyon: Option<u64>,
    /// a scenario JSON file for the scenario table, the sweep and the Monte Carlo
    #[arg(long)]
    pub scenario_file: Option<PathBuf>,
    /// a trajectory file (quadgain CSV, EuRoC ASL or TUM) replacing the path of the scenario
    /// table, the sweep and the Monte Carlo; flown to its end
    #[arg(long)]
    pub path_file: Option<PathBuf>,
    /// factor on the disturbance intensity of the scenario table and the Monte Carlo, in [0, 100]
    #[arg(long, value_name = "X", value_parser = common::parse_intensity)]
    pub intensity: Option<f64>,
    /// parameter perturbation of the scenario table and the sweep: `mass=1.2,inertia=0.9,kf=1,km=1` or JSON
    #[arg(long, value_name = "P", value_parser = common::parse_perturbation)]
    pub perturbation: Option<Perturbation>,
    /// sweep intensities, a comma list of factors on intensity_scale (e.g. `0,1,2,4,6,8`)
    #[arg(long, value_name = "LIST", value_parser = common::parse_sweep)]
    pub sweep: Option<common::SweepList>,
    /// exported regulator for the adaptive controllers (default: the shipped one,
    /// tuned/regulator.*, embedded in the binary)
    #[arg(long)]
    pub regulator: Option<PathBuf>,
    /// worker threads, 1 to 256 (default: one per core)
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_THREADS))]
    pub threads: Option<u64>,
}

impl EvaluateArgs {
    /// The spec these flags describe.
    fn spec(&self) -> Result<StudySpec, CliError> {
        let mut spec = match (&self.spec, self.quick, self.full) {
            (Some(f), _, _) => StudySpec::from_file(f)?,
            (None, true, _) => StudySpec::quick(),
            (None, false, true) => StudySpec::full(),
            (None, false, false) => StudySpec::default(),
        };
        let kinds = common::controllers(&self.controllers)?;
        if self.controllers != "all" || kinds.len() != quadgain_control::ControllerKind::ALL.len() {
            spec.controllers = kinds.iter().map(|k| k.name().to_string()).collect();
        }
        if let Some(n) = self.seeds {
            spec.euroc.seeds = n;
        }
        if let Some(n) = self.sweep_seeds {
            spec.sweep.seeds = n;
        }
        if let Some(n) = self.monte_carlo {
            spec.monte_carlo.flights = n;
        }
        if let Some(n) = self.urban_canyon {
            spec.urban_canyon.seeds = n;
        }
        if let Some(f) = &self.scenario_file {
            let f = f.display().to_string();
            spec.euroc.scenarios = vec![f.clone()];
            spec.sweep.scenario.clone_from(&f);
            spec.monte_carlo.scenarios = Some(vec![f]);
            spec.monte_carlo.scenario = None;
        }
        if let Some(p) = &self.path_file {
            spec.overrides.path_file = Some(p.display().to_string());
        }
        if let Some(x) = self.intensity {
            spec.overrides.intensity = Some(x);
        }
        if let Some(p) = self.perturbation {
            spec.overrides.perturbation = Some(p);
        }
        if let Some(xs) = &self.sweep {
            spec.sweep.intensities.clone_from(&xs.0);
        }
        Ok(spec)
    }
}

/// Run `evaluate`.
///
/// # Errors
/// A bad spec, scenario, regulator or flag; an output file that cannot be written. A flight
/// that crashes is a row with `success: false`, not an error.
pub fn run(args: &EvaluateArgs) -> Result<(), CliError> {
    let regulators = common::regulators(args.regulator.as_ref())?;
    let spec = args.spec()?;
    let jobs = spec.plan()?;
    std::fs::create_dir_all(&args.out).map_err(|e| CliError::File(args.out.clone(), e))?;
    let spec_path = args.out.join("spec.json");
    std::fs::write(&spec_path, serde_json::to_string_pretty(&spec)?).map_err(|e| CliError::File(spec_path, e))?;
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} flights  {elapsed_precise} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let make = |k| regulators.make(k);
    let progress = || bar.inc(1);
    let result = match args.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(usize::try_from(n).unwrap_or(1))
            .build()?
            .install(|| study::fly_jobs(&jobs, &make, &progress)),
        None => study::fly_jobs(&jobs, &make, &progress),
    };
    bar.finish_and_clear();
    let (rows, traces) = result?;
    let report = study::write_report(&rows, &traces, &args.out).map_err(|e| CliError::File(args.out.clone(), e))?;
    let mut out = std::io::stdout().lock();
    if let Some((_, summary)) = report.tables.first() {
        writeln!(out, "{summary}")?;
    }
    writeln!(out, "{} flights; tables, rows.json and traces in {}", rows.len(), args.out.display())?;
    Ok(())
}
