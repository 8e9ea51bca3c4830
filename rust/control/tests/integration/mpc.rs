//! Numerical properties of the H-infinity MPC: linearisation, the closed-form inner max,
//! nominal limit, fast path versus Clarabel, constraint satisfaction, closed-loop convergence.
use nalgebra::{DMatrix, DVector, Vector2, Vector3, Vector6};
use quadgain_control::mpc::{
    continuous_model, discrete_model, translational_acceleration, AttitudeModel, Geofence, Mpc, MpcConfig,
    MpcStatus, VehicleModel,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The default configuration without the wall-time budget: these tests compare against
/// Clarabel, which takes milliseconds in test builds; the budget has its own tests
/// (`tests/integration/mpc_dual_active_set.rs`).
fn unbudgeted() -> MpcConfig {
    MpcConfig { time_budget_us: None, ..MpcConfig::default() }
}

fn assert_close(expected: f64, actual: f64, tol: f64, what: &str) {
    assert!(
        (expected - actual).abs() <= tol,
        "{what}: expected {expected}, got {actual} (|diff| = {:e} > {tol:e})",
        (expected - actual).abs()
    );
}

fn assert_mat_close(expected: &DMatrix<f64>, actual: &DMatrix<f64>, tol: f64, what: &str) {
    assert_eq!(expected.shape(), actual.shape(), "{what}: shape");
    let diff = (expected - actual).amax();
    assert!(diff <= tol, "{what}: max |diff| = {diff:e} > {tol:e}");
}


fn hover_reference(np: usize, p: Vector3<f64>) -> Vec<Vector6<f64>> {
    vec![Vector6::new(p.x, p.y, p.z, 0.0, 0.0, 0.0); np]
}

/// Nonlinear translational dynamics with a first-order attitude lag, state [p, v, phi, theta].
fn nonlinear_rhs(vehicle: &VehicleModel, tau: f64, psi: f64, x: &DVector<f64>, u: &Vector3<f64>) -> DVector<f64> {
    let v = Vector3::new(x[3], x[4], x[5]);
    let a = translational_acceleration(vehicle, &v, x[6], x[7], psi, u[2], &Vector3::zeros());
    DVector::from_vec(vec![x[3], x[4], x[5], a.x, a.y, a.z, (u[0] - x[6]) / tau, (u[1] - x[7]) / tau])
}

fn integrate(vehicle: &VehicleModel, tau: f64, psi: f64, x0: &DVector<f64>, u: &Vector3<f64>, t: f64) -> DVector<f64> {
    let steps = 400;
    let h = t / f64::from(steps);
    let mut x = x0.clone();
    for _ in 0..steps {
        let k1 = nonlinear_rhs(vehicle, tau, psi, &x, u);
        let k2 = nonlinear_rhs(vehicle, tau, psi, &(&x + &k1 * (h / 2.0)), u);
        let k3 = nonlinear_rhs(vehicle, tau, psi, &(&x + &k2 * (h / 2.0)), u);
        let k4 = nonlinear_rhs(vehicle, tau, psi, &(&x + &k3 * h), u);
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

#[test]
fn continuous_model_matches_finite_difference_of_nonlinear_acceleration() {
    let vehicle = VehicleModel::default();
    let config = MpcConfig { attitude_model: AttitudeModel::Instant, ..unbudgeted() };
    let hover = vehicle.hover_thrust_n();
    let h = 1e-5;
    for psi in [0.0, 0.7, -2.1, 3.0] {
        let lin = continuous_model(&config, &vehicle, psi);
        let acc = |v: Vector3<f64>, phi: f64, theta: f64, t: f64| {
            translational_acceleration(&vehicle, &v, phi, theta, psi, t, &Vector3::zeros())
        };
        for axis in 0..3 {
            let mut dv = Vector3::zeros();
            dv[axis] = h;
            let col = (acc(dv, 0.0, 0.0, hover) - acc(-dv, 0.0, 0.0, hover)) / (2.0 * h);
            for r in 0..3 {
                assert_close(lin.a[(3 + r, 3 + axis)], col[r], 1e-6, &format!("psi {psi}: dv'/dv[{r},{axis}]"));
            }
        }
        let z = Vector3::zeros();
        let cols = [
            (acc(z, h, 0.0, hover) - acc(z, -h, 0.0, hover)) / (2.0 * h),
            (acc(z, 0.0, h, hover) - acc(z, 0.0, -h, hover)) / (2.0 * h),
            (acc(z, 0.0, 0.0, hover + h) - acc(z, 0.0, 0.0, hover - h)) / (2.0 * h),
        ];
        for (j, col) in cols.iter().enumerate() {
            for r in 0..3 {
                assert_close(lin.b[(3 + r, j)], col[r], 1e-6, &format!("psi {psi}: dv'/du[{r},{j}]"));
            }
        }
        // hover is an equilibrium of the nonlinear model
        let a0 = acc(z, 0.0, 0.0, hover);
        assert!(a0.norm() < 1e-12, "psi {psi}: hover acceleration {a0}");
    }
}

#[test]
fn discrete_model_matches_finite_difference_of_integrated_nonlinear_model() {
    let vehicle = VehicleModel::default();
    let config = unbudgeted();
    assert_eq!(config.attitude_model, AttitudeModel::FirstOrder, "default attitude model");
    let hover = vehicle.hover_thrust_n();
    let (tau, dt) = (config.tau_att_s, config.dt_s);
    let h = 1e-4;
    for psi in [0.0, 0.9, -1.7, 2.8] {
        let lin = discrete_model(&config, &vehicle, psi);
        let x0 = DVector::zeros(8);
        let u0 = Vector3::new(0.0, 0.0, hover);
        for j in 0..8 {
            let mut e = DVector::zeros(8);
            e[j] = h;
            let col = (integrate(&vehicle, tau, psi, &(&x0 + &e), &u0, dt) - integrate(&vehicle, tau, psi, &(&x0 - &e), &u0, dt))
                / (2.0 * h);
            for r in 0..8 {
                assert_close(lin.a[(r, j)], col[r], 1e-6, &format!("psi {psi}: A[{r},{j}]"));
            }
        }
        for j in 0..3 {
            let mut e = Vector3::zeros();
            e[j] = h;
            let col = (integrate(&vehicle, tau, psi, &x0, &(u0 + e), dt) - integrate(&vehicle, tau, psi, &x0, &(u0 - e), dt))
                / (2.0 * h);
            for r in 0..8 {
                assert_close(lin.b[(r, j)], col[r], 1e-6, &format!("psi {psi}: B[{r},{j}]"));
            }
        }
    }
}

#[test]
fn hessian_is_yaw_invariant_with_isotropic_weights() {
    let mpc = Mpc::new(unbudgeted(), VehicleModel::default()).expect("default MPC");
    let pr = mpc.prediction();
    let (_, phi0, _, qt0) = pr.world_frame(0.0);
    let h0 = phi0.transpose() * &qt0 * &phi0;
    for yaw in [0.4, -1.3, 2.9] {
        let (_, phi, _, qt) = pr.world_frame(yaw);
        let h = phi.transpose() * &qt * &phi;
        assert_mat_close(&h0, &h, 1e-9 * h0.amax(), &format!("Phi^T Qtilde Phi at yaw {yaw}"));
        // the world-frame model is the directly discretised model at that yaw
        let direct = discrete_model(mpc.config(), mpc.vehicle(), yaw);
        let (s, c) = yaw.sin_cos();
        let mut rot = DMatrix::identity(8, 8);
        for p in [0, 3] {
            rot[(p, p)] = c;
            rot[(p, p + 1)] = -s;
            rot[(p + 1, p)] = s;
            rot[(p + 1, p + 1)] = c;
        }
        assert_mat_close(&direct.a, &(&rot * &pr.model.a * rot.transpose()), 1e-12, &format!("A(psi) = S A(0) S^T, yaw {yaw}"));
        assert_mat_close(&direct.b, &(&rot * &pr.model.b), 1e-12, &format!("B(psi) = S B(0), yaw {yaw}"));
    }
}

#[test]
fn closed_form_inner_max_equals_numeric_max() {
    let config = MpcConfig { np: 5, nc: 2, ..unbudgeted() };
    let probe = Mpc::new(config.clone(), VehicleModel::default()).expect("small MPC");
    let gamma = 3.0 * probe.gamma_min();
    let mpc = Mpc::new(MpcConfig { gamma, ..config }, VehicleModel::default()).expect("small MPC, gamma = 3 gamma_min");
    let pr = mpc.prediction();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for trial in 0..5 {
        let x0 = DVector::from_fn(pr.nx, |_, _| rng.random_range(-1.0..1.0));
        let u = DVector::from_fn(pr.phi.ncols(), |_, _| rng.random_range(-0.2..0.2));
        let xref = DVector::from_fn(pr.phi.nrows(), |_, _| rng.random_range(-1.0..1.0));
        let d_hat = DVector::from_fn(3, |_, _| rng.random_range(-0.5..0.5));
        let e = &pr.psi * &x0 + &pr.phi * &u + &pr.gamma_held * &d_hat - &xref;
        // brute force: gradient ascent on the concave quadratic in Delta
        let nd = pr.gamma_s.ncols();
        let qg = DMatrix::from_fn(pr.qbar.len(), nd, |r, c| pr.qbar[r] * pr.gamma_s[(r, c)]);
        let curvature = pr.gamma_s.transpose() * &qg;
        let step = 1.0 / (2.0 * (gamma * gamma + curvature.norm()));
        let mut delta = DVector::zeros(nd);
        for _ in 0..20_000 {
            let r = &e + &pr.gamma_s * &delta;
            let grad = (qg.transpose() * &r - &delta * (gamma * gamma)) * 2.0;
            delta += grad * step;
        }
        let numeric = pr.hinf_cost(&e, &delta);
        let closed = pr.worst_case_cost(&e);
        assert_close(closed, numeric, 1e-9 * closed.abs().max(1.0), &format!("trial {trial}: max_D J = E^T Qtilde E"));
        let star = pr.worst_case_deviation(&e).expect("H-infinity enabled");
        assert!((star - &delta).amax() < 1e-7, "trial {trial}: argmax Delta* matches gradient ascent");
        // any other deviation gives less
        let other = &delta + DVector::from_fn(nd, |_, _| rng.random_range(-0.1..0.1));
        assert!(pr.hinf_cost(&e, &other) < closed, "trial {trial}: perturbed Delta is not better");
    }
}

#[test]
fn huge_gamma_reproduces_nominal_mpc() {
    let vehicle = VehicleModel::default();
    let mut robust = Mpc::new(MpcConfig { gamma: 1e8, ..unbudgeted() }, vehicle).expect("gamma 1e8");
    let mut nominal = Mpc::new(MpcConfig { hinf_enabled: false, ..unbudgeted() }, vehicle).expect("nominal");
    assert_mat_close(
        &DMatrix::from_diagonal(&nominal.prediction().qbar),
        &robust.prediction().qtilde,
        1e-10,
        "Qtilde(gamma = 1e8) vs Qbar",
    );
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for step in 0..30 {
        // mix of fast-path and constrained states
        let scale = if step % 2 == 0 { 0.2 } else { 5.0 };
        let x0 = Vector6::from_fn(|_, _| rng.random_range(-scale..scale));
        let yaw = rng.random_range(-3.0..3.0);
        let d = Vector3::from_fn(|_, _| rng.random_range(-0.5..0.5));
        let reference = hover_reference(20, Vector3::zeros());
        let a = robust.solve(&x0, yaw, &reference, &d);
        let b = nominal.solve(&x0, yaw, &reference, &d);
        assert!(a.status.is_ok() && b.status.is_ok(), "step {step}: statuses {:?} {:?}", a.status, b.status);
        assert!((a.u - b.u).amax() <= 1e-6, "step {step}: u robust {} vs nominal {}", a.u, b.u);
    }
}

#[test]
fn hinf_term_changes_the_solution_at_paper_gamma() {
    let vehicle = VehicleModel::default();
    let robust = Mpc::new(unbudgeted(), vehicle).expect("gamma 1.5");
    let pr = robust.prediction();
    assert!(pr.gamma_min < 1.5, "gamma 1.5 admissible: gamma_min = {}", pr.gamma_min);
    assert!(pr.gamma_min > 0.5, "gamma 1.5 meaningful (not >> gamma_min): gamma_min = {}", pr.gamma_min);
    let extra = (&pr.qtilde - DMatrix::from_diagonal(&pr.qbar)).amax() / pr.qbar.amax();
    assert!(extra > 0.01, "Qtilde differs from Qbar by {extra} (relative)");
    println!("gamma_min = {}, max abs(Qtilde - Qbar) / max Qbar = {extra}", pr.gamma_min);
}

#[test]
fn fast_path_equals_clarabel_when_no_constraint_is_active() {
    let vehicle = VehicleModel::default();
    let tight = MpcConfig { tol_gap: 1e-10, tol_feas: 1e-10, ..unbudgeted() };
    let mut fast = Mpc::new(tight.clone(), vehicle).expect("fast");
    let mut forced = Mpc::new(MpcConfig { force_clarabel: true, ..tight }, vehicle).expect("forced");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut compared = 0;
    for trial in 0..40 {
        fast.reset();
        forced.reset();
        let x0 = Vector6::from_fn(|_, _| rng.random_range(-0.15..0.15));
        let yaw = rng.random_range(-3.1..3.1);
        let d = Vector3::from_fn(|_, _| rng.random_range(-0.3..0.3));
        let att = Vector2::from_fn(|_, _| rng.random_range(-0.05..0.05));
        let reference = hover_reference(20, Vector3::new(0.05, -0.05, 0.0));
        let a = fast.solve_with_attitude(&x0, &att, yaw, &reference, &d);
        let b = forced.solve_with_attitude(&x0, &att, yaw, &reference, &d);
        assert_eq!(b.status, MpcStatus::Solved, "trial {trial}: forced Clarabel");
        if a.status != MpcStatus::FastPath {
            continue;
        }
        compared += 1;
        assert_eq!(a.iterations, 0, "trial {trial}: fast path iterations");
        let (za, zb) = (fast.qp_vectors().z.to_vec(), forced.qp_vectors().z.to_vec());
        let diff = za.iter().zip(&zb).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(diff <= 1e-6, "trial {trial}: |z_fast - z_clarabel| = {diff:e}");
        assert!((a.u - b.u).amax() <= 1e-6, "trial {trial}: u fast {} vs clarabel {}", a.u, b.u);
    }
    assert!(compared >= 30, "only {compared} of 40 trials took the fast path");
}

#[test]
fn constrained_solutions_respect_every_bound() {
    let vehicle = VehicleModel::default();
    let config = MpcConfig {
        v_max_mps: [1.0, 1.0, 0.5],
        geofence: Some(Geofence { min_m: [-3.0, -3.0, -1.0], max_m: [3.0, 3.0, 3.0] }),
        ..unbudgeted()
    };
    let mut mpc = Mpc::new(config.clone(), vehicle).expect("constrained MPC");
    let hover = vehicle.hover_thrust_n();
    let tol = 1e-6;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut clarabel_steps = 0;
    for step in 0..60 {
        let x0 = Vector6::new(
            rng.random_range(-2.5..2.5),
            rng.random_range(-2.5..2.5),
            rng.random_range(-0.5..2.5),
            rng.random_range(-1.5..1.5),
            rng.random_range(-1.5..1.5),
            rng.random_range(-0.8..0.8),
        );
        let yaw = rng.random_range(-3.0..3.0);
        let target = Vector3::new(rng.random_range(-8.0..8.0), rng.random_range(-8.0..8.0), rng.random_range(-3.0..5.0));
        let reference = hover_reference(20, target);
        let u_prev = mpc.previous_input();
        let sol = mpc.solve(&x0, yaw, &reference, &Vector3::new(0.2, -0.1, 0.1));
        assert!(sol.status.is_ok(), "step {step}: status {:?}", sol.status);
        if sol.status != MpcStatus::FastPath || mpc.last_working_set() > 0 {
            clarabel_steps += 1;
        }
        let plan = mpc.plan();
        let z = mpc.qp_vectors().z.to_vec();
        let mut prev = u_prev;
        for (i, u) in plan.inputs.iter().enumerate() {
            assert!(u.x.abs() <= config.tilt_max_rad + tol, "step {step} i {i}: |phi_ref| = {}", u.x);
            assert!(u.y.abs() <= config.tilt_max_rad + tol, "step {step} i {i}: |theta_ref| = {}", u.y);
            assert!(u.z >= config.thrust_min_n - tol && u.z <= config.thrust_max_n + tol, "step {step} i {i}: thrust {}", u.z);
            for ch in 0..3 {
                assert!((u[ch] - prev[ch]).abs() <= config.du_max[ch] + tol, "step {step} i {i} ch {ch}: increment {}", u[ch] - prev[ch]);
            }
            prev = *u;
        }
        for (k, x) in plan.states.iter().enumerate() {
            let eps = z[24 + k];
            assert!(eps >= -tol, "step {step} k {k}: slack {eps}");
            for a in 0..3 {
                assert!(x[3 + a].abs() <= config.v_max_mps[a] + eps + tol, "step {step} k {k}: |v[{a}]| = {} > v_max + eps", x[3 + a]);
                let g = config.geofence.as_ref().expect("geofence");
                assert!(x[a] <= g.max_m[a] + eps + tol && x[a] >= g.min_m[a] - eps - tol, "step {step} k {k}: p[{a}] = {}", x[a]);
            }
        }
        assert!(sol.u.iter().all(|v| v.is_finite()), "step {step}: finite u");
        assert!((sol.u.z - hover).abs() < 30.0, "step {step}: thrust sane");
    }
    assert!(clarabel_steps > 40, "constraints were active in {clarabel_steps} of 60 steps");
}

#[test]
fn receding_horizon_converges_to_set_point_on_linear_model() {
    for attitude_model in [AttitudeModel::FirstOrder, AttitudeModel::Instant] {
        let vehicle = VehicleModel::default();
        let config = MpcConfig { attitude_model, ..unbudgeted() };
        let mut mpc = Mpc::new(config.clone(), vehicle).expect("MPC");
        let yaw = 0.8;
        let plant = discrete_model(&config, &vehicle, yaw);
        let nx = config.nx();
        let mut x = DVector::zeros(nx);
        x[0] = 2.0;
        x[1] = -1.5;
        x[2] = 0.7;
        let target = Vector3::new(0.5, 0.5, 1.0);
        let reference = hover_reference(20, target);
        let d = Vector3::new(0.3, -0.2, 0.1);
        let hover = vehicle.hover_thrust_n();
        let mut fast = 0;
        for _ in 0..200 {
            let x0 = Vector6::new(x[0], x[1], x[2], x[3], x[4], x[5]);
            let sol = if nx == 8 {
                mpc.solve_with_attitude(&x0, &Vector2::new(x[6], x[7]), yaw, &reference, &d)
            } else {
                mpc.solve(&x0, yaw, &reference, &d)
            };
            assert!(sol.status.is_ok(), "{attitude_model:?}: status {:?}", sol.status);
            fast += usize::from(sol.status == MpcStatus::FastPath);
            let u = DVector::from_vec(vec![sol.u.x, sol.u.y, sol.u.z - hover]);
            x = &plant.a * &x + &plant.b * u + &plant.bd * DVector::from_vec(vec![d.x, d.y, d.z]);
        }
        for i in 0..3 {
            assert_close(target[i], x[i], 1e-3, &format!("{attitude_model:?}: final position[{i}]"));
            assert_close(0.0, x[3 + i], 1e-3, &format!("{attitude_model:?}: final velocity[{i}]"));
        }
        assert!(fast > 100, "{attitude_model:?}: fast path in {fast} of 200 steps");
    }
}

#[test]
fn working_set_fast_path_equals_clarabel_on_constrained_states() {
    let vehicle = VehicleModel::default();
    let tight = MpcConfig { tol_gap: 1e-10, tol_feas: 1e-10, ..unbudgeted() };
    let mut fast = Mpc::new(tight.clone(), vehicle).expect("fast");
    let mut forced = Mpc::new(MpcConfig { force_clarabel: true, ..tight }, vehicle).expect("forced");
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut certified, mut to_clarabel) = (0, 0);
    for trial in 0..60 {
        fast.reset();
        forced.reset();
        // position errors up to 1.5 m and speeds up to 1 m/s: a few input/increment bounds active
        let x0 = Vector6::new(
            rng.random_range(-1.5..1.5),
            rng.random_range(-1.5..1.5),
            rng.random_range(-0.5..0.5),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            0.0,
        );
        let yaw = rng.random_range(-3.1..3.1);
        let d = Vector3::from_fn(|_, _| rng.random_range(-0.3..0.3));
        let reference = hover_reference(20, Vector3::zeros());
        let a = fast.solve(&x0, yaw, &reference, &d);
        let b = forced.solve(&x0, yaw, &reference, &d);
        assert_eq!(b.status, MpcStatus::Solved, "trial {trial}: forced Clarabel");
        if a.status == MpcStatus::FastPath && fast.last_working_set() > 0 {
            certified += 1;
            let (za, zb) = (fast.qp_vectors().z.to_vec(), forced.qp_vectors().z.to_vec());
            let diff = za.iter().zip(&zb).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            // the interior-point iterate stays ~1e-6 inside active bounds; the working-set point is
            // exactly on them, so compare objectives too: the certified point must not be worse
            assert!(diff <= 1e-5, "trial {trial}: working set of {} rows: |z - z_clarabel| = {diff:e}", fast.last_working_set());
            let qp = fast.qp_data();
            let (ja, jb) = (qp.objective(&za), qp.objective(&zb));
            assert!(ja <= jb + 1e-9 * jb.abs().max(1.0), "trial {trial}: objective active set {ja} vs Clarabel {jb}");
            let mut az = vec![0.0; qp.m];
            for (j, zj) in za.iter().enumerate() {
                for k in qp.a.colptr[j]..qp.a.colptr[j + 1] {
                    az[qp.a.rowval[k]] += qp.a.nzval[k] * zj;
                }
            }
            let viol = az.iter().zip(&qp.b).map(|(a, b)| a - b).fold(f64::NEG_INFINITY, f64::max);
            assert!(viol <= 1e-9, "trial {trial}: active-set point violates a row by {viol:e}");
        } else if a.status != MpcStatus::FastPath {
            to_clarabel += 1;
        }
        assert!((a.u - b.u).amax() <= 1e-6, "trial {trial}: u {} vs clarabel {}", a.u, b.u);
    }
    assert!(certified >= 10, "active-set path certified {certified} of 60 (Clarabel: {to_clarabel})");
}
