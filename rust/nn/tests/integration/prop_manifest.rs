//! Property-based checks of the manifest parser and the export loader (issue 11): the
//! fixture manifest with one leaf replaced, or arbitrary text, gives a typed error or a model
//! that runs to finite outputs in (-1, 1); never a panic or an unbounded allocation (the
//! architecture is checked against `MAX_PARAMETERS` and `MAX_WORKSPACE_VALUES` first).
use crate::common;

use proptest::prelude::*;
use quadgain_nn::{sha256_hex, Manifest, Transformer, Workspace, OUTPUTS};
use serde_json::Value;

/// Every leaf of a JSON value, as JSON pointers.
fn leaf_pointers(v: &Value, at: &str, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => m.iter().for_each(|(k, x)| leaf_pointers(x, &format!("{at}/{k}"), out)),
        Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| leaf_pointers(x, &format!("{at}/{i}"), out)),
        _ => out.push(at.to_string()),
    }
}

fn replacement() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        (0u64..64).prop_map(Value::from),
        Just(Value::from(1u64 << 20)),
        Just(Value::from(u64::MAX)),
        Just(Value::from(-1)),
        Just(Value::from(1e300)),
        Just(Value::from(0.0)),
        "[a-z_.]{0,12}".prop_map(Value::from),
        Just(Value::from("../model.safetensors")),
        Just(Value::Array(vec![])),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn mutated_manifests_load_or_are_refused(pick in any::<prop::sample::Index>(), new in replacement(), fix_sha in any::<bool>()) {
        let (w, m) = common::model_data("model");
        let mut v: Value = serde_json::from_str(&m).expect("fixture manifest");
        let mut ptrs = Vec::new();
        leaf_pointers(&v, "", &mut ptrs);
        let ptr: &String = pick.get(&ptrs);
        if let Some(slot) = v.pointer_mut(ptr) {
            *slot = new;
        }
        if fix_sha {
            v["sha256"] = Value::from(sha256_hex(&w));
        }
        let text = v.to_string();
        let parsed = Manifest::parse(&text);
        match Transformer::from_bytes(&w, &text) {
            Ok(model) => {
                prop_assert!(parsed.is_ok());
                let mut ws = Workspace::new(&model);
                let window = vec![0.1f32; model.window_len()];
                let mut alpha = [0.0f32; OUTPUTS];
                model.forward(&mut ws, &window, &mut alpha).expect("a loaded model runs");
                prop_assert!(alpha.iter().all(|a| a.is_finite() && a.abs() <= 1.0));
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    #[test]
    fn arbitrary_text_never_panics_the_manifest_parser(text in "[ -~]{0,300}") {
        let _ = Manifest::parse(&text);
    }

    #[test]
    fn arbitrary_bytes_never_panic_the_weights_parser(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let (_, m) = common::model_data("model");
        prop_assert!(Transformer::from_bytes(&bytes, &m).is_err());
    }
}
