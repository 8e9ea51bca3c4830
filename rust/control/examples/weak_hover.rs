//! An 8 s hover of hybrid-fixed on the weakest vehicle of the +-25 % family (mass, inertia
//! x1.25, `k_f`, `k_m` x0.75; control effectiveness 0.6) in calm air: roll-rate RMS after 2 s and
//! the ringing's frequency. Used to choose the roll/pitch feedforward (benchmarks/RESULTS.md).
//!
//! `cargo run --release -p quadgain-control --example weak_hover -- KFF T_FF [KP KI KD [OBSERVER_SCALE]]`
//! sets roll and pitch `Kff` and the feedforward filter `T_ff` (s), optionally the roll/pitch
//! base gains (default: the tuned ones) and the observer scale (default 1).
use quadgain_control::flight::{ControllerKind, FlightLoop, FlightStatus};
use quadgain_control::config_for;
use quadgain_sim::{Perturbation, Scenario};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<f64> = std::env::args().skip(1).map(|x| x.parse::<f64>()).collect::<Result<_, _>>()?;
    if a.len() < 2 {
        return Err("usage: weak_hover KFF T_FF [KP KI KD [OBSERVER_SCALE]]".into());
    }
    let kind = ControllerKind::HybridFixed;
    let mut sc = Scenario::builtin("hover")?;
    sc.perturbation = Perturbation { mass_scale: 1.25, inertia_scale: 1.25, kf_scale: 0.75, km_scale: 0.75 };
    sc.duration_s = Some(8.0);
    let mut c = config_for(kind);
    for ch in 0..2 {
        c.pid.kff[ch] = a[0];
        c.pid.feedforward_tau[ch] = a[1];
        if a.len() >= 5 {
            c.pid.base.kp[ch] = a[2];
            c.pid.base.ki[ch] = a[3];
            c.pid.base.kd[ch] = a[4];
        }
    }
    if let Some(&s) = a.get(5) {
        c.observer_scale = s;
    }
    // the configurations compared need not all hold the margin: fly them as given
    c.certificate.parameter_range = 0.0;
    c.certificate.phase_margin_deg = 0.0;
    c.certificate.gain_margin_db = 0.0;
    let mut f = FlightLoop::new(&sc, kind, c, 3)?;
    f.record_inner_trace(true);
    while f.status() == FlightStatus::Running {
        f.step(&[0.0; 12])?;
    }
    let tr: Vec<f64> = f.inner_trace().iter().filter(|s| s.t > 2.0).map(|s| s.omega[0]).collect();
    let rms = (tr.iter().map(|w| w * w).sum::<f64>() / tr.len().max(1) as f64).sqrt();
    let upward = tr.windows(2).filter(|w| w[0] < 0.0 && w[1] >= 0.0).count();
    println!("{:?}: roll-rate RMS {rms:.3} rad/s, {:.2} Hz, hover-thrust ratio {:.3}", f.status(), upward as f64 / 6.0, f.hover_thrust().eta());
    Ok(())
}
