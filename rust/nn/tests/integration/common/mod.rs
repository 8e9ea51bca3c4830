//! Fixture helpers shared by the integration tests (`use crate::common;`).
#![allow(dead_code)]

use std::path::PathBuf;

use safetensors::SafeTensors;

/// Folder of the committed fixtures (written by `quadgain-export --fixture`).
pub fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// `(weights bytes, manifest text)` of a fixture model (`"model"` or `"alt"`).
pub fn model_data(name: &str) -> (Vec<u8>, String) {
    let dir = fixtures();
    let w = std::fs::read(dir.join(format!("{name}.safetensors"))).expect("fixture weights");
    let m = std::fs::read_to_string(dir.join(format!("{name}.json"))).expect("fixture manifest");
    (w, m)
}

/// `(inputs, outputs, n)` from a parity file: flat `n x W x F` inputs and `n x 12` outputs.
pub fn parity_data(file: &str) -> (Vec<f32>, Vec<f32>, usize) {
    let bytes = std::fs::read(fixtures().join(file)).expect("parity fixture");
    let st = SafeTensors::deserialize(&bytes).expect("parity fixture parses");
    let read = |name: &str| -> (Vec<f32>, Vec<usize>) {
        let t = st.tensor(name).expect("parity tensor");
        let v = t
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        (v, t.shape().to_vec())
    };
    let (x, xs) = read("inputs");
    let (y, ys) = read("outputs");
    assert_eq!(
        xs[0], ys[0],
        "inputs and outputs disagree on the number of windows"
    );
    (x, y, xs[0])
}
