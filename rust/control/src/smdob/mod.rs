//! Sliding-mode disturbance observer (SMDOB, paper Table 3, DESIGN section 7).
//!
//! # Model
//!
//! Each channel is a first-order output equation `y' = f(x) + b u + d`, where `f + b u`
//! (the *drift*, same unit as `y'`) is known from the model and the applied input, and `d` is
//! the lumped disturbance (external force/torque plus model error) to be estimated.
//!
//! The observer integrates an auxiliary state and a sliding variable
//!
//! ```text
//! z' = f + b u + v,        s = y - z,
//! v  = Lambda s + K sat(s / Phi),          sat(x) = clamp(x, -1, 1),
//! d_hat' = wc (v - d_hat),                 d_hat saturated to [-d_max, d_max].
//! ```
//!
//! Subtracting, the sliding variable obeys the scalar, autonomous, piecewise-affine ODE
//! `s' = d - v(s)`. Because `v(s)` is strictly increasing, `s` moves monotonically to the
//! unique equilibrium `v(s*) = d`, where the injection `v` equals the disturbance: `v` is the
//! *equivalent control*, and the low-pass filter removes what remains of its chattering.
//!
//! # Convergence time predicted by the gains (constant `d`, `s(0) = 0`, `d_hat(0) = 0`)
//!
//! Write `a1 = Lambda + K / Phi` (the slope of `v` inside the boundary layer) and
//! `edge = Lambda Phi + K` (the value of `v` at the layer's edge). The injection error
//! `e_v = d - v = s'` then evolves as:
//!
//! * **inside the layer** (`|d| <= edge`): `s' = d - a1 s`, so `e_v(t) = d e^{-a1 t}`;
//! * **reaching outside** (`|d| > edge`): first `e_v = d e^{-a1 t}` until `s` leaves the layer at
//!   `t1 = -ln(1 - Phi a1 / |d|) / a1`, then `s' = (d - K sign d) - Lambda s`, so
//!   `e_v(t) = (|d| - edge) e^{-Lambda (t - t1)}` (sign of `d`).
//!
//! The estimate error `e_h = d - d_hat` obeys `e_h' = -wc e_h + wc e_v`, `e_h(0) = d`, a cascade
//! of two first-order lags whose closed form is, for `e_v = E e^{-a tau}` from `e_h(t0) = H`:
//! `e_h = H e^{-wc tau} + wc E (e^{-a tau} - e^{-wc tau}) / (wc - a)`. `e_h` keeps the sign of `d`
//! and decreases monotonically in magnitude, so the first time `|e_h| <= tol |d|` is the
//! convergence time ([`SmdobChannel::predicted_convergence_time`] evaluates it exactly).
//!
//! With Table 3 (roll channel: `Lambda = 4.2`, `K = 1.5`, `Phi = 0.05`, `wc = 15 rad/s`):
//! `a1 = 34.2 rad/s`, `edge = 1.71 rad/s^2`. A disturbance under 1.71 rad/s^2 is tracked
//! with the fast pole 34.2 rad/s and the filter pole 15 rad/s (5 % in about 0.24 s); a larger one
//! spends most of its transient outside the layer at the slow rate `Lambda = 4.2 rad/s`
//! (`d = 2.5 rad/s^2`: 5 % in 0.55 s, `d = 3`: 0.62 s). The table's small `Lambda` and `K` therefore
//! make the observer slow for large disturbances; that is the paper's choice and is kept.
//!
//! # Discretisation (exact for the piecewise-affine sliding dynamics)
//!
//! Over one observer step `[t_k, t_k + dt]` the drift is held at the value the caller supplies
//! (the bank uses the trapezoidal mean of `f` at both ends plus `b u` of the input applied over
//! the step). The measured increment then gives the *apparent disturbance*
//! `delta = (y_{k+1} - y_k) / dt - drift`, constant over the step, and `s' = delta - v(s)` is
//! integrated **exactly**: inside one affine piece `s(t) = s_eq + (s0 - s_eq) e^{-a t}`, and the
//! time of a crossing of `+-Phi` is solved in closed form (at most two crossings, since the
//! motion is monotone). This is stable for any `dt` (forward Euler would need `a1 dt < 2`,
//! i.e. `dt < 58 ms` with Table 3, and would chatter near that bound). The filter is fed the
//! exact step-average of `v`, `v_bar = delta - (s_{k+1} - s_k) / dt`, and discretised
//! exactly for a held input: `d_hat += (1 - e^{-wc dt}) (v_bar - d_hat)`. The filter state
//! itself is clamped to `+-d_max` (no wind-up of the estimate beyond its range). When the plant
//! is exactly `y' = drift + d` with `d` constant over the step, `delta = d` and the discrete
//! observer samples the continuous one without error.
//!
//! # Banks
//!
//! [`AttitudeObserver`] estimates the four disturbances of the PID channels: roll, pitch and yaw
//! rate (`y = omega_i`, rad/s^2) and vertical velocity (`y = v_z`, m/s^2).
//! [`TranslationalObserver`] estimates the world-frame acceleration disturbance fed to the MPC.
//!
//! # Files
//!
//! `channel.rs`: one channel ([`SmdobChannelConfig`], [`SmdobChannel`]: the exact step, the
//! predicted convergence time) and the input checks; `bank.rs`: the two banks built on it.
mod bank;
mod channel;

pub use bank::{
    thrust_direction, AttitudeObserver, AttitudeObserverConfig, AttitudeObserverInput, TranslationalObserver,
    TranslationalObserverConfig,
};
pub(crate) use channel::check_dt;
pub use channel::{SmdobChannel, SmdobChannelConfig};
