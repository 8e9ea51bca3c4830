//! The full-rate baselines' inner step: `se3` (the geometric law), `indi` (incremental
//! nonlinear dynamic inversion) and `l1-se3` (the geometric law with L1 augmentation). Each
//! runs whole at the inner rate: the reference is sampled at the step's instant, the law's
//! thrust and moments go through the mixer (clipped to `[0, Omega_max]`), and the command is
//! held over the physics steps. `u_ref` records the desired attitude (roll, pitch, yaw of
//! `R_d`) and the collective thrust flown.
use nalgebra::Vector3;
use quadgain_sim::State;

use crate::error::ControlError;

use super::{ControllerKind, FlightLoop};

impl FlightLoop {
    /// One inner step of the full-rate baseline flown (module docs).
    pub(super) fn full_rate_step(&mut self, y: &State, t: f64, dt: f64) -> Result<(), ControlError> {
        let r = self.setup.path.sample(t);
        let (attitude_ref, thrust, moment) = match self.kind {
            ControllerKind::Indi => {
                let acting = self.acting_now(y);
                let out = self.s.indi.update(y, &acting, &r, dt)?;
                (out.attitude_ref, out.thrust, out.moment)
            }
            ControllerKind::L1Se3 => {
                let base = self.s.se3.update(y, &r, dt)?;
                let acting = self.acting_now(y);
                let out = self.s.l1.update(y, &acting, base.thrust, &base.moment, dt)?;
                (base.attitude_ref, out.thrust, out.moment)
            }
            _ => {
                let out = self.s.se3.update(y, &r, dt)?;
                (out.attitude_ref, out.thrust, out.moment)
            }
        };
        self.s.u_ref = [attitude_ref[0], attitude_ref[1], attitude_ref[2], thrust];
        let cmd = self.mixer.inverse(thrust.max(0.0), &Vector3::from(moment));
        let outputs = self.lower_outputs();
        self.hold(cmd, outputs);
        Ok(())
    }

    /// `[f (N), tau (N m)]` the rotors produce at the measured speeds (the nominal mixer: the
    /// rotor telemetry the observers are fed too).
    fn acting_now(&self, y: &State) -> [f64; 4] {
        let (f, tau) = self.mixer.forward(&y.rotor);
        [f, tau.x, tau.y, tau.z]
    }

    /// The full-rate baselines' "PID outputs": the commanded moments and `f - m g`.
    pub(super) fn full_rate_outputs(&self) -> [f64; 4] {
        let (thrust, moment) = match self.kind {
            ControllerKind::Indi => {
                let o = self.s.indi.last();
                (o.thrust, o.moment)
            }
            ControllerKind::L1Se3 => {
                let o = self.s.l1.last();
                (o.thrust, o.moment)
            }
            _ => {
                let o = self.s.se3.last();
                (o.thrust, o.moment)
            }
        };
        let weight = self.setup.nominal.mass * self.setup.nominal.gravity;
        [moment[0], moment[1], moment[2], thrust - weight]
    }
}
