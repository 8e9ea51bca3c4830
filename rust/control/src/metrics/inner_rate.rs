//! Figures accumulated at the inner-loop rate, so that no flight log of 500 Hz rows is needed.
//!
//! The flight log holds one record per outer period (20 Hz by default). Attitude oscillation
//! (body rates through a first-order high-pass) and chattering (total variation of the PID
//! outputs and rotor commands) change at the inner rate (500 Hz): sampled at 20 Hz they alias.
//! [`InnerRateStats`] is fed once per inner step with the true body rates at the end of the step,
//! the PID outputs computed in it and the rotor commands it held, and gives exactly what
//! [`super::high_pass_rms`] and a total variation would give on a 500 Hz trace of the same
//! samples (a test checks this against the closed loop's 500 Hz trace, `FlightLoop::inner_trace`).
use serde::{Deserialize, Serialize};

/// One inner-step sample (only recorded when a trace is asked for).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InnerSample {
    /// time at the end of the inner step, s
    pub t: f64,
    /// true body rates at that time, rad/s
    pub omega: [f64; 3],
    /// PID outputs of the step: `[tau_x, tau_y, tau_z (N m), dT (N)]`
    pub pid: [f64; 4],
    /// rotor speed commands held over the step, rad/s
    pub rotor: [f64; 4],
}

/// Running sums over inner steps (part of the loop's snapshot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InnerRateStats {
    /// high-pass time constant `1 / (2 pi f_c)`, s
    tau: f64,
    h: [f64; 3],
    last: Option<InnerSample>,
    first_t: f64,
    sum_h2: f64,
    samples: usize,
    tv_pid: [f64; 4],
    tv_rotor: f64,
}

impl InnerRateStats {
    /// Empty sums for a high-pass cut-off `cutoff_hz` (> 0).
    #[must_use]
    pub fn new(cutoff_hz: f64) -> Self {
        Self {
            tau: 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz),
            h: [0.0; 3],
            last: None,
            first_t: 0.0,
            sum_h2: 0.0,
            samples: 0,
            tv_pid: [0.0; 4],
            tv_rotor: 0.0,
        }
    }

    /// Forget every sample (same cut-off).
    pub fn clear(&mut self) {
        *self = Self::new(1.0 / (2.0 * std::f64::consts::PI * self.tau));
    }

    /// Add one inner-step sample (times must increase). A sample with a non-finite value (a
    /// diverging run's last one) is not added: the figures are those of the finite flight.
    pub fn push(&mut self, s: &InnerSample) {
        if !(s.t.is_finite() && s.omega.iter().chain(&s.pid).chain(&s.rotor).all(|v| v.is_finite())) {
            return;
        }
        match self.last {
            None => self.first_t = s.t,
            Some(prev) => {
                let a = self.tau / (self.tau + (s.t - prev.t));
                for i in 0..3 {
                    self.h[i] = a * (self.h[i] + s.omega[i] - prev.omega[i]);
                }
                self.sum_h2 += self.h[0] * self.h[0] + self.h[1] * self.h[1] + self.h[2] * self.h[2];
                for i in 0..4 {
                    self.tv_pid[i] += (s.pid[i] - prev.pid[i]).abs();
                    self.tv_rotor += (s.rotor[i] - prev.rotor[i]).abs();
                }
            }
        }
        self.samples += 1;
        self.last = Some(*s);
    }

    /// Inner steps added.
    #[must_use]
    pub fn samples(&self) -> usize {
        self.samples
    }

    fn duration(&self) -> f64 {
        self.last.map_or(0.0, |l| l.t - self.first_t)
    }

    /// RMS of the high-pass filtered body rates, rad/s (`None` before the first sample).
    #[must_use]
    pub fn attitude_oscillation(&self) -> Option<f64> {
        (self.samples > 0).then(|| (self.sum_h2 / self.samples as f64).sqrt())
    }

    /// Total variation per second of each PID output (`[N m/s; 3], N/s`); `None` under two samples.
    #[must_use]
    pub fn chattering_pid(&self) -> Option<[f64; 4]> {
        let d = self.duration();
        (d > 0.0).then(|| self.tv_pid.map(|v| v / d))
    }

    /// Total variation per second of the rotor commands, mean of the four, rad/s^2.
    #[must_use]
    pub fn chattering_rotor(&self) -> Option<f64> {
        let d = self.duration();
        (d > 0.0).then(|| self.tv_rotor / 4.0 / d)
    }
}
