//! `quadgain evaluate`: the paper's whole study in one command (tables, JSON rows, traces).
use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use quadgain_env::output::OutputFolder;
use quadgain_env::study::{self, StudySpec};

use super::common;
use crate::error::CliError;

/// Run the study: the scenario table, the intensity sweep, the parameter Monte Carlo, the
/// urban canyon and the position step, for every controller.
///
/// Writes into `--out`: `rows.json` (one row per flight), `summary.md`, one table per part
/// (`euroc.md`, `sweep.md`, `monte_carlo.md`, `urban_canyon.md`, `step.md`, `metrics.md`),
/// `report.md` (all tables), `spec.json` (the spec flown, written last: a folder with it holds
/// one consistent set) and `traces/` (one flight per controller of the scenario table's last
/// scenario and of the step, as `fly --log` CSV). The folder is locked while the study runs
/// (`.quadgain.lock`): a second run into it is refused as busy.
/// `training/figures.py DIR` draws the figures from them. Flags override the spec (the
/// built-in default, `--quick`, `--full`, or `--spec FILE`).
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// output folder (created if missing; locked while the study runs)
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
    /// sweep intensities, a comma list of factors on intensity_scale (e.g. `0,1,2,4,6,8`)
    #[arg(long, value_name = "LIST", value_parser = common::parse_sweep)]
    pub sweep: Option<common::SweepList>,
    /// controllers, scenario file and path, intensity, perturbation, regulator, threads
    #[command(flatten)]
    pub inputs: common::FlightInputArgs,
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
        let kinds = common::controllers(&self.inputs.controllers)?;
        if self.inputs.controllers != "all" || kinds.len() != quadgain_control::ControllerKind::ALL.len() {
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
        if let Some(f) = &self.inputs.scenario_file {
            let f = f.display().to_string();
            spec.euroc.scenarios = vec![f.clone()];
            spec.sweep.scenario.clone_from(&f);
            spec.monte_carlo.scenarios = Some(vec![f]);
            spec.monte_carlo.scenario = None;
        }
        if let Some(p) = &self.inputs.path_file {
            spec.overrides.path_file = Some(p.display().to_string());
        }
        if let Some(x) = self.inputs.intensity {
            spec.overrides.intensity = Some(x);
        }
        if let Some(p) = self.inputs.perturbation {
            spec.overrides.perturbation = Some(p);
        }
        if let Some(xs) = &self.sweep {
            spec.sweep.intensities.clone_from(&xs.0);
        }
        Ok(spec)
    }
}

/// Every file a run of `spec` reads, besides the regulator: the spec file, the scenario files
/// it names (a name with `/` or ending in `.json`) and the trajectory files its jobs fly.
fn input_files(args: &EvaluateArgs, spec: &StudySpec, jobs: &[study::FlightJob]) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = [&args.spec, &args.inputs.scenario_file, &args.inputs.path_file].into_iter().flatten().cloned().collect();
    let names = spec
        .euroc
        .scenarios
        .iter()
        .chain([&spec.sweep.scenario, &spec.urban_canyon.scenario, &spec.step.scenario])
        .chain(spec.monte_carlo.scenario.iter())
        .chain(spec.monte_carlo.scenarios.iter().flatten());
    // the rule of the study's scenario loader (a name with `/` or ending in `.json` is a file)
    #[allow(clippy::case_sensitive_file_extension_comparisons)]
    files.extend(names.filter(|n| n.contains('/') || n.ends_with(".json")).map(PathBuf::from));
    files.extend(spec.overrides.path_file.iter().map(PathBuf::from));
    files.extend(jobs.iter().filter_map(|j| common::path_file(&j.scenario)).map(PathBuf::from));
    files.sort();
    files.dedup();
    files
}

/// Run `evaluate`.
///
/// The output folder is locked for the whole run (a second `evaluate` into it is refused by
/// name); `spec.json` of an earlier run is removed before flying and the new one is written
/// last, after the rows, tables and traces: a folder with a `spec.json` holds one consistent
/// set, and no output replaces an input (the spec, scenario, trajectory or regulator files).
///
/// # Errors
/// A bad spec, scenario, regulator or flag; a busy output folder; an output file that is an
/// input or cannot be written. A flight that crashes is a row with `success: false`, not an
/// error.
pub fn run(args: &EvaluateArgs) -> Result<(), CliError> {
    let regulators = common::regulators(args.inputs.regulator.as_ref())?;
    let spec = args.spec()?;
    let jobs = spec.plan()?;
    if jobs.is_empty() {
        return Err(CliError::EmptyStudy);
    }
    let mut inputs = input_files(args, &spec, &jobs);
    inputs.extend(regulators.files().iter().cloned());
    let out = OutputFolder::lock(&args.out, &inputs)?;
    // every fixed output name is checked now, not after flying
    for name in ["spec.json", "rows.json", "traces/index.json"].into_iter().chain(study::report::TABLE_FILES) {
        quadgain_env::output::ensure_not_input(&args.out.join(name), &inputs)?;
    }
    if let Some(input) = inputs.iter().find(|i| {
        std::fs::canonicalize(i).ok().and_then(|c| c.parent().map(std::path::Path::to_path_buf))
            == std::fs::canonicalize(args.out.join("traces")).ok()
    }) {
        return Err(quadgain_env::OutputError::OverwritesInput { output: args.out.join("traces"), input: input.clone() }.into());
    }
    // the marker of a complete set goes first, and comes back last
    out.remove_stale("spec.json")?;
    let spec_text = serde_json::to_string_pretty(&spec)?;
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} flights  {elapsed_precise} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let make = |k| regulators.make(k);
    let progress = || bar.inc(1);
    let result = match args.inputs.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(usize::try_from(n).unwrap_or(1))
            .build()?
            .install(|| study::fly_jobs(&jobs, &make, &progress)),
        None => study::fly_jobs(&jobs, &make, &progress),
    };
    bar.finish_and_clear();
    let (rows, traces) = result?;
    let report = study::write_report(&rows, &traces, &out)?;
    out.write("spec.json", spec_text.as_bytes())?;
    let mut stdout = std::io::stdout().lock();
    if let Some((_, summary)) = report.tables.first() {
        writeln!(stdout, "{summary}")?;
    }
    writeln!(stdout, "{} flights; tables, rows.json and traces in {}", rows.len(), args.out.display())?;
    Ok(())
}
