//! The per-step calls of the lower-layer blocks allocate nothing.
//!
//! The allocation counter is process-wide, and other tests running on parallel threads of the
//! same binary would be counted too: the test holds the binary's one lock ([`crate::serial`]).
use quadgain_control::features::{step_features, FeatureWindow, DEFAULT_WINDOW};
use quadgain_control::geometric::{Se3Controller, Se3Gains};
use quadgain_control::log::{FlightLog, FlightRecord};
use quadgain_control::pid::{AdaptivePid, PidConfig, PidInput};
use quadgain_control::regulator::{ConstantRegulator, ExternalRegulator, Regulator, ZeroRegulator};
use quadgain_control::smdob::{
    AttitudeObserver, AttitudeObserverConfig, AttitudeObserverInput, TranslationalObserver,
    TranslationalObserverConfig,
};

use nalgebra::Vector3;
use quadgain_sim::path::Reference;
use quadgain_sim::{QuadParams, State};
use stats_alloc::Region;

use crate::{serial, GLOBAL};

#[test]
fn per_step_calls_allocate_nothing() {
    let _g = serial();
    let mut att = AttitudeObserver::new(AttitudeObserverConfig::default()).unwrap();
    let mut tr = TranslationalObserver::new(TranslationalObserverConfig::default()).unwrap();
    let mut pid = AdaptivePid::new(PidConfig::default()).unwrap();
    let mut se3 = Se3Controller::new(Se3Gains::default(), &QuadParams::default()).unwrap();
    let hover = State::hover(Vector3::new(0.0, 0.0, 1.0), 0.1, &QuadParams::default());
    let mut window = FeatureWindow::new(DEFAULT_WINDOW).unwrap();
    let mut flat = vec![0.0f32; window.flat_len()];
    let mut regs: Vec<Box<dyn Regulator>> = vec![
        Box::new(ZeroRegulator),
        Box::new(ConstantRegulator::new([0.1; 12]).unwrap()),
        Box::new(ExternalRegulator::new()),
    ];
    let mut log = FlightLog::for_duration(6.0, 0.01).unwrap();
    let mut alpha = [0.0; 12];
    // The harness's own thread may allocate now and then: measure 5 runs of 100 steps and
    // take the least. An allocation in these calls would show in every run.
    let mut least = usize::MAX;
    for run in 0..5usize {
        let region = Region::new(GLOBAL);
        for k in 0..100usize {
            let t = (run * 100 + k) as f64 * 0.01;
            let input = AttitudeObserverInput {
                omega: [0.1 * t, 0.0, 0.2],
                v_z: 0.1 * t,
                thrust: 12.0,
                ..Default::default()
            };
            let d_hat = att.update(&input, 0.01).unwrap();
            tr.update(&[0.1, 0.0, 0.1 * t], &[0.0, 0.05, 0.0], 12.0, 0.01)
                .unwrap();
            let reg = &mut regs[k % 3];
            reg.alpha(&window, &mut alpha).unwrap();
            pid.set_alpha(&alpha).unwrap();
            let pid_in = PidInput {
                attitude_ref: [0.1, 0.0, 0.0],
                z_ref: 1.0,
                d_hat,
                tilt_cos: 1.0,
                ..Default::default()
            };
            let out = pid.update(&pid_in, 0.01).unwrap();
            let r = Reference { p: Vector3::new(0.01 * t, 0.0, 1.0), v: Vector3::new(0.01, 0.0, 0.0), a: Vector3::zeros(), yaw: 0.2, yaw_rate: 0.0 };
            se3.update(&hover, &r, 0.01).unwrap();
            window.push(&step_features(&pid)).unwrap();
            window.as_slice_ordered(&mut flat).unwrap();
            log.push(FlightRecord {
                t,
                pid: out.as_array(),
                alpha,
                d_hat,
                ..Default::default()
            });
        }
        let stats = region.change();
        least = least.min(stats.allocations + stats.reallocations);
    }
    assert_eq!(
        least, 0,
        "per-step observer/PID/SE(3)/regulator/feature/log calls allocated {least} times per 100 steps"
    );
}
