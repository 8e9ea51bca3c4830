//! Records and times the MPC's QPs over a closed-loop flight; prints one JSON object.
//!
//! ```text
//! cargo run --release -p quadgain-control --example mpc_bench -- \
//!     [--source flight | synthetic | replay --replay INPUTS.json] [--steps 5000] [--seed 1 (synthetic)]
//!     [--scenario V1_02_medium] [--controller hybrid-fixed]
//!     [--record QPS.json] [--attitude-model first_order|instant] [--save-inputs INPUTS.json]
//!     [--omega 1.0] [--force-clarabel]
//! ```
//!
//! `flight` (default): the real closed loop. [`FlightLoop`] flies the built-in `--scenario`
//! with `--controller` (`eval::config_for`, `alpha = 0`), seeds `scenario.seed + i` for
//! `i = 0, 1, ..` until `--steps` MPC steps are recorded. Each MPC step is recorded as the
//! inputs the loop gave the MPC ([`FlightLoop::mpc_input`]) plus the MPC's memory from before
//! the step ([`Mpc::memory`]: previous input, attitude estimate, plan). The timed replay then
//! feeds them to a fresh [`Mpc`] of the flight's MPC configuration, calling
//! [`Mpc::restore_memory`] (untimed) before each [`Mpc::solve_with_attitude`], so every
//! replayed QP is the flight's QP; this is checked (`replay_max_qp_diff`, the largest
//! difference of `q`, `b` from the flight's own [`Mpc::qp_vectors`], must be 0 to 1e-12).
//! The same replay with `force_clarabel` gives the `clarabel_forced_*` figures.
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
use quadgain_control::mpc::{translational_acceleration, AttitudeModel, Mpc, MpcConfig, MpcMemory, MpcStatus, VehicleModel};
use quadgain_control::{ControllerKind, FlightLoop, FlightStatus};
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

/// Fly the real closed loop until `args.steps` MPC steps are recorded (see the module docs).
fn fly_flights(args: &Args) -> Result<Flights, String> {
    let scenario = Scenario::builtin(&args.scenario).map_err(|e| e.to_string())?;
    let kind = ControllerKind::from_name(&args.controller).map_err(|e| e.to_string())?;
    if !kind.uses_mpc() {
        return Err(format!("--controller {} flies no MPC", args.controller));
    }
    let path = std::sync::Arc::new(scenario.path.build(&scenario.path_options).map_err(|e| e.to_string())?);
    let config = config_for(kind);
    let alpha = [0.0; 12];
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
        while flight.status() == FlightStatus::Running && steps.len() < args.steps {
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
    active_set_steps: usize,
    max_qp_diff: f64,
    max_z_diff: f64,
    status_mismatches: usize,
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
        if let Some(memory) = &step.memory {
            mpc.restore_memory(memory).map_err(|e| format!("step {k}: {e}"))?;
        }
        let sol = mpc.solve_with_attitude(
            &Vector6::from_column_slice(&step.x0),
            &Vector2::from_column_slice(&step.attitude),
            step.yaw,
            &reference,
            &Vector3::from_column_slice(&step.d_hat),
        );
        out.times.push(sol.solve_time_us);
        if sol.status == MpcStatus::FastPath {
            out.fast += 1;
            out.active_set_steps += usize::from(mpc.last_active_set() > 0);
        } else {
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

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

fn run() -> Result<serde_json::Value, String> {
    let args = parse_args()?;
    // the QP source: the inputs to replay, or the synthetic flight flown below
    let flights = if args.source == "flight" { Some(fly_flights(&args)?) } else { None };
    let (base_config, vehicle) = match &flights {
        Some(f) => (f.config.clone(), f.vehicle),
        None => (MpcConfig { attitude_model: args.attitude_model, ..MpcConfig::default() }, VehicleModel::default()),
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
                let one = replay_steps(mpc, std::slice::from_ref(step), None, record.as_mut(), np);
                match one {
                    Ok(r) => {
                        times_in_flight.times.extend(r.times);
                        times_in_flight.clarabel_times.extend(r.clarabel_times);
                        times_in_flight.fast += r.fast;
                        times_in_flight.fallbacks += r.fallbacks;
                        times_in_flight.iterations += r.iterations;
                        times_in_flight.active_set_steps += r.active_set_steps;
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
            replay_steps(&mut mpc, steps, None, record.as_mut(), config.np)?
        }
        _ => {
            let f = flights.as_ref().ok_or("flight source without flights")?;
            let r = replay_steps(&mut mpc, &f.steps, Some(&f.qps), record.as_mut(), config.np)?;
            if r.max_qp_diff > 1e-12 {
                return Err(format!("the replayed QPs differ from the flight's by {:e} (q, b)", r.max_qp_diff));
            }
            // the same QPs with the fast paths off: Rust Clarabel on every QP
            let mut forced_mpc = Mpc::new(MpcConfig { force_clarabel: true, ..base_config.clone() }, vehicle).map_err(|e| e.to_string())?;
            let forced = replay_steps(&mut forced_mpc, &f.steps, Some(&f.qps), None, config.np)?;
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
        "active_set_steps": replay.active_set_steps,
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
