//! Forward-pass cost of the regulator under two builds of `quadgain-nn` in one process: the
//! kernels of an older commit (`old`) and those of this checkout (`new`), on the same
//! sliding windows, batches interleaved. Built and run by `benchmarks/nn_against.sh`.
//!
//! Per batch (one pass over the windows) it reads the thread's on-CPU time
//! (`/proc/thread-self/schedstat`, first field, ns) and the wall time; it prints the medians
//! per window over the batches, as JSON.
use std::path::Path;
use std::time::Instant;

fn cpu_ns() -> u64 {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").expect("schedstat");
    s.split_whitespace().next().and_then(|v| v.parse().ok()).expect("schedstat field")
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn rows(path: &Path) -> Vec<f32> {
    let bytes = std::fs::read(path).expect("rows file");
    let st = safetensors::SafeTensors::deserialize(&bytes).expect("safetensors");
    let t = st.tensor("sliding_rows").expect("sliding_rows");
    t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

/// A runner over one build of the crate; with a third argument, the function that switches a
/// loaded network to that build's scalar fallback (only this checkout's build has one).
macro_rules! runner {
    ($name:ident, $krate:ident $(, $scalar:path)?) => {
        mod $name {
            pub struct R {
                net: $krate::Transformer,
                ws: $krate::Workspace,
                pub out: Vec<f32>,
            }
            impl R {
                fn load(dir: &std::path::Path) -> $krate::Transformer {
                    $krate::Transformer::load(&dir.join("regulator.safetensors"), &dir.join("regulator.json")).expect("load")
                }
                fn with(net: $krate::Transformer) -> Self {
                    let ws = $krate::Workspace::new(&net);
                    Self { net, ws, out: Vec::new() }
                }
                pub fn new(dir: &std::path::Path) -> Self {
                    Self::with(Self::load(dir))
                }
                $(
                /// The same network on the scalar fallback.
                pub fn scalar(dir: &std::path::Path) -> Self {
                    let mut net = Self::load(dir);
                    $scalar(&mut net);
                    Self::with(net)
                }
                )?
                /// Alpha of every window in `order`, appended to `out`.
                pub fn pass(&mut self, windows: &[f32], order: &[usize], keep: bool) {
                    let wl = self.net.window_len();
                    let mut o = [0.0f32; 12];
                    for &i in order {
                        self.net.forward(&mut self.ws, &windows[i * wl..][..wl], &mut o).expect("forward");
                        if keep {
                            self.out.extend_from_slice(&o);
                        }
                        std::hint::black_box(&o);
                    }
                }
            }
        }
    };
}
runner!(old, quadgain_nn_old);
runner!(new, quadgain_nn, quadgain_nn::Transformer::force_scalar);

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = Path::new(&args[0]);
    let rows = rows(Path::new(&args[1]));
    let batches: usize = args.get(2).map_or(200, |s| s.parse().expect("batches"));
    let (w, f) = (16, 20);
    let n = rows.len() / f - w + 1;
    let windows: Vec<f32> = (0..n).flat_map(|t| rows[t * f..t * f + w * f].iter().copied()).collect();
    let sliding: Vec<usize> = (0..n).collect();
    // every window once, never after its predecessor (no row in common with the last one)
    let scattered: Vec<usize> = (0..n).map(|i| (i * 37) % n).collect();
    let mut o = old::R::new(dir);
    let mut s = new::R::new(dir);
    let mut c = new::R::new(dir);
    let mut sc = new::R::scalar(dir);
    // parity: the same alpha bits on the flight's windows
    o.pass(&windows, &sliding, true);
    s.pass(&windows, &sliding, true);
    let same = o.out.iter().zip(&s.out).all(|(a, b)| a == b);
    let worst = o.out.iter().zip(&s.out).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    let mut t: [Vec<f64>; 8] = Default::default();
    let per = n as f64;
    for b in 0..batches {
        let runs: [(&mut dyn FnMut(), usize); 4] = [
            (&mut || o.pass(&windows, &sliding, false), 0),
            (&mut || s.pass(&windows, &sliding, false), 1),
            (&mut || c.pass(&windows, &scattered, false), 2),
            (&mut || sc.pass(&windows, &sliding, false), 3),
        ];
        let mut runs = runs;
        if b % 2 == 1 {
            runs.reverse();
        }
        for (run, k) in runs {
            let (c0, w0) = (cpu_ns(), Instant::now());
            run();
            let (c1, w1) = (cpu_ns(), w0.elapsed());
            t[2 * k].push((c1 - c0) as f64 / per / 1e3);
            t[2 * k + 1].push(w1.as_secs_f64() * 1e6 / per);
        }
    }
    let m: Vec<f64> = t.iter_mut().map(|v| median(v)).collect();
    let json = serde_json::json!({
        "windows_per_batch": n,
        "batches": batches,
        "old_sliding_cpu_us": m[0], "old_sliding_wall_us": m[1],
        "new_sliding_cpu_us": m[2], "new_sliding_wall_us": m[3],
        "new_scattered_cpu_us": m[4], "new_scattered_wall_us": m[5],
        "new_scalar_sliding_cpu_us": m[6], "new_scalar_sliding_wall_us": m[7],
        "speedup_cpu": m[0] / m[2],
        "new_equals_old_bits": same,
        "max_abs_diff_new_vs_old": worst,
    });
    println!("{json}");
}
