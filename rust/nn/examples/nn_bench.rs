//! Latency of `Transformer::forward` at batch 1, and parity with provided torch outputs.
//!
//! ```text
//! cargo run --release -p quadgain-nn --example nn_bench -- \
//!     MODEL.safetensors MODEL.json INPUTS.safetensors [ITERS]
//! ```
//!
//! `INPUTS.safetensors` holds `inputs` `(N, W, F)` and optionally `outputs` `(N, 12)`
//! (`PyTorch`'s alpha for the same windows). Prints one JSON object: `rust_p50_us`,
//! `rust_p99_us`, `rust_mean_us`, `iters`, `windows`, `simd`, and `max_abs_diff` (over all
//! `N` windows; `null` without `outputs`).

use std::error::Error;
use std::path::Path;
use std::time::Instant;

use quadgain_nn::{BatchWorkspace, Transformer, Workspace, OUTPUTS};
use safetensors::SafeTensors;

fn tensor(st: &SafeTensors<'_>, name: &str) -> Option<Vec<f32>> {
    let t = st.tensor(name).ok()?;
    Some(
        t.data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
    )
}

/// What pulp's dispatch picks on this CPU.
fn simd_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        return "avx2+fma";
    }
    if cfg!(target_arch = "aarch64") {
        "neon"
    } else {
        "scalar"
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        return Err(
            "usage: nn_bench MODEL.safetensors MODEL.json INPUTS.safetensors [ITERS]".into(),
        );
    }
    let iters: usize = args.get(3).map_or(Ok(20_000), |s| s.parse())?;
    let model = Transformer::load(Path::new(&args[0]), Path::new(&args[1]))?;
    let bytes = std::fs::read(&args[2])?;
    let st = SafeTensors::deserialize(&bytes)?;
    let x = tensor(&st, "inputs").ok_or("inputs file has no F32 tensor `inputs`")?;
    let wl = model.window_len();
    let n = x.len() / wl;
    if n == 0 || x.len() % wl != 0 {
        return Err(format!("`inputs` has {} values, not a multiple of {wl}", x.len()).into());
    }
    let mut ws = Workspace::new(&model);
    let mut out = [0.0f32; OUTPUTS];
    // parity over every window (single path and batch path)
    let mut alpha = vec![0.0f32; n * OUTPUTS];
    for (win, o) in x.chunks_exact(wl).zip(alpha.chunks_exact_mut(OUTPUTS)) {
        model.forward(&mut ws, win, &mut out)?;
        o.copy_from_slice(&out);
    }
    let mut batch = vec![0.0f32; n * OUTPUTS];
    model.forward_batch(&mut BatchWorkspace::new(&model, 64), &x, &mut batch)?;
    let batch_vs_single = alpha
        .iter()
        .zip(&batch)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    let max_abs_diff = tensor(&st, "outputs").map(|y| {
        alpha
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max)
    });
    // latency: warm up, then time each call
    for i in 0..iters.min(2000) {
        model.forward(&mut ws, &x[(i % n) * wl..][..wl], &mut out)?;
    }
    let mut us = Vec::with_capacity(iters);
    for i in 0..iters {
        let win = &x[(i % n) * wl..][..wl];
        let t = Instant::now();
        model.forward(&mut ws, win, &mut out)?;
        us.push(t.elapsed().as_secs_f64() * 1e6);
        std::hint::black_box(&out);
    }
    us.sort_by(f64::total_cmp);
    let pct = |p: f64| us[((us.len() - 1) as f64 * p).round() as usize];
    let mean = us.iter().sum::<f64>() / us.len() as f64;
    let json = serde_json::json!({
        "rust_p50_us": pct(0.5),
        "rust_p99_us": pct(0.99),
        "rust_mean_us": mean,
        "iters": iters,
        "windows": n,
        "max_abs_diff": max_abs_diff,
        "batch_vs_single_max_abs_diff": batch_vs_single,
        "simd": simd_level(),
    });
    println!("{json}");
    Ok(())
}
