//! Feature vector layout and normalisation, window ordering and padding, regulators.
use quadgain_control::features::{
    normalise, step_features, FeatureWindow, DEFAULT_WINDOW, FEATURES_PER_STEP, FEATURE_CLIP,
    FEATURE_NAMES, FEATURE_SCALES,
};
use quadgain_control::pid::{AdaptivePid, PidConfig, PidInput};
use quadgain_control::regulator::{ConstantRegulator, ExternalRegulator, Regulator, ZeroRegulator};
use quadgain_control::ControlError;

fn token(k: usize) -> [f32; FEATURES_PER_STEP] {
    std::array::from_fn(|j| (k * 100 + j) as f32 * 0.001)
}

#[test]
fn window_is_ordered_oldest_to_newest_token_major_after_wrapping() {
    let mut w = FeatureWindow::new(4).unwrap();
    for k in 0..7 {
        w.push(&token(k)).unwrap();
    }
    assert!(
        w.is_full() && w.len() == 4,
        "len {} after 7 pushes into W = 4",
        w.len()
    );
    let mut out = vec![0.0f32; w.flat_len()];
    w.as_slice_ordered(&mut out).unwrap();
    for (t, k) in (3..7).enumerate() {
        assert_eq!(
            &out[t * 20..(t + 1) * 20],
            &token(k),
            "token {t} must be step {k} (oldest first)"
        );
    }
    assert_eq!(w.latest().unwrap(), &token(6), "latest is the newest push");
}

#[test]
fn window_zero_pads_the_oldest_tokens_before_it_fills() {
    let mut w = FeatureWindow::new(DEFAULT_WINDOW).unwrap();
    let mut out = vec![1.0f32; DEFAULT_WINDOW * 20];
    w.as_slice_ordered(&mut out).unwrap();
    assert!(
        out.iter().all(|&x| x == 0.0),
        "an empty window is all zeros"
    );
    assert!(w.latest().is_none(), "no latest token when empty");
    for k in 0..3 {
        w.push(&token(k + 1)).unwrap();
    }
    w.as_slice_ordered(&mut out).unwrap();
    let pad = (DEFAULT_WINDOW - 3) * 20;
    assert!(
        out[..pad].iter().all(|&x| x == 0.0),
        "the first W - 3 tokens are zero padding"
    );
    for k in 0..3 {
        let t = DEFAULT_WINDOW - 3 + k;
        assert_eq!(
            &out[t * 20..(t + 1) * 20],
            &token(k + 1),
            "real token {k} at position {t}"
        );
    }
    w.clear();
    assert!(w.is_empty(), "clear empties the window");
}

#[test]
fn window_rejects_bad_buffers_values_and_sizes() {
    let mut w = FeatureWindow::new(4).unwrap();
    let mut short = vec![0.0f32; 79];
    assert!(
        matches!(
            w.as_slice_ordered(&mut short),
            Err(ControlError::DimensionMismatch {
                expected: 80,
                got: 79,
                ..
            })
        ),
        "buffer of the wrong length"
    );
    let mut bad = token(0);
    bad[13] = f32::NAN;
    assert!(
        matches!(
            w.push(&bad),
            Err(ControlError::NonFinite {
                name: "features",
                index: 13,
                ..
            })
        ),
        "NaN feature 13"
    );
    assert!(w.is_empty(), "a refused push adds nothing");
    assert!(
        matches!(
            FeatureWindow::new(0),
            Err(ControlError::InvalidParameter { name: "window", .. })
        ),
        "W = 0"
    );
}

#[test]
fn window_snapshot_round_trips_and_corrupt_snapshots_are_refused() {
    let mut w = FeatureWindow::new(5).unwrap();
    for k in 0..8 {
        w.push(&token(k)).unwrap();
    }
    let json = serde_json::to_string(&w).unwrap();
    let r: FeatureWindow = serde_json::from_str(&json).unwrap();
    assert_eq!(r, w, "restored window equals the original");
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    v["data"].as_array_mut().unwrap().pop();
    assert!(
        serde_json::from_value::<FeatureWindow>(v).is_err(),
        "a snapshot with a truncated buffer is refused"
    );
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    v["head"] = serde_json::json!(5);
    assert!(
        serde_json::from_value::<FeatureWindow>(v).is_err(),
        "a snapshot with head >= W is refused"
    );
}

#[test]
#[allow(clippy::needless_range_loop)]
fn features_follow_the_documented_layout_and_scales() {
    assert_eq!(FEATURE_NAMES.len(), 20, "20 features per step (Eq. 9)");
    for (j, name) in FEATURE_NAMES.iter().enumerate() {
        assert!(
            name.contains('[') && name.ends_with(']'),
            "feature {j} `{name}` must carry its unit"
        );
        assert!(FEATURE_SCALES[j] > 0.0, "scale of feature {j}");
    }
    let mut pid = AdaptivePid::new(PidConfig {
        derivative_tau: [0.0; 4],
        ..Default::default()
    })
    .unwrap();
    let input = PidInput {
        attitude_ref: [0.1, -0.05, 0.2],
        attitude_rate: [0.4, 0.0, -1.0],
        z_ref: 2.0, // 2 m error: 4 scales, inside the clip
        vz_ref: 0.5,
        d_hat: [1.5, -3.0, 2.0, 1.0],
        tilt_cos: 1.0,
        ..Default::default()
    };
    pid.update(&input, 0.01).unwrap();
    let f = step_features(&pid);
    let s = pid.signals();
    for c in 0..4 {
        let raw = [
            s[c].error,
            s[c].integral,
            s[c].derivative,
            s[c].d_hat,
            s[c].output,
        ];
        for q in 0..5 {
            let j = 4 * q + c;
            let expected = ((raw[q] / FEATURE_SCALES[j]) as f32).clamp(-FEATURE_CLIP, FEATURE_CLIP);
            assert_eq!(
                f[j], expected,
                "feature {j} ({}) = raw / scale",
                FEATURE_NAMES[j]
            );
        }
    }
    assert!(
        (f[0] - 0.5).abs() < 1e-6,
        "e_roll 0.1 rad / 0.2 = 0.5, got {}",
        f[0]
    );
    assert!(
        (f[3] - 4.0).abs() < 1e-6,
        "e_alt 2 m / 0.5 = 4, got {}",
        f[3]
    );
    assert!(
        (f[13] + 1.0).abs() < 1e-6,
        "d_hat_pitch -3 / 3 = -1, got {}",
        f[13]
    );
    assert!(
        (f[8] + 0.2).abs() < 1e-6,
        "de_roll = -0.4 rad/s / 2 = -0.2, got {}",
        f[8]
    );
    let huge = normalise(&[
        [100.0, -100.0, f64::NAN, 0.0],
        [0.0; 4],
        [0.0; 4],
        [0.0; 4],
        [0.0; 4],
    ]);
    assert_eq!(
        (huge[0], huge[1], huge[2]),
        (FEATURE_CLIP, -FEATURE_CLIP, 0.0),
        "clip at +-5, NaN to 0"
    );
}

#[test]
fn regulators_write_their_alpha_and_validate() {
    let w = FeatureWindow::default();
    let mut out = [9.0; 12];
    ZeroRegulator.alpha(&w, &mut out).unwrap();
    assert_eq!(out, [0.0; 12], "zero regulator");
    let a: [f64; 12] = std::array::from_fn(|i| (i as f64 - 5.5) / 6.0);
    let mut c = ConstantRegulator::new(a).unwrap();
    c.alpha(&w, &mut out).unwrap();
    assert_eq!(out, a, "constant regulator");
    let mut bad = a;
    bad[4] = 1.5;
    assert!(
        matches!(
            ConstantRegulator::new(bad),
            Err(ControlError::InvalidParameter {
                name: "alpha[4]",
                ..
            })
        ),
        "constant alpha outside [-1, 1] is refused by index"
    );
    let mut e = ExternalRegulator::new();
    let mut act = [0.5; 12];
    act[2] = -3.0;
    e.set(&act).unwrap();
    e.alpha(&w, &mut out).unwrap();
    assert_eq!(out[2], -1.0, "external action clipped to the box");
    assert_eq!(out[0], 0.5, "external action passed through");
    act[9] = f64::NAN;
    assert!(
        matches!(
            e.set(&act),
            Err(ControlError::InvalidParameter {
                name: "alpha[9]",
                ..
            })
        ),
        "NaN action"
    );
    e.alpha(&w, &mut out).unwrap();
    assert_eq!(out[9], 0.5, "a refused action keeps the previous alpha");
    e.reset();
    e.alpha(&w, &mut out).unwrap();
    assert_eq!(out, [0.0; 12], "reset returns to the base gains");
    let regs: Vec<Box<dyn Regulator>> = vec![Box::new(ZeroRegulator), Box::new(c), Box::new(e)];
    let names: Vec<&str> = regs.iter().map(|r| r.name()).collect();
    assert_eq!(
        names,
        ["zero", "constant", "external"],
        "object-safe trait, names"
    );
}

