//! Locating the two files of an export of `training/export.py`.

use std::path::{Path, PathBuf};

use crate::NnError;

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

/// The manifest of the export in folder `dir` (what `quadgain-export --out DIR` writes):
/// `DIR/model.json` (the default `--name`), else the folder's only `.json` file.
///
/// # Errors
/// [`NnError::Io`] if the folder cannot be listed, [`NnError::NotAnExport`] if it holds no
/// `.json` file or several (they are listed).
pub(crate) fn manifest_in_dir(dir: &Path) -> Result<PathBuf, NnError> {
    let default = dir.join("model.json");
    if default.is_file() {
        return Ok(default);
    }
    let entries = std::fs::read_dir(dir).map_err(|source| NnError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut found: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "json"))
        .collect();
    found.sort();
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => Err(NnError::NotAnExport {
            path: dir.to_path_buf(),
            reason: "the folder holds no manifest (.json) of an export".into(),
        }),
        _ => Err(NnError::NotAnExport {
            path: dir.to_path_buf(),
            reason: format!(
                "the folder holds several manifests, name one: {}",
                found.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
            ),
        }),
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
