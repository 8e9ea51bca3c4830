//! A regulator whose normalisation would divide by (almost) zero is refused by name (issue
//! 21): `normalization.std` entries below `MIN_NORMALIZATION_STD` made every alpha NaN, and
//! the CLI's error named neither the file nor the field.
use std::path::Path;

use quadgain_nn::{Transformer, MIN_NORMALIZATION_STD};
use serde_json::Value;

#[test]
fn a_tiny_or_subnormal_normalisation_std_is_refused_naming_the_file_and_field() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let text = std::fs::read_to_string(fixtures.join("model.json")).expect("fixture");
    let dir = std::env::temp_dir().join(format!("quadgain-nn-std-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::copy(fixtures.join("model.safetensors"), dir.join("model.safetensors")).expect("copy");
    for bad in [1e-45, 1e-30, 0.5 * f64::from(MIN_NORMALIZATION_STD)] {
        let mut v: Value = serde_json::from_str(&text).expect("JSON");
        v["normalization"]["std"][3] = serde_json::json!(bad);
        std::fs::write(dir.join("model.json"), v.to_string()).expect("write");
        let e = Transformer::load_export(&dir.join("model.json")).expect_err("refused").to_string();
        for part in ["model.json", "normalization.std[3]", "MIN_NORMALIZATION_STD"] {
            assert!(e.contains(part), "std {bad}: the error should name `{part}`: {e}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
