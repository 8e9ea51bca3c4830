//! Output files: validated before any work is done, never the same file as an input, and
//! written atomically (a temporary file in the same folder, renamed over the target).
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::CliError;

/// An output file opened before the work that fills it: [`AtomicFile::create`] fails at
/// once when the folder is missing or not writable (so a long flight or tuning run is not
/// lost at the end), and [`AtomicFile::commit`] writes everything to the temporary file
/// `.<name>.tmp-<pid>` beside the target, then renames it over the target: a reader sees the
/// old file or the whole new one, never a part. Dropped without a commit, the temporary
/// file is removed and the target is untouched.
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    tmp: PathBuf,
    file: Option<std::fs::File>,
}

impl AtomicFile {
    /// Opens the temporary file beside `target`, refusing a `target` that is one of `inputs`.
    ///
    /// # Errors
    /// [`CliError::OverwritesInput`], [`CliError::MissingFolder`], or [`CliError::File`] when
    /// the folder is not writable.
    pub fn create(target: &Path, inputs: &[&Path]) -> Result<Self, CliError> {
        if let Some(input) = inputs.iter().find(|i| same_file(target, i)) {
            return Err(CliError::OverwritesInput { output: target.to_path_buf(), input: input.to_path_buf() });
        }
        if target.is_dir() {
            return Err(CliError::File(
                target.to_path_buf(),
                std::io::Error::other("is a folder, not a file"),
            ));
        }
        let name = target.file_name().ok_or_else(|| {
            CliError::File(target.to_path_buf(), std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"))
        })?;
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if !dir.is_dir() {
            return Err(CliError::MissingFolder { path: target.to_path_buf(), folder: dir });
        }
        let tmp = dir.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| CliError::File(target.to_path_buf(), e))?;
        Ok(Self { target: target.to_path_buf(), tmp, file: Some(file) })
    }

    /// Writes the content with `fill`, then renames the temporary file over the target.
    ///
    /// # Errors
    /// [`CliError::File`] naming the target.
    pub fn commit(mut self, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<(), CliError> {
        let err = |e| CliError::File(self.target.clone(), e);
        let file = self.file.take().ok_or_else(|| err(std::io::Error::other("already committed")))?;
        let mut w = std::io::BufWriter::new(file);
        fill(&mut w).map_err(err)?;
        let file = w.into_inner().map_err(|e| err(e.into_error()))?;
        file.sync_all().map_err(err)?;
        drop(file);
        std::fs::rename(&self.tmp, &self.target).map_err(err)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // committed: the temporary file was renamed away and this finds nothing
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// Whether `a` and `b` are the same existing file (after symbolic links; on Unix also hard
/// links).
#[must_use]
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ca), Ok(cb)) = (std::fs::canonicalize(a), std::fs::canonicalize(b)) else {
        return false;
    };
    if ca == cb {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (std::fs::metadata(&ca), std::fs::metadata(&cb)) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
    }
    false
}
