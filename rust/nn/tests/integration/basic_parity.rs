//! Parity of the Rust forward pass with `PyTorch` on the committed fixtures.

use crate::common;

use quadgain_nn::{BatchWorkspace, Transformer, Workspace, OUTPUTS};

const TOL: f32 = 1e-5;

fn load(name: &str) -> Transformer {
    let dir = common::fixtures();
    Transformer::load(
        &dir.join(format!("{name}.safetensors")),
        &dir.join(format!("{name}.json")),
    )
    .expect("fixture loads")
}

fn single_path_max_diff(model: &Transformer, x: &[f32], y: &[f32]) -> f32 {
    let mut ws = Workspace::new(model);
    let mut out = [0.0f32; OUTPUTS];
    let mut worst = 0.0f32;
    for (win, want) in x
        .chunks_exact(model.window_len())
        .zip(y.chunks_exact(OUTPUTS))
    {
        model.forward(&mut ws, win, &mut out).expect("forward");
        for (a, b) in out.iter().zip(want) {
            worst = worst.max((a - b).abs());
        }
    }
    worst
}

fn batch_path_max_diff(model: &Transformer, x: &[f32], y: &[f32], cap: usize) -> f32 {
    let mut ws = BatchWorkspace::new(model, cap);
    let mut out = vec![0.0f32; y.len()];
    model
        .forward_batch(&mut ws, x, &mut out)
        .expect("forward_batch");
    out.iter()
        .zip(y)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max)
}

#[test]
fn table2_single_window_matches_pytorch() {
    let model = load("model");
    let (x, y, n) = common::parity_data("parity.safetensors");
    assert!(n >= 1000, "fixture has only {n} windows");
    let d = single_path_max_diff(&model, &x, &y);
    assert!(
        d <= TOL,
        "single path: max |alpha_rust - alpha_torch| = {d:e} > {TOL:e} over {n} windows"
    );
}

#[test]
fn table2_batch_matches_pytorch() {
    let model = load("model");
    let (x, y, n) = common::parity_data("parity.safetensors");
    // 64 does not divide 1024 - 1 = 1023 windows: exercise a partial final chunk too.
    let wl = model.window_len();
    for cap in [64, 7] {
        let d = batch_path_max_diff(&model, &x[..(n - 1) * wl], &y[..(n - 1) * OUTPUTS], cap);
        assert!(
            d <= TOL,
            "batch path (capacity {cap}): max diff {d:e} > {TOL:e}"
        );
    }
}

#[test]
fn postnorm_gelu_variant_matches_pytorch() {
    let model = load("alt");
    let (x, y, n) = common::parity_data("alt_parity.safetensors");
    let d = single_path_max_diff(&model, &x, &y);
    assert!(d <= TOL, "alt single path: max diff {d:e} over {n} windows");
    let d = batch_path_max_diff(&model, &x, &y, 32);
    assert!(d <= TOL, "alt batch path: max diff {d:e} over {n} windows");
}

#[test]
fn from_bytes_equals_load() {
    let (w, m) = common::model_data("model");
    let a = Transformer::from_bytes(&w, &m).expect("from_bytes");
    let b = load("model");
    let (x, _, _) = common::parity_data("parity.safetensors");
    let win = &x[..a.window_len()];
    let (mut oa, mut ob) = ([0.0f32; OUTPUTS], [0.0f32; OUTPUTS]);
    a.forward(&mut Workspace::new(&a), win, &mut oa)
        .expect("forward a");
    b.forward(&mut Workspace::new(&b), win, &mut ob)
        .expect("forward b");
    assert_eq!(oa, ob, "from_bytes and load disagree");
    assert_eq!(a.manifest().output_names[0], "kp_roll");
    assert_eq!(a.manifest().output_names[11], "kd_thrust");
    assert_eq!(a.architecture(), &quadgain_nn::Architecture::table2());
}
