//! One outer period of the loop, along the data flow: measurement, upper layer (MPC or the
//! cascade's position loop), `inner_hz / outer_hz` observer + PID + mixer steps, each holding
//! its rotor command over `physics_hz / inner_hz` physics steps, then the features and the
//! crash rules (module docs of [`super`]).
use nalgebra::{Vector2, Vector3, Vector4, Vector6};
use quadgain_sim::path::Reference;
use quadgain_sim::state::euler_rate_matrix;
use quadgain_sim::State;

use crate::error::ControlError;
use crate::features::step_features;
use crate::mpc::MpcStatus;
use crate::pid::PidInput;
use crate::smdob::AttitudeObserverInput;

use super::{state_is_finite, CrashReason, FlightLoop, FlightStatus, InnerSample, MpcInputState, StepInfo, PID_OUTPUT_SCALE};

impl FlightLoop {
    /// Advance one outer period with the gain-adjustment factor `alpha` (ignored, i.e. zero,
    /// for controllers that do not adapt their gains).
    ///
    /// # Errors
    /// A non-finite `alpha` (naming its index), or a step after the run ended.
    pub fn step(&mut self, alpha: &[f64; 12]) -> Result<StepInfo, ControlError> {
        if self.s.status != FlightStatus::Running {
            return Err(ControlError::Finished);
        }
        let applied = if self.kind.adapts_gains() {
            let clipped = crate::pid::clip_alpha(alpha)?;
            // no regulator, RL policy or user export can leave the certified box (alpha = 0,
            // the box's centre, needs no search)
            if clipped == [0.0; 12] {
                clipped
            } else {
                self.gain_certificate()?.map_or(clipped, |c| c.project(&clipped))
            }
        } else {
            [0.0; 12]
        };
        self.s.pid.set_alpha(&applied)?;
        self.s.alpha = *self.s.pid.alpha();

        let outer_dt = 1.0 / f64::from(self.config.outer_hz);
        let inner_dt = 1.0 / f64::from(self.config.inner_hz);
        let t0 = self.s.world.time();
        let y0 = self.s.world.measure();
        if self.kind.uses_pid() {
            let n = &self.setup.nominal;
            let tilt = y0.euler.x.abs().max(y0.euler.y.abs());
            self.s.hover.start_period(y0.v.z, outer_dt, tilt, n.gravity, n.k_d / n.mass);
        }
        let r0 = self.setup.path.sample(t0);
        let (mpc_status, solve_us, fallback) = self.upper_layer(t0, &y0, &r0, outer_dt);

        let mut chatter = 0.0;
        let out_start = self.s.pid_out_norm;
        let mut diverged = !state_is_finite(&y0);
        for i in 0..self.inner_per_outer {
            if diverged {
                break;
            }
            let y = if i == 0 { y0 } else { self.s.world.measure() };
            if !state_is_finite(&y) {
                diverged = true;
                break;
            }
            let frac = i as f64 / self.inner_per_outer as f64;
            let t = t0 + i as f64 * inner_dt;
            match self.inner_step(&y, t, frac, inner_dt) {
                Ok(()) => {}
                // finite but huge measurements can overflow inside a layer: the same divergence
                Err(ControlError::NonFinite { .. } | ControlError::NonFiniteInput { .. }) => {
                    diverged = true;
                    break;
                }
                Err(e) => return Err(e),
            }
            let mut change = 0.0;
            let out = self.lower_outputs();
            for c in 0..4 {
                let n = out[c] / PID_OUTPUT_SCALE[c];
                change += (n - self.s.pid_out_norm[c]).abs();
                self.s.pid_out_norm[c] = n;
            }
            if i > 0 || self.s.period > 0 {
                chatter += change / 4.0;
            }
        }
        let increment = (0..4).map(|c| (self.s.pid_out_norm[c] - out_start[c]).abs()).sum::<f64>() / 4.0;
        self.s.features.push(&step_features(&self.s.pid))?;
        self.s.period += 1;

        let t = self.s.world.time();
        let truth = *self.s.world.true_state();
        let r = self.setup.path.sample(t);
        let err = (truth.p - r.p).norm();
        self.s.status = if diverged { FlightStatus::Crashed(CrashReason::NonFiniteState) } else { self.judge(&truth, err) };
        Ok(StepInfo {
            t,
            p: truth.p.into(),
            p_ref: r.p.into(),
            position_error_m: err,
            mpc_status,
            mpc_solve_time_us: solve_us,
            mpc_fallback: fallback,
            mpc_fallbacks: self.mpc.as_ref().map_or(0, |m| {
                let c = m.counters();
                c.budget_fallbacks + c.failure_fallbacks
            }),
            alpha: self.s.alpha,
            chattering: chatter / self.inner_per_outer as f64,
            control_increment: increment,
            status: self.s.status,
        })
    }

    /// MPC (or cascade position loop) at the start of a period: sets `u_ref` and `z_plan`.
    fn upper_layer(&mut self, t0: f64, y: &State, r0: &Reference, dt: f64) -> (Option<MpcStatus>, f64, bool) {
        let yaw_ref = r0.yaw;
        if let Some(mpc) = self.mpc.as_mut() {
            for (k, row) in self.reference_rows.iter_mut().enumerate() {
                let rk = self.setup.path.sample(t0 + (k + 1) as f64 * dt);
                *row = Vector6::new(rk.p.x, rk.p.y, rk.p.z, rk.v.x, rk.v.y, rk.v.z);
            }
            let x0 = Vector6::new(y.p.x, y.p.y, y.p.z, y.v.x, y.v.y, y.v.z);
            // horizontal estimate only: the vertical one is cancelled by the PID's thrust
            // feedforward (module docs, "compensated exactly once")
            let d_hat = if self.kind.uses_smdob() {
                let [dx, dy, _] = self.s.translational_observer.estimate();
                Vector3::new(dx, dy, 0.0) * self.config.observer_scale
            } else {
                Vector3::zeros()
            };
            let att = Vector2::new(y.euler.x, y.euler.y);
            let sol = mpc.solve_with_attitude(&x0, &att, y.euler.z, &self.reference_rows, &d_hat);
            self.mpc_input = Some(MpcInputState { x0, attitude: att, yaw: y.euler.z, d_hat });
            self.s.u_ref = [sol.u.x, sol.u.y, yaw_ref, sol.u.z];
            let plan = mpc.plan();
            let next = plan.states.first().copied().unwrap_or(x0);
            self.s.z_plan = [[y.p.z, y.v.z], [next[2], next[5]]];
            (Some(sol.status), sol.solve_time_us, sol.fallback)
        } else if !self.kind.uses_pid() {
            // se3, indi, l1-se3: the whole law runs at the inner rate (full_rate.rs); nothing to plan here
            (None, 0.0, false)
        } else {
            let (phi, theta, thrust) =
                self.s.cascade.update(&self.config.cascade, y, r0, &self.setup.nominal, self.config.mpc.tilt_max_rad, dt);
            self.s.u_ref = [phi, theta, yaw_ref, thrust];
            // the cascade's thrust channel holds the reference altitude directly
            let r1 = self.setup.path.sample(t0 + dt);
            self.s.z_plan = [[r0.p.z, r0.v.z], [r1.p.z, r1.v.z]];
            (None, 0.0, false)
        }
    }

    /// One PID + observer step (or one SE(3) step) followed by `physics_per_inner` physics steps.
    fn inner_step(&mut self, y: &State, t: f64, frac: f64, dt: f64) -> Result<(), ControlError> {
        if !self.kind.uses_pid() {
            return self.full_rate_step(y, t, dt);
        }
        let euler = [y.euler.x, y.euler.y, y.euler.z];
        let omega = [y.omega.x, y.omega.y, y.omega.z];
        let j_r = self.setup.nominal.j_r;
        let omega_r = y.rotor[0] - y.rotor[1] + y.rotor[2] - y.rotor[3];
        // what the rotors produce now; over the step just ended the force went from the
        // previous step's value to this one (trapezoid), whatever the commands were
        let (thrust_now, torque_now) = self.mixer.forward(&y.rotor);
        let now = [thrust_now, torque_now.x, torque_now.y, torque_now.z];
        let before = self.s.acting.unwrap_or(now);
        let acting = [0, 1, 2, 3].map(|i| 0.5 * (before[i] + now[i]));
        self.s.acting = Some(now);
        let tilt_cos = euler[0].cos() * euler[1].cos();
        self.s.hover.accumulate(thrust_now, tilt_cos, self.setup.nominal.mass);
        // the observers model the true vehicle's thrust: the nominal one over the estimate
        let eta = self.s.hover.eta();
        let thrust_model = acting[0] / eta;
        let d_att = if self.kind.uses_smdob() {
            let input = AttitudeObserverInput {
                omega,
                euler,
                v_z: y.v.z,
                torque: [acting[1], acting[2], acting[3]],
                thrust: thrust_model,
                rotor_momentum: -j_r * omega_r,
            };
            let d = self.s.attitude_observer.update(&input, dt)?;
            self.s.translational_observer.update(&[y.v.x, y.v.y, y.v.z], &euler, thrust_model, dt)?;
            d.map(|x| x * self.config.observer_scale)
        } else {
            [0.0; 4]
        };
        let rate = euler_rate_matrix(&y.euler) * y.omega;
        let [z0, vz0] = self.s.z_plan[0];
        let [z1, vz1] = self.s.z_plan[1];
        let input = PidInput {
            attitude_ref: [self.s.u_ref[0], self.s.u_ref[1], self.s.u_ref[2]],
            attitude: euler,
            attitude_rate: [rate.x, rate.y, rate.z],
            z_ref: z0 + frac * (z1 - z0),
            vz_ref: vz0 + frac * (vz1 - vz0),
            z: y.p.z,
            v_z: y.v.z,
            d_hat: d_att,
            tilt_cos,
        };
        let out = self.s.pid.update(&input, dt)?;
        // the upper layer planned with the nominal vehicle: its thrust is flown scaled by the
        // hover-thrust ratio; the PID's correction is not (its loop gain is what is certified)
        let thrust_cmd = (eta * self.s.u_ref[3] + out.thrust_correction).max(0.0);
        let cmd: Vector4<f64> = self.mixer.inverse(thrust_cmd, &Vector3::from(out.torque));
        self.hold(cmd, out.as_array());
        Ok(())
    }

    /// Hold the rotor command `cmd` over `physics_per_inner` physics steps and record the inner
    /// sample (`outputs`: the lower layer's `[tau, dT]` of the step).
    pub(super) fn hold(&mut self, cmd: Vector4<f64>, outputs: [f64; 4]) {
        self.s.rotor_cmd = cmd.into();
        for _ in 0..self.physics_per_inner {
            self.s.world.step(&cmd);
        }
        let sample = InnerSample {
            t: self.s.world.time(),
            omega: self.s.world.true_state().omega.into(),
            pid: outputs,
            rotor: self.s.rotor_cmd,
        };
        self.s.stats.push(&sample);
        if let Some(trace) = self.inner_trace.as_mut() {
            trace.push(sample);
        }
    }

    fn judge(&self, x: &State, err: f64) -> FlightStatus {
        let finite = x.p.iter().chain(x.v.iter()).chain(x.euler.iter()).chain(x.omega.iter()).all(|v| v.is_finite());
        let lim = &self.config.limits;
        let crash = if !finite || !err.is_finite() {
            Some(CrashReason::NonFiniteState)
        } else if x.euler.x.abs() > lim.max_tilt_rad || x.euler.y.abs() > lim.max_tilt_rad {
            Some(CrashReason::Tilt)
        } else if err > lim.max_error_m {
            Some(CrashReason::LostTrack)
        } else if x.p.z < self.setup.floor_z {
            Some(CrashReason::Floor)
        } else if self.setup.geofence.as_ref().is_some_and(|g| !g.contains(&x.p)) {
            Some(CrashReason::Geofence)
        } else {
            None
        };
        match crash {
            Some(c) => FlightStatus::Crashed(c),
            None if self.s.period >= self.periods() => FlightStatus::Finished,
            None => FlightStatus::Running,
        }
    }

}
