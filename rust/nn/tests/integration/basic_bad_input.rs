//! Every malformed export and every bad forward input is an `Err` naming the culprit.

use crate::common;

use quadgain_nn::{sha256_hex, BatchWorkspace, NnError, Transformer, Workspace, OUTPUTS};
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};
use serde_json::Value;

type Owned = Vec<(String, Dtype, Vec<usize>, Vec<u8>)>;

/// The fixture's tensors as owned `(name, dtype, shape, bytes)`.
fn tensors(weights: &[u8]) -> Owned {
    let st = SafeTensors::deserialize(weights).expect("fixture parses");
    let mut v: Owned = st
        .tensors()
        .into_iter()
        .map(|(n, t)| (n, t.dtype(), t.shape().to_vec(), t.data().to_vec()))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

fn serialize(t: &Owned) -> Vec<u8> {
    let views: Vec<(String, TensorView<'_>)> = t
        .iter()
        .map(|(n, d, s, b)| {
            (
                n.clone(),
                TensorView::new(*d, s.clone(), b).expect("consistent view"),
            )
        })
        .collect();
    safetensors::serialize(views, &None).expect("serialize")
}

/// The fixture manifest with its `sha256` set to that of `weights`.
fn manifest_for(weights: &[u8], edit: impl FnOnce(&mut Value)) -> String {
    let (_, m) = common::model_data("model");
    let mut v: Value = serde_json::from_str(&m).expect("fixture manifest parses");
    v["sha256"] = Value::String(sha256_hex(weights));
    edit(&mut v);
    v.to_string()
}

fn load_modified(
    edit_tensors: impl FnOnce(&mut Owned),
    edit_manifest: impl FnOnce(&mut Value),
) -> NnError {
    let (w, _) = common::model_data("model");
    let mut t = tensors(&w);
    edit_tensors(&mut t);
    let w = serialize(&t);
    let m = manifest_for(&w, edit_manifest);
    match Transformer::from_bytes(&w, &m) {
        Ok(_) => panic!("a malformed export was accepted"),
        Err(e) => e,
    }
}

fn model() -> Transformer {
    let (w, m) = common::model_data("model");
    Transformer::from_bytes(&w, &m).expect("fixture loads")
}

#[test]
fn unmodified_reserialised_fixture_loads() {
    let (w, _) = common::model_data("model");
    let w = serialize(&tensors(&w));
    Transformer::from_bytes(&w, &manifest_for(&w, |_| {})).expect("re-serialised fixture loads");
}

#[test]
fn missing_tensor_is_named() {
    let e = load_modified(|t| t.retain(|x| x.0 != "layers.1.ffn.fc1.bias"), |_| {});
    assert!(
        matches!(&e, NnError::MissingTensor { name, location: "weights file" } if name == "layers.1.ffn.fc1.bias"),
        "{e}"
    );
    assert!(e.to_string().contains("layers.1.ffn.fc1.bias"));
}

#[test]
fn extra_tensor_is_named() {
    let e = load_modified(
        |t| t.push(("layers.0.attn.gate".into(), Dtype::F32, vec![2], vec![0; 8])),
        |_| {},
    );
    assert!(
        matches!(&e, NnError::ExtraTensor { name, .. } if name == "layers.0.attn.gate"),
        "{e}"
    );
}

#[test]
fn wrong_shape_is_named() {
    let e = load_modified(
        |t| {
            let x = t
                .iter_mut()
                .find(|x| x.0 == "head.weight")
                .expect("head.weight");
            x.2 = vec![64, 12];
        },
        |_| {},
    );
    assert!(
        matches!(&e, NnError::ShapeMismatch { name, expected, actual, location: "weights file" }
            if name == "head.weight" && expected == &[12, 64] && actual == &[64, 12]),
        "{e}"
    );
}

#[test]
fn wrong_dtype_is_named() {
    let e = load_modified(
        |t| {
            let x = t
                .iter_mut()
                .find(|x| x.0 == "embed.bias")
                .expect("embed.bias");
            x.1 = Dtype::F64;
            x.3 = x
                .3
                .chunks_exact(4)
                .flat_map(|c| f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])).to_le_bytes())
                .collect();
        },
        |_| {},
    );
    assert!(
        matches!(&e, NnError::DtypeMismatch { name, actual, .. } if name == "embed.bias" && actual == "F64"),
        "{e}"
    );
}

#[test]
fn truncated_file_is_rejected() {
    let (w, m) = common::model_data("model");
    for cut in [w.len() - 1000, 6, 0] {
        let short = &w[..cut];
        let e = Transformer::from_bytes(short, &m).expect_err("truncated file accepted");
        assert!(
            matches!(e, NnError::Safetensors { len, .. } if len == cut),
            "cut at {cut}: {e}"
        );
    }
}

#[test]
fn nan_weight_is_named() {
    let e = load_modified(
        |t| {
            let x = t
                .iter_mut()
                .find(|x| x.0 == "layers.2.attn.out.weight")
                .expect("tensor");
            x.3[40..44].copy_from_slice(&f32::NAN.to_le_bytes());
        },
        |_| {},
    );
    assert!(
        matches!(&e, NnError::NonFiniteWeight { name, index: 10, .. } if name == "layers.2.attn.out.weight"),
        "{e}"
    );
}

#[test]
fn manifest_heads_mismatch_is_named() {
    let e = load_modified(|_| {}, |m| m["architecture"]["heads"] = 8.into());
    assert!(
        matches!(&e, NnError::ManifestField { field, .. } if field == "architecture.heads"),
        "{e}"
    );
}

#[test]
fn manifest_window_mismatch_is_named() {
    let e = load_modified(|_| {}, |m| m["window"] = 8.into());
    assert!(
        matches!(&e, NnError::ManifestField { field, .. } if field == "window"),
        "{e}"
    );
}

#[test]
fn manifest_missing_field_is_named() {
    let e = load_modified(
        |_| {},
        |m| {
            m["architecture"]
                .as_object_mut()
                .expect("object")
                .remove("ffn");
        },
    );
    assert!(
        matches!(&e, NnError::ManifestField { field, .. } if field == "architecture.ffn"),
        "{e}"
    );
}

#[test]
fn manifest_tensor_list_shape_is_checked() {
    let e = load_modified(
        |_| {},
        |m| m["tensors"][0]["shape"] = serde_json::json!([64, 21]),
    );
    assert!(
        matches!(&e, NnError::ShapeMismatch { name, location: "manifest", .. } if name == "embed.weight"),
        "{e}"
    );
}

#[test]
fn manifest_bad_std_is_named() {
    let e = load_modified(|_| {}, |m| m["normalization"]["std"][3] = (-1.0).into());
    assert!(
        matches!(&e, NnError::ManifestField { field, .. } if field == "normalization.std[3]"),
        "{e}"
    );
}

#[test]
fn unsupported_format_version() {
    let e = load_modified(|_| {}, |m| m["format_version"] = 2.into());
    assert!(
        matches!(
            e,
            NnError::UnsupportedVersion {
                found: 2,
                supported: 1
            }
        ),
        "{e}"
    );
}

#[test]
fn checksum_mismatch() {
    let (mut w, m) = common::model_data("model");
    let last = w.len() - 1;
    w[last] ^= 0x01; // a mantissa bit of the last weight: still a finite f32
    let e = Transformer::from_bytes(&w, &m).expect_err("tampered file accepted");
    assert!(matches!(&e, NnError::ChecksumMismatch { .. }), "{e}");
}

#[test]
fn invalid_json_manifest() {
    let (w, _) = common::model_data("model");
    let e = Transformer::from_bytes(&w, "{ not json").expect_err("accepted");
    assert!(matches!(e, NnError::ManifestJson { .. }), "{e}");
}

#[test]
fn missing_file_is_io_error() {
    let dir = common::fixtures();
    let e = Transformer::load(&dir.join("absent.safetensors"), &dir.join("model.json"))
        .expect_err("accepted");
    assert!(
        matches!(&e, NnError::Io { path, .. } if path.ends_with("absent.safetensors")),
        "{e}"
    );
}

#[test]
fn forward_rejects_wrong_window_length() {
    let m = model();
    let mut ws = Workspace::new(&m);
    let mut out = [0.0f32; OUTPUTS];
    let e = m
        .forward(&mut ws, &vec![0.0; m.window_len() - 20], &mut out)
        .expect_err("accepted");
    assert!(
        matches!(
            e,
            NnError::BufferLength {
                buffer: "window",
                expected: 320,
                actual: 300
            }
        ),
        "{e}"
    );
}

#[test]
fn forward_rejects_nan_input() {
    let m = model();
    let mut ws = Workspace::new(&m);
    let mut out = [0.0f32; OUTPUTS];
    let mut x = vec![0.5f32; m.window_len()];
    x[3 * 20 + 7] = f32::NAN;
    let e = m.forward(&mut ws, &x, &mut out).expect_err("accepted");
    assert!(
        matches!(
            e,
            NnError::NonFiniteInput {
                index: 67,
                step: 3,
                feature: 7,
                ..
            }
        ),
        "{e}"
    );
    x[67] = f32::INFINITY;
    assert!(
        m.forward(&mut ws, &x, &mut out).is_err(),
        "infinite input accepted"
    );
}

#[test]
fn forward_batch_rejects_bad_lengths() {
    let m = model();
    let mut ws = BatchWorkspace::new(&m, 4);
    let x = vec![0.1f32; 3 * m.window_len()];
    let mut out = vec![0.0f32; 2 * OUTPUTS];
    let e = m
        .forward_batch(&mut ws, &x, &mut out)
        .expect_err("accepted");
    assert!(
        matches!(
            e,
            NnError::BufferLength {
                buffer: "out",
                expected: 36,
                actual: 24
            }
        ),
        "{e}"
    );
    let e = m
        .forward_batch(&mut ws, &x[1..], &mut out)
        .expect_err("accepted");
    assert!(
        matches!(
            e,
            NnError::BufferLength {
                buffer: "windows",
                ..
            }
        ),
        "{e}"
    );
    let e = m
        .forward_batch(&mut ws, &[], &mut [])
        .expect_err("accepted");
    assert!(
        matches!(
            e,
            NnError::BufferLength {
                buffer: "windows",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn workspace_of_another_model_is_rejected() {
    let m = model();
    let (w, j) = common::model_data("alt");
    let alt = Transformer::from_bytes(&w, &j).expect("alt loads");
    let mut ws = Workspace::new(&alt);
    let mut out = [0.0f32; OUTPUTS];
    let e = m
        .forward(&mut ws, &vec![0.0; m.window_len()], &mut out)
        .expect_err("accepted");
    assert!(matches!(e, NnError::WorkspaceMismatch { .. }), "{e}");
}
