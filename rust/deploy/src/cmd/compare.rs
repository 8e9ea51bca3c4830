//! `quadgain compare`: controllers x scenarios x seeds, as JSON rows or Markdown tables.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;
use std::sync::Arc;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use quadgain_env::eval::{self, EvalRow};
use quadgain_control::{ControlError, ControllerKind};
use quadgain_sim::path::Path;
use quadgain_sim::Scenario;
use rayon::prelude::*;

use super::common;
use crate::error::CliError;

/// Most `--seeds` per scenario.
pub const MAX_SEEDS: u64 = 1000;

/// The five EuRoC scenarios of the paper's Table 5.
pub const EUROC: [&str; 5] = ["MH_01_easy", "V1_01_easy", "V1_02_medium", "V2_02_medium", "V2_03_difficult"];

/// Compare controllers on scenarios over several seeds.
///
/// Seeds: run i of a scenario uses the scenario's own seed + i. Every controller flies the same
/// seeds. `--json` prints a list of rows (fields in docs/CLI.md); `--markdown` prints
/// per-scenario means and the cross-scenario summary with ratios against the paper's.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// scenario names (comma list), `euroc` (the five EuRoC ones) or `all` (every built-in)
    #[arg(long, default_value = "euroc")]
    pub scenarios: String,
    /// controllers, scenario file and path, intensity, perturbation, regulator, threads
    #[command(flatten)]
    pub inputs: common::FlightInputArgs,
    /// seeds per scenario, 1 to 1000 (run i uses the scenario's seed + i)
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=MAX_SEEDS))]
    pub seeds: u64,
    /// print the rows as JSON
    #[arg(long, conflicts_with = "markdown")]
    pub json: bool,
    /// print Markdown tables (the default output)
    #[arg(long)]
    pub markdown: bool,
}

fn scenario_names(list: &str) -> Vec<String> {
    match list {
        "euroc" => EUROC.iter().map(ToString::to_string).collect(),
        "all" => Scenario::builtin_names().iter().map(ToString::to_string).collect(),
        _ => list.split(',').map(|s| s.trim().to_string()).collect(),
    }
}

/// Run `compare`.
///
/// # Errors
/// Bad names, regulator or output errors; a failed *flight* is a row with `success: false`.
pub fn run(args: &CompareArgs) -> Result<(), CliError> {
    let mut scenarios = Vec::new();
    let bases: Vec<Scenario> = match &args.inputs.scenario_file {
        Some(f) => vec![common::scenario(None, Some(f), args.inputs.path_file.as_ref(), None)?],
        None => scenario_names(&args.scenarios)
            .iter()
            .map(|name| common::scenario(Some(name), None, args.inputs.path_file.as_ref(), None))
            .collect::<Result<_, _>>()?,
    };
    for mut s in bases {
        if let Some(x) = args.inputs.intensity {
            s.disturbance.intensity_scale *= x;
        }
        if let Some(p) = args.inputs.perturbation {
            s.perturbation = p;
        }
        s.validate().map_err(|source| quadgain_sim::ScenarioError::Invalid { source_name: format!("{} (with --intensity / --perturbation)", s.name), source })?;
        let path = Arc::new(s.path.build(&s.path_options)?);
        scenarios.push((s, path));
    }
    let regulators = common::regulators(args.inputs.regulator.as_ref())?;
    let kinds = common::controllers(&args.inputs.controllers)?;
    let jobs: Vec<(usize, ControllerKind, u64)> = (0..scenarios.len())
        .flat_map(|i| kinds.iter().flat_map(move |&k| (0..args.seeds).map(move |s| (i, k, s))))
        .collect();
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} flights  {elapsed_precise} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let fly = |&(i, kind, s): &(usize, ControllerKind, u64)| -> Result<EvalRow, ControlError> {
        let (scenario, path): &(Scenario, Arc<Path>) = &scenarios[i];
        let factory = || regulators.make(kind);
        let seed = scenario.seed.wrapping_add(s);
        let r = eval::evaluate(scenario, Arc::clone(path), kind, seed, &factory)
            .map(|(row, _)| EvalRow { regulator: regulators.label(kind), ..row });
        bar.inc(1);
        r
    };
    let rows: Vec<Result<EvalRow, ControlError>> = match args.inputs.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(usize::try_from(n).unwrap_or(1))
            .build()?
            .install(|| jobs.par_iter().map(fly).collect()),
        None => jobs.par_iter().map(fly).collect(),
    };
    bar.finish_and_clear();
    let rows: Vec<EvalRow> = rows.into_iter().collect::<Result<_, _>>()?;
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string_pretty(&rows)?)?;
    } else {
        write!(out, "{}", markdown(&rows, &kinds, args.seeds))?;
    }
    Ok(())
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Per-scenario means over seeds, then the cross-scenario summary against the paper.
#[must_use]
pub fn markdown(rows: &[EvalRow], kinds: &[ControllerKind], seeds: u64) -> String {
    let mut s = String::new();
    let mut by: BTreeMap<(String, String), Vec<&EvalRow>> = BTreeMap::new();
    for r in rows {
        by.entry((r.scenario.clone(), r.controller.clone())).or_default().push(r);
    }
    let scenarios: Vec<String> = {
        let mut v: Vec<String> = rows.iter().map(|r| r.scenario.clone()).collect();
        v.dedup();
        let mut seen = Vec::new();
        for x in v {
            if !seen.contains(&x) {
                seen.push(x);
            }
        }
        seen
    };
    let _ = writeln!(s, "Means over {seeds} seeds per scenario (seed = scenario seed + 0..{seeds}).\n");
    let _ = writeln!(s, "| scenario | controller | success | RMSE [m] | RMSE [% path] | max err [m] | att. osc. [rad/s] | DRR | MPC p50 / p99 [us] |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for sc in &scenarios {
        for k in kinds {
            let Some(rs) = by.get(&(sc.clone(), k.name().to_string())) else { continue };
            let ok = rs.iter().filter(|r| r.success).count();
            let f = |g: &dyn Fn(&EvalRow) -> Option<f64>| mean(&rs.iter().filter_map(|r| g(r)).collect::<Vec<_>>());
            let mpc = match (f(&|r| r.mpc_p50_us), f(&|r| r.mpc_p99_us)) {
                (a, b) if a.is_nan() || b.is_nan() => "-".to_string(),
                (a, b) => format!("{a:.0} / {b:.0}"),
            };
            let _ = writeln!(
                s,
                "| {sc} | {} | {ok}/{} | {:.3} | {:.2} | {:.3} | {:.3} | {:.3} | {mpc} |",
                k.name(),
                rs.len(),
                f(&|r| Some(r.rmse_m)),
                f(&|r| r.rmse_pct_path),
                f(&|r| Some(r.max_err_m)),
                f(&|r| Some(r.attitude_osc)),
                f(&|r| r.drr),
            );
        }
    }
    let _ = writeln!(s, "\nSummary over all scenarios and seeds (ratios against mpc-pid; paper in brackets):\n");
    let _ = writeln!(s, "| controller | success | mean RMSE [m] | RMSE / mpc-pid | mean DRR | att. osc. / hybrid-fixed |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    let summary = |name: &str, g: &dyn Fn(&EvalRow) -> Option<f64>| {
        mean(&rows.iter().filter(|r| r.controller == name).filter_map(g).collect::<Vec<_>>())
    };
    let base_rmse = summary("mpc-pid", &|r| Some(r.rmse_m));
    let base_osc = summary("hybrid-fixed", &|r| Some(r.attitude_osc));
    let paper_ratio = |name: &str| match name {
        "cascade-pid" => " [8.42/5.87 = 1.43]",
        "mpc-pid" => " [1.00]",
        "hybrid" => " [3.92/5.87 = 0.67]",
        _ => "",
    };
    for k in kinds {
        let n = k.name();
        let total = rows.iter().filter(|r| r.controller == n).count();
        let ok = rows.iter().filter(|r| r.controller == n && r.success).count();
        let _ = writeln!(
            s,
            "| {n} | {ok}/{total} | {:.3} | {:.2}{} | {:.3}{} | {:.2}{} |",
            summary(n, &|r| Some(r.rmse_m)),
            summary(n, &|r| Some(r.rmse_m)) / base_rmse,
            paper_ratio(n),
            summary(n, &|r| r.drr),
            if n == "hybrid" { " [0.92]" } else { "" },
            summary(n, &|r| Some(r.attitude_osc)) / base_osc,
            if n == "hybrid-no-smdob" { " [3.07 vs the hybrid]" } else { "" },
        );
    }
    s
}
