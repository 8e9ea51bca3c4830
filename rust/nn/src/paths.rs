//! Locating the two files of an export of `training/export.py`.

use std::path::{Path, PathBuf};

/// The two files of an export from any one of them (or their common stem):
/// `(stem.safetensors, stem.json)`.
///
/// `model.json` and `model.safetensors` name the same export; any other path is taken as
/// the stem, with its last extension (if any) replaced, as `training/export.py` does.
///
/// ```
/// use std::path::PathBuf;
/// let (w, m) = quadgain_nn::export_paths("runs/model.json".as_ref());
/// assert_eq!((w, m), (PathBuf::from("runs/model.safetensors"), PathBuf::from("runs/model.json")));
/// ```
#[must_use]
pub fn export_paths(file: &Path) -> (PathBuf, PathBuf) {
    match file.extension().and_then(|e| e.to_str()) {
        Some("json") => (file.with_extension("safetensors"), file.to_path_buf()),
        Some("safetensors") => (file.to_path_buf(), file.with_extension("json")),
        _ => (file.with_extension("safetensors"), file.with_extension("json")),
    }
}

#[cfg(test)]
mod tests {
    use super::export_paths;
    use std::path::PathBuf;

    #[test]
    fn either_file_or_the_stem_names_the_export() {
        let want = (PathBuf::from("d/m.safetensors"), PathBuf::from("d/m.json"));
        assert_eq!(export_paths("d/m.json".as_ref()), want);
        assert_eq!(export_paths("d/m.safetensors".as_ref()), want);
        assert_eq!(export_paths("d/m".as_ref()), want);
    }
}
