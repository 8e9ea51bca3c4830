//! The forward pass against alpha recorded bit for bit from the kernels as they stood before
//! issue 22 (`git show 872c591:rust/nn/src/kernels.rs`), on the committed fixtures, the
//! regulator shipped then (kept as the fixture `reference_regulator.*`: trained weights, whose
//! ReLU outputs have the exact zeros the kernels leave out; `tuned/regulator.*` has been
//! retrained since) and a sliding window over 315 feature rows recorded from a flight of that
//! regulator (V1_02_medium, seed 5; the window fills up from zeros first).
//!
//! Where pulp dispatches to AVX2+FMA the outputs must be equal (`==`: equal bits, or zeros
//! of either sign): the kernels keep each output's order of floating-point operations, and
//! skipping a product with an exact zero changes at most the sign of a zero sum. Elsewhere
//! (the scalar fallback, whose multiply-adds round twice) they must agree to the parity
//! bound, 1e-5. Regenerate after a deliberate change of the arithmetic (and say so in the
//! commit):
//!
//! ```text
//! QUADGAIN_REGENERATE=1 cargo test -p quadgain-nn --test integration reference_bits
//! ```
use crate::common;

use std::collections::BTreeMap;

use quadgain_nn::{BatchWorkspace, Transformer, Workspace, OUTPUTS};
use safetensors::{tensor::TensorView, Dtype, SafeTensors};

const FILE: &str = "reference_bits.safetensors";
const TOL: f32 = 1e-5;
/// Windows taken from each parity fixture.
const PARITY_WINDOWS: usize = 256;

/// The regulator shipped when the reference bits were recorded.
fn shipped() -> Transformer {
    fixture("reference_regulator")
}

fn fixture(name: &str) -> Transformer {
    let dir = common::fixtures();
    Transformer::load(&dir.join(format!("{name}.safetensors")), &dir.join(format!("{name}.json"))).expect("fixture loads")
}

fn read(st: &SafeTensors<'_>, name: &str) -> Vec<f32> {
    let t = st.tensor(name).unwrap_or_else(|_| panic!("{FILE} has no tensor {name}"));
    t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

/// The sliding windows over `rows` (`n x F`, oldest first), as a flight feeds them.
fn sliding(rows: &[f32], model: &Transformer) -> Vec<f32> {
    let wl = model.window_len();
    let f = model.architecture().features;
    (0..=rows.len() / f - model.architecture().window).flat_map(|t| rows[t * f..t * f + wl].iter().copied()).collect()
}

/// Alpha for each window through one workspace, in order (the flight's use).
fn alphas(model: &Transformer, windows: &[f32]) -> Vec<f32> {
    let mut ws = Workspace::new(model);
    let mut out = [0.0f32; OUTPUTS];
    let mut all = Vec::with_capacity(windows.len() / model.window_len() * OUTPUTS);
    for win in windows.chunks_exact(model.window_len()) {
        model.forward(&mut ws, win, &mut out).expect("forward");
        all.extend_from_slice(&out);
    }
    all
}

/// `(name, model, windows)` of every recorded case.
fn cases(rows: &[f32]) -> Vec<(&'static str, Transformer, Vec<f32>)> {
    let (model, alt, ship) = (fixture("model"), fixture("alt"), shipped());
    let parity = |file: &str, m: &Transformer| common::parity_data(file).0[..PARITY_WINDOWS * m.window_len()].to_vec();
    let model_parity = parity("parity.safetensors", &model);
    let alt_parity = parity("alt_parity.safetensors", &alt);
    let model_sliding = sliding(rows, &model);
    let shipped_sliding = sliding(rows, &ship);
    vec![
        ("model_parity", model.clone(), model_parity.clone()),
        ("alt_parity", alt, alt_parity),
        ("shipped_parity", ship.clone(), model_parity),
        ("model_sliding", model, model_sliding),
        ("shipped_sliding", ship, shipped_sliding),
    ]
}

fn regenerate(rows: &[f32]) {
    let mut outputs: BTreeMap<String, Vec<u8>> = BTreeMap::new();
    let mut shapes: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (name, model, windows) in cases(rows) {
        let alpha = alphas(&model, &windows);
        shapes.insert(name.to_string(), vec![alpha.len() / OUTPUTS, OUTPUTS]);
        outputs.insert(name.to_string(), alpha.iter().flat_map(|v| v.to_le_bytes()).collect());
    }
    let f = 20;
    shapes.insert("sliding_rows".into(), vec![rows.len() / f, f]);
    outputs.insert("sliding_rows".into(), rows.iter().flat_map(|v| v.to_le_bytes()).collect());
    let views: Vec<(String, TensorView<'_>)> = outputs
        .iter()
        .map(|(k, v)| (k.clone(), TensorView::new(Dtype::F32, shapes[k].clone(), v).expect("view")))
        .collect();
    let path = common::fixtures().join(FILE);
    safetensors::serialize_to_file(views, &None, &path).expect("write the reference");
    eprintln!("wrote {}", path.display());
}

#[test]
fn forward_pass_reproduces_the_recorded_bits() {
    let bytes = std::fs::read(common::fixtures().join(FILE)).expect("the committed reference (see the module docs)");
    let st = SafeTensors::deserialize(&bytes).expect("the reference parses");
    let rows = read(&st, "sliding_rows");
    if std::env::var_os("QUADGAIN_REGENERATE").is_some() {
        regenerate(&rows);
        return;
    }
    for (name, model, windows) in cases(&rows) {
        let want = read(&st, name);
        let exact = model.simd_level() == quadgain_nn::SimdLevel::Avx2Fma;
        for (what, got) in [
            ("one workspace, in order", alphas(&model, &windows)),
            (
                "a fresh workspace per window",
                windows.chunks_exact(model.window_len()).flat_map(|w| alphas(&model, w)).collect(),
            ),
            ("batch path", {
                let mut out = vec![0.0f32; want.len()];
                model.forward_batch(&mut BatchWorkspace::new(&model, 24), &windows, &mut out).expect("batch");
                out
            }),
        ] {
            assert_eq!(got.len(), want.len(), "{name}");
            for (i, (a, b)) in got.iter().zip(&want).enumerate() {
                if exact {
                    assert!(a == b, "{name}, {what}: alpha[{}][{}] = {a:e}, recorded {b:e}", i / OUTPUTS, i % OUTPUTS);
                } else {
                    assert!((a - b).abs() <= TOL, "{name}, {what}: alpha[{}][{}] = {a:e}, recorded {b:e}", i / OUTPUTS, i % OUTPUTS);
                }
            }
        }
    }
}

/// The scalar fallback, forced where AVX2 is present, stays within the parity bound of the
/// recorded (AVX2+FMA) alpha on every case.
#[test]
fn scalar_fallback_stays_within_the_bound() {
    let bytes = std::fs::read(common::fixtures().join(FILE)).expect("the committed reference");
    let st = SafeTensors::deserialize(&bytes).expect("the reference parses");
    let rows = read(&st, "sliding_rows");
    for (name, mut model, windows) in cases(&rows) {
        model.force_scalar();
        assert_eq!(model.simd_level(), quadgain_nn::SimdLevel::Scalar);
        let want = read(&st, name);
        let got = alphas(&model, &windows);
        let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst <= TOL, "{name}: scalar path differs from the recorded alpha by {worst:e}");
    }
}
