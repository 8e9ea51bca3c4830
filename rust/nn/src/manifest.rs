//! The JSON manifest: parsing, validation, and the tensor list an architecture implies.

use serde_json::{Map, Value};

use crate::NnError;

/// The manifest `format` string this crate reads.
pub const FORMAT_NAME: &str = "quadgain-gain-transformer";
/// The manifest `format_version` this crate reads.
pub const FORMAT_VERSION: u64 = 1;
/// Number of outputs (the 12 gain-adjustment factors alpha).
pub const OUTPUTS: usize = 12;
/// The manifest's `outputs`, in order (Eqs. 13-15): the gain each alpha adjusts.
pub const OUTPUT_NAMES: [&str; OUTPUTS] = [
    "kp_roll", "kp_pitch", "kp_yaw", "kp_thrust", "ki_roll", "ki_pitch", "ki_yaw", "ki_thrust", "kd_roll",
    "kd_pitch", "kd_yaw", "kd_thrust",
];
/// Smallest `normalization.std` entry accepted: `1 / std` scales an input, and below this the
/// normalised features of any real flight overflow `f32` or are meaningless.
pub const MIN_NORMALIZATION_STD: f32 = 1e-6;
/// Largest manifest file read, bytes (4 MiB; the Table-2 manifest is about 7 kB).
pub const MAX_MANIFEST_BYTES: u64 = 4 << 20;
/// Largest weights file read, bytes (256 MiB; the Table-2 weights are about 0.6 MB).
pub const MAX_WEIGHTS_BYTES: u64 = 256 << 20;
/// Most `f32` values a manifest's architecture may have in its weights
/// ([`MAX_WEIGHTS_BYTES`] / 4), checked before anything is allocated.
pub const MAX_PARAMETERS: usize = (MAX_WEIGHTS_BYTES / 4) as usize;
/// Most `f32` values of one forward-pass [`Workspace`](crate::Workspace) (64 MiB), checked
/// at manifest parse time so a workspace can always be allocated.
pub const MAX_WORKSPACE_VALUES: usize = 16 << 20;

/// Activation of the feed-forward sub-layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Activation {
    /// `max(x, 0)` (manifest value `"relu"`).
    Relu,
    /// Exact GELU `x/2 (1 + erf(x / sqrt 2))` (manifest value `"gelu"`).
    Gelu,
}

/// The hyper-parameters of an exported network (manifest object `architecture`).
#[derive(Debug, Clone, PartialEq)]
pub struct Architecture {
    /// Tokens per window `W`.
    pub window: usize,
    /// Embedding dimension `d`.
    pub d_model: usize,
    /// Attention heads `H`.
    pub heads: usize,
    /// Per-head dimension `d_k = d / H`.
    pub d_k: usize,
    /// Encoder layers `L`.
    pub layers: usize,
    /// FFN hidden size.
    pub ffn: usize,
    /// Input features per token.
    pub features: usize,
    /// Outputs (always [`OUTPUTS`]).
    pub outputs: usize,
    /// FFN activation.
    pub activation: Activation,
    /// Pre-norm (`true`, with a final LayerNorm) or post-norm (`false`) layers.
    pub norm_first: bool,
    /// LayerNorm epsilon.
    pub layer_norm_eps: f32,
}

impl Architecture {
    /// The paper's Table-2 network: W = 16, d = 64, H = 4, d_k = 16, L = 3, FFN 256,
    /// 20 features, 12 outputs, ReLU, pre-norm, eps 1e-5.
    ///
    /// ```
    /// let a = quadgain_nn::Architecture::table2();
    /// assert_eq!(a.d_k * a.heads, a.d_model);
    /// ```
    #[must_use]
    pub fn table2() -> Self {
        Self {
            window: 16,
            d_model: 64,
            heads: 4,
            d_k: 16,
            layers: 3,
            ffn: 256,
            features: 20,
            outputs: OUTPUTS,
            activation: Activation::Relu,
            norm_first: true,
            layer_norm_eps: 1e-5,
        }
    }

    /// Names and shapes of every tensor in the weights file, in manifest order.
    ///
    /// ```
    /// let t = quadgain_nn::Architecture::table2().tensor_specs();
    /// assert_eq!(t[0], ("embed.weight".to_string(), vec![64, 20]));
    /// ```
    #[must_use]
    pub fn tensor_specs(&self) -> Vec<(String, Vec<usize>)> {
        let d = self.d_model;
        let mut v = vec![
            ("embed.weight".to_string(), vec![d, self.features]),
            ("embed.bias".to_string(), vec![d]),
            ("pos_embed".to_string(), vec![self.window, d]),
        ];
        for i in 0..self.layers {
            let p = format!("layers.{i}.");
            v.extend([
                (format!("{p}norm1.weight"), vec![d]),
                (format!("{p}norm1.bias"), vec![d]),
                (format!("{p}attn.qkv.weight"), vec![3 * d, d]),
                (format!("{p}attn.qkv.bias"), vec![3 * d]),
                (format!("{p}attn.out.weight"), vec![d, d]),
                (format!("{p}attn.out.bias"), vec![d]),
                (format!("{p}norm2.weight"), vec![d]),
                (format!("{p}norm2.bias"), vec![d]),
                (format!("{p}ffn.fc1.weight"), vec![self.ffn, d]),
                (format!("{p}ffn.fc1.bias"), vec![self.ffn]),
                (format!("{p}ffn.fc2.weight"), vec![d, self.ffn]),
                (format!("{p}ffn.fc2.bias"), vec![d]),
            ]);
        }
        if self.norm_first {
            v.push(("final_norm.weight".to_string(), vec![d]));
            v.push(("final_norm.bias".to_string(), vec![d]));
        }
        v.push(("head.weight".to_string(), vec![self.outputs, d]));
        v.push(("head.bias".to_string(), vec![self.outputs]));
        v
    }

    /// Number of `f32` weights (the product of every tensor shape, summed), or `None` on
    /// overflow. Computed without building the tensor list.
    ///
    /// ```
    /// let a = quadgain_nn::Architecture::table2();
    /// let from_specs: usize = a.tensor_specs().iter().map(|(_, s)| s.iter().product::<usize>()).sum();
    /// assert_eq!(a.parameter_count(), Some(from_specs));
    /// assert_eq!(from_specs, 153_228);
    /// ```
    #[must_use]
    pub fn parameter_count(&self) -> Option<usize> {
        let (d, f, w, ffn, o) = (self.d_model, self.features, self.window, self.ffn, self.outputs);
        let lin = |o: usize, i: usize| o.checked_mul(i)?.checked_add(o);
        let layer = [lin(3 * d, d)?, lin(d, d)?, lin(ffn, d)?, lin(d, ffn)?, 4 * d]
            .iter()
            .try_fold(0usize, |a, b| a.checked_add(*b))?;
        let layers = layer.checked_mul(self.layers)?;
        let final_norm = if self.norm_first { 2 * d } else { 0 };
        [lin(d, f)?, w.checked_mul(d)?, layers, final_norm, lin(o, d)?]
            .iter()
            .try_fold(0usize, |a, b| a.checked_add(*b))
    }

    /// `f32` (and `u32` index) values of one forward-pass workspace (batch 1), or `None`
    /// on overflow.
    #[must_use]
    pub fn workspace_values(&self) -> Option<usize> {
        let (d, w) = (self.d_model, self.window);
        let per_token = self.features.checked_add(d.checked_mul(7)?)?.checked_add(self.ffn)?;
        let buffers = w
            .checked_mul(per_token)?
            .checked_add(w.checked_mul(w)?)?
            .checked_add(d.checked_mul(4)?)?
            .checked_add(self.ffn)?
            .checked_add(OUTPUTS)?;
        // the matrix product's packed left operand: W rows of the largest inner dimension,
        // an index per entry of each row block (at most min(W, W / 4 + 3) blocks)
        let k = self.features.max(d).max(self.ffn).max(w);
        let blocks = w.min(w / 4 + 3);
        let pack = w.checked_add(blocks)?.checked_mul(k)?.checked_add(blocks)?;
        // the embedding cache: the last window and its rows' embeddings
        let cache = w.checked_mul(self.features.checked_add(d)?)?;
        buffers.checked_add(pack)?.checked_add(cache)
    }
}

/// A parsed and validated manifest.
#[derive(Debug, Clone, PartialEq)]
pub struct Manifest {
    /// The network's hyper-parameters.
    pub architecture: Architecture,
    /// Per-feature input mean (`normalization.mean`).
    pub mean: Vec<f32>,
    /// Per-feature input scale (`normalization.std`), all positive.
    pub std: Vec<f32>,
    /// Names of the 12 outputs (`outputs`).
    pub output_names: Vec<String>,
    /// The manifest's tensor list: `(name, shape, dtype)`.
    pub tensors: Vec<(String, Vec<usize>, String)>,
    /// Lower-case hex SHA-256 of the weights file.
    pub sha256: String,
    /// File name of the weights file (`weights_file`), a bare name in the manifest's folder.
    pub weights_file: String,
    /// Bounds applied to the 12 outputs after the tanh (`output_bounds`, optional): the
    /// export's own deployment box, e.g. the shipped regulator's floor on the roll and pitch
    /// `Kp` factors (training/README.md). Absent: `[-1, 1]` each, which the tanh never leaves.
    pub output_bounds: OutputBounds,
}

/// Per-output `[lo, hi]` applied to a network's `alpha` after the tanh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputBounds {
    /// lower bounds, in output order
    pub lo: [f32; OUTPUTS],
    /// upper bounds, in output order
    pub hi: [f32; OUTPUTS],
}

impl Default for OutputBounds {
    fn default() -> Self {
        Self { lo: [-1.0; OUTPUTS], hi: [1.0; OUTPUTS] }
    }
}

impl OutputBounds {
    /// Whether these are the trivial bounds `[-1, 1]` (a manifest without `output_bounds`).
    #[must_use]
    pub fn is_trivial(&self) -> bool {
        *self == Self::default()
    }

    /// Parse `{"lo": [12 numbers], "hi": [12 numbers]}` (other keys, such as a `why`, are
    /// ignored); every bound in `[-1, 1]` and `lo <= hi`.
    fn parse(v: &Value) -> Result<Self, NnError> {
        let obj = v.as_object().ok_or_else(|| field_err("output_bounds", "must be an object with `lo` and `hi`"))?;
        let side = |key: &str| -> Result<[f32; OUTPUTS], NnError> {
            let name = format!("output_bounds.{key}");
            let arr = get(obj, "output_bounds.", key)?.as_array().ok_or_else(|| field_err(&name, "must be an array of numbers"))?;
            if arr.len() != OUTPUTS {
                return Err(field_err(&name, format!("has {} entries, the regulator has {OUTPUTS} outputs", arr.len())));
            }
            let mut out = [0.0_f32; OUTPUTS];
            for (i, (o, v)) in out.iter_mut().zip(arr).enumerate() {
                let x = v.as_f64().ok_or_else(|| field_err(&format!("{name}[{i}]"), format!("must be a number, got {v}")))?;
                if !(-1.0..=1.0).contains(&x) {
                    return Err(field_err(&format!("{name}[{i}]"), format!("must be in [-1, 1] (the gain factor's range), got {x}")));
                }
                *o = x as f32;
            }
            Ok(out)
        };
        let (lo, hi) = (side("lo")?, side("hi")?);
        if let Some(i) = (0..OUTPUTS).find(|&i| lo[i] > hi[i]) {
            return Err(field_err(&format!("output_bounds.lo[{i}]"), format!("is {} > output_bounds.hi[{i}] = {} ({})", lo[i], hi[i], OUTPUT_NAMES[i])));
        }
        Ok(Self { lo, hi })
    }
}

fn field_err(field: &str, reason: impl Into<String>) -> NnError {
    NnError::ManifestField {
        field: field.to_string(),
        reason: reason.into(),
    }
}

fn get<'a>(obj: &'a Map<String, Value>, prefix: &str, key: &str) -> Result<&'a Value, NnError> {
    obj.get(key)
        .ok_or_else(|| field_err(&format!("{prefix}{key}"), "is missing"))
}

fn get_usize(obj: &Map<String, Value>, prefix: &str, key: &str) -> Result<usize, NnError> {
    let v = get(obj, prefix, key)?;
    let n = v.as_u64().ok_or_else(|| {
        field_err(
            &format!("{prefix}{key}"),
            format!("must be a positive integer, got {v}"),
        )
    })?;
    if n == 0 || n > 1 << 20 {
        return Err(field_err(
            &format!("{prefix}{key}"),
            format!("must be in 1..=1048576, got {n}"),
        ));
    }
    Ok(n as usize)
}

fn get_str<'a>(obj: &'a Map<String, Value>, prefix: &str, key: &str) -> Result<&'a str, NnError> {
    let v = get(obj, prefix, key)?;
    v.as_str().ok_or_else(|| {
        field_err(
            &format!("{prefix}{key}"),
            format!("must be a string, got {v}"),
        )
    })
}

fn expect_str(
    obj: &Map<String, Value>,
    prefix: &str,
    key: &str,
    want: &str,
) -> Result<(), NnError> {
    let s = get_str(obj, prefix, key)?;
    if s == want {
        Ok(())
    } else {
        Err(field_err(
            &format!("{prefix}{key}"),
            format!("is {s:?}; only {want:?} is supported"),
        ))
    }
}

fn get_f32_vec(
    obj: &Map<String, Value>,
    prefix: &str,
    key: &str,
    len: usize,
) -> Result<Vec<f32>, NnError> {
    let name = format!("{prefix}{key}");
    let arr = get(obj, prefix, key)?
        .as_array()
        .ok_or_else(|| field_err(&name, "must be an array of numbers"))?;
    if arr.len() != len {
        return Err(field_err(
            &name,
            format!("has {} entries, architecture.features is {len}", arr.len()),
        ));
    }
    arr.iter()
        .enumerate()
        .map(|(i, v)| {
            let x = v.as_f64().ok_or_else(|| {
                field_err(
                    &format!("{name}[{i}]"),
                    format!("must be a number, got {v}"),
                )
            })?;
            let x = x as f32;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(field_err(
                    &format!("{name}[{i}]"),
                    format!("must be finite as f32, got {v}"),
                ))
            }
        })
        .collect()
}

/// Refuses an architecture needing more than `limit` `f32` values of `what` (`None`: the
/// count overflowed `usize`), before anything is allocated.
fn size_limit(count: Option<usize>, limit: usize, what: &str, name: &str) -> Result<(), NnError> {
    match count {
        Some(n) if n <= limit => Ok(()),
        n => Err(field_err(
            "architecture",
            format!(
                "implies {} {what}, more than the {limit} allowed ({name})",
                n.map_or_else(|| "over usize::MAX".to_string(), |n| n.to_string())
            ),
        )),
    }
}

impl Manifest {
    /// Parse and validate a manifest (JSON text).
    ///
    /// Checks the format name and version, every architecture field (including
    /// `d_k * heads == d_model` and `window == architecture.window`), the normalisation
    /// vectors, the output names, and that the tensor list is exactly the one the
    /// architecture implies (names, shapes, dtype `F32`).
    ///
    /// # Errors
    /// [`NnError::ManifestJson`], [`NnError::ManifestField`] naming the field,
    /// [`NnError::UnsupportedVersion`], or a tensor error with `location == "manifest"`.
    pub fn parse(text: &str) -> Result<Self, NnError> {
        let root: Value = serde_json::from_str(text).map_err(|e| NnError::ManifestJson {
            message: e.to_string(),
        })?;
        let root = root
            .as_object()
            .ok_or_else(|| field_err("(root)", "must be a JSON object"))?;
        expect_str(root, "", "format", FORMAT_NAME)?;
        let version = get(root, "", "format_version")?;
        let version = version.as_u64().ok_or_else(|| {
            field_err(
                "format_version",
                format!("must be an integer, got {version}"),
            )
        })?;
        if version != FORMAT_VERSION {
            return Err(NnError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let arch = get(root, "", "architecture")?
            .as_object()
            .ok_or_else(|| field_err("architecture", "must be an object"))?;
        let p = "architecture.";
        let activation = match get_str(arch, p, "activation")? {
            "relu" => Activation::Relu,
            "gelu" => Activation::Gelu,
            other => {
                return Err(field_err(
                    "architecture.activation",
                    format!("is {other:?}; expected \"relu\" or \"gelu\""),
                ))
            }
        };
        let norm_first = get(arch, p, "norm_first")?
            .as_bool()
            .ok_or_else(|| field_err("architecture.norm_first", "must be a boolean"))?;
        let eps_v = get(arch, p, "layer_norm_eps")?;
        let eps = eps_v
            .as_f64()
            .map(|e| e as f32)
            .filter(|e| e.is_finite() && *e > 0.0);
        let layer_norm_eps = eps.ok_or_else(|| {
            field_err(
                "architecture.layer_norm_eps",
                format!("must be a positive number, got {eps_v}"),
            )
        })?;
        expect_str(arch, p, "positional_encoding", "learned")?;
        expect_str(arch, p, "pooling", "last_token")?;
        expect_str(arch, p, "output_activation", "tanh")?;
        let a = Architecture {
            window: get_usize(arch, p, "window")?,
            d_model: get_usize(arch, p, "d_model")?,
            heads: get_usize(arch, p, "heads")?,
            d_k: get_usize(arch, p, "d_k")?,
            layers: get_usize(arch, p, "layers")?,
            ffn: get_usize(arch, p, "ffn")?,
            features: get_usize(arch, p, "features")?,
            outputs: get_usize(arch, p, "outputs")?,
            activation,
            norm_first,
            layer_norm_eps,
        };
        if a.heads * a.d_k != a.d_model {
            return Err(field_err(
                "architecture.heads",
                format!(
                    "is {}: heads * d_k = {} * {} != d_model = {}",
                    a.heads, a.heads, a.d_k, a.d_model
                ),
            ));
        }
        if a.outputs != OUTPUTS {
            return Err(field_err(
                "architecture.outputs",
                format!("is {}; the regulator has {OUTPUTS} outputs", a.outputs),
            ));
        }
        size_limit(a.parameter_count(), MAX_PARAMETERS, "weights", "MAX_PARAMETERS")?;
        size_limit(a.workspace_values(), MAX_WORKSPACE_VALUES, "workspace values", "MAX_WORKSPACE_VALUES")?;
        let window = get_usize(root, "", "window")?;
        if window != a.window {
            return Err(field_err(
                "window",
                format!("is {window} but architecture.window is {}", a.window),
            ));
        }
        let norm = get(root, "", "normalization")?
            .as_object()
            .ok_or_else(|| field_err("normalization", "must be an object"))?;
        let mean = get_f32_vec(norm, "normalization.", "mean", a.features)?;
        let std = get_f32_vec(norm, "normalization.", "std", a.features)?;
        // 1/std multiplies every input: a subnormal or tiny std overflows to infinity (NaN
        // alphas downstream), so it must be a normal, not absurdly small, scale
        if let Some(i) = std.iter().position(|s| !(s.is_finite() && *s >= MIN_NORMALIZATION_STD)) {
            return Err(field_err(
                &format!("normalization.std[{i}]"),
                format!("must be a finite scale of at least {MIN_NORMALIZATION_STD:e} (MIN_NORMALIZATION_STD), got {:e}", std[i]),
            ));
        }
        let names = get(root, "", "outputs")?
            .as_array()
            .ok_or_else(|| field_err("outputs", "must be an array of strings"))?;
        if names.len() != OUTPUTS {
            return Err(field_err(
                "outputs",
                format!("has {} names, expected {OUTPUTS}", names.len()),
            ));
        }
        let output_names = names
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let name = v
                    .as_str()
                    .ok_or_else(|| field_err(&format!("outputs[{i}]"), "must be a string"))?;
                if name == OUTPUT_NAMES[i] {
                    Ok(name.to_string())
                } else {
                    Err(field_err(
                        &format!("outputs[{i}]"),
                        format!("is {name:?}; output {i} is {:?} (order: {})", OUTPUT_NAMES[i], OUTPUT_NAMES.join(", ")),
                    ))
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        let list = get(root, "", "tensors")?
            .as_array()
            .ok_or_else(|| field_err("tensors", "must be an array"))?;
        let mut tensors = Vec::with_capacity(list.len());
        for (i, t) in list.iter().enumerate() {
            let f = format!("tensors[{i}].");
            let t = t
                .as_object()
                .ok_or_else(|| field_err(&format!("tensors[{i}]"), "must be an object"))?;
            let name = get_str(t, &f, "name")?.to_string();
            let shape = get(t, &f, "shape")?
                .as_array()
                .and_then(|s| {
                    s.iter()
                        .map(|d| d.as_u64().map(|d| d as usize))
                        .collect::<Option<Vec<_>>>()
                })
                .ok_or_else(|| {
                    field_err(
                        &format!("{f}shape"),
                        "must be an array of non-negative integers",
                    )
                })?;
            let dtype = get_str(t, &f, "dtype")?.to_string();
            tensors.push((name, shape, dtype));
        }
        let sha256 = get_str(root, "", "sha256")?.to_ascii_lowercase();
        if sha256.len() != 64 || !sha256.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(field_err("sha256", "must be 64 hexadecimal digits"));
        }
        let weights_file = get_str(root, "", "weights_file")?;
        let bare = std::path::Path::new(weights_file)
            .file_name()
            .is_some_and(|n| n == std::ffi::OsStr::new(weights_file));
        if !bare || weights_file.contains('\\') {
            return Err(field_err(
                "weights_file",
                format!("is {weights_file:?}; it must be a bare file name in the manifest's folder"),
            ));
        }
        let output_bounds = match root.get("output_bounds") {
            None | Some(Value::Null) => OutputBounds::default(),
            Some(v) => OutputBounds::parse(v)?,
        };
        let m = Self {
            architecture: a,
            mean,
            std,
            output_names,
            tensors,
            sha256,
            weights_file: weights_file.to_string(),
            output_bounds,
        };
        m.check_tensor_list()?;
        Ok(m)
    }

    fn check_tensor_list(&self) -> Result<(), NnError> {
        let specs = self.architecture.tensor_specs();
        let location = "manifest";
        for (name, shape, dtype) in &self.tensors {
            let Some((_, want)) = specs.iter().find(|(n, _)| n == name) else {
                return Err(NnError::ExtraTensor {
                    name: name.clone(),
                    location,
                });
            };
            if shape != want {
                return Err(NnError::ShapeMismatch {
                    name: name.clone(),
                    location,
                    expected: want.clone(),
                    actual: shape.clone(),
                });
            }
            if dtype != "F32" {
                return Err(NnError::DtypeMismatch {
                    name: name.clone(),
                    location,
                    actual: dtype.clone(),
                });
            }
        }
        for (name, _) in &specs {
            if !self.tensors.iter().any(|(n, _, _)| n == name) {
                return Err(NnError::MissingTensor {
                    name: name.clone(),
                    location,
                });
            }
        }
        if self.tensors.len() != specs.len() {
            return Err(field_err("tensors", "lists a tensor more than once"));
        }
        Ok(())
    }
}
