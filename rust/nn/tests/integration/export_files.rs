//! Loading an export from files (issue 11): every error names the file, the manifest's
//! `weights_file` is honoured, output names are checked, `--regulator DIR` works, and files
//! are read with a bounded reader.
use crate::common;

use std::path::{Path, PathBuf};

use quadgain_nn::{Architecture, NnError, Transformer, Workspace, MAX_WORKSPACE_VALUES, OUTPUT_NAMES};
use serde_json::Value;

/// A fresh folder holding a copy of the `model` fixture under `stem.{json,safetensors}`,
/// the manifest edited by `edit` (its `weights_file` set to `stem.safetensors` first).
fn export_dir(tag: &str, stem: &str, edit: impl FnOnce(&mut Value, &mut Vec<u8>)) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadgain-nn-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (mut w, m) = common::model_data("model");
    let mut v: Value = serde_json::from_str(&m).expect("fixture manifest");
    v["weights_file"] = Value::String(format!("{stem}.safetensors"));
    edit(&mut v, &mut w);
    std::fs::write(dir.join(format!("{stem}.safetensors")), &w).expect("weights");
    std::fs::write(dir.join(format!("{stem}.json")), v.to_string()).expect("manifest");
    dir
}

fn message_names(e: &NnError, file: &Path) {
    let msg = e.to_string();
    assert!(msg.starts_with(&file.display().to_string()), "`{msg}` should start with {}", file.display());
}

#[test]
fn a_folder_written_by_export_py_loads() {
    let dir = export_dir("dir", "model", |_, _| {});
    Transformer::load_export(&dir).expect("the folder of an export loads");
    Transformer::load_export(&dir.join("model.json")).expect("its manifest loads");
    Transformer::load_export(&dir.join("model.safetensors")).expect("its weights file loads");
    Transformer::load_export(&dir.join("model")).expect("its stem loads");
    // a folder with another --name and a single manifest
    let other = export_dir("dir-named", "policy", |_, _| {});
    Transformer::load_export(&other).expect("the only manifest of the folder");
    std::fs::write(other.join("second.json"), "{}").expect("second manifest");
    let e = Transformer::load_export(&other).expect_err("two manifests are ambiguous");
    assert!(matches!(e, NnError::NotAnExport { .. }), "{e}");
    assert!(e.to_string().contains("policy.json") && e.to_string().contains("second.json"), "{e}");
    let empty = std::env::temp_dir().join(format!("quadgain-nn-empty-{}", std::process::id()));
    std::fs::create_dir_all(&empty).expect("empty dir");
    let e = Transformer::load_export(&empty).expect_err("no manifest");
    assert!(matches!(e, NnError::NotAnExport { .. }), "{e}");
    for d in [dir, other, empty] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn the_manifests_weights_file_is_used() {
    // manifest `m.json` names `weights-v2.safetensors`; there is no `m.safetensors`
    let dir = export_dir("wfile", "m", |_, _| {});
    std::fs::rename(dir.join("m.safetensors"), dir.join("weights-v2.safetensors")).expect("rename");
    let manifest = dir.join("m.json");
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&manifest).expect("read")).expect("json");
    v["weights_file"] = Value::String("weights-v2.safetensors".into());
    std::fs::write(&manifest, v.to_string()).expect("write");
    Transformer::load_export(&manifest).expect("loads the weights file the manifest names");
    // a weights path that is not the one the manifest names is refused, naming both
    std::fs::copy(dir.join("weights-v2.safetensors"), dir.join("m.safetensors")).expect("copy");
    let e = Transformer::load_export(&dir.join("m.safetensors")).expect_err("not the manifest's file");
    assert!(matches!(e, NnError::NotAnExport { .. }) && e.to_string().contains("weights-v2.safetensors"), "{e}");
    // a weights_file with a folder in it is refused
    v["weights_file"] = Value::String("../elsewhere.safetensors".into());
    std::fs::write(&manifest, v.to_string()).expect("write");
    let e = Transformer::load_export(&manifest).expect_err("not a bare name");
    message_names(&e, &manifest);
    assert!(e.to_string().contains("`weights_file`"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn checksum_header_and_nan_errors_name_the_weights_file() {
    let dir = export_dir("sha", "model", |_, w| {
        let last = w.len() - 1;
        w[last] ^= 1;
    });
    let e = Transformer::load_export(&dir).expect_err("checksum");
    let weights = dir.join("model.safetensors");
    message_names(&e, &weights);
    assert!(matches!(&e, NnError::InFile { source, .. } if matches!(**source, NnError::ChecksumMismatch { .. })), "{e}");

    // a header length of 2^60: safetensors' HeaderTooLarge
    let dir2 = export_dir("hdr", "model", |_, w| w[..8].copy_from_slice(&(1u64 << 60).to_le_bytes()));
    let e = Transformer::load_export(&dir2).expect_err("header too large");
    message_names(&e, &dir2.join("model.safetensors"));
    assert!(e.to_string().contains("HeaderTooLarge"), "{e}");

    // a NaN weight (the last f32 of the data section: head.bias, say)
    let dir3 = export_dir("nan", "model", |v, w| {
        let n = w.len();
        w[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
        v["sha256"] = Value::String(quadgain_nn::sha256_hex(w));
    });
    let e = Transformer::load_export(&dir3).expect_err("NaN weight");
    message_names(&e, &dir3.join("model.safetensors"));
    assert!(e.to_string().contains("non-finite"), "{e}");
    for d in [dir, dir2, dir3] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn manifest_errors_name_the_manifest() {
    let dir = export_dir("mf", "model", |v, _| v["architecture"]["heads"] = Value::from(3));
    let e = Transformer::load(&dir.join("model.safetensors"), &dir.join("model.json")).expect_err("heads");
    message_names(&e, &dir.join("model.json"));
    assert!(e.to_string().contains("architecture.heads"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn output_names_are_checked() {
    let (w, m) = common::model_data("model");
    let mut v: Value = serde_json::from_str(&m).expect("json");
    v["outputs"][1] = Value::String("kp_roll".into());
    let e = Transformer::from_bytes(&w, &v.to_string()).expect_err("wrong output name");
    assert!(matches!(&e, NnError::ManifestField { field, .. } if field == "outputs[1]"), "{e}");
    assert!(e.to_string().contains(OUTPUT_NAMES[1]), "{e}");
}

#[test]
fn unbounded_files_hit_the_size_limit() {
    let (_, m) = {
        let dir = common::fixtures();
        (dir.join("model.safetensors"), dir.join("model.json"))
    };
    let e = Transformer::load("/dev/zero".as_ref(), &m).expect_err("unbounded weights");
    assert!(matches!(e, NnError::FileTooLarge { .. }), "{e}");
    let e = Transformer::load(&common::fixtures().join("model.safetensors"), "/dev/zero".as_ref())
        .expect_err("unbounded manifest");
    assert!(matches!(e, NnError::FileTooLarge { .. }), "{e}");
}

#[test]
fn huge_architectures_are_refused_before_allocating() {
    let (w, m) = common::model_data("model");
    let mut v: Value = serde_json::from_str(&m).expect("json");
    v["architecture"]["ffn"] = Value::from(1 << 20);
    v["architecture"]["layers"] = Value::from(1 << 20);
    let e = Transformer::from_bytes(&w, &v.to_string()).expect_err("too many weights");
    assert!(e.to_string().contains("MAX_PARAMETERS"), "{e}");
    let mut v: Value = serde_json::from_str(&m).expect("json");
    v["architecture"]["window"] = Value::from(1 << 20);
    v["window"] = Value::from(1 << 20);
    let e = Transformer::from_bytes(&w, &v.to_string()).expect_err("huge workspace");
    assert!(e.to_string().contains("MAX_PARAMETERS") || e.to_string().contains("MAX_WORKSPACE_VALUES"), "{e}");
    // the estimate is the workspace's real footprint
    let model = Transformer::from_bytes(&w, &m).expect("fixture");
    let a: &Architecture = model.architecture();
    assert_eq!(a.workspace_values(), Some(Workspace::new(&model).footprint()));
    assert!(a.workspace_values().is_some_and(|n| n < MAX_WORKSPACE_VALUES));
}
