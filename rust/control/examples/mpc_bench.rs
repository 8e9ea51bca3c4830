//! Records and times the MPC's QPs over a closed-loop flight; prints one JSON object.
//!
//! ```text
//! cargo run --release -p quadgain-control --example mpc_bench -- \
//!     [--source flight | synthetic | replay --replay INPUTS.json] [--steps 5000] [--seed 1 (synthetic)]
//!     [--scenario V1_02_medium] [--controller hybrid-fixed]
//!     [--record QPS.json] [--attitude-model first_order|instant] [--save-inputs INPUTS.json]
//!     [--omega 1.0] [--force-clarabel] [--intensity-scale 1.0] [--regulator MODEL.json]
//!     [--time-budget-us 500 (real-time default; 0: none)] [--active-set-iterations 500 (0: tier off)] [--repeats 1]
//! ```
//!
//! `flight` (default): the real closed loop. [`FlightLoop`] flies the built-in `--scenario`
//! with `--controller` (`config_for`, `alpha = 0`), seeds `scenario.seed + i` for
//! `i = 0, 1, ..` until `--steps` MPC steps are recorded. Each MPC step is recorded as the
//! inputs the loop gave the MPC ([`FlightLoop::mpc_input`]) plus the MPC's memory from before
//! the step ([`Mpc::memory`]: previous input, attitude estimate, plan). The timed replay then
//! feeds them to a fresh [`Mpc`] of the flight's MPC configuration, calling
//! [`Mpc::restore_memory`] (untimed) before each [`Mpc::solve_with_attitude`], so every
//! replayed QP is the flight's QP; this is checked (`replay_max_qp_diff`, the largest
//! difference of `q`, `b` from the flight's own [`Mpc::qp_vectors`], must be 0 to 1e-12).
//! The same replay with `force_clarabel` gives the `clarabel_forced_*` figures.
//!
//! `--intensity-scale` multiplies the scenario's disturbances (`V2_03_difficult` at 8 is the
//! strong-wind source of `bench_mpc.py`); `--regulator` flies the gains of an exported network
//! (`LearnedRegulator`, e.g. the random-weight fixture `rust/nn/tests/fixtures/model.json` with
//! `--controller hybrid`) instead of `alpha = 0`.
//!
//! Every replayed step is also classified by the tier that solved it (`tiers`: count, p50,
//! p99, max per tier) and, on the `flight` source, compared with the forced-Clarabel replay of
//! the same QP: largest `|z - z_clarabel|` and relative objective difference
//! `|J - J_clarabel| / (1 + |J_clarabel|)` over the steps the tiers solved without Clarabel,
//! and `kkt_failures`, the accepted active-set solutions whose independent re-check (every row
//! within 1e-9 relative, the tier's own certificate) fails.
//!
//! `synthetic`: the MPC flies receding-horizon on the nonlinear translational model
//! (`translational_acceleration`, RK4 at 1 kHz) with a first-order attitude lag (tau 0.08 s),
//! a seeded wind-like disturbance (mean plus first-order Gauss-Markov gusts), an observer
//! estimate lagging the true disturbance by 0.1 s, tracking a 2 m x 1 m lemniscate
//! (`--omega` rad/s, default 1.0: peak 1.4 m/s, 2 m/s^2) with slowly varying yaw. `replay`: the MPC is fed recorded inputs
//! (`{"steps": [{"x0": [6], "attitude": [2], "yaw": f, "reference": [[6] x Np], "d_hat": [3], "memory": optional}]}`,
//! the format `--save-inputs` writes; with `memory` (flight recordings) it is restored before
//! each solve). `--record` writes every QP
//! (structure once, then per step yaw, q, b and the MPC's solution z) for `bench_mpc.py`.
use std::fs::File;
use std::io::{BufWriter, Write};

use nalgebra::{Vector2, Vector3, Vector6};
use quadgain_control::config_for;
use quadgain_control::learned::LearnedRegulator;
use quadgain_control::mpc::{translational_acceleration, AttitudeModel, Mpc, MpcConfig, MpcMemory, MpcStatus, VehicleModel};
use quadgain_control::regulator::Regulator;
use quadgain_control::{ControllerKind, FlightLoop, FlightStatus};
use quadgain_nn::Transformer;
use quadgain_sim::Scenario;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr_free::gauss;
use serde::{Deserialize, Serialize};

/// Box-Muller normal samples without an extra dependency.
mod rand_distr_free {
    use rand::Rng;
    pub fn gauss(rng: &mut impl Rng) -> f64 {
        let u1: f64 = rng.random_range(f64::EPSILON..1.0);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct InputStep {
    x0: [f64; 6],
    attitude: [f64; 2],
    yaw: f64,
    reference: Vec<[f64; 6]>,
    d_hat: [f64; 3],
    /// the MPC's memory before this step, restored before the replayed solve
    #[serde(default, skip_serializing_if = "Option::is_none")]
    memory: Option<MpcMemory>,
}

/// The flight's own QP of one recorded MPC step, to check the replay against.
struct FlightQp {
    q: Vec<f64>,
    b: Vec<f64>,
    z: Vec<f64>,
    status: MpcStatus,
    solve_time_us: f64,
}

/// What the `flight` source flew.
struct Flights {
    steps: Vec<InputStep>,
    qps: Vec<FlightQp>,
    config: MpcConfig,
    vehicle: VehicleModel,
    seeds: Vec<u64>,
    crashed: usize,
}

#[derive(Debug, Serialize, Deserialize)]
struct Inputs {
    steps: Vec<InputStep>,
}

#[derive(Serialize)]
struct RecordStep<'a> {
    yaw: f64,
    status: MpcStatus,
    q: &'a [f64],
    b: &'a [f64],
    z: &'a [f64],
}

struct Args {
    source: String,
    replay: Option<String>,
    scenario: String,
    controller: String,
    steps: usize,
    seed: u64,
    record: Option<String>,
    save_inputs: Option<String>,
    attitude_model: AttitudeModel,
    omega: f64,
    force_clarabel: bool,
    intensity_scale: Option<f64>,
    regulator: Option<String>,
    /// `--time-budget-us X` (0: none; default the real-time budget, 500 us) sets the budget
    time_budget_us: Option<f64>,
    /// `--active-set-iterations N` (0: tier off) overrides the configuration's cap
    active_set_iterations: Option<u32>,
    /// `--repeats K`: time each recorded step K times (memory restored before each) and keep
    /// the fastest, which filters out preemptions on a loaded machine (flight source)
    repeats: usize,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        source: "flight".into(),
        replay: None,
        scenario: "V1_02_medium".into(),
        controller: "hybrid-fixed".into(),
        steps: 5000,
        seed: 1,
        record: None,
        save_inputs: None,
        attitude_model: MpcConfig::default().attitude_model,
        omega: 1.0,
        force_clarabel: false,
        intensity_scale: None,
        regulator: None,
        time_budget_us: Some(MpcConfig::REAL_TIME_BUDGET_US),
        active_set_iterations: None,
        repeats: 1,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--source" => args.source = value()?,
            "--replay" => args.replay = Some(value()?),
            "--scenario" => args.scenario = value()?,
            "--controller" => args.controller = value()?,
            "--steps" => args.steps = value()?.parse().map_err(|e| format!("--steps: {e}"))?,
            "--seed" => args.seed = value()?.parse().map_err(|e| format!("--seed: {e}"))?,
            "--record" => args.record = Some(value()?),
            "--save-inputs" => args.save_inputs = Some(value()?),
            "--force-clarabel" => args.force_clarabel = true,
            "--intensity-scale" => args.intensity_scale = Some(value()?.parse().map_err(|e| format!("--intensity-scale: {e}"))?),
            "--regulator" => args.regulator = Some(value()?),
            "--repeats" => args.repeats = value()?.parse::<usize>().map_err(|e| format!("--repeats: {e}"))?.clamp(1, 16),
            "--time-budget-us" => args.time_budget_us = Some(value()?.parse().map_err(|e| format!("--time-budget-us: {e}"))?),
            "--active-set-iterations" => {
                args.active_set_iterations = Some(value()?.parse().map_err(|e| format!("--active-set-iterations: {e}"))?);
            }
            "--omega" => args.omega = value()?.parse().map_err(|e| format!("--omega: {e}"))?,
            "--attitude-model" => {
                args.attitude_model = match value()?.as_str() {
                    "first_order" => AttitudeModel::FirstOrder,
                    "instant" => AttitudeModel::Instant,
                    other => return Err(format!("--attitude-model: unknown {other}")),
                }
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if !["flight", "synthetic", "replay"].contains(&args.source.as_str()) {
        return Err(format!("--source must be flight, synthetic or replay, got {}", args.source));
    }
    if args.source == "replay" && args.replay.is_none() {
        return Err("--source replay needs --replay FILE".into());
    }
    Ok(args)
}

/// Lemniscate 2 m x 1 m around (0, 0, 1) m at angular rate `w` rad/s (peak speed about
/// `1.41 w` m/s, peak lateral acceleration `2 w^2` m/s^2); returns (p, v).
fn lemniscate(w: f64, t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let p = Vector3::new((w * t).sin(), 0.5 * (2.0 * w * t).sin(), 1.0 + 0.2 * (0.5 * w * t).sin());
    let v = Vector3::new(w * (w * t).cos(), w * (2.0 * w * t).cos(), 0.1 * w * (0.5 * w * t).cos());
    (p, v)
}

fn yaw_ref(t: f64) -> f64 {
    0.6 * (0.1 * t).sin()
}

struct Plant {
    p: Vector3<f64>,
    v: Vector3<f64>,
    att: Vector2<f64>,
}

fn plant_step(plant: &mut Plant, vehicle: &VehicleModel, u: &Vector3<f64>, yaw: f64, d: &Vector3<f64>, dt: f64) {
    const TAU_PLANT: f64 = 0.08;
    let rhs = |v: &Vector3<f64>, att: &Vector2<f64>| {
        let a = translational_acceleration(vehicle, v, att.x, att.y, yaw, u.z, d);
        let att_dot = (Vector2::new(u.x, u.y) - att) / TAU_PLANT;
        (a, att_dot)
    };
    let (p, v, att) = (plant.p, plant.v, plant.att);
    let (a1, w1) = rhs(&v, &att);
    let (a2, w2) = rhs(&(v + a1 * (dt / 2.0)), &(att + w1 * (dt / 2.0)));
    let (a3, w3) = rhs(&(v + a2 * (dt / 2.0)), &(att + w2 * (dt / 2.0)));
    let (a4, w4) = rhs(&(v + a3 * dt), &(att + w3 * dt));
    let v2 = v + a2 * (dt / 2.0);
    let v3 = v + a3 * (dt / 2.0);
    let v4 = v + a4 * dt;
    plant.p = p + (v + v2 * 2.0 + v3 * 2.0 + v4) * (dt / 6.0);
    plant.v = v + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt / 6.0);
    plant.att = att + (w1 + w2 * 2.0 + w3 * 2.0 + w4) * (dt / 6.0);
}

fn synthetic_inputs(args: &Args, mpc: &mut Mpc, vehicle: &VehicleModel, mut on_step: impl FnMut(&mut Mpc, &InputStep)) -> f64 {
    let config = mpc.config().clone();
    let (dt, np) = (config.dt_s, config.np);
    let substeps = 50;
    let h = dt / f64::from(substeps);
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let (p0, v0) = lemniscate(args.omega, 0.0);
    let mut plant = Plant { p: p0, v: v0, att: Vector2::zeros() };
    let mean = Vector3::new(0.4, -0.3, 0.1);
    let (gust_sigma, gust_tau) = (0.6, 1.5);
    let mut gust = Vector3::zeros();
    let mut d_hat = Vector3::zeros();
    let mut sq_err = 0.0;
    for k in 0..args.steps {
        let t = k as f64 * dt;
        let yaw = yaw_ref(t);
        let reference: Vec<[f64; 6]> = (1..=np)
            .map(|i| {
                let (p, v) = lemniscate(args.omega, t + i as f64 * dt);
                [p.x, p.y, p.z, v.x, v.y, v.z]
            })
            .collect();
        let step = InputStep {
            x0: [plant.p.x, plant.p.y, plant.p.z, plant.v.x, plant.v.y, plant.v.z],
            attitude: [plant.att.x, plant.att.y],
            yaw,
            reference,
            d_hat: [d_hat.x, d_hat.y, d_hat.z],
            memory: None,
        };
        on_step(mpc, &step);
        let u = mpc.previous_input();
        for _ in 0..substeps {
            // first-order Gauss-Markov gusts, exact discretisation
            let phi = (-h / gust_tau).exp();
            let kick = gust_sigma * (1.0 - phi * phi).sqrt();
            gust = gust * phi + Vector3::new(gauss(&mut rng), gauss(&mut rng), 0.3 * gauss(&mut rng)) * kick;
            let d = mean + gust;
            plant_step(&mut plant, vehicle, &u, yaw, &d, h);
            // observer: first-order estimate of the true disturbance, 0.1 s
            d_hat += (d - d_hat) * (h / 0.1);
        }
        let (p_ref, _) = lemniscate(args.omega, t + dt);
        sq_err += (plant.p - p_ref).norm_squared();
    }
    (sq_err / args.steps as f64).sqrt()
}

/// Apply `--time-budget-us` and `--active-set-iterations` to an MPC configuration.
fn override_mpc(args: &Args, mpc: &mut MpcConfig) {
    if let Some(us) = args.time_budget_us {
        mpc.time_budget_us = (us > 0.0).then_some(us);
    }
    if let Some(n) = args.active_set_iterations {
        mpc.active_set_iterations = n;
    }
}

/// Fly the real closed loop until `args.steps` MPC steps are recorded (see the module docs).
fn fly_flights(args: &Args) -> Result<Flights, String> {
    let mut scenario = Scenario::builtin(&args.scenario).map_err(|e| e.to_string())?;
    if let Some(scale) = args.intensity_scale {
        scenario.disturbance.intensity_scale = scale;
    }
    let mut regulator = match &args.regulator {
        Some(file) => {
            let (weights, manifest) = quadgain_nn::export_paths(std::path::Path::new(file));
            let net = Transformer::load(&weights, &manifest).map_err(|e| format!("{file}: {e}"))?;
            Some(LearnedRegulator::new(std::sync::Arc::new(net)).map_err(|e| e.to_string())?)
        }
        None => None,
    };
    let kind = ControllerKind::from_name(&args.controller).map_err(|e| e.to_string())?;
    if !kind.uses_mpc() {
        return Err(format!("--controller {} flies no MPC", args.controller));
    }
    let path = std::sync::Arc::new(scenario.path.build(&scenario.path_options).map_err(|e| e.to_string())?);
    let mut config = config_for(kind);
    override_mpc(args, &mut config.mpc);
    let mut alpha = [0.0; 12];
    let (mut steps, mut qps, mut seeds, mut crashed) = (Vec::with_capacity(args.steps), Vec::with_capacity(args.steps), Vec::new(), 0);
    let mut mpc_config = None;
    let mut vehicle = None;
    while steps.len() < args.steps {
        let seed = scenario.seed + seeds.len() as u64;
        if seeds.len() > 1000 {
            return Err(format!("{} flights gave only {} MPC steps", seeds.len(), steps.len()));
        }
        seeds.push(seed);
        let mut flight = FlightLoop::with_path(&scenario, std::sync::Arc::clone(&path), kind, config.clone(), seed).map_err(|e| e.to_string())?;
        let mpc = flight.mpc().ok_or("the loop has no MPC")?;
        mpc_config.get_or_insert_with(|| mpc.config().clone());
        vehicle.get_or_insert(*mpc.vehicle());
        if let Some(reg) = regulator.as_mut() {
            reg.reset();
        }
        while flight.status() == FlightStatus::Running && steps.len() < args.steps {
            if let Some(reg) = regulator.as_mut() {
                reg.alpha(flight.features(), &mut alpha).map_err(|e| e.to_string())?;
            }
            let memory = flight.mpc().map(Mpc::memory);
            let info = flight.step(&alpha).map_err(|e| e.to_string())?;
            let (Some(status), Some(input), Some(mpc)) = (info.mpc_status, flight.mpc_input(), flight.mpc()) else {
                continue;
            };
            let v = mpc.qp_vectors();
            steps.push(InputStep {
                x0: input.x0.into(),
                attitude: input.attitude.into(),
                yaw: input.yaw,
                reference: input.reference.iter().map(|r| (*r).into()).collect(),
                d_hat: input.d_hat.into(),
                memory,
            });
            qps.push(FlightQp { q: v.q.to_vec(), b: v.b.to_vec(), z: v.z.to_vec(), status, solve_time_us: info.mpc_solve_time_us });
        }
        crashed += usize::from(matches!(flight.status(), FlightStatus::Crashed(_)));
    }
    let config = mpc_config.ok_or("no flight flown")?;
    let vehicle = vehicle.ok_or("no flight flown")?;
    Ok(Flights { steps, qps, config, vehicle, seeds, crashed })
}

/// Largest absolute elementwise difference of two equally long slices.
fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(if a.len() == b.len() { 0.0 } else { f64::INFINITY }, f64::max)
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let idx = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[idx]
}

/// Solve the recorded inputs in order (restoring each step's memory when recorded);
/// `check` compares each replayed QP with the flight's.
#[derive(Default)]
struct Replay {
    times: Vec<f64>,
    clarabel_times: Vec<f64>,
    fast: usize,
    fallbacks: usize,
    iterations: u64,
    working_set_steps: usize,
    max_qp_diff: f64,
    max_z_diff: f64,
    status_mismatches: usize,
    /// per step: status and solve time
    statuses: Vec<(MpcStatus, f64, u32)>,
    /// per step: the decision vector `z` (kept for the comparison with forced Clarabel)
    zs: Vec<Vec<f64>>,
    /// accepted active-set solutions failing the independent re-check
    kkt_failures: usize,
}

/// The QP recording being written (`--record`): steps written so far, for the separators.
struct Recorder {
    w: BufWriter<File>,
    written: usize,
}

fn replay_steps(
    mpc: &mut Mpc,
    steps: &[InputStep],
    flight: Option<&[FlightQp]>,
    mut record: Option<&mut Recorder>,
    np: usize,
    repeats: usize,
) -> Result<Replay, String> {
    let mut out = Replay { times: Vec::with_capacity(steps.len()), ..Replay::default() };
    let mut reference = vec![Vector6::zeros(); np];
    for (k, step) in steps.iter().enumerate() {
        if step.reference.len() != np {
            return Err(format!("step {k}: reference has {} rows, Np = {np}", step.reference.len()));
        }
        for (dst, src) in reference.iter_mut().zip(&step.reference) {
            *dst = Vector6::from_column_slice(src);
        }
        let (x0, att, d_hat) = (Vector6::from_column_slice(&step.x0), Vector2::from_column_slice(&step.attitude), Vector3::from_column_slice(&step.d_hat));
        // repeats need the memory to restore: the last solve is the step's result, timed by
        // the fastest repeat that ended with the same status (a preempted repeat can end on
        // the budget instead)
        let mut times = [(MpcStatus::NotRun, f64::INFINITY); 16];
        let n = if step.memory.is_some() { repeats.min(times.len()) } else { 1 };
        let mut last = None;
        for t in times.iter_mut().take(n) {
            if let Some(memory) = &step.memory {
                mpc.restore_memory(memory).map_err(|e| format!("step {k}: {e}"))?;
            }
            let s = mpc.solve_with_attitude(&x0, &att, step.yaw, &reference, &d_hat);
            *t = (s.status, s.solve_time_us);
            last = Some(s);
        }
        let mut sol = last.ok_or("no solve")?;
        sol.solve_time_us = times[..n].iter().filter(|(st, _)| *st == sol.status).map(|(_, t)| *t).fold(f64::INFINITY, f64::min);
        out.times.push(sol.solve_time_us);
        out.statuses.push((sol.status, sol.solve_time_us, sol.iterations));
        out.zs.push(mpc.qp_vectors().z.to_vec());
        if sol.status == MpcStatus::DualActiveSet {
            let certified = mpc.last_kkt().is_some_and(|k| k.certified());
            let qp = mpc.qp_data();
            let row = worst_row(&qp.a, &qp.b, mpc.qp_vectors().z);
            if !certified || row > 1e-9 {
                eprintln!("mpc_bench: step {k}: accepted active-set solution fails the re-check: {:?}, worst row {row:e}", mpc.last_kkt());
                out.kkt_failures += 1;
            }
        }
        if sol.status == MpcStatus::FastPath {
            out.fast += 1;
            out.working_set_steps += usize::from(mpc.last_working_set() > 0);
        } else if matches!(sol.status, MpcStatus::Solved | MpcStatus::AlmostSolved) {
            out.clarabel_times.push(sol.solve_time_us);
        }
        out.fallbacks += usize::from(sol.fallback);
        out.iterations += u64::from(sol.iterations);
        let v = mpc.qp_vectors();
        if let Some(f) = flight.and_then(|f| f.get(k)) {
            out.max_qp_diff = out.max_qp_diff.max(max_abs_diff(v.q, &f.q)).max(max_abs_diff(v.b, &f.b));
            if sol.status.is_ok() && f.status.is_ok() {
                out.max_z_diff = out.max_z_diff.max(max_abs_diff(v.z, &f.z));
            }
            out.status_mismatches += usize::from(sol.status != f.status);
        }
        if let Some(r) = record.as_mut() {
            let rs = RecordStep { yaw: v.yaw, status: sol.status, q: v.q, b: v.b, z: v.z };
            let sep = if r.written > 0 { "," } else { "" };
            let text = serde_json::to_string(&rs).map_err(|e| e.to_string())?;
            write!(r.w, "{sep}{text}").map_err(|e| e.to_string())?;
            r.written += 1;
        }
    }
    Ok(out)
}

/// Largest `(a_r^T z - b_r) / (1 + |b_r|)` over the rows.
fn worst_row(a: &quadgain_control::mpc::CscData, b: &[f64], z: &[f64]) -> f64 {
    let mut az = vec![0.0; a.m];
    for (j, zj) in z.iter().enumerate() {
        for k in a.colptr[j]..a.colptr[j + 1] {
            az[a.rowval[k]] += a.nzval[k] * zj;
        }
    }
    az.iter().zip(b).map(|(x, bi)| (x - bi) / (1.0 + bi.abs())).fold(f64::NEG_INFINITY, f64::max)
}


/// Count, p50, p99 and max of the solve times per tier.
fn tier_table(statuses: &[(MpcStatus, f64, u32)]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    let total = statuses.len().max(1) as f64;
    for tier in [MpcStatus::FastPath, MpcStatus::DualActiveSet, MpcStatus::Solved, MpcStatus::AlmostSolved, MpcStatus::BudgetExceeded, MpcStatus::Infeasible, MpcStatus::MaxIterations, MpcStatus::NumericalError] {
        let t = sorted(statuses.iter().filter(|(s, _, _)| *s == tier).map(|(_, t, _)| *t).collect());
        let it = sorted(statuses.iter().filter(|(s, _, _)| *s == tier).map(|(_, _, i)| f64::from(*i)).collect());
        if !t.is_empty() {
            out.insert(
                tier.as_str().into(),
                serde_json::json!({
                    "count": t.len(), "share": t.len() as f64 / total,
                    "p50_us": percentile(&t, 0.5), "p99_us": percentile(&t, 0.99), "max_us": t.last().copied(),
                    "iterations_p50": percentile(&it, 0.5), "iterations_p99": percentile(&it, 0.99), "iterations_max": it.last().copied(),
                }),
            );
        }
    }
    out.into()
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

fn run() -> Result<serde_json::Value, String> {
    let args = parse_args()?;
    // the QP source: the inputs to replay, or the synthetic flight flown below
    let flights = if args.source == "flight" { Some(fly_flights(&args)?) } else { None };
    let (base_config, vehicle) = if let Some(f) = &flights {
        (f.config.clone(), f.vehicle)
    } else {
        let mut c = MpcConfig { attitude_model: args.attitude_model, ..MpcConfig::default() };
        override_mpc(&args, &mut c);
        (c, VehicleModel::default())
    };
    let config = MpcConfig { force_clarabel: args.force_clarabel, ..base_config.clone() };
    let mut mpc = Mpc::new(config.clone(), vehicle).map_err(|e| e.to_string())?;
    let structure = mpc.qp_structure();

    let mut record = match &args.record {
        Some(path) => {
            let mut w = BufWriter::new(File::create(path).map_err(|e| format!("{path}: {e}"))?);
            let settings = serde_json::json!({
                "verbose": false, "presolve_enable": false, "input_sparse_dropzeros": false,
                "max_iter": config.max_iterations, "tol_gap_abs": config.tol_gap,
                "tol_gap_rel": config.tol_gap, "tol_feas": config.tol_feas,
            });
            write!(w, "{{\"structure\":{},\"settings\":{},\"steps\":[", serde_json::to_string(&structure).map_err(|e| e.to_string())?, settings)
                .map_err(|e| e.to_string())?;
            Some(Recorder { w, written: 0 })
        }
        None => None,
    };

    let mut extra = serde_json::Map::new();
    let replay = match args.source.as_str() {
        "synthetic" => {
            // the flying MPC is the timed one: each input is solved once, in order
            let mut steps = Vec::new();
            let mut times_in_flight = Replay::default();
            let np = config.np;
            let mut err = None;
            let rms = synthetic_inputs(&args, &mut mpc, &vehicle, |mpc, step| {
                let one = replay_steps(mpc, std::slice::from_ref(step), None, record.as_mut(), np, 1);
                match one {
                    Ok(r) => {
                        times_in_flight.times.extend(r.times);
                        times_in_flight.clarabel_times.extend(r.clarabel_times);
                        times_in_flight.fast += r.fast;
                        times_in_flight.fallbacks += r.fallbacks;
                        times_in_flight.iterations += r.iterations;
                        times_in_flight.working_set_steps += r.working_set_steps;
                    }
                    Err(e) => err = Some(e),
                }
                if args.save_inputs.is_some() {
                    steps.push(step.clone());
                }
            });
            if let Some(e) = err {
                return Err(e);
            }
            extra.insert("rms_position_error_m".into(), rms.into());
            if let Some(path) = &args.save_inputs {
                let f = File::create(path).map_err(|e| format!("{path}: {e}"))?;
                serde_json::to_writer(BufWriter::new(f), &Inputs { steps }).map_err(|e| e.to_string())?;
            }
            times_in_flight
        }
        "replay" => {
            let path = args.replay.as_deref().unwrap_or_default();
            let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
            let inputs: Inputs = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
            let steps = &inputs.steps[..inputs.steps.len().min(args.steps)];
            replay_steps(&mut mpc, steps, None, record.as_mut(), config.np, args.repeats)?
        }
        _ => {
            let f = flights.as_ref().ok_or("flight source without flights")?;
            let r = replay_steps(&mut mpc, &f.steps, Some(&f.qps), record.as_mut(), config.np, args.repeats)?;
            if r.max_qp_diff > 1e-12 {
                return Err(format!("the replayed QPs differ from the flight's by {:e} (q, b)", r.max_qp_diff));
            }
            // the same QPs with the fast paths off: Rust Clarabel on every QP
            let mut forced_mpc = Mpc::new(MpcConfig { force_clarabel: true, ..base_config.clone() }, vehicle).map_err(|e| e.to_string())?;
            let forced = replay_steps(&mut forced_mpc, &f.steps, Some(&f.qps), None, config.np, 1)?;
            // the tiers' solutions against Clarabel's on the same QPs (the steps Clarabel did
            // not solve itself in the tiered replay)
            let (mut max_dz, mut max_rel_j, mut compared) = (0.0_f64, 0.0_f64, 0_usize);
            for (k, ((st, _, _), z)) in r.statuses.iter().zip(&r.zs).enumerate() {
                if !matches!(st, MpcStatus::FastPath | MpcStatus::DualActiveSet) || forced.statuses[k].0 != MpcStatus::Solved {
                    continue;
                }
                let zc = &forced.zs[k];
                let q = &f.qps[k].q;
                let (j, jc) = (structure.objective(q, z), structure.objective(q, zc));
                max_rel_j = max_rel_j.max((j - jc).abs() / (1.0 + jc.abs()));
                max_dz = max_dz.max(max_abs_diff(z, zc));
                compared += 1;
            }
            extra.insert("vs_clarabel_compared".into(), compared.into());
            extra.insert("vs_clarabel_max_z_diff".into(), max_dz.into());
            extra.insert("vs_clarabel_max_rel_objective_diff".into(), max_rel_j.into());
            let forced_times = sorted(forced.times);
            let in_loop = sorted(f.qps.iter().map(|q| q.solve_time_us).collect());
            extra.insert("scenario".into(), args.scenario.clone().into());
            extra.insert("controller".into(), args.controller.clone().into());
            extra.insert("seeds".into(), f.seeds.clone().into());
            extra.insert("flights_crashed".into(), f.crashed.into());
            extra.insert("replay_max_qp_diff".into(), r.max_qp_diff.into());
            extra.insert("replay_max_z_diff".into(), r.max_z_diff.into());
            extra.insert("replay_status_mismatches".into(), r.status_mismatches.into());
            extra.insert("flight_in_loop_p50_us".into(), percentile(&in_loop, 0.5).into());
            extra.insert("flight_in_loop_p99_us".into(), percentile(&in_loop, 0.99).into());
            extra.insert("clarabel_forced_p50_us".into(), percentile(&forced_times, 0.5).into());
            extra.insert("clarabel_forced_p99_us".into(), percentile(&forced_times, 0.99).into());
            extra.insert("clarabel_forced_max_us".into(), forced_times.last().copied().unwrap_or(f64::NAN).into());
            extra.insert(
                "clarabel_forced_mean_iterations".into(),
                (forced.iterations as f64 / forced_times.len().max(1) as f64).into(),
            );
            extra.insert("clarabel_forced_max_z_diff".into(), forced.max_z_diff.into());
            if let Some(path) = &args.save_inputs {
                let file = File::create(path).map_err(|e| format!("{path}: {e}"))?;
                serde_json::to_writer(BufWriter::new(file), &Inputs { steps: f.steps.clone() }).map_err(|e| e.to_string())?;
            }
            r
        }
    };
    if let Some(mut r) = record {
        write!(r.w, "]}}").and_then(|()| r.w.flush()).map_err(|e| e.to_string())?;
    }
    let solves = replay.times.len();
    let times = sorted(replay.times);
    let clarabel_times = sorted(replay.clarabel_times);
    let (n, m) = mpc.qp_size();
    let mut out = serde_json::json!({
        "source": args.source,
        "solves": solves,
        "n": n,
        "m": m,
        "attitude_model": format!("{:?}", config.attitude_model),
        "hinf_enabled": config.hinf_enabled,
        "geofence": config.geofence.is_some(),
        "gamma": config.gamma,
        "gamma_min": mpc.gamma_min(),
        "p50_us": percentile(&times, 0.5),
        "p99_us": percentile(&times, 0.99),
        "p999_us": percentile(&times, 0.999),
        "max_us": times.last().copied().unwrap_or(f64::NAN),
        "mean_us": times.iter().sum::<f64>() / solves.max(1) as f64,
        "fast_path_rate": replay.fast as f64 / solves.max(1) as f64,
        "clarabel_steps": clarabel_times.len(),
        "clarabel_p50_us": percentile(&clarabel_times, 0.5),
        "clarabel_p99_us": percentile(&clarabel_times, 0.99),
        "clarabel_mean_iterations": replay.iterations as f64 / clarabel_times.len().max(1) as f64,
        "fallbacks": replay.fallbacks,
        "working_set_steps": replay.working_set_steps,
        "tiers": tier_table(&replay.statuses),
        "kkt_failures": replay.kkt_failures,
        "time_budget_us": config.time_budget_us,
        "intensity_scale": args.intensity_scale,
        "regulator": args.regulator,
        "repeats": args.repeats,
        "record": args.record,
    });
    if args.source == "synthetic" {
        out["omega_rad_s"] = args.omega.into();
    }
    if let Some(o) = out.as_object_mut() {
        o.extend(extra);
    }
    Ok(out)
}

fn main() {
    match run() {
        Ok(v) => println!("{v}"),
        Err(e) => {
            eprintln!("mpc_bench: {e}");
            std::process::exit(2);
        }
    }
}
