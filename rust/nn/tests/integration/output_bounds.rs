//! A manifest's `output_bounds`: applied after the tanh, in the single and the batched forward
//! pass, bit for bit the clamp of the unbounded output; malformed bounds are refused by name.

use crate::common;

use quadgain_nn::{BatchWorkspace, NnError, Transformer, Workspace, OUTPUTS};
use serde_json::{json, Value};

/// The fixture model with `edit` applied to its manifest.
fn with_manifest(edit: impl FnOnce(&mut Value)) -> Result<Transformer, NnError> {
    let (w, m) = common::model_data("model");
    let mut v: Value = serde_json::from_str(&m).expect("fixture manifest parses");
    edit(&mut v);
    Transformer::from_bytes(&w, &v.to_string())
}

/// The shipped regulator's kind of bounds: roll and pitch `Kp` factors held at >= 0, and an
/// upper bound below the tanh's range on another output.
fn bounds() -> Value {
    let mut lo = vec![-1.0; OUTPUTS];
    let mut hi = vec![1.0; OUTPUTS];
    lo[0] = 0.0;
    lo[1] = 0.0;
    hi[8] = 0.01;
    json!({"lo": lo, "hi": hi, "why": "a test"})
}

fn field(e: &NnError) -> String {
    match e {
        NnError::ManifestField { field, .. } => field.clone(),
        other => panic!("expected a manifest field error, got {other:?}"),
    }
}

#[test]
fn bounds_clamp_the_output_in_both_forward_passes() {
    let plain = with_manifest(|_| {}).expect("fixture loads");
    let bounded = with_manifest(|v| v["output_bounds"] = bounds()).expect("bounded fixture loads");
    assert!(plain.manifest().output_bounds.is_trivial());
    assert!(!bounded.manifest().output_bounds.is_trivial());
    let (inputs, _, n) = common::parity_data("parity.safetensors");
    let per = plain.window_len();
    let (lo, hi) = (bounded.manifest().output_bounds.lo, bounded.manifest().output_bounds.hi);
    let (mut ws_p, mut ws_b) = (Workspace::new(&plain), Workspace::new(&bounded));
    let mut clamped_any = [false; OUTPUTS];
    let mut batch_want = Vec::with_capacity(n * OUTPUTS);
    for k in 0..n {
        let x = &inputs[k * per..(k + 1) * per];
        let (mut a, mut b) = ([0.0_f32; OUTPUTS], [0.0_f32; OUTPUTS]);
        plain.forward(&mut ws_p, x, &mut a).expect("forward");
        bounded.forward(&mut ws_b, x, &mut b).expect("forward");
        for j in 0..OUTPUTS {
            let want = a[j].clamp(lo[j], hi[j]);
            assert_eq!(b[j].to_bits(), want.to_bits(), "window {k}, output {j}: {} vs clamp({}) = {want}", b[j], a[j]);
            clamped_any[j] |= want != a[j];
        }
        batch_want.extend_from_slice(&b);
    }
    assert!(clamped_any[0] || clamped_any[1] || clamped_any[8], "the fixture windows exercise at least one bound");
    let mut bws = BatchWorkspace::new(&bounded, 4);
    let mut got = vec![0.0_f32; n * OUTPUTS];
    bounded.forward_batch(&mut bws, &inputs[..n * per], &mut got).expect("batch forward");
    for (i, (g, w)) in got.iter().zip(&batch_want).enumerate() {
        assert!((g - w).abs() <= 1e-5, "batched window {}, output {}: {g} vs {w}", i / OUTPUTS, i % OUTPUTS);
        assert!(*g >= lo[i % OUTPUTS] && *g <= hi[i % OUTPUTS], "batched output {i} inside its bounds");
    }
}

#[test]
fn null_bounds_are_the_trivial_ones() {
    let m = with_manifest(|v| v["output_bounds"] = Value::Null).expect("null is absent");
    assert!(m.manifest().output_bounds.is_trivial());
}

#[test]
fn malformed_bounds_are_refused_by_name() {
    let cases: Vec<(Value, &str)> = vec![
        (json!([0.0, 1.0]), "output_bounds"),
        (json!({"hi": vec![1.0; OUTPUTS]}), "output_bounds.lo"),
        (json!({"lo": vec![-1.0; 11], "hi": vec![1.0; OUTPUTS]}), "output_bounds.lo"),
        (json!({"lo": vec![-1.0; OUTPUTS], "hi": "up"}), "output_bounds.hi"),
        ({
            let mut hi = vec![json!(1.0); OUTPUTS];
            hi[3] = json!(1.5);
            json!({"lo": vec![-1.0; OUTPUTS], "hi": hi})
        }, "output_bounds.hi[3]"),
        ({
            let mut lo = vec![json!(-1.0); OUTPUTS];
            lo[5] = json!("x");
            json!({"lo": lo, "hi": vec![1.0; OUTPUTS]})
        }, "output_bounds.lo[5]"),
        ({
            let mut lo = vec![-1.0; OUTPUTS];
            lo[7] = 0.5;
            let mut hi = vec![1.0; OUTPUTS];
            hi[7] = 0.25;
            json!({"lo": lo, "hi": hi})
        }, "output_bounds.lo[7]"),
    ];
    for (bounds, want) in cases {
        let e = with_manifest(|v| v["output_bounds"] = bounds.clone()).expect_err("malformed bounds refused");
        assert_eq!(field(&e), want, "{bounds}: {e}");
        assert!(e.to_string().contains(want), "the message names {want}: {e}");
    }
}
