#!/usr/bin/env bash
# The regulator's forward pass under the kernels of an older commit and of this checkout, in
# one process (benchmarks/nn_against/main.rs). Usage:
#   benchmarks/nn_against.sh [REV (default 872c591)] [BATCHES (default 200)]
# Builds a scratch crate in a temporary folder (nothing in the checkout is written).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
REV="${1:-872c591}"
BATCHES="${2:-200}"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
mkdir -p "$TMP/old" "$TMP/bench/src"
git -C "$ROOT" archive "$REV" rust/nn/src rust/nn/Cargo.toml | tar -x -C "$TMP/old"
# the old crate outside its workspace: concrete package fields, its own version
python3 - "$TMP/old/rust/nn/Cargo.toml" <<'PY'
import re, sys
p = sys.argv[1]
t = open(p).read()
t = re.sub(r"^(license|rust-version)\.workspace = true\n", "", t, flags=re.M)
t = re.sub(r"^version\.workspace = true", 'version = "0.0.0-old"', t, flags=re.M)
t = re.sub(r"^edition\.workspace = true", 'edition = "2021"', t, flags=re.M)
t = t.replace("[lints]\nworkspace = true\n", "")
t = re.sub(r"\[dev-dependencies\].*?(?=\n\[|\Z)", "", t, flags=re.S)
deps = {"pulp": '"0.22"', "safetensors": '"0.4"', "serde": '{ version = "1", features = ["derive"] }',
        "sha2": '"0.10"', "serde_json": '"1"', "thiserror": '"2"'}
for k, v in deps.items():
    t = t.replace(f"{k} = {{ workspace = true }}", f"{k} = {v}")
open(p, "w").write(t)
PY
cp "$ROOT/benchmarks/nn_against/main.rs" "$TMP/bench/src/main.rs"
cat > "$TMP/bench/Cargo.toml" <<TOML
[package]
name = "nn-against"
version = "0.0.0"
edition = "2021"
publish = false

[dependencies]
quadgain_nn_old = { package = "quadgain-nn", path = "$TMP/old/rust/nn" }
quadgain_nn = { package = "quadgain-nn", path = "$ROOT/rust/nn" }
safetensors = "0.4"
serde_json = "1"

[profile.release]
# both crates built alike (no LTO: their forward passes live inside each crate)
codegen-units = 1

[workspace]
TOML
cp "$ROOT/Cargo.lock" "$TMP/bench/Cargo.lock"
CARGO_TARGET_DIR="${NN_AGAINST_TARGET:-$ROOT/target/nn-against}" \
  cargo run --release --quiet --manifest-path "$TMP/bench/Cargo.toml" -- \
  "$ROOT/tuned" "$ROOT/rust/nn/tests/fixtures/reference_bits.safetensors" "$BATCHES"
