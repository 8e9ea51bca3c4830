//! The error type of the crate.

use std::path::PathBuf;

/// Everything that can go wrong while loading a model or running it.
///
/// Loading errors name the manifest field (as a dotted path such as
/// `architecture.heads`) or the tensor (such as `layers.1.attn.qkv.weight`) at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NnError {
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file that failed.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// An error in one file of an export: names the file, then what is wrong with it.
    #[error("{}: {source}", path.display())]
    InFile {
        /// The manifest or weights file at fault.
        path: PathBuf,
        /// What is wrong.
        #[source]
        source: Box<NnError>,
    },
    /// A file is larger than its limit ([`MAX_MANIFEST_BYTES`](crate::MAX_MANIFEST_BYTES) or
    /// [`MAX_WEIGHTS_BYTES`](crate::MAX_WEIGHTS_BYTES)); read with a bounded reader.
    #[error("{}: larger than the {limit_bytes}-byte limit for {what}", path.display())]
    FileTooLarge {
        /// The file.
        path: PathBuf,
        /// `"manifests"` or `"weights files"`.
        what: &'static str,
        /// The limit, bytes.
        limit_bytes: u64,
    },
    /// `--regulator` (or another export path) does not name an export.
    #[error("{}: {reason}", path.display())]
    NotAnExport {
        /// The path given.
        path: PathBuf,
        /// Why it is not one (e.g. a folder with no manifest, or several).
        reason: String,
    },
    /// The manifest is not valid JSON.
    #[error("manifest is not valid JSON: {message}")]
    ManifestJson {
        /// The parser's message.
        message: String,
    },
    /// A manifest field is missing, has the wrong type or an invalid value.
    #[error("manifest field `{field}` {reason}")]
    ManifestField {
        /// Dotted path of the field, e.g. `architecture.heads` or `normalization.std[3]`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The manifest's `format_version` is not one this crate reads.
    #[error(
        "manifest field `format_version` is {found}; this reader supports version {supported}"
    )]
    UnsupportedVersion {
        /// The version found in the manifest.
        found: u64,
        /// The version this crate supports.
        supported: u64,
    },
    /// The weights file is not a well-formed safetensors file (e.g. truncated).
    #[error("weights file is not valid safetensors ({len} bytes): {message}")]
    Safetensors {
        /// Length of the byte buffer that was parsed.
        len: usize,
        /// The parser's message.
        message: String,
    },
    /// A tensor the architecture requires is absent.
    #[error("tensor `{name}` is missing from the {location}")]
    MissingTensor {
        /// Name of the tensor.
        name: String,
        /// `"weights file"` or `"manifest"`.
        location: &'static str,
    },
    /// A tensor the architecture does not have is present.
    #[error("tensor `{name}` in the {location} is not part of the architecture")]
    ExtraTensor {
        /// Name of the tensor.
        name: String,
        /// `"weights file"` or `"manifest"`.
        location: &'static str,
    },
    /// A tensor has the wrong shape.
    #[error("tensor `{name}` in the {location} has shape {actual:?}, the architecture needs {expected:?}")]
    ShapeMismatch {
        /// Name of the tensor.
        name: String,
        /// `"weights file"` or `"manifest"`.
        location: &'static str,
        /// Shape required by the architecture.
        expected: Vec<usize>,
        /// Shape found.
        actual: Vec<usize>,
    },
    /// A tensor is not stored as little-endian `F32`.
    #[error("tensor `{name}` in the {location} has dtype {actual}, expected F32")]
    DtypeMismatch {
        /// Name of the tensor.
        name: String,
        /// `"weights file"` or `"manifest"`.
        location: &'static str,
        /// Dtype found.
        actual: String,
    },
    /// A weight is NaN or infinite.
    #[error("tensor `{name}` has a non-finite value {value} at flat index {index}")]
    NonFiniteWeight {
        /// Name of the tensor.
        name: String,
        /// Flat (row-major) index of the first bad value.
        index: usize,
        /// The bad value.
        value: f32,
    },
    /// The SHA-256 of the weights file differs from the manifest's `sha256`.
    #[error("manifest field `sha256` is {expected} but the weights file hashes to {actual}")]
    ChecksumMismatch {
        /// Digest written in the manifest.
        expected: String,
        /// Digest of the bytes actually loaded.
        actual: String,
    },
    /// An input or output buffer has the wrong length.
    #[error("{buffer} has {actual} values, expected {expected}")]
    BufferLength {
        /// Which buffer (`"window"`, `"windows"`, `"out"`).
        buffer: &'static str,
        /// Required length (for batches: a multiple of the per-window length).
        expected: usize,
        /// Length given.
        actual: usize,
    },
    /// An input value is NaN or infinite.
    #[error(
        "input value {value} at flat index {index} (step {step}, feature {feature}) is not finite"
    )]
    NonFiniteInput {
        /// Flat index into the input slice.
        index: usize,
        /// Time step within the window (0 = oldest) of the bad value.
        step: usize,
        /// Feature index of the bad value.
        feature: usize,
        /// The bad value.
        value: f32,
    },
    /// A workspace was built for a model with different dimensions.
    #[error("workspace was built for {workspace}, the model is {model}")]
    WorkspaceMismatch {
        /// Dimensions the workspace was built for.
        workspace: String,
        /// Dimensions of the model.
        model: String,
    },
}
