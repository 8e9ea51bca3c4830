//! Records and times the MPC's QPs over a closed-loop flight; prints one JSON object.
//!
//! ```text
//! cargo run --release -p quadgain-control --example mpc_bench -- \
//!     [--source synthetic | --source replay --replay INPUTS.json] [--steps 5000] [--seed 1]
//!     [--record QPS.json] [--attitude-model first_order|instant] [--save-inputs INPUTS.json]
//!     [--omega 1.0] [--force-clarabel]
//! ```
//!
//! `synthetic`: the MPC flies receding-horizon on the nonlinear translational model
//! (`translational_acceleration`, RK4 at 1 kHz) with a first-order attitude lag (tau 0.08 s),
//! a seeded wind-like disturbance (mean plus first-order Gauss-Markov gusts), an observer
//! estimate lagging the true disturbance by 0.1 s, tracking a 2 m x 1 m lemniscate
//! (`--omega` rad/s, default 1.0: peak 1.4 m/s, 2 m/s^2) with slowly varying yaw. `replay`: the MPC is fed recorded inputs
//! (`{"steps": [{"x0": [6], "attitude": [2], "yaw": f, "reference": [[6] x Np], "d_hat": [3]}]}`),
//! e.g. a recording of the real closed loop. `--record` writes every QP
//! (structure once, then per step yaw, q, b and the MPC's solution z) for `bench_mpc.py`.
use std::fs::File;
use std::io::{BufWriter, Write};

use nalgebra::{Vector2, Vector3, Vector6};
use quadgain_control::mpc::{translational_acceleration, AttitudeModel, Mpc, MpcConfig, MpcStatus, VehicleModel};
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
        source: "synthetic".into(),
        replay: None,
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
    if args.source != "synthetic" && args.source != "replay" {
        return Err(format!("--source must be synthetic or replay, got {}", args.source));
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

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let idx = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[idx]
}

fn run() -> Result<serde_json::Value, String> {
    let args = parse_args()?;
    let vehicle = VehicleModel::default();
    let config = MpcConfig { attitude_model: args.attitude_model, force_clarabel: args.force_clarabel, ..MpcConfig::default() };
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
            Some(w)
        }
        None => None,
    };
    let mut times = Vec::with_capacity(args.steps);
    let mut clarabel_times = Vec::new();
    let (mut fast, mut fallbacks, mut iterations, mut active_set_steps) = (0usize, 0usize, 0u64, 0usize);
    let mut saved = Vec::new();
    let mut err: Option<String> = None;
    let mut reference = vec![Vector6::zeros(); config.np];
    let mut handle = |mpc: &mut Mpc, step: &InputStep| {
        if step.reference.len() != reference.len() {
            err = Some(format!("reference has {} rows, Np = {}", step.reference.len(), reference.len()));
            return;
        }
        for (dst, src) in reference.iter_mut().zip(&step.reference) {
            *dst = Vector6::from_column_slice(src);
        }
        let sol = mpc.solve_with_attitude(
            &Vector6::from_column_slice(&step.x0),
            &Vector2::from_column_slice(&step.attitude),
            step.yaw,
            &reference,
            &Vector3::from_column_slice(&step.d_hat),
        );
        times.push(sol.solve_time_us);
        if sol.status == MpcStatus::FastPath {
            fast += 1;
            active_set_steps += usize::from(mpc.last_active_set() > 0);
        } else {
            clarabel_times.push(sol.solve_time_us);
        }
        fallbacks += usize::from(sol.fallback);
        iterations += u64::from(sol.iterations);
        if let Some(w) = record.as_mut() {
            let v = mpc.qp_vectors();
            let rs = RecordStep { yaw: v.yaw, status: sol.status, q: v.q, b: v.b, z: v.z };
            let sep = if times.len() > 1 { "," } else { "" };
            if let Err(e) = serde_json::to_string(&rs).map_err(|e| e.to_string()).and_then(|s| write!(w, "{sep}{s}").map_err(|e| e.to_string())) {
                err = Some(e);
            }
        }
        if args.save_inputs.is_some() {
            saved.push(step.clone());
        }
    };
    let rms = if args.source == "synthetic" {
        Some(synthetic_inputs(&args, &mut mpc, &vehicle, &mut handle))
    } else {
        let path = args.replay.as_deref().unwrap_or_default();
        let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
        let inputs: Inputs = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
        for step in inputs.steps.iter().take(args.steps) {
            handle(&mut mpc, step);
        }
        None
    };
    if let Some(e) = err {
        return Err(e);
    }
    if let Some(mut w) = record {
        write!(w, "]}}").and_then(|()| w.flush()).map_err(|e| e.to_string())?;
    }
    if let Some(path) = &args.save_inputs {
        let f = File::create(path).map_err(|e| format!("{path}: {e}"))?;
        serde_json::to_writer(BufWriter::new(f), &Inputs { steps: saved }).map_err(|e| e.to_string())?;
    }
    let solves = times.len();
    times.sort_by(f64::total_cmp);
    clarabel_times.sort_by(f64::total_cmp);
    let (n, m) = mpc.qp_size();
    Ok(serde_json::json!({
        "source": args.source,
        "omega_rad_s": args.omega,
        "solves": solves,
        "n": n,
        "m": m,
        "attitude_model": format!("{:?}", config.attitude_model),
        "gamma": config.gamma,
        "gamma_min": mpc.gamma_min(),
        "p50_us": percentile(&times, 0.5),
        "p99_us": percentile(&times, 0.99),
        "p999_us": percentile(&times, 0.999),
        "max_us": times.last().copied().unwrap_or(f64::NAN),
        "mean_us": times.iter().sum::<f64>() / solves.max(1) as f64,
        "fast_path_rate": fast as f64 / solves.max(1) as f64,
        "clarabel_p50_us": percentile(&clarabel_times, 0.5),
        "clarabel_p99_us": percentile(&clarabel_times, 0.99),
        "clarabel_mean_iterations": iterations as f64 / clarabel_times.len().max(1) as f64,
        "fallbacks": fallbacks,
        "active_set_steps": active_set_steps,
        "rms_position_error_m": rms,
        "record": args.record,
    }))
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
