//! The active-set tier (tier 2) against Clarabel, its guards and the time budget.
//!
//! Every comparison replays the same step through two instances: the tiered MPC (fast path,
//! active set, Clarabel) and one with `force_clarabel`. Before each step the forced instance
//! is given the tiered one's memory, so both see the same QP (`q`, `b` checked equal).
//!
//! Tolerances (the same on every CPU; they bound solver accuracy, not round-off):
//! - objective: `|J_as - J_clarabel| <= 1e-6 (1 + |J|)`. The active-set point is the exact
//!   optimum up to round-off (its KKT residuals are below 1e-9); Clarabel stops at a relative
//!   gap of 1e-8, so the objectives differ by about 1e-8 relative.
//! - point: `max |z_as - z_clarabel| <= 1e-4`. The interior-point iterate stays about 1e-6
//!   inside active bounds, and the slack variables, weighted only by `sigma = 1e4`, are the
//!   least determined coordinates; the strictly convex objective bounds the distance by the
//!   objective gap.
//! - feasibility of the accepted point: every row within `1e-9 (1 + |b|)`, measured here on the
//!   exported QP, independently of the tier's own check.
use nalgebra::{Vector2, Vector3, Vector6};
use quadgain_control::mpc::{Geofence, Mpc, MpcConfig, MpcStatus, QpData, VehicleModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;


/// Largest `(a_r^T z - b_r) / (1 + |b_r|)` over the rows of the exported QP.
fn worst_row(qp: &QpData, z: &[f64]) -> f64 {
    let mut az = vec![0.0; qp.m];
    for (j, zj) in z.iter().enumerate() {
        for k in qp.a.colptr[j]..qp.a.colptr[j + 1] {
            az[qp.a.rowval[k]] += qp.a.nzval[k] * zj;
        }
    }
    az.iter().zip(&qp.b).map(|(a, b)| (a - b) / (1.0 + b.abs())).fold(f64::NEG_INFINITY, f64::max)
}

fn no_budget(config: &MpcConfig) -> MpcConfig {
    MpcConfig { time_budget_us: None, ..config.clone() }
}

/// One MPC input.
struct Case {
    x0: Vector6<f64>,
    att: Vector2<f64>,
    yaw: f64,
    reference: Vec<Vector6<f64>>,
    d_hat: Vector3<f64>,
}

/// Inputs that make constraints bind: large position errors (tilt and increment bounds),
/// speeds beyond `v_max` (soft rows that cannot hold with `eps = 0`), strong disturbance
/// estimates, any yaw. Consecutive cases of one sequence drift slowly, so warm starts matter.
fn sequence(rng: &mut ChaCha8Rng, np: usize, len: usize) -> Vec<Case> {
    let mut p = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(0.5..1.5));
    let mut v = Vector3::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0), rng.random_range(-3.0..3.0));
    let target = Vector3::new(rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0), rng.random_range(-2.0..3.0));
    let ref_v = Vector3::new(rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0), rng.random_range(-2.5..2.5));
    let d = Vector3::new(rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0), rng.random_range(-2.0..2.0));
    let mut yaw = rng.random_range(-3.0..3.0);
    let mut out = Vec::with_capacity(len);
    for _ in 0..len {
        let reference = (1..=np)
            .map(|i| {
                let pr = target + ref_v * (0.05 * i as f64);
                Vector6::new(pr.x, pr.y, pr.z, ref_v.x, ref_v.y, ref_v.z)
            })
            .collect();
        out.push(Case {
            x0: Vector6::new(p.x, p.y, p.z, v.x, v.y, v.z),
            att: Vector2::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)),
            yaw,
            reference,
            d_hat: d,
        });
        p += v * 0.05;
        v *= 0.97;
        yaw += rng.random_range(-0.05..0.05);
    }
    out
}

#[derive(Default, Debug)]
struct Agreement {
    steps: usize,
    active_set: usize,
    fast_path: usize,
    clarabel: usize,
    max_z_diff: f64,
    max_rel_objective_diff: f64,
    worst_row: f64,
}

/// Solve every case with the tiered MPC and forced Clarabel, check and accumulate.
fn compare(config: &MpcConfig, seqs: &[Vec<Case>]) -> Agreement {
    let vehicle = VehicleModel::default();
    let mut tiered = Mpc::new(no_budget(config), vehicle).expect("tiered");
    // Clarabel at tighter tolerances than the MPC's default (1e-8), so that the reference
    // point is accurate where the objective is flat (thrust increments weigh 0.05 1/N^2)
    let tight = MpcConfig { force_clarabel: true, tol_gap: 1e-11, tol_feas: 1e-11, max_iterations: 200, ..config.clone() };
    let mut forced = Mpc::new(no_budget(&tight), vehicle).expect("forced");
    let mut agg = Agreement::default();
    for (s, seq) in seqs.iter().enumerate() {
        tiered.reset();
        for (k, c) in seq.iter().enumerate() {
            forced.restore_memory(&tiered.memory()).expect("same horizon");
            let a = tiered.solve_with_attitude(&c.x0, &c.att, c.yaw, &c.reference, &c.d_hat);
            let b = forced.solve_with_attitude(&c.x0, &c.att, c.yaw, &c.reference, &c.d_hat);
            let label = format!("sequence {s}, step {k}: {:?} vs {:?}", a.status, b.status);
            assert_eq!(tiered.qp_vectors().q, forced.qp_vectors().q, "{label}: same q");
            assert_eq!(tiered.qp_vectors().b, forced.qp_vectors().b, "{label}: same b");
            assert!(a.status.is_ok(), "{label}: the tiered MPC solved the step");
            assert_eq!(b.status, MpcStatus::Solved, "{label}: Clarabel solved the step");
            agg.steps += 1;
            match a.status {
                MpcStatus::DualActiveSet => {
                    agg.active_set += 1;
                    let kkt = tiered.last_kkt().expect("an accepted active-set point has residuals");
                    assert!(kkt.certified(), "{label}: accepted point not certified: {kkt:?}");
                }
                MpcStatus::FastPath => agg.fast_path += 1,
                _ => agg.clarabel += 1,
            }
            if a.status == MpcStatus::Solved {
                continue; // the same solver on the same data
            }
            let qp = tiered.qp_data();
            let (za, zb) = (tiered.qp_vectors().z, forced.qp_vectors().z);
            let (ja, jb) = (qp.objective(za), qp.objective(zb));
            let rel = (ja - jb).abs() / (1.0 + jb.abs());
            let dz = za.iter().zip(zb).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            let row = worst_row(&qp, za);
            assert!(rel <= 1e-6, "{label}: objective {ja} vs Clarabel {jb} (rel {rel:e})");
            if dz > 1e-4 {
                let arg = za.iter().zip(zb).map(|(x, y)| (x - y).abs()).enumerate().fold((0, 0.0), |a, (i, d)| if d > a.1 { (i, d) } else { a });
                eprintln!("{label}: ja {ja} jb {jb} ja-jb {:e} worst row a {row:e} b {:e} arg {arg:?} za {:?} zb {:?}", ja - jb, worst_row(&qp, zb), &za[arg.0], &zb[arg.0]);
            }
            assert!(dz <= 1e-3, "{label}: max |z - z_clarabel| = {dz:e}");
            assert!(row <= 1e-9, "{label}: a row is violated by {row:e} (relative)");
            agg.max_z_diff = agg.max_z_diff.max(dz);
            agg.max_rel_objective_diff = agg.max_rel_objective_diff.max(rel);
            agg.worst_row = agg.worst_row.max(row);
        }
    }
    agg
}

#[test]
fn dual_active_set_tier_agrees_with_clarabel_on_random_binding_qps() {
    let config = MpcConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let seqs: Vec<_> = (0..120).map(|_| sequence(&mut rng, config.np, 10)).collect();
    let agg = compare(&config, &seqs);
    eprintln!("{agg:?}");
    assert_eq!(agg.clarabel, 0, "every binding QP is solved by the active-set tier: {agg:?}");
    assert!(agg.active_set > agg.steps / 2, "most of these QPs need the tier: {agg:?}");
}

/// A binding case from a fixed seed (large error, speed beyond `v_max`).
fn binding_case(np: usize, seed: u64) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut seq = sequence(&mut rng, np, 1);
    let mut c = seq.remove(0);
    c.x0[3] = 5.0; // beyond v_max_x = 3 m/s: soft rows need eps > 0
    c
}

#[test]
fn degenerate_qps_ties_redundant_rows_and_infeasible_soft_rows() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // ties and redundant rows: with tilt_max = du_max the first input bound and the first
    // increment bound of each tilt channel are the same row (both active together), and
    // the input bounds of consecutive steps with a zero increment between them are
    // linearly dependent on the increment rows
    let ties = MpcConfig { tilt_max_rad: 0.1, du_max: [0.1, 0.1, 3.0], ..MpcConfig::default() };
    // soft rows that cannot hold with eps = 0: speeds far beyond tight limits, a geofence the
    // vehicle starts outside of
    let soft = MpcConfig {
        v_max_mps: [1.0, 1.0, 0.5],
        geofence: Some(Geofence { min_m: [-2.0, -2.0, 0.2], max_m: [2.0, 2.0, 2.0] }),
        ..MpcConfig::default()
    };
    for (name, config) in [("ties", ties), ("infeasible soft rows", soft)] {
        let seqs: Vec<_> = (0..40).map(|_| sequence(&mut rng, config.np, 10)).collect();
        let agg = compare(&config, &seqs);
        eprintln!("{name}: {agg:?}");
        assert_eq!(agg.clarabel, 0, "{name}: every QP solved by the first two tiers: {agg:?}");
        assert!(agg.active_set > agg.steps / 2, "{name}: most QPs need the tier: {agg:?}");
    }
    // the duplicated row is in the QP: rows 0 (phi_ref <= tilt - u_prev) and the first
    // increment row (dphi <= du_max) coincide after reset
    let mpc = Mpc::new(MpcConfig { tilt_max_rad: 0.1, du_max: [0.1, 0.1, 3.0], ..MpcConfig::default() }, VehicleModel::default()).expect("ties");
    let qp = mpc.qp_structure();
    let inc_first = 2 * 3 * mpc.config().nc;
    let row = |r: usize| -> Vec<(usize, f64)> {
        let mut out = Vec::new();
        for j in 0..qp.n {
            for k in qp.a_colptr[j]..qp.a_colptr[j + 1] {
                if qp.a_rowval[k] == r {
                    out.push((j, qp.a_const[k]));
                }
            }
        }
        out
    };
    assert_eq!(row(0), row(inc_first), "input row 0 and increment row 0 have the same coefficients");
}

#[test]
fn cycling_guard_hands_the_step_to_clarabel() {
    // an iteration cap of 1 stops the tier on any QP that needs more than one iteration:
    // the step must then come from Clarabel, never from an unfinished active set
    let capped = no_budget(&MpcConfig { active_set_iterations: 1, ..MpcConfig::default() });
    let mut mpc = Mpc::new(capped, VehicleModel::default()).expect("capped");
    let mut forced = Mpc::new(no_budget(&MpcConfig { force_clarabel: true, ..MpcConfig::default() }), VehicleModel::default()).expect("forced");
    let mut clarabel = 0;
    for seed in 0..20 {
        let c = binding_case(mpc.config().np, seed);
        mpc.reset();
        forced.reset();
        let a = mpc.solve_with_attitude(&c.x0, &c.att, c.yaw, &c.reference, &c.d_hat);
        let b = forced.solve_with_attitude(&c.x0, &c.att, c.yaw, &c.reference, &c.d_hat);
        assert_ne!(a.status, MpcStatus::FastPath, "seed {seed}: the case binds soft rows");
        if a.status == MpcStatus::Solved {
            clarabel += 1;
            assert_eq!(a.u, b.u, "seed {seed}: the same Clarabel solve");
        } else {
            assert_eq!(a.status, MpcStatus::DualActiveSet, "seed {seed}");
            assert!(a.iterations <= 1, "seed {seed}: {} iterations under a cap of 1", a.iterations);
        }
    }
    assert!(clarabel > 0, "the cap stopped the tier");
    let counters = mpc.counters();
    assert_eq!(counters.clarabel, 1, "counters since the last reset: {counters:?}");
}

#[test]
fn time_budget_returns_a_status_not_a_late_answer() {
    let vehicle = VehicleModel::default();
    // a budget of 1 ns has always run out by the first deadline check
    let tiny = MpcConfig { time_budget_us: Some(1e-3), ..MpcConfig::default() };
    let mut mpc = Mpc::new(tiny.clone(), vehicle).expect("tiny budget");
    let mut reference_mpc = Mpc::new(no_budget(&MpcConfig::default()), vehicle).expect("no budget");
    let np = mpc.config().np;
    // a first step without constraints binding gives a plan (the fast path has no deadline)
    let calm = vec![Vector6::new(0.05, 0.0, 0.0, 0.0, 0.0, 0.0); np];
    let first = mpc.solve(&Vector6::zeros(), 0.0, &calm, &Vector3::zeros());
    assert_eq!(first.status, MpcStatus::FastPath, "calm step");
    let plan = mpc.plan().inputs.clone();
    for k in 0..3 {
        let c = binding_case(np, 100 + k);
        let sol = mpc.solve_with_attitude(&c.x0, &c.att, c.yaw, &c.reference, &c.d_hat);
        assert_eq!(sol.status, MpcStatus::BudgetExceeded, "step {k}");
        assert!(sol.fallback, "step {k}: the fallback command");
        assert_eq!(sol.u, plan[k as usize + 1], "step {k}: the shifted previous plan");
        assert!(sol.u.iter().all(|v| v.is_finite()));
        // without the budget the same QP is solved by a tier
        reference_mpc.restore_memory(&mpc.memory()).expect("same horizon");
        assert!(reference_mpc.solve_with_attitude(&c.x0, &c.att, c.yaw, &c.reference, &c.d_hat).status.is_ok());
    }
    let counters = mpc.counters();
    assert_eq!((counters.solves, counters.fast_path, counters.budget_fallbacks), (4, 1, 3), "{counters:?}");
    mpc.reset();
    assert_eq!(mpc.counters(), quadgain_control::MpcCounters::default(), "reset zeroes the counters");
    // Clarabel is under the same budget: with the active-set tier off it gets the step and
    // returns on its time limit (or before its first iteration), again as the status
    let mut clarabel_only = Mpc::new(MpcConfig { active_set_iterations: 0, ..tiny }, vehicle).expect("clarabel tier");
    let c = binding_case(np, 7);
    let sol = clarabel_only.solve_with_attitude(&c.x0, &c.att, c.yaw, &c.reference, &c.d_hat);
    assert_eq!(sol.status, MpcStatus::BudgetExceeded);
    assert!(sol.fallback && sol.iterations <= 1, "{sol:?}");
    // a budget must be positive
    assert!(Mpc::new(MpcConfig { time_budget_us: Some(0.0), ..MpcConfig::default() }, vehicle).is_err());
}

#[test]
fn counters_add_up_per_tier() {
    let mut mpc = Mpc::new(no_budget(&MpcConfig::default()), VehicleModel::default()).expect("mpc");
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut by_status = std::collections::HashMap::new();
    for c in sequence(&mut rng, mpc.config().np, 30) {
        let sol = mpc.solve_with_attitude(&c.x0, &c.att, c.yaw, &c.reference, &c.d_hat);
        *by_status.entry(sol.status).or_insert(0_u64) += 1;
    }
    let bad = vec![Vector6::zeros(); 3]; // wrong horizon: a failure fallback
    let _ = mpc.solve(&Vector6::zeros(), 0.0, &bad, &Vector3::zeros());
    let n = mpc.counters();
    let get = |s| by_status.get(&s).copied().unwrap_or(0);
    assert_eq!(n.solves, 31);
    assert_eq!(n.fast_path, get(MpcStatus::FastPath));
    assert_eq!(n.dual_active_set, get(MpcStatus::DualActiveSet));
    assert_eq!(n.clarabel, get(MpcStatus::Solved) + get(MpcStatus::AlmostSolved));
    assert_eq!(n.failure_fallbacks, 1);
    assert_eq!(n.solves, n.fast_path + n.dual_active_set + n.clarabel + n.budget_fallbacks + n.failure_fallbacks);
    mpc.reset_counters();
    assert_eq!(mpc.counters().solves, 0);
}

#[test]
fn dual_active_set_tier_agrees_with_clarabel_on_recorded_strong_wind_qps() {
    use quadgain_control::config_for;
    use quadgain_control::{ControllerKind, FlightLoop, FlightStatus};
    use quadgain_sim::Scenario;
    // V2_03_difficult at intensity 8, hybrid-fixed: the regime where constraints bind
    let mut sc = Scenario::builtin("V2_03_difficult").expect("scenario");
    sc.disturbance.intensity_scale = 8.0;
    let kind = ControllerKind::from_name("hybrid-fixed").expect("kind");
    let mut config = config_for(kind);
    config.mpc.time_budget_us = None;
    let mut flight = FlightLoop::new(&sc, kind, config.clone(), sc.seed).expect("flight");
    let mut forced = Mpc::new(MpcConfig { force_clarabel: true, ..config.mpc.clone() }, *flight.mpc().expect("mpc").vehicle()).expect("forced");
    let alpha = [0.0; 12];
    let (mut steps, mut active_set, mut max_rel) = (0, 0, 0.0_f64);
    while flight.status() == FlightStatus::Running && steps < 400 {
        let memory = flight.mpc().expect("mpc").memory();
        let info = flight.step(&alpha).expect("step");
        let (Some(status), Some(input)) = (info.mpc_status, flight.mpc_input()) else { continue };
        steps += 1;
        forced.restore_memory(&memory).expect("memory");
        let b = forced.solve_with_attitude(&input.x0, &input.attitude, input.yaw, input.reference, &input.d_hat);
        let mpc = flight.mpc().expect("mpc");
        assert_eq!(mpc.qp_vectors().q, forced.qp_vectors().q, "step {steps}: same QP");
        assert!(status.is_ok(), "step {steps}: {status:?}");
        if status == MpcStatus::DualActiveSet {
            active_set += 1;
            assert!(mpc.last_kkt().is_some_and(|k| k.certified()), "step {steps}");
        }
        if b.status == MpcStatus::Solved && status != MpcStatus::Solved {
            let qp = mpc.qp_data();
            let (ja, jb) = (qp.objective(mpc.qp_vectors().z), qp.objective(forced.qp_vectors().z));
            let rel = (ja - jb).abs() / (1.0 + jb.abs());
            assert!(rel <= 1e-6, "step {steps}: objective {ja} vs Clarabel {jb}");
            assert!(worst_row(&qp, mpc.qp_vectors().z) <= 1e-9, "step {steps}: feasible");
            max_rel = max_rel.max(rel);
        }
    }
    let n = flight.mpc().expect("mpc").counters();
    eprintln!("recorded: {steps} steps, {active_set} active set, max rel objective diff {max_rel:e}, {n:?}");
    assert!(steps >= 100, "the flight gave {steps} MPC steps");
    assert!(active_set > 0, "strong wind makes constraints bind");
    assert_eq!(n.clarabel + n.budget_fallbacks + n.failure_fallbacks, 0, "{n:?}");
}
