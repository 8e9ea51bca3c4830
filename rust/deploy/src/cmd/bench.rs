//! `quadgain bench`: closed-loop speed and regulator latency, as JSON figures.
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use clap::Subcommand;

use quadgain_control::flight::FlightLoop;
use quadgain_control::learned::LearnedRegulator;
use quadgain_control::regulator::Regulator;
use quadgain_control::ControllerKind;
use quadgain_nn::{Transformer, Workspace};
use quadgain_sim::Scenario;

use super::common;
use crate::error::CliError;

/// Benchmarks (one thread; medians over repeats).
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Closed-loop real-time factor (simulated s per wall s) of each controller.
    Loop {
        /// scenario flown
        #[arg(long, default_value = "V1_02_medium")]
        scenario: String,
        /// controllers (comma list or `all`)
        #[arg(long, default_value = "all")]
        controllers: String,
        /// repeats per controller (the median is reported), 1 to 1000
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=1000))]
        repeats: u64,
        /// exported regulator for the adaptive controllers (default: the shipped one, embedded)
        #[arg(long)]
        regulator: Option<PathBuf>,
    },
    /// Regulator forward-pass latency (batch 1) and the whole control-period latency.
    Nn {
        /// exported regulator (default: the shipped one, tuned/regulator.*, embedded in the
        /// binary): an export folder, its manifest .json, its .safetensors or their stem
        #[arg(long)]
        regulator: Option<PathBuf>,
        /// forward passes timed, 1 to 10 000 000
        #[arg(long, default_value_t = 5000, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
        iterations: u64,
        /// scenario flown for the control-period latency
        #[arg(long, default_value = "V1_02_medium")]
        scenario: String,
        /// factor on the scenario's disturbance intensity (`intensity_scale`)
        #[arg(long)]
        intensity_scale: Option<f64>,
        /// also fly the flight this many more times without the MPC time budget (identical
        /// flights) and report the fastest time of each period (`control_step_fastest_*`);
        /// the first flight runs under the real-time budget (`MpcConfig::REAL_TIME_BUDGET_US`);
        /// 0 to 1000
        #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1000))]
        repeats: u64,
    },
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The calling thread's on-CPU time in seconds (Linux: `/proc/thread-self/schedstat`, first
/// field, ns); `None` where it cannot be read. Unlike the wall clock it leaves out the time
/// other processes of a shared machine hold the core.
fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    percentile(v, 0.5)
}

/// Run a benchmark and print one JSON object.
///
/// # Errors
/// Bad names or files.
pub fn run(cmd: &BenchCommand) -> Result<(), CliError> {
    let value = match cmd {
        BenchCommand::Loop { scenario, controllers, repeats, regulator } => {
            let sc = Scenario::builtin(scenario)?;
            let path = Arc::new(sc.path.build(&sc.path_options)?);
            let regs = common::regulators(regulator.as_ref())?;
            let kinds = common::controllers(controllers)?;
            let mut rates = vec![(Vec::new(), Vec::new()); kinds.len()];
            let mut sim_s = 0.0;
            // repeat by repeat, every controller once: a shared machine's load then falls on
            // all of them alike
            for _ in 0..*repeats {
                for (&kind, (wall_rates, cpu_rates)) in kinds.iter().zip(rates.iter_mut()) {
                    let config = quadgain_control::config_for(kind);
                    let mut flight = FlightLoop::with_path(&sc, Arc::clone(&path), kind, config, sc.seed)?;
                    let mut reg = regs.make(kind)?;
                    let (start, cpu0) = (Instant::now(), thread_cpu_s());
                    flight.run(reg.as_mut(), None)?;
                    let wall = start.elapsed().as_secs_f64();
                    sim_s = flight.time();
                    wall_rates.push(sim_s / wall);
                    if let (Some(a), Some(b)) = (cpu0, thread_cpu_s()) {
                        cpu_rates.push(sim_s / (b - a));
                    }
                }
            }
            let mut rtf = serde_json::Map::new();
            let mut rtf_cpu = serde_json::Map::new();
            for (kind, (wall_rates, cpu_rates)) in kinds.iter().zip(rates.iter_mut()) {
                rtf.insert(kind.name().to_string(), serde_json::json!(median(wall_rates)));
                if cpu_rates.len() == wall_rates.len() {
                    rtf_cpu.insert(kind.name().to_string(), serde_json::json!(median(cpu_rates)));
                }
            }
            serde_json::json!({"scenario": scenario, "simulated_s": sim_s, "repeats": repeats, "rtf": rtf, "rtf_cpu": rtf_cpu})
        }
        BenchCommand::Nn { regulator, iterations, scenario, intensity_scale, repeats } => {
            let net = match regulator {
                Some(file) => Arc::new(Transformer::load_export(file)?),
                None => quadgain_control::regulators::shipped()?,
            };
            let mut ws = Workspace::new(&net);
            let (n, f) = (net.window_len(), net.architecture().features);
            // a window sliding by one row per call, as a flight feeds it (the workspace then
            // embeds only the new row): rows from a fixed pseudo-random sequence in [-1, 1)
            let rows = 4096;
            let series: Vec<f32> = (0..(rows + n / f) * f).map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0).collect();
            let window = |i: u64| &series[(i as usize % rows) * f..][..n];
            let mut out = [0.0f32; 12];
            for i in 0..200 {
                net.forward(&mut ws, window(i), &mut out)?;
            }
            let mut lat = Vec::with_capacity(usize::try_from(*iterations).unwrap_or(usize::MAX));
            let cpu0 = thread_cpu_s();
            for i in 0..*iterations {
                let t = Instant::now();
                net.forward(&mut ws, window(i), &mut out)?;
                lat.push(t.elapsed().as_secs_f64() * 1e6);
            }
            let cpu_us = thread_cpu_s().zip(cpu0).map(|(b, a)| (b - a) * 1e6 / *iterations as f64);
            lat.sort_by(f64::total_cmp);
            // the whole control period: MPC + observers + PID + regulator (+ the physics steps)
            let mut sc = Scenario::builtin(scenario)?;
            if let Some(scale) = intensity_scale {
                sc.disturbance.intensity_scale = *scale;
            }
            let fly = |config: quadgain_control::FlightConfig| -> Result<(Vec<f64>, FlightLoop), CliError> {
                let mut flight = FlightLoop::new(&sc, ControllerKind::Hybrid, config, sc.seed)?;
                let mut reg = LearnedRegulator::new(Arc::clone(&net))?;
                let mut periods = Vec::new();
                let mut alpha = [0.0; 12];
                while flight.status() == quadgain_control::flight::FlightStatus::Running {
                    let t = Instant::now();
                    reg.alpha(flight.features(), &mut alpha)?;
                    flight.step(&alpha)?;
                    periods.push(t.elapsed().as_secs_f64() * 1e6);
                }
                Ok((periods, flight))
            };
            // the timed flight runs under the real-time MPC budget; the repeats without it are
            // identical flights, so period i is the same work in each
            let mut budgeted = quadgain_control::config_for(ControllerKind::Hybrid);
            budgeted.mpc.time_budget_us = Some(quadgain_control::MpcConfig::REAL_TIME_BUDGET_US);
            let (mut periods, flight) = fly(budgeted)?;
            let mut unbudgeted = quadgain_control::config_for(ControllerKind::Hybrid);
            unbudgeted.mpc.time_budget_us = None;
            let mut fastest: Vec<f64> = Vec::new();
            for _ in 0..*repeats {
                let (p, _) = fly(unbudgeted.clone())?;
                if fastest.is_empty() {
                    fastest = p;
                } else {
                    fastest.iter_mut().zip(&p).for_each(|(a, b)| *a = a.min(*b));
                }
            }
            fastest.sort_by(f64::total_cmp);
            periods.sort_by(f64::total_cmp);
            serde_json::json!({
                "regulator": regulator.as_ref().map_or_else(|| quadgain_control::regulators::SHIPPED_NAME.to_owned(), |f| f.display().to_string()),
                "rust_p50_us": percentile(&lat, 0.5),
                "rust_p99_us": percentile(&lat, 0.99),
                "iterations": iterations,
                "rust_cpu_mean_us": cpu_us,
                "control_step_p50_us": percentile(&periods, 0.5),
                "control_step_p99_us": percentile(&periods, 0.99),
                "control_step_max_us": percentile(&periods, 1.0),
                "control_steps": periods.len(),
                "intensity_scale": sc.disturbance.intensity_scale,
                "flight_status": format!("{:?}", flight.status()),
                "mpc_counters": flight.mpc().map(quadgain_control::Mpc::counters),
                "control_step_fastest_p50_us": (*repeats > 0).then(|| percentile(&fastest, 0.5)),
                "control_step_fastest_p99_us": (*repeats > 0).then(|| percentile(&fastest, 0.99)),
                "control_step_fastest_max_us": (*repeats > 0).then(|| percentile(&fastest, 1.0)),
                "control_step_fastest_of": repeats,
                "control_step_includes": "regulator forward + MPC + 25 PID/SMDOB steps + 50 RK4 physics steps",
            })
        }
    };
    writeln!(std::io::stdout().lock(), "{}", serde_json::to_string_pretty(&value)?)?;
    Ok(())
}
