//! The binary, the extension and `cargo test --workspace` resolve every shared dependency to
//! one feature set (this crate's Cargo.toml says why), so one release build serves all three.
//!
//! Runs `cargo tree --offline -e features` for each root as the Makefile builds it
//! (`-p quadgain-deploy`, `-p quadgain-py`, `--workspace`) and compares the enabled features of
//! every package the trees share.
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// package "name vX.Y.Z" -> its enabled features, from `cargo tree -f '{p} {f}'`.
fn features(selection: &[&str]) -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| env!("CARGO").to_owned());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = Command::new(cargo)
        .current_dir(&root)
        .args(["tree", "--offline", "-e", "features", "--prefix", "none", "-f", "{p} {f}"])
        .args(selection)
        .output()
        .expect("cargo runs");
    assert!(out.status.success(), "cargo tree {selection:?}: {}", String::from_utf8_lossy(&out.stderr));
    let mut map: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in String::from_utf8(out.stdout).expect("utf-8").lines() {
        let parts: Vec<&str> = line.split_whitespace().collect();
        // feature nodes ("serde feature \"std\"") repeat what the package line lists
        if parts.len() < 2 || parts[1] == "feature" {
            continue;
        }
        let entry = map.entry(format!("{} {}", parts[0], parts[1])).or_default();
        if let Some(list) = parts.get(2).filter(|f| !f.starts_with('(')) {
            entry.extend(list.split(',').map(str::to_owned));
        }
    }
    map
}

#[test]
fn the_binary_the_extension_and_the_tests_share_one_feature_set() {
    let roots = [
        ("cargo build -p quadgain-deploy", features(&["-p", "quadgain-deploy"])),
        ("maturin (quadgain-py)", features(&["-p", "quadgain-py"])),
        ("cargo test --workspace", features(&["--workspace"])),
    ];
    let mut drift = Vec::new();
    let (first_name, first) = &roots[0];
    assert!(first.keys().any(|k| k.starts_with("nalgebra ")), "the tree lists the shared dependencies");
    for (name, tree) in &roots[1..] {
        for (package, feats) in first {
            if let Some(other) = tree.get(package) {
                if other != feats {
                    drift.push(format!("{package}: {first_name} {feats:?} vs {name} {other:?}"));
                }
            }
        }
    }
    assert!(drift.is_empty(), "add the union of these features to rust/unify/Cargo.toml:\n{}", drift.join("\n"));
}
