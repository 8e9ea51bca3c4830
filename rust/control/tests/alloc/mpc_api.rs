//! API checks of the MPC: configuration validation, errors, fallback, export, allocation.
//!
//! Every test holds the binary's one lock ([`crate::serial`]) so that the allocation count sees
//! only its own test.
use std::sync::Arc;

use nalgebra::{Vector2, Vector3, Vector6};
use quadgain_control::mpc::{Mpc, MpcConfig, MpcShared, MpcSolution, MpcStatus, QpData, VehicleModel};
use quadgain_control::ControlError;
use stats_alloc::Region;

use crate::{serial, GLOBAL};

/// The default configuration without the wall-time budget: these tests compare against
/// Clarabel, which takes milliseconds in test builds; the budget has its own tests
/// (`tests/integration/mpc_dual_active_set.rs`).
fn unbudgeted() -> MpcConfig {
    MpcConfig { time_budget_us: None, ..MpcConfig::default() }
}

/// Allocation counts of `f`, the quietest of three runs: the test harness's own threads
/// (result printing, output capture) allocate now and then while a test runs, and the global
/// allocator counts them too; an allocation made by `f` itself shows in every run.
fn quietest(mut f: impl FnMut()) -> stats_alloc::Stats {
    (0..3)
        .map(|_| {
            let region = Region::new(GLOBAL);
            f();
            region.change()
        })
        .min_by_key(|s| (s.allocations + s.reallocations, s.bytes_allocated))
        .expect("three runs")
}

fn reference(np: usize, p: Vector3<f64>) -> Vec<Vector6<f64>> {
    vec![Vector6::new(p.x, p.y, p.z, 0.0, 0.0, 0.0); np]
}

fn invalid_name(err: ControlError) -> &'static str {
    match err {
        ControlError::InvalidParameter { name, .. } => name,
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

#[test]
fn default_config_is_valid_and_round_trips_through_json() {
    let _g = serial();
    let config = unbudgeted();
    config.validate().expect("default config valid");
    config.validate_with(&VehicleModel::default()).expect("default config valid for the default vehicle");
    let json = serde_json::to_string(&config).expect("serialise");
    let back: MpcConfig = serde_json::from_str(&json).expect("deserialise");
    assert_eq!(config, back, "JSON round trip");
    let partial: MpcConfig = serde_json::from_str(r#"{"np": 10, "nc": 4}"#).expect("partial config");
    assert_eq!((partial.np, partial.nc, partial.gamma), (10, 4, 1.5), "missing fields take defaults");
    assert!(serde_json::from_str::<MpcConfig>(r#"{"gama": 2.0}"#).is_err(), "unknown field rejected");
}

#[test]
fn validation_names_the_offending_field() {
    let _g = serial();
    let base = MpcConfig::default();
    let cases: Vec<(MpcConfig, &str)> = vec![
        (MpcConfig { dt_s: 0.0, ..base.clone() }, "dt_s"),
        (MpcConfig { nc: 30, ..base.clone() }, "nc"),
        (MpcConfig { np: 0, ..base.clone() }, "np"),
        (MpcConfig { gamma: f64::NAN, ..base.clone() }, "gamma"),
        (MpcConfig { r_du: [1.0, 0.0, 1.0], ..base.clone() }, "r_du[1]"),
        (MpcConfig { du_max: [0.1, 0.1, -1.0], ..base.clone() }, "du_max[2]"),
        (MpcConfig { v_max_mps: [1.0, f64::INFINITY, 1.0], ..base.clone() }, "v_max_mps[1]"),
        (MpcConfig { slack_weight: 0.0, ..base.clone() }, "slack_weight"),
        (MpcConfig { thrust_max_n: 1.0, ..base.clone() }, "thrust_max_n"),
        (MpcConfig { tilt_max_rad: 2.0, ..base.clone() }, "tilt_max_rad"),
    ];
    for (config, field) in cases {
        let err = config.validate().expect_err(field);
        assert_eq!(invalid_name(err), field, "error names {field}");
    }
    // thrust bounds that do not bracket hover (m g = 11.772 N)
    let config = MpcConfig { thrust_max_n: 11.0, thrust_min_n: 1.0, ..base.clone() };
    let err = Mpc::new(config, VehicleModel::default()).expect_err("hover above thrust_max");
    assert_eq!(invalid_name(err), "thrust_max_n", "thrust_max below hover");
    let vehicle = VehicleModel { mass_kg: -1.0, ..VehicleModel::default() };
    let err = Mpc::new(base, vehicle).expect_err("negative mass");
    assert_eq!(invalid_name(err), "vehicle.mass_kg", "vehicle field named");
}

#[test]
fn inadmissible_gamma_reports_the_smallest_admissible_gamma() {
    let _g = serial();
    let vehicle = VehicleModel::default();
    let gamma_min = Mpc::new(unbudgeted(), vehicle).expect("default").gamma_min();
    for gamma in [0.5 * gamma_min, gamma_min] {
        let err = Mpc::new(MpcConfig { gamma, ..unbudgeted() }, vehicle).expect_err("gamma too small");
        match &err {
            ControlError::InadmissibleGamma { gamma: g, gamma_min: gm, disturbance_unit_mps2 } => {
                assert_eq!(*g, gamma, "reported gamma");
                assert!((gm - gamma_min).abs() <= 1e-12 * gamma_min, "reported gamma_min {gm} vs {gamma_min}");
                assert_eq!(*disturbance_unit_mps2, unbudgeted().disturbance_unit_mps2, "reported scaling");
            }
            other => panic!("expected InadmissibleGamma, got {other:?}"),
        }
        let msg = err.to_string();
        assert!(msg.contains(&format!("gamma_min = {gamma_min}")), "message states gamma_min: {msg}");
    }
    Mpc::new(MpcConfig { gamma: 1.001 * gamma_min, ..unbudgeted() }, vehicle).expect("gamma just above gamma_min");
    // a larger disturbance unit raises gamma_min proportionally
    let scaled = MpcConfig { disturbance_unit_mps2: 2.0 * unbudgeted().disturbance_unit_mps2, gamma: 10.0, ..unbudgeted() };
    let gm2 = Mpc::new(scaled, vehicle).expect("gamma 10").gamma_min();
    assert!((gm2 - 2.0 * gamma_min).abs() <= 1e-9 * gamma_min, "gamma_min scales with d_nom: {gm2} vs {}", 2.0 * gamma_min);
}

#[test]
fn wrong_dimensions_and_non_finite_input_are_reported() {
    let _g = serial();
    let mut mpc = Mpc::new(unbudgeted(), VehicleModel::default()).expect("default");
    let x0 = Vector6::zeros();
    let d = Vector3::zeros();
    let short = reference(19, Vector3::zeros());
    match mpc.try_solve(&x0, 0.0, &short, &d) {
        Err(ControlError::DimensionMismatch { what, expected, got }) => {
            assert!(what.starts_with("reference"), "names the reference: {what}");
            assert_eq!((expected, got), (20, 19), "expected Np rows");
        }
        other => panic!("expected DimensionMismatch, got {other:?}"),
    }
    let good = reference(20, Vector3::zeros());
    let mut nan_x = x0;
    nan_x[4] = f64::NAN;
    assert_eq!(non_finite(mpc.try_solve(&nan_x, 0.0, &good, &d)), Some("x0"), "NaN in x0");
    assert_eq!(non_finite(mpc.try_solve(&x0, f64::NAN, &good, &d)), Some("yaw"), "NaN yaw");
    let mut nan_ref = good.clone();
    nan_ref[7][2] = f64::INFINITY;
    assert_eq!(non_finite(mpc.try_solve(&x0, 0.0, &nan_ref, &d)), Some("reference"), "inf in reference");
    assert_eq!(non_finite(mpc.try_solve(&x0, 0.0, &good, &Vector3::new(0.0, f64::NAN, 0.0))), Some("d_hat"), "NaN d_hat");
    assert_eq!(non_finite(mpc.try_solve_with_attitude(&x0, Some(&Vector2::new(f64::NAN, 0.0)), 0.0, &good, &d)), Some("attitude"), "NaN attitude");
    // the infallible solve falls back to hover and reports it
    let sol = mpc.solve(&nan_x, 0.0, &good, &d);
    assert_eq!(sol.status, MpcStatus::NumericalError, "status on NaN input");
    assert!(sol.fallback, "fallback flagged");
    assert_eq!(sol.u, Vector3::new(0.0, 0.0, VehicleModel::default().hover_thrust_n()), "hover without a plan");
    let sol = mpc.solve(&x0, 0.0, &short, &d);
    assert!(sol.fallback && sol.status == MpcStatus::NumericalError, "wrong length -> fallback");
}

#[test]
fn fallback_shifts_the_previous_plan_then_hovers() {
    let _g = serial();
    let vehicle = VehicleModel::default();
    let mut mpc = Mpc::new(unbudgeted(), vehicle).expect("default");
    let good = reference(20, Vector3::new(3.0, -2.0, 1.0));
    let sol = mpc.solve(&Vector6::zeros(), 0.3, &good, &Vector3::zeros());
    assert!(sol.status.is_ok() && !sol.fallback, "first solve ok: {:?}", sol.status);
    let planned: Vec<Vector3<f64>> = mpc.plan().inputs.clone();
    let bad = reference(20, Vector3::new(f64::NAN, 0.0, 0.0));
    for (i, planned_u) in planned.iter().enumerate().skip(1) {
        let sol = mpc.solve(&Vector6::zeros(), 0.3, &bad, &Vector3::zeros());
        assert!(sol.fallback, "step {i}: fallback");
        assert!((sol.u - planned_u).amax() < 1e-12, "step {i}: shifted plan input {} vs {planned_u}", sol.u);
        assert_eq!(mpc.plan().age, i, "plan age");
    }
    let sol = mpc.solve(&Vector6::zeros(), 0.3, &bad, &Vector3::zeros());
    assert_eq!(sol.u, Vector3::new(0.0, 0.0, vehicle.hover_thrust_n()), "plan exhausted -> hover");
    assert!(!mpc.plan().valid, "plan invalid once exhausted");
    mpc.reset();
    assert_eq!(mpc.previous_input(), Vector3::new(0.0, 0.0, vehicle.hover_thrust_n()), "reset to hover");
}

#[test]
fn exported_qp_solved_by_clarabel_matches_the_mpc() {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
    let _g = serial();
    let config = MpcConfig { force_clarabel: true, ..unbudgeted() };
    let mut mpc = Mpc::new(config, VehicleModel::default()).expect("default");
    let sol = mpc.solve(&Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0), 1.1, &reference(20, Vector3::new(6.0, 3.0, 1.0)), &Vector3::new(0.2, 0.0, 0.0));
    assert_eq!(sol.status, MpcStatus::Solved, "status");
    let qp: QpData = serde_json::from_str(&serde_json::to_string(&mpc.qp_data()).expect("serialise")).expect("deserialise");
    assert_eq!((qp.n, qp.m), mpc.qp_size(), "sizes");
    assert_eq!(qp.nonnegative_cone, qp.m, "one nonnegative cone");
    let p = CscMatrix::new(qp.n, qp.n, qp.p.colptr, qp.p.rowval, qp.p.nzval);
    let a = CscMatrix::new(qp.m, qp.n, qp.a.colptr, qp.a.rowval, qp.a.nzval);
    let settings = DefaultSettingsBuilder::default().verbose(false).presolve_enable(false).build().expect("settings");
    let mut solver = DefaultSolver::new(&p, &qp.q, &a, &qp.b, &[SupportedConeT::NonnegativeConeT(qp.m)], settings).expect("setup");
    solver.solve();
    let z = mpc.qp_vectors().z;
    let diff = solver.solution.x.iter().zip(z).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(diff <= 1e-6, "fresh Clarabel on the exported QP vs the MPC's updated solver: {diff:e}");
    let structure = mpc.qp_structure();
    let (s, c) = 1.1_f64.sin_cos();
    let rebuilt: Vec<f64> = structure.a_const.iter().zip(&structure.a_cos).zip(&structure.a_sin).map(|((a0, ac), as_)| a0 + c * ac + s * as_).collect();
    assert_eq!(rebuilt, mpc.qp_data().a.nzval, "A = a_const + cos a_cos + sin a_sin");
}

#[test]
fn solve_loop_allocates_nothing_after_setup() {
    let _g = serial();
    let vehicle = VehicleModel::default();
    let refs = [reference(20, Vector3::new(0.02, 0.0, 0.0)), reference(20, Vector3::new(8.0, -6.0, 2.0))];
    let mut fast_mpc = Mpc::new(unbudgeted(), vehicle).expect("fast");
    let mut forced = Mpc::new(MpcConfig { force_clarabel: true, ..unbudgeted() }, vehicle).expect("forced");
    // warm up once so that lazily created solver internals exist
    let _ = fast_mpc.solve(&Vector6::zeros(), 0.1, &refs[0], &Vector3::zeros());
    let _ = forced.solve(&Vector6::zeros(), 0.1, &refs[1], &Vector3::zeros());

    let mut fast_steps = 0;
    let fast_stats = quietest(|| {
        for k in 0..50 {
            let sol = fast_mpc.solve(&Vector6::zeros(), 0.1 + 0.01 * f64::from(k), &refs[0], &Vector3::new(0.1, 0.0, 0.0));
            fast_steps += usize::from(sol.status == MpcStatus::FastPath);
        }
    });
    assert_eq!(fast_steps, 150, "all steps on the fast path");
    assert_eq!(fast_stats.allocations + fast_stats.reallocations, 0, "fast path allocations: {fast_stats:?}");

    // active-set fast path: a 1.5 m step saturates the tilt bounds for a few steps (the
    // active-set tier off, so that the steps it would take go to Clarabel as before)
    let mut active = Mpc::new(MpcConfig { active_set_iterations: 0, ..unbudgeted() }, vehicle).expect("active set");
    let step_ref = reference(20, Vector3::new(1.5, -1.0, 0.3));
    let _ = active.solve(&Vector6::zeros(), 0.2, &step_ref, &Vector3::zeros());
    let (mut certified, mut clarabel) = (0, 0);
    let active_stats = quietest(|| {
        // the same ten steps from reset in each run
        active.reset();
        (certified, clarabel) = (0, 0);
        for k in 0..10 {
            let sol = active.solve(&Vector6::zeros(), 0.2 + 0.01 * f64::from(k), &step_ref, &Vector3::zeros());
            certified += usize::from(sol.status == MpcStatus::FastPath && active.last_working_set() > 0);
            clarabel += usize::from(sol.status != MpcStatus::FastPath);
        }
    });
    assert!(certified > 0, "the active-set path was exercised ({certified} steps)");
    // steps the active set could not certify went to Clarabel: its one timer block each (below)
    assert_eq!(active_stats.reallocations, 0, "active-set loop reallocations: {active_stats:?}");
    assert!(active_stats.allocations <= clarabel, "active-set loop: {active_stats:?} with {clarabel} Clarabel steps");

    // the active-set tier (default configuration) on QPs whose soft rows bind
    let mut tier2 = Mpc::new(unbudgeted(), vehicle).expect("tier 2");
    let fast_x0 = Vector6::new(0.0, 0.0, 0.0, 5.0, -4.0, 0.0);
    let _ = tier2.solve(&fast_x0, 0.3, &refs[1], &Vector3::zeros());
    let mut tier2_steps = 0;
    let tier2_stats = quietest(|| {
        tier2.reset();
        tier2_steps = 0;
        for k in 0..10 {
            let sol = tier2.solve(&fast_x0, 0.3 + 0.02 * f64::from(k), &refs[1], &Vector3::new(0.5, 0.0, 0.0));
            assert!(matches!(sol.status, MpcStatus::FastPath | MpcStatus::DualActiveSet), "step {k}: {sol:?}");
            tier2_steps += usize::from(sol.status == MpcStatus::DualActiveSet);
        }
    });
    assert!(tier2_steps > 0, "the active-set tier was exercised");
    assert_eq!(tier2_stats.allocations + tier2_stats.reallocations, 0, "active-set tier allocations: {tier2_stats:?}");

    let clarabel_stats = quietest(|| {
        for k in 0..20 {
            let sol = forced.solve(&Vector6::zeros(), 0.1 + 0.05 * f64::from(k), &refs[1], &Vector3::new(0.1, 0.0, 0.0));
            assert_eq!(sol.status, MpcStatus::Solved, "step {k}: Clarabel path");
        }
    });
    // Clarabel 0.11 `solve()` resets its timer tree, dropping the nested timer map of
    // "IP iteration", and rebuilds it: one short-lived heap block per solve inside Clarabel
    // (clarabel-0.11.1/src/timers/timers.rs, `InnerTimer::reset`). Nothing else allocates.
    assert!(clarabel_stats.reallocations == 0, "Clarabel path reallocations: {clarabel_stats:?}");
    assert!(clarabel_stats.allocations <= 20, "Clarabel path: at most one allocation per solve: {clarabel_stats:?}");
    assert!(clarabel_stats.bytes_allocated <= 20 * 512, "Clarabel path: under 512 bytes per solve: {clarabel_stats:?}");
    assert_eq!(clarabel_stats.allocations, clarabel_stats.deallocations, "Clarabel path: nothing retained: {clarabel_stats:?}");
}

/// Everything a step returns except its wall time, plus the instance's plan and decision
/// vector, as bits.
fn step_bits(sol: &MpcSolution, mpc: &Mpc) -> Vec<u64> {
    let mut bits = vec![sol.iterations.into(), u64::from(sol.fallback), sol.status as u64];
    bits.extend(sol.u.iter().map(|v| v.to_bits()));
    bits.extend(mpc.qp_vectors().z.iter().map(|v| v.to_bits()));
    bits.extend(mpc.qp_vectors().q.iter().chain(mpc.qp_vectors().b).map(|v| v.to_bits()));
    let plan = mpc.plan();
    bits.extend(plan.inputs.iter().flat_map(|u| u.iter().map(|v| v.to_bits())));
    bits.extend(plan.states.iter().flat_map(|x| x.iter().map(|v| v.to_bits())));
    bits.extend(plan.attitude.iter().flat_map(|a| a.iter().map(|v| v.to_bits())));
    bits.extend(mpc.previous_input().iter().map(|v| v.to_bits()));
    bits
}

/// The input of step `k` of run `run`: distinct states, yaws (so `A` changes), references
/// and disturbances per run.
type Case = (Vector6<f64>, Vector2<f64>, f64, Vec<Vector6<f64>>, Vector3<f64>);

fn shared_case(run: usize, k: usize) -> Case {
    let (r, t) = (run as f64, k as f64);
    let x0 = Vector6::new(0.1 * t, -0.05 * r * t, 0.02 * t, 0.3 - 0.1 * r, 0.2 * r, -0.05 * t);
    let att = Vector2::new(0.01 * t * (1.0 - r), -0.02 * r);
    // run 0 keeps its yaw for a few steps (A is not rewritten by it), run 1 turns every step
    let yaw = if run == 0 { 0.3 * (k / 3) as f64 } else { -0.7 + 0.11 * t };
    let target = Vector3::new(2.0 - 3.0 * r, 1.5 * r - 0.5 * t, 0.5 + 0.1 * t);
    let d = Vector3::new(0.2 * r - 0.1, 0.05 * t, -0.1 * r);
    (x0, att, yaw, reference(20, target), d)
}

#[test]
fn instances_sharing_one_part_solve_exactly_like_independent_ones() {
    fn assert_send<T: Send>() {}
    fn assert_send_sync<T: Send + Sync>() {}
    let _g = serial();
    assert_send::<Mpc>();
    assert_send_sync::<MpcShared>();

    let vehicle = VehicleModel::default();
    for config in [MpcConfig { force_clarabel: true, ..unbudgeted() }, unbudgeted()] {
        let mut independent = [Mpc::new(config.clone(), vehicle).expect("a"), Mpc::new(config.clone(), vehicle).expect("b")];
        let first = Mpc::new(config.clone(), vehicle).expect("shared");
        let second = first.fork();
        let third = Mpc::from_shared(Arc::clone(first.shared()));
        assert!(Arc::ptr_eq(first.shared(), second.shared()) && Arc::ptr_eq(first.shared(), third.shared()));
        let mut shared = [first, second];
        let mut clarabel_steps = 0;
        // interleave: run 0, run 1, run 0, ... on the shared pair; each independent instance
        // flies its run alone
        for k in 0..24 {
            for run in 0..2 {
                let (x0, att, yaw, refs, d) = shared_case(run, k);
                let a = independent[run].solve_with_attitude(&x0, &att, yaw, &refs, &d);
                let b = shared[run].solve_with_attitude(&x0, &att, yaw, &refs, &d);
                clarabel_steps += usize::from(a.status != MpcStatus::FastPath);
                assert_eq!(
                    step_bits(&a, &independent[run]),
                    step_bits(&b, &shared[run]),
                    "force_clarabel {}: run {run}, step {k}: {a:?} vs {b:?}",
                    config.force_clarabel
                );
            }
        }
        if config.force_clarabel {
            assert_eq!(clarabel_steps, 48, "every step went to Clarabel");
        }
        // a snapshot taken from a shared instance continues exactly in an independent one
        let memory = shared[1].memory();
        let mut restored = Mpc::new(config.clone(), vehicle).expect("restored");
        restored.restore_memory(&memory).expect("same horizon");
        let mut fresh = shared[0].fork();
        fresh.restore_memory(&memory).expect("same horizon");
        let (x0, att, yaw, refs, d) = shared_case(1, 30);
        let a = restored.solve_with_attitude(&x0, &att, yaw, &refs, &d);
        let b = fresh.solve_with_attitude(&x0, &att, yaw, &refs, &d);
        assert_eq!(step_bits(&a, &restored), step_bits(&b, &fresh), "restored memory on a fork");
    }
}

/// The input a `NonFiniteInput` error names (`None` for any other outcome).
fn non_finite<T>(r: Result<T, ControlError>) -> Option<&'static str> {
    match r {
        Err(ControlError::NonFiniteInput { what }) => Some(what),
        _ => None,
    }
}
