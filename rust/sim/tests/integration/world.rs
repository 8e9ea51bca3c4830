//! World tests: determinism, snapshots, reset, faults, disturbance acceleration, errors.

use quadgain_sim::nalgebra::{Vector3, Vector4};
use quadgain_sim::{
    DisturbanceConfig, FaultConfig, MotorFault, QuadParams, SensorConfig, SimError, State, World, WorldConfig,
};

fn world_config_data() -> WorldConfig {
    WorldConfig {
        disturbance: DisturbanceConfig::preset("thermal_convection").expect("preset"),
        sensors: SensorConfig { position_std_m: 0.01, velocity_std_mps: 0.02, attitude_std_rad: 0.003, rate_std_radps: 0.01 },
        faults: FaultConfig { motors: vec![MotorFault { motor: 2, efficiency: 0.9, bias_radps: 5.0, start_s: 0.5, onset_jitter_s: 0.2 }] },
        ..WorldConfig::default()
    }
}

/// Fly `steps` steps with a command that varies with the measured state; record everything.
fn fly(world: &mut World, steps: usize) -> Vec<(State, State, Vector3<f64>)> {
    let h = world.params().hover_rotor_speed();
    (0..steps)
        .map(|k| {
            let y = world.measure();
            let wobble = 10.0 * (k as f64 * 0.01).sin() - 20.0 * y.v.z;
            world.step(&Vector4::new(h + wobble, h - wobble, h + wobble, h - wobble));
            (*world.true_state(), y, world.last_wind().velocity)
        })
        .collect()
}

#[test]
fn same_seed_is_bit_identical_and_different_seeds_differ() {
    let p = QuadParams::default();
    let mut a = World::new(p, world_config_data(), 11).expect("world");
    let mut b = World::new(p, world_config_data(), 11).expect("world");
    let mut c = World::new(p, world_config_data(), 12).expect("world");
    let ra = fly(&mut a, 3000);
    let rb = fly(&mut b, 3000);
    let rc = fly(&mut c, 3000);
    assert!(ra == rb, "same seed: bit-identical trajectories, measurements and winds");
    assert!(ra != rc, "different seeds: different runs");
    assert!(ra.iter().any(|r| r.2.norm() > 0.1), "disturbances are active");
}

#[test]
fn serde_snapshot_continues_bit_identically() {
    let p = QuadParams::default();
    let mut world = World::new(p, world_config_data(), 5).expect("world");
    fly(&mut world, 700);
    let snapshot = serde_json::to_string(&world).expect("serialise");
    assert!(snapshot.len() < 64 * 1024, "snapshot size {} bytes (limit 64 KiB)", snapshot.len());
    let mut restored: World = serde_json::from_str(&snapshot).expect("deserialise");
    assert_eq!(restored, world, "restored world equals the original");
    let mut cloned = world.clone();
    let original = fly(&mut world, 1500);
    assert!(fly(&mut restored, 1500) == original, "restored snapshot continues bit-identically");
    assert!(fly(&mut cloned, 1500) == original, "clone continues bit-identically");
}

#[test]
fn reset_replays_the_run() {
    let p = QuadParams::default();
    let start = State::hover(Vector3::new(1.0, 2.0, 1.5), 0.2, &p);
    let mut world = World::new(p, world_config_data(), 0).expect("world");
    world.reset(&start, 99);
    let first = fly(&mut world, 1000);
    assert!((world.time() - 1.0).abs() < 1e-12, "time after 1000 steps: {}", world.time());
    world.reset(&start, 99);
    assert_eq!(world.time(), 0.0, "reset sets time to zero");
    assert!(fly(&mut world, 1000) == first, "reset with the same seed replays bit-identically");
    let mut fresh = World::new(p, world_config_data(), 99).expect("world");
    fresh.reset(&start, 99);
    assert!(fly(&mut fresh, 1000) == first, "a fresh world with the same seed replays too");
}

#[test]
fn calm_world_hovers_and_reports_no_disturbance() {
    let p = QuadParams::default();
    let mut world = World::new(p, WorldConfig::default(), 1).expect("world");
    let start = State::hover(Vector3::new(0.0, 0.0, 1.0), 0.0, &p);
    world.reset(&start, 1);
    let cmd = Vector4::repeat(p.hover_rotor_speed());
    for _ in 0..5000 {
        world.step(&cmd);
    }
    assert!((world.true_state().p - start.p).norm() < 1e-3, "calm hover drift {:?}", world.true_state().p);
    assert_eq!(world.disturbance_accel(), Vector3::zeros(), "no disturbance in calm air");
    assert_eq!(world.measure(), *world.true_state(), "zero noise measures exactly");
}

#[test]
fn disturbance_accel_is_wind_force_per_mass() {
    let p = QuadParams::default();
    let cfg = WorldConfig {
        disturbance: serde_json::from_str(r#"{"components": [{"constant": {"velocity_mps": [2.0, -1.0, 0.5]}}]}"#).expect("config"),
        ..WorldConfig::default()
    };
    let mut world = World::new(p, cfg, 0).expect("world");
    world.step(&Vector4::repeat(p.hover_rotor_speed()));
    let want = Vector3::new(2.0, -1.0, 0.5) * (p.k_d / p.mass);
    assert!((world.disturbance_accel() - want).norm() < 1e-15, "k_d v_wind / m: {:?}", world.disturbance_accel());
    assert!((world.last_wind().velocity - Vector3::new(2.0, -1.0, 0.5)).norm() < 1e-15, "last wind");
    // the wind pushes the vehicle downwind
    for _ in 0..999 {
        world.step(&Vector4::repeat(p.hover_rotor_speed()));
    }
    assert!(world.true_state().v.x > 0.0 && world.true_state().v.y < 0.0, "drift downwind: {:?}", world.true_state().v);
}

#[test]
fn motor_fault_reduces_thrust_after_onset() {
    let p = QuadParams::default();
    let faults = FaultConfig { motors: (1..=4).map(|m| MotorFault { motor: m, efficiency: 0.5, bias_radps: 0.0, start_s: 0.5, onset_jitter_s: 0.0 }).collect() };
    let mut world = World::new(p, WorldConfig { faults, ..WorldConfig::default() }, 0).expect("world");
    let cmd = Vector4::repeat(p.hover_rotor_speed());
    for _ in 0..500 {
        world.step(&cmd);
    }
    assert!(world.true_state().v.z.abs() < 1e-6, "healthy before onset: vz {}", world.true_state().v.z);
    for _ in 0..500 {
        world.step(&cmd);
    }
    let vz = world.true_state().v.z;
    assert!(vz < -0.5 * p.gravity * 0.5 * 0.9, "half thrust: falls at about g/2, vz {vz} after 0.5 s");
    let (eff, _) = world.faults_at(0.6);
    assert_eq!(eff, Vector4::repeat(0.5), "efficiency active after onset");
}

#[test]
fn forgetting_scheduled_events_drops_a_fault_not_yet_begun_and_keeps_one_in_effect() {
    let p = QuadParams::default();
    let fault = |start_s| FaultConfig { motors: vec![MotorFault { motor: 1, efficiency: 0.5, bias_radps: 0.0, start_s, onset_jitter_s: 0.1 }] };
    let with = |faults| World::new(p, WorldConfig { faults, ..world_config_data() }, 7).expect("world");
    let cmd = Vector4::repeat(p.hover_rotor_speed());
    let steps = |w: &mut World, n: usize| (0..n).map(|_| { w.step(&cmd); *w.true_state() }).collect::<Vec<_>>();
    // a fault due at 0.5-0.6 s, forgotten at 0.3 s: the world flies on as the healthy one does
    let (mut faulty, mut healthy) = (with(fault(0.5)), with(FaultConfig::default()));
    assert_eq!(steps(&mut faulty, 300), steps(&mut healthy, 300), "identical before the onset");
    let mut forgot = faulty.clone();
    forgot.forget_scheduled_events();
    let (f, h, real) = (steps(&mut forgot, 500), steps(&mut healthy, 500), steps(&mut faulty, 500));
    assert_eq!(f, h, "a forgotten fault never strikes");
    assert_ne!(real, h, "the real fault does");
    // a fault in effect (onset 0.1-0.2 s, forgotten at 0.3 s) stays
    let mut early = with(fault(0.1));
    steps(&mut early, 300);
    let mut kept = early.clone();
    kept.forget_scheduled_events();
    assert_eq!(steps(&mut kept, 200), steps(&mut early, 200), "a fault in effect is kept");
}

#[test]
fn bad_world_configs_name_the_field() {
    let p = QuadParams::default();
    let bad_motor = WorldConfig {
        faults: FaultConfig { motors: vec![MotorFault { motor: 5, efficiency: 0.5, bias_radps: 0.0, start_s: 0.0, onset_jitter_s: 0.0 }] },
        ..WorldConfig::default()
    };
    match World::new(p, bad_motor, 0) {
        Err(SimError::InvalidIndex { field, value, .. }) => {
            assert_eq!(field, "faults.motors[0].motor", "field path");
            assert_eq!(value, 5, "value");
        }
        other => panic!("expected InvalidIndex, got {other:?}"),
    }
    let bad_noise = WorldConfig { sensors: SensorConfig { velocity_std_mps: -1.0, ..SensorConfig::default() }, ..WorldConfig::default() };
    let err = World::new(p, bad_noise, 0).expect_err("negative noise");
    assert!(err.to_string().contains("sensors.velocity_std_mps"), "names the field: {err}");
    let mut bad_dt = WorldConfig::default();
    bad_dt.plant.dt = f64::NAN;
    let err = World::new(p, bad_dt, 0).expect_err("NaN dt");
    assert!(err.to_string().contains("plant.dt"), "names the field: {err}");
    let err = World::new(QuadParams { mass: f64::NAN, ..p }, WorldConfig::default(), 0).expect_err("NaN mass");
    assert!(err.to_string().contains("`mass`"), "names the field: {err}");
}
