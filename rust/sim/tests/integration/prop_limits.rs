//! Property tests of the flown-path limits (issue 21): whatever `time_scale` and speed a
//! synthetic path is given, a built path's reference is never faster than
//! `MAX_REFERENCE_SPEED_MPS` nor longer than `MAX_DURATION_S` as flown; a refusal names the
//! limit. Bounded: 128 cases.
use proptest::prelude::*;
use quadgain_sim::limits::{MAX_DURATION_S, MAX_REFERENCE_SPEED_MPS};
use quadgain_sim::path::{PathOptions, PathSpec};

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn a_built_path_is_within_the_speed_and_duration_limits(
        log_scale in -3.0f64..7.0,
        speed in 0.01f64..60.0,
        radius in 0.1f64..20.0,
        duration in 0.5f64..600.0,
    ) {
        let spec = PathSpec::Circle { center: [0.0, 0.0, 1.0], radius_m: radius, speed_mps: speed, duration_s: duration };
        let opts = PathOptions { time_scale: 10f64.powf(log_scale), ..PathOptions::default() };
        match spec.build(&opts) {
            Ok(path) => {
                let info = path.info();
                prop_assert!(info.max_speed_mps <= MAX_REFERENCE_SPEED_MPS, "{info:?}");
                prop_assert!(path.duration() <= MAX_DURATION_S + 1e-9, "{}", path.duration());
            }
            Err(e) => {
                let m = e.to_string();
                prop_assert!(m.contains("MAX_REFERENCE_SPEED_MPS") || m.contains("MAX_DURATION_S") || m.contains("time_scale") || m.contains("speed_mps"), "{m}");
            }
        }
    }
}

#[test]
fn the_issue_case_a_million_fold_time_scale_is_refused() {
    let spec = PathSpec::Euroc { sequence: "V1_02_medium".into() };
    let opts = PathOptions { time_scale: 1e6, ..PathOptions::default() };
    let e = spec.build(&opts).unwrap_err();
    assert!(e.to_string().contains("MAX_REFERENCE_SPEED_MPS") || e.to_string().contains("time_scale"), "{e}");
}
