//! The full-rate adaptive baselines in the closed loop: `indi` (incremental nonlinear dynamic
//! inversion) and `l1-se3` (the SE(3) law with L1 augmentation) fly the `EuRoC` paths with the
//! gains they fly (`tuned/gains.json`), at the inner rate, with the "PID outputs" convention of
//! `se3` (their commanded moments and `f - m g`).
//!
//! RMSE bound: on the `EuRoC` scenarios (disturbed, perturbed vehicle, up to 2 m/s) the tuned
//! controllers leave 1-5 cm (benchmarks/RESULTS.md); 6 cm is the bound `se3`'s test uses, above
//! the worst of them (cascade-pid, 5.1 cm on `V2_03_difficult`). A sign or frame error diverges
//! or leaves metre-scale errors.
use quadgain_control::flight::{ControllerKind, FlightLoop, FlightStatus};
use quadgain_control::log::FlightLog;
use quadgain_control::regulator::ZeroRegulator;
use quadgain_control::{config_for, Metrics};
use quadgain_sim::{QuadParams, Scenario};

const KINDS: [ControllerKind; 2] = [ControllerKind::Indi, ControllerKind::L1Se3];

fn fly(sc: &Scenario, kind: ControllerKind) -> (FlightLoop, Metrics) {
    let mut f = FlightLoop::new(sc, kind, config_for(kind), sc.seed).unwrap();
    let mut log = FlightLog::with_capacity(f.periods() as usize);
    f.run(&mut ZeroRegulator, Some(&mut log)).unwrap();
    let m = f.metrics(&log, None).unwrap();
    (f, m)
}

#[test]
fn both_fly_the_euroc_paths() {
    for kind in KINDS {
        for name in ["MH_01_easy", "V2_03_difficult"] {
            let sc = Scenario::builtin(name).unwrap();
            let (f, m) = fly(&sc, kind);
            assert_eq!(f.status(), FlightStatus::Finished, "{kind} {name}: ended {:?} at t = {:.2} s", f.status(), f.time());
            assert!(m.success, "{kind} {name}");
            assert!(m.position_rmse_m < 0.06, "{kind} {name}: RMSE {} m", m.position_rmse_m);
        }
    }
}

#[test]
fn their_inner_figures_are_their_moments() {
    let sc = Scenario::builtin("V1_02_medium").unwrap();
    let q = QuadParams::default();
    for kind in KINDS {
        let mut f = FlightLoop::new(&sc, kind, config_for(kind), sc.seed).unwrap();
        f.record_inner_trace(true);
        for _ in 0..40 {
            f.step(&[0.0; 12]).unwrap();
        }
        let trace = f.inner_trace();
        assert_eq!(trace.len(), 40 * 25, "{kind}: the law runs at the 500 Hz inner rate");
        let last = trace.last().unwrap();
        let (thrust, moment) = match kind {
            ControllerKind::Indi => (f.indi().last().thrust, f.indi().last().moment),
            _ => (f.l1().last().thrust, f.l1().last().moment),
        };
        assert_eq!(last.pid, [moment[0], moment[1], moment[2], thrust - q.mass * q.gravity], "{kind}");
        assert_eq!(f.lower_outputs(), last.pid);
        let c = f.inner_stats().chattering_pid().unwrap();
        assert!(c[0] > 0.0, "{kind}: a flying vehicle's moments move");
        assert!(f.pid().signals().iter().all(|s| s.output == 0.0 && s.error == 0.0), "{kind}: no PID is stepped");
        assert!(f.mpc().is_none());
        assert_eq!(f.indi().resets() + f.l1().resets(), 0, "{kind}: no estimate restarted");
    }
    // l1-se3 flies the SE(3) law as its baseline, plus the augmentation
    let kind = ControllerKind::L1Se3;
    let mut f = FlightLoop::new(&sc, kind, config_for(kind), sc.seed).unwrap();
    for _ in 0..40 {
        f.step(&[0.0; 12]).unwrap();
    }
    let (base, l1) = (f.se3().last(), f.l1().last());
    assert_eq!(l1.thrust, base.thrust + l1.u_ad[0]);
    assert!(l1.u_ad.iter().any(|u| *u != 0.0), "the perturbed vehicle needs some augmentation: {l1:?}");
}

#[test]
fn they_adapt_no_gains_and_are_named() {
    for (kind, name) in [(ControllerKind::Indi, "indi"), (ControllerKind::L1Se3, "l1-se3")] {
        assert_eq!(ControllerKind::from_name(name).unwrap(), kind);
        assert_eq!(kind.name(), name);
        assert!(ControllerKind::ALL.contains(&kind));
        assert!(!kind.adapts_gains() && !kind.uses_mpc() && !kind.uses_smdob() && !kind.uses_hinf() && !kind.uses_pid());
        assert!(config_for(kind).gain_certificate(kind).unwrap().is_none(), "{kind}: no PID to certify");
        let sc = Scenario::builtin("V1_01_easy").unwrap();
        let mut a = FlightLoop::new(&sc, kind, config_for(kind), 3).unwrap();
        let mut b = FlightLoop::new(&sc, kind, config_for(kind), 3).unwrap();
        for _ in 0..20 {
            assert_eq!(a.step(&[0.0; 12]).unwrap().p, b.step(&[0.9; 12]).unwrap().p, "{kind}: alpha has no effect");
        }
    }
}

#[test]
fn their_snapshots_continue_bit_identically() {
    let sc = Scenario::builtin("V2_02_medium").unwrap();
    for kind in KINDS {
        let mut a = FlightLoop::new(&sc, kind, config_for(kind), 11).unwrap();
        for _ in 0..30 {
            a.step(&[0.0; 12]).unwrap();
        }
        let snap = a.snapshot();
        let mut b = FlightLoop::new(&sc, kind, config_for(kind), 99).unwrap();
        b.restore(&snap).unwrap();
        assert_eq!(a.indi(), b.indi());
        assert_eq!(a.l1(), b.l1());
        for _ in 0..30 {
            assert_eq!(a.step(&[0.0; 12]).unwrap().p, b.step(&[0.0; 12]).unwrap().p, "{kind}");
        }
        // a reset forgets the estimates
        a.reset(5).unwrap();
        assert_eq!(a.indi().last(), &quadgain_control::IndiOutput::default());
        assert_eq!(a.l1().last(), &quadgain_control::L1Output::default());
    }
}
