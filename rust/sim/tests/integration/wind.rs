//! Disturbance model tests: Dryden statistics, gust/vortex/thermal/draft/fan/canyon shapes,
//! seeding and validation.

use quadgain_sim::nalgebra::Vector3;
use quadgain_sim::wind::{
    CanyonConfig, DisturbanceComponent as C, DisturbanceConfig, DraftConfig, DraftFront, DrydenConfig, FanConfig,
    GustConfig, RandomGusts, ScheduledGust, ShearProfile, ShearWind, ThermalColumn, ThermalConfig, VortexConfig, Wake,
    PRESET_NAMES,
};
use quadgain_sim::{Disturbances, SimError};

fn dryden_data() -> DrydenConfig {
    // T = L / V = (0.2, 0.4, 0.2) s
    DrydenConfig { sigma_mps: [1.0, 0.5, 0.3], length_scale_m: [0.4, 0.8, 0.4], airspeed_mps: 2.0 }
}

fn run(config: DisturbanceConfig, dt: f64, steps: usize, seed: u64) -> Vec<Vector3<f64>> {
    let mut d = Disturbances::new(config, dt, seed).expect("valid disturbances");
    let p = Vector3::new(0.0, 0.0, 1.0);
    let v = Vector3::zeros();
    (0..steps).map(|k| d.sample(k as f64 * dt, &p, &v).velocity).collect()
}

fn autocorrelation(x: &[f64], lag: usize) -> (f64, f64) {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    let cov = (0..n - lag).map(|i| (x[i] - mean) * (x[i + lag] - mean)).sum::<f64>() / (n - lag) as f64;
    (var, cov / var)
}

/// Solve `(1 - x/2) exp(-x) = rho` for x in (0, 2) by bisection.
fn invert_second_order(rho: f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 2.0_f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if (1.0 - 0.5 * mid) * (-mid).exp() > rho {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

fn check_dryden(dt: f64, duration: f64) {
    let cfg = dryden_data();
    let steps = (duration / dt) as usize;
    let out = run(DisturbanceConfig { components: vec![C::Dryden(cfg)], scale: 1.0 }, dt, steps, 42);
    let t = cfg.correlation_times();
    for axis in 0..3 {
        let x: Vec<f64> = out.iter().map(|v| v[axis]).collect();
        let lag = (t[axis] / dt).round() as usize;
        let (var, rho) = autocorrelation(&x, lag);
        let want_var = cfg.sigma_mps[axis].powi(2);
        assert!(
            (var / want_var - 1.0).abs() < 0.10,
            "dt={dt} axis {axis}: variance {var} vs {want_var} (10 % tolerance)"
        );
        let lag_s = lag as f64 * dt;
        let t_est = if axis == 0 { -lag_s / rho.ln() } else { lag_s / invert_second_order(rho) };
        assert!(
            (t_est / t[axis] - 1.0).abs() < 0.10,
            "dt={dt} axis {axis}: correlation time {t_est} s vs {} s (10 % tolerance), rho(T)={rho}",
            t[axis]
        );
    }
}

#[test]
fn dryden_variance_and_correlation_time_at_1khz() {
    check_dryden(1e-3, 1500.0);
}

#[test]
fn dryden_variance_and_correlation_time_at_coarse_dt() {
    // dt comparable to the correlation time: exact discretisation keeps the statistics
    check_dryden(0.04, 8000.0);
}

#[test]
fn scheduled_one_cosine_gust_shape() {
    let gust = ScheduledGust { onset_s: 1.0, duration_s: 2.0, amplitude_mps: [3.0, 0.0, -1.0] };
    let cfg = DisturbanceConfig { components: vec![C::Gusts(GustConfig { schedule: vec![gust], random: None })], scale: 1.0 };
    let out = run(cfg, 0.01, 400, 0);
    assert!(out[50].norm() == 0.0, "zero before onset: {:?}", out[50]);
    assert!((out[200] - Vector3::new(3.0, 0.0, -1.0)).norm() < 1e-9, "peak at mid-gust: {:?}", out[200]);
    assert!((out[150].x - 1.5).abs() < 1e-9, "half amplitude at quarter time: {}", out[150].x);
    assert!(out[350].norm() == 0.0, "zero after the gust: {:?}", out[350]);
}

#[test]
fn random_gusts_occur_at_the_configured_rate() {
    let random = RandomGusts { rate_hz: 0.5, amplitude_mps: [1.0, 2.0], duration_s: [0.5, 1.0], vertical_fraction: 0.0, start_s: 0.0 };
    let cfg = DisturbanceConfig { components: vec![C::Gusts(GustConfig { schedule: vec![], random: Some(random) })], scale: 1.0 };
    let dt = 0.01;
    let out = run(cfg, dt, 200_000, 3);
    let mut onsets = 0;
    for w in out.windows(2) {
        if w[0].norm() == 0.0 && w[1].norm() > 0.0 {
            onsets += 1;
        }
    }
    // onsets seen as calm -> gusty transitions: Poisson rate times P(no gust active),
    // P = exp(-rate * mean duration) = exp(-0.5 * 0.75)
    let expected = 0.5 * 2000.0 * (-0.5_f64 * 0.75).exp();
    assert!((f64::from(onsets) / expected - 1.0).abs() < 0.12, "gust onsets {onsets}, expected about {expected}");
    let peak = out.iter().map(Vector3::norm).fold(0.0, f64::max);
    assert!((1.0..=2.0 * 4.0 + 1e-9).contains(&peak), "peak gust speed {peak} m/s within overlap bounds");
}

#[test]
fn rankine_vortex_profile() {
    let v = VortexConfig {
        center_m: [1.0, 2.0],
        core_radius_m: 1.0,
        max_speed_mps: 2.0,
        drift_mps: [0.0, 0.0],
        wander_radius_m: 0.0,
        wander_period_s: 20.0,
        core_updraft_mps: 0.0,
    };
    let at = |x: f64, y: f64| v.sample(0.0, &Vector3::new(x, y, 1.0));
    assert!((at(2.0, 2.0) - Vector3::new(0.0, 2.0, 0.0)).norm() < 1e-12, "V at r=R, counter-clockwise: {:?}", at(2.0, 2.0));
    assert!((at(1.5, 2.0).norm() - 1.0).abs() < 1e-12, "solid-body core: {}", at(1.5, 2.0).norm());
    assert!((at(1.0, 6.0).norm() - 0.5).abs() < 1e-12, "1/r outside: {}", at(1.0, 6.0).norm());
    assert!(at(1.0, 2.0).norm() < 1e-12, "still on the axis");
}

#[test]
fn thermal_column_updraft_and_sink_ring() {
    let cfg = ThermalConfig {
        columns: vec![ThermalColumn { center_m: [0.0, 0.0], radius_m: 1.0, updraft_mps: 2.0, pulsation: 0.0, period_s: 8.0, drift_mps: [0.0, 0.0] }],
    };
    let comp = DisturbanceConfig { components: vec![C::Thermals(cfg)], scale: 1.0 };
    let mut d = Disturbances::new(comp, 0.01, 1).expect("thermal");
    let w0 = d.sample(0.0, &Vector3::new(0.0, 0.0, 1.0), &Vector3::zeros()).velocity;
    let w_ring = d.sample(0.01, &Vector3::new(1.5, 0.0, 1.0), &Vector3::zeros()).velocity;
    assert!((w0.z - 2.0).abs() < 1e-12, "peak updraft on the axis: {}", w0.z);
    assert!(w_ring.z < 0.0, "sinking ring at 1.5 R: {}", w_ring.z);
    assert!(w0.xy().norm() == 0.0, "thermals are vertical");
}

#[test]
fn shear_power_law() {
    let s = ShearWind { velocity_mps: [2.0, 0.0], reference_height_m: 10.0, ground_z_m: 0.0, profile: ShearProfile::PowerLaw { exponent: 0.25 } };
    let w = s.sample(&Vector3::new(0.0, 0.0, 160.0));
    assert!((w.x - 4.0).abs() < 1e-12, "(160/10)^0.25 = 2 -> 4 m/s, got {}", w.x);
    assert!(s.sample(&Vector3::new(0.0, 0.0, -1.0)).norm() == 0.0, "no wind below ground");
}

#[test]
fn draft_front_propagates_from_the_door() {
    let f = DraftFront {
        origin_m: [0.0, 0.0, 1.0],
        direction: [1.0, 0.0],
        peak_speed_mps: 2.0,
        front_speed_mps: 1.0,
        rise_m: 0.5,
        decay_length_m: 1e6,
        half_width_m: 1.0,
        open_s: 1.0,
        open_duration_s: 4.0,
        repeat_period_s: None,
    };
    let d = DraftConfig { fronts: vec![f] };
    let p = Vector3::new(2.0, 0.0, 1.0);
    assert!(d.sample(0.5, &p).norm() == 0.0, "closed door: no draft");
    assert!(d.sample(2.9, &p).norm() == 0.0, "front has not arrived (at 1.9 m)");
    let full = d.sample(4.0, &p);
    assert!((full.x - 2.0).abs() < 1e-4 && full.y.abs() < 1e-12, "established draft along +x: {full:?}");
    assert!(d.sample(8.0, &p).norm() == 0.0, "tail passed after closing");
}

#[test]
fn forgetting_the_openings_keeps_the_draft_under_way_and_drops_later_ones() {
    let front = |open_s: f64| DraftFront {
        origin_m: [0.0, 0.0, 1.0],
        direction: [1.0, 0.0],
        peak_speed_mps: 2.0,
        front_speed_mps: 1.0,
        rise_m: 0.5,
        decay_length_m: 1e6,
        half_width_m: 1.0,
        open_s,
        open_duration_s: 2.0,
        repeat_period_s: Some(5.0),
    };
    let real = DraftConfig { fronts: vec![front(1.0), front(20.0)] };
    let mut known = real.clone();
    known.forget_openings_after(6.5);
    assert_eq!(known.fronts.len(), 1, "the front first opening at 20 s is forgotten");
    assert_eq!((known.fronts[0].open_s, known.fronts[0].repeat_period_s), (6.0, None), "the opening at 6 s stays, alone");
    let near = Vector3::new(0.3, 0.0, 1.0);
    let far = Vector3::new(2.5, 0.0, 1.0);
    for (t, p) in [(6.5, near), (7.5, near), (8.9, far), (9.2, far)] {
        let (a, b) = (real.sample(t, &p), known.sample(t, &p));
        assert!((a - b).norm() < 1e-12, "the draft under way at t = {t}: {a:?} vs {b:?}");
    }
    assert!(real.sample(8.9, &far).norm() > 0.1, "a draft is under way there");
    assert!(real.sample(11.8, &near).norm() > 0.1 && known.sample(11.8, &near).norm() == 0.0, "the opening at 11 s is not foreseen");
    assert!(real.sample(20.8, &near).norm() > 0.1 && known.sample(20.8, &near).norm() == 0.0);
}

#[test]
fn forgetting_scheduled_gusts_keeps_the_one_under_way() {
    let g = |onset_s| ScheduledGust { onset_s, duration_s: 1.0, amplitude_mps: [2.0, 0.0, 0.0] };
    let config = DisturbanceConfig {
        components: vec![C::Gusts(GustConfig { schedule: vec![g(0.5), g(2.0)], random: None })],
        scale: 1.0,
    };
    let mut real = Disturbances::new(config, 0.01, 3).expect("valid");
    let (p, v) = (Vector3::new(0.0, 0.0, 1.0), Vector3::zeros());
    for k in 0..100 {
        real.sample(f64::from(k) * 0.01, &p, &v);
    }
    let mut known = real.clone();
    known.forget_scheduled_after(1.0);
    for k in 100..300 {
        let t = f64::from(k) * 0.01;
        let (a, b) = (real.sample(t, &p, &v), known.sample(t, &p, &v));
        if t < 1.5 {
            assert_eq!(a, b, "the gust under way at t = {t}");
        } else if (2.1..2.9).contains(&t) {
            assert!(a.velocity.x > 0.1 && b.velocity.x == 0.0, "the gust at 2 s is forgotten (t = {t})");
        }
    }
}

#[test]
fn fan_switches_and_jet_decays_with_distance() {
    let fan = FanConfig {
        position_m: [0.0, 0.0, 1.0],
        direction: [1.0, 0.0, 0.0],
        exit_speed_mps: 4.0,
        exit_radius_m: 0.3,
        spread_rate: 0.1,
        mean_on_s: 2.0,
        mean_off_s: 2.0,
        spool_s: 0.2,
        start_on: true,
    };
    let cfg = DisturbanceConfig { components: vec![C::Fan(fan)], scale: 1.0 };
    let near = run(cfg.clone(), 0.01, 20_000, 9);
    let mut d = Disturbances::new(cfg, 0.01, 9).expect("fan");
    let mut far = Vec::new();
    for k in 0..20_000 {
        far.push(d.sample(f64::from(k) * 0.01, &Vector3::new(3.0, 0.0, 1.0), &Vector3::zeros()).velocity);
    }
    let on_fraction = near.iter().filter(|v| v.x > 2.0).count() as f64 / near.len() as f64;
    assert!(on_fraction > 0.25 && on_fraction < 0.75, "fan on about half the time: {on_fraction}");
    let peak_near = near.iter().map(|v| v.x).fold(0.0, f64::max);
    let peak_far = far.iter().map(|v| v.x).fold(0.0, f64::max);
    assert!((peak_near - 4.0).abs() < 0.05, "outlet speed at the outlet: {peak_near}");
    let expected_far = 4.0 * 0.3 / (0.3 + 0.1 * 3.0);
    assert!((peak_far - expected_far).abs() < 0.05, "centreline decay at 3 m: {peak_far} vs {expected_far}");
}

#[test]
fn canyon_channels_wind_and_wakes_oscillate() {
    let c = CanyonConfig {
        origin_m: [0.0, 0.0],
        direction: [1.0, 0.0],
        half_width_m: 5.0,
        building_height_m: 20.0,
        ground_z_m: 0.0,
        speed_mps: 4.0,
        height_exponent: 0.3,
        wakes: vec![Wake { along_m: -5.0, lateral_m: 0.0, diameter_m: 2.0, deficit: 0.5, strouhal: 0.2, lateral_amplitude_mps: 1.0, decay_length_m: 10.0 }],
        side_streets: vec![],
        vortex: None,
    };
    let no_wake = CanyonConfig { wakes: vec![], ..c.clone() };
    let centre = no_wake.sample(0.0, &Vector3::new(0.0, 0.0, 20.0 * 0.5));
    assert!((centre.x - 4.0 * 0.5f64.powf(0.3)).abs() < 1e-12 && centre.y == 0.0, "channelled along x: {centre:?}");
    assert!(no_wake.sample(0.0, &Vector3::new(0.0, 5.0, 10.0)).norm() < 1e-12, "zero at the wall");
    let deficit = c.sample(0.0, &Vector3::new(0.0, 0.0, 10.0)).x / centre.x;
    assert!(deficit < 0.9 && deficit > 0.5, "wake deficit factor {deficit}");
    let lateral: Vec<f64> = (0..500).map(|k| c.sample(f64::from(k) * 0.01, &Vector3::new(0.0, 0.0, 10.0)).y).collect();
    let (lo, hi) = lateral.iter().fold((0.0_f64, 0.0_f64), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(lo < -0.1 && hi > 0.1, "lateral wake oscillation both ways: [{lo}, {hi}]");
}

#[test]
fn seeds_reproduce_and_differ() {
    let cfg = DisturbanceConfig::preset("thermal_convection").expect("preset");
    let a = run(cfg.clone(), 1e-3, 5000, 7);
    let b = run(cfg.clone(), 1e-3, 5000, 7);
    let c = run(cfg, 1e-3, 5000, 8);
    assert!(a == b, "same seed bit-identical");
    assert!(a != c, "different seeds differ");
}

#[test]
fn presets_parse_validate_and_round_trip() {
    for name in PRESET_NAMES {
        let cfg = DisturbanceConfig::preset(name).expect("preset exists");
        cfg.validate().expect("preset validates");
        let text = serde_json::to_string(&cfg).expect("serialise");
        let back: DisturbanceConfig = serde_json::from_str(&text).expect("deserialise");
        assert_eq!(back, cfg, "preset {name} JSON round trip");
    }
    let err = DisturbanceConfig::preset("tornado").expect_err("unknown preset");
    let msg = err.to_string();
    assert!(msg.contains("tornado") && msg.contains("thermal_convection") && msg.contains("calm"), "lists names: {msg}");
}

#[test]
fn invalid_component_names_the_field() {
    let bad = DisturbanceConfig {
        components: vec![
            C::Constant(quadgain_sim::wind::ConstantWind { velocity_mps: [1.0, 0.0, 0.0] }),
            C::Dryden(DrydenConfig { sigma_mps: [1.0, -0.5, 0.3], ..dryden_data() }),
        ],
        scale: 1.0,
    };
    match Disturbances::new(bad, 1e-3, 0) {
        Err(SimError::InvalidParameter { field, value, .. }) => {
            assert_eq!(field, "components[1].dryden.sigma_mps[1]", "field path");
            assert_eq!(value, -0.5, "value reported");
        }
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
    let json = r#"{"components": [{"dryden": {"sigma_mps": [1, 1, 1], "length_scale_m": [1, 1, 1], "airspeed_mps": 1, "gain": 2}}]}"#;
    let err = serde_json::from_str::<DisturbanceConfig>(json).expect_err("unknown field");
    assert!(err.to_string().contains("gain"), "serde names the unknown field: {err}");
    let nan = DisturbanceConfig { components: vec![], scale: f64::NAN };
    assert!(matches!(nan.validate(), Err(SimError::InvalidParameter { ref field, .. }) if field == "scale"), "NaN scale");
}

#[test]
fn urban_canyon_v1_is_the_canyon_before_issue_20_value_for_value() {
    use quadgain_sim::wind::TorqueNoiseConfig;
    let wake = |along: f64, lateral: f64| Wake {
        along_m: along,
        lateral_m: lateral,
        diameter_m: 2.0,
        deficit: 0.5,
        strouhal: 0.2,
        lateral_amplitude_mps: 1.5,
        decay_length_m: 8.0,
    };
    // the preset as it was written before issue 20 (git show a914184:rust/sim/src/wind/mod.rs)
    let old = vec![
        C::Canyon(CanyonConfig {
            origin_m: [0.0, 0.0],
            direction: [1.0, 0.0],
            half_width_m: 5.0,
            building_height_m: 20.0,
            ground_z_m: 0.0,
            speed_mps: 4.0,
            height_exponent: 0.3,
            wakes: vec![wake(-9.0, 3.0), wake(-4.0, -3.0)],
            side_streets: vec![],
            vortex: None,
        }),
        C::Dryden(DrydenConfig { sigma_mps: [0.8, 0.8, 0.4], length_scale_m: [3.0, 3.0, 1.5], airspeed_mps: 4.0 }),
        C::Gusts(GustConfig {
            schedule: vec![],
            random: Some(RandomGusts { rate_hz: 0.15, amplitude_mps: [1.0, 2.5], duration_s: [0.5, 1.5], vertical_fraction: 0.3, start_s: 0.0 }),
        }),
        C::TorqueNoise(TorqueNoiseConfig { std_nm: [0.015, 0.015, 0.0075], correlation_s: 0.2 }),
    ];
    let v1 = DisturbanceConfig::preset("urban_canyon_v1").expect("preset");
    assert_eq!(v1.components, old);
    // its JSON has no field the old schema lacks
    let text = serde_json::to_string(&v1).expect("serialise");
    assert!(!text.contains("side_streets") && !text.contains("vortex"), "{text}");
    // version 2 is the same street at the calibrated wind, with the jets and the vortex
    let v2 = DisturbanceConfig::preset("urban_canyon").expect("preset");
    let C::Canyon(c) = &v2.components[0] else { panic!("the canyon comes first: {:?}", v2.components[0]) };
    assert_eq!(c.speed_mps, quadgain_sim::wind::URBAN_CANYON_WIND_MPS);
    assert!(c.side_streets.len() == 2 && c.vortex.is_some());
}
