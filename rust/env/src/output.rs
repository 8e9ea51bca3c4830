//! Output files and folders: the one writer every command uses (the CLI's `fly --log`,
//! `tune --out`, `evaluate --out`, and the Python `write_study_report`).
//!
//! The guarantees, stated in docs/CLI.md:
//!
//! - **An output never replaces an input.** [`AtomicFile::create`] refuses a target that is the
//!   same file as any input (same canonical path, which covers symbolic links, or on Unix the
//!   same device and inode, which covers hard links).
//! - **Every write is atomic.** The content goes to a temporary file `.<name>.tmp-<pid>-<n>`
//!   beside the target, is flushed to disk (`fsync`), and is renamed over the target; the
//!   folder is then synced. A reader sees the old file or the whole new one, never a part;
//!   a full disk leaves the old file as it was. A temporary file is removed when its writer is
//!   dropped without a commit, and [`remove_pending_temp_files`] removes every one still open
//!   (the CLI calls it from its SIGINT / SIGTERM handler).
//! - **Nothing that is not a regular file is replaced.** A symbolic link is written through
//!   (its target, a regular file, is replaced atomically; the link stays); a FIFO, device,
//!   socket, folder or dangling link is refused by name ([`OutputError::NotRegularFile`]).
//! - **One writer per output folder.** [`OutputFolder::lock`] takes an exclusive advisory lock
//!   (`flock`) on `<folder>/.quadgain.lock`, holding the writer's pid; a second writer is
//!   refused at once with [`OutputError::Busy`], naming the folder and the pid. The lock goes
//!   with the process (a crash or a kill frees the folder); the small lock file stays.
use std::collections::BTreeSet;
use std::io::{Read as _, Seek as _, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// The lock file [`OutputFolder::lock`] takes in a folder.
pub const LOCK_FILE_NAME: &str = ".quadgain.lock";

/// Why an output could not be written (every variant names the path).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The output is the same file as an input (path, symbolic link or hard link).
    #[error("refusing to write {}: it is the input {}", output.display(), input.display())]
    OverwritesInput {
        /// the output file asked for
        output: PathBuf,
        /// the input it is the same file as
        input: PathBuf,
    },
    /// The output's folder does not exist (checked before any work is done).
    #[error("cannot write {}: the folder {} does not exist", path.display(), folder.display())]
    MissingFolder {
        /// the output file asked for
        path: PathBuf,
        /// its folder
        folder: PathBuf,
    },
    /// The output exists and is not a regular file (nor a link to one): it is not replaced.
    #[error("refusing to write {}: it is {kind}, not a regular file (quadgain replaces only regular files)", path.display())]
    NotRegularFile {
        /// the output asked for
        path: PathBuf,
        /// what it is: `a folder`, `a FIFO`, `a character device`, ...
        kind: &'static str,
    },
    /// An output folder exists and is not a folder.
    #[error("cannot write into {}: it exists and is not a folder", path.display())]
    NotAFolder {
        /// the folder asked for
        path: PathBuf,
    },
    /// Another process holds the output folder's lock.
    #[error(
        "the output folder {} is busy: another quadgain process ({holder}) is writing into it; wait for it to finish or choose another folder",
        folder.display()
    )]
    Busy {
        /// the folder
        folder: PathBuf,
        /// who holds it, as the lock file says (`pid 1234`), or `unknown pid`
        holder: String,
    },
    /// Creating, writing, syncing or renaming failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// the file or folder
        path: PathBuf,
        /// the system's error
        source: std::io::Error,
    },
}

impl OutputError {
    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Io { path: path.to_path_buf(), source }
    }
}

/// Temporary files of uncommitted [`AtomicFile`]s of this process.
static PENDING: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());
/// Makes temporary names unique among the writers of one process.
static COUNTER: AtomicU64 = AtomicU64::new(0);

fn pending() -> std::sync::MutexGuard<'static, BTreeSet<PathBuf>> {
    PENDING.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Remove every temporary file of an [`AtomicFile`] of this process not yet committed or
/// dropped; returns how many were removed. Meant for a signal handler that then exits (a
/// process killed by SIGINT runs no destructors): the targets are left as they were.
#[must_use = "the count says whether anything was left to remove"]
pub fn remove_pending_temp_files() -> usize {
    let mut set = pending();
    let n = set.iter().filter(|p| std::fs::remove_file(p).is_ok()).count();
    set.clear();
    n
}

/// Whether `a` and `b` are the same existing file: the same canonical path (symbolic links
/// resolved) or, on Unix, the same device and inode (hard links).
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

/// [`OutputError::OverwritesInput`] if `output` is the same file as one of `inputs`.
///
/// # Errors
/// As said.
pub fn ensure_not_input<P: AsRef<Path>>(output: &Path, inputs: &[P]) -> Result<(), OutputError> {
    match inputs.iter().map(AsRef::as_ref).find(|i| same_file(output, i)) {
        Some(input) => Err(OutputError::OverwritesInput { output: output.to_path_buf(), input: input.to_path_buf() }),
        None => Ok(()),
    }
}

/// What a non-regular file is, in words.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a folder";
    }
    if t.is_symlink() {
        return "a symbolic link";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// The regular file a write to `target` replaces: `target` itself, or the file a symbolic link
/// resolves to (written through); `Ok(target)` when nothing exists there yet.
fn resolve_target(target: &Path) -> Result<PathBuf, OutputError> {
    let meta = match std::fs::symlink_metadata(target) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(target.to_path_buf()),
        Err(e) => return Err(OutputError::io(target)(e)),
    };
    if meta.file_type().is_symlink() {
        let real = std::fs::canonicalize(target)
            .map_err(|_| OutputError::NotRegularFile { path: target.to_path_buf(), kind: "a dangling symbolic link" })?;
        let real_meta = std::fs::metadata(&real).map_err(OutputError::io(target))?;
        if !real_meta.is_file() {
            return Err(OutputError::NotRegularFile { path: target.to_path_buf(), kind: kind_of(&real_meta) });
        }
        return Ok(real);
    }
    if !meta.is_file() {
        return Err(OutputError::NotRegularFile { path: target.to_path_buf(), kind: kind_of(&meta) });
    }
    Ok(target.to_path_buf())
}

/// An output file opened before the work that fills it: [`AtomicFile::create`] fails at once
/// when the target is an input, not a regular file, or its folder is missing or not writable
/// (so a long run is not lost at the end), and [`AtomicFile::commit`] writes everything to the
/// temporary file beside the target, syncs it and renames it over the target. Dropped without
/// a commit, the temporary file is removed and the target is untouched.
#[derive(Debug)]
pub struct AtomicFile {
    /// the path asked for (named in errors)
    target: PathBuf,
    /// the regular file replaced (`target`, or what its symbolic link resolves to)
    real: PathBuf,
    tmp: PathBuf,
    file: Option<std::fs::File>,
}

impl AtomicFile {
    /// Opens the temporary file beside `target`, refusing a `target` that is one of `inputs`.
    ///
    /// # Errors
    /// [`OutputError::OverwritesInput`], [`OutputError::NotRegularFile`],
    /// [`OutputError::MissingFolder`], or [`OutputError::Io`] when the folder is not writable.
    pub fn create<P: AsRef<Path>>(target: &Path, inputs: &[P]) -> Result<Self, OutputError> {
        ensure_not_input(target, inputs)?;
        let real = resolve_target(target)?;
        let name = real.file_name().ok_or_else(|| OutputError::Io {
            path: target.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"),
        })?;
        let dir = match real.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if !dir.is_dir() {
            return Err(OutputError::MissingFolder { path: target.to_path_buf(), folder: dir });
        }
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{}.tmp-{}-{n}", name.to_string_lossy(), std::process::id()));
        // registered before it exists, so a signal between the two still finds it
        pending().insert(tmp.clone());
        let file = match std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => f,
            Err(e) => {
                pending().remove(&tmp);
                return Err(OutputError::io(target)(e));
            }
        };
        // the new file keeps the permissions of the one it replaces
        if let Ok(meta) = std::fs::metadata(&real) {
            let _ = file.set_permissions(meta.permissions());
        }
        Ok(Self { target: target.to_path_buf(), real, tmp, file: Some(file) })
    }

    /// The path asked for.
    #[must_use]
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Writes the content with `fill`, syncs it, then renames the temporary file over the
    /// target (and syncs the folder).
    ///
    /// # Errors
    /// [`OutputError::Io`] naming the target; the target is then as it was.
    pub fn commit(mut self, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<(), OutputError> {
        let target = self.target.clone();
        let err = OutputError::io(&target);
        let file = self.file.take().ok_or_else(|| std::io::Error::other("already committed")).map_err(OutputError::io(&target))?;
        let mut w = std::io::BufWriter::new(file);
        fill(&mut w).map_err(OutputError::io(&target))?;
        let file = w.into_inner().map_err(|e| OutputError::io(&target)(e.into_error()))?;
        file.sync_all().map_err(OutputError::io(&target))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.real).map_err(err)?;
        pending().remove(&self.tmp);
        if let Some(dir) = self.real.parent().filter(|d| !d.as_os_str().is_empty()) {
            // durability of the rename itself; not every file system lets a folder be synced
            if let Ok(d) = std::fs::File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(())
    }

    /// [`create`](Self::create) and [`commit`](Self::commit) of `bytes` in one call.
    ///
    /// # Errors
    /// As those two.
    pub fn write<P: AsRef<Path>>(target: &Path, inputs: &[P], bytes: &[u8]) -> Result<(), OutputError> {
        Self::create(target, inputs)?.commit(|w| w.write_all(bytes))
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.is_some() || pending().remove(&self.tmp) {
            let _ = std::fs::remove_file(&self.tmp);
            pending().remove(&self.tmp);
        }
    }
}

/// An output folder this process holds the lock of (see the module doc); files written
/// through [`OutputFolder::file`] also refuse the inputs given at [`OutputFolder::lock`].
#[derive(Debug)]
pub struct OutputFolder {
    dir: PathBuf,
    inputs: Vec<PathBuf>,
    /// holds the `flock` for as long as this value lives
    _lock: std::fs::File,
}

impl OutputFolder {
    /// Creates `dir` (and its parents) if missing and takes its lock; `inputs` are the files
    /// the run reads, which no file of this folder may replace.
    ///
    /// # Errors
    /// [`OutputError::Busy`] when another process holds the lock, [`OutputError::NotAFolder`]
    /// when `dir` is not a folder, [`OutputError::Io`] otherwise.
    pub fn lock<P: AsRef<Path>>(dir: &Path, inputs: &[P]) -> Result<Self, OutputError> {
        if let Ok(meta) = std::fs::metadata(dir) {
            if !meta.is_dir() {
                return Err(OutputError::NotAFolder { path: dir.to_path_buf() });
            }
        }
        std::fs::create_dir_all(dir).map_err(OutputError::io(dir))?;
        let path = dir.join(LOCK_FILE_NAME);
        ensure_not_input(&path, inputs)?;
        if let Ok(meta) = std::fs::symlink_metadata(&path) {
            if !meta.is_file() {
                return Err(OutputError::NotRegularFile { path, kind: kind_of(&meta) });
            }
        }
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(OutputError::io(&path))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = (&file).take(64).read_to_string(&mut text);
                let holder = match text.trim() {
                    t if !t.is_empty() && t.chars().all(|c| c.is_ascii_digit()) => format!("pid {t}"),
                    _ => "unknown pid".to_string(),
                };
                return Err(OutputError::Busy { folder: dir.to_path_buf(), holder });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(OutputError::io(&path)(e)),
        }
        // the pid, for the message of a refused second writer
        file.set_len(0).map_err(OutputError::io(&path))?;
        file.rewind().map_err(OutputError::io(&path))?;
        write!(file, "{}", std::process::id()).map_err(OutputError::io(&path))?;
        let inputs = inputs.iter().map(|p| p.as_ref().to_path_buf()).collect();
        Ok(Self { dir: dir.to_path_buf(), inputs, _lock: file })
    }

    /// The folder.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// The inputs given at [`lock`](Self::lock).
    #[must_use]
    pub fn inputs(&self) -> &[PathBuf] {
        &self.inputs
    }

    /// An atomic writer of `relative` inside the folder (see [`AtomicFile::create`]).
    ///
    /// # Errors
    /// As [`AtomicFile::create`].
    pub fn file(&self, relative: impl AsRef<Path>) -> Result<AtomicFile, OutputError> {
        AtomicFile::create(&self.dir.join(relative), &self.inputs)
    }

    /// Write `bytes` to `relative` inside the folder, atomically.
    ///
    /// # Errors
    /// As [`AtomicFile::create`] and [`AtomicFile::commit`].
    pub fn write(&self, relative: impl AsRef<Path>, bytes: &[u8]) -> Result<(), OutputError> {
        self.file(relative)?.commit(|w| w.write_all(bytes))
    }

    /// Create the subfolder `relative` if missing (refusing a non-folder there).
    ///
    /// # Errors
    /// [`OutputError::NotAFolder`] or [`OutputError::Io`].
    pub fn subfolder(&self, relative: impl AsRef<Path>) -> Result<PathBuf, OutputError> {
        let p = self.dir.join(relative);
        if let Ok(meta) = std::fs::symlink_metadata(&p) {
            if !meta.is_dir() {
                return Err(OutputError::NotAFolder { path: p });
            }
        }
        std::fs::create_dir_all(&p).map_err(OutputError::io(&p))?;
        Ok(p)
    }

    /// Remove `relative` inside the folder if it is a regular file there (stale output of an
    /// earlier run); a missing file is fine.
    ///
    /// # Errors
    /// [`OutputError::Io`] when it exists and cannot be removed.
    pub fn remove_stale(&self, relative: impl AsRef<Path>) -> Result<(), OutputError> {
        let p = self.dir.join(relative);
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.is_file() => {
                ensure_not_input(&p, &self.inputs)?;
                std::fs::remove_file(&p).map_err(OutputError::io(&p))
            }
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`remove_pending_temp_files`] acts on the whole process: these tests run one at a time.
    static SERIAL: Mutex<()> = Mutex::new(());

    fn serial() -> std::sync::MutexGuard<'static, ()> {
        SERIAL.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("quadgain-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect()
    }

    #[test]
    fn commit_replaces_whole_and_drop_leaves_target_untouched() {
        let _serial = serial();
        let d = scratch("commit");
        let t = d.join("a.txt");
        std::fs::write(&t, "old").unwrap();
        let f = AtomicFile::create(&t, &[] as &[&Path]).unwrap();
        assert_eq!(leftovers(&d).len(), 1, "temporary file beside the target");
        drop(f);
        assert_eq!(std::fs::read_to_string(&t).unwrap(), "old");
        assert!(leftovers(&d).is_empty(), "dropped writer leaves no temporary file");
        AtomicFile::write(&t, &[] as &[&Path], b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&t).unwrap(), "new");
        // a failing fill (a full disk, as seen by the writer) leaves the old content
        let f = AtomicFile::create(&t, &[] as &[&Path]).unwrap();
        let e = f.commit(|w| {
            w.write_all(b"part")?;
            Err(std::io::Error::other("no space left on device"))
        });
        assert!(matches!(e, Err(OutputError::Io { .. })), "{e:?}");
        assert_eq!(std::fs::read_to_string(&t).unwrap(), "new");
        assert!(leftovers(&d).is_empty());
    }

    #[test]
    fn pending_temp_files_are_removed_as_on_sigint() {
        let _serial = serial();
        let d = scratch("sigint");
        let f = AtomicFile::create(&d.join("b.csv"), &[] as &[&Path]).unwrap();
        assert_eq!(leftovers(&d).len(), 1);
        assert!(remove_pending_temp_files() >= 1);
        assert!(leftovers(&d).is_empty());
        drop(f);
        assert!(!d.join("b.csv").exists());
    }

    #[cfg(unix)]
    #[test]
    fn inputs_are_refused_through_links() {
        let _serial = serial();
        let d = scratch("links");
        let input = d.join("in.json");
        std::fs::write(&input, "{}").unwrap();
        std::fs::hard_link(&input, d.join("hard.json")).unwrap();
        std::os::unix::fs::symlink(&input, d.join("soft.json")).unwrap();
        for out in ["in.json", "hard.json", "soft.json", "./in.json"] {
            let e = AtomicFile::create(&d.join(out), &[&input]).unwrap_err();
            assert!(matches!(e, OutputError::OverwritesInput { .. }), "{out}: {e}");
        }
        assert_eq!(std::fs::read_to_string(&input).unwrap(), "{}");
    }

    #[cfg(unix)]
    #[test]
    fn non_regular_targets_are_refused_and_links_written_through() {
        let _serial = serial();
        let d = scratch("nonregular");
        let e = AtomicFile::create(Path::new("/dev/null"), &[] as &[&Path]).unwrap_err();
        assert!(matches!(e, OutputError::NotRegularFile { kind: "a character device", .. }), "{e}");
        let e = AtomicFile::create(&d, &[] as &[&Path]).unwrap_err();
        assert!(matches!(e, OutputError::NotRegularFile { kind: "a folder", .. }), "{e}");
        std::os::unix::fs::symlink(d.join("nowhere"), d.join("dangling")).unwrap();
        let e = AtomicFile::create(&d.join("dangling"), &[] as &[&Path]).unwrap_err();
        assert!(matches!(e, OutputError::NotRegularFile { kind: "a dangling symbolic link", .. }), "{e}");
        let real = d.join("real.csv");
        std::fs::write(&real, "old").unwrap();
        let link = d.join("link.csv");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        AtomicFile::write(&link, &[] as &[&Path], b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(), "the link stays a link");
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new");
    }

    #[test]
    fn a_locked_folder_is_busy_until_released() {
        let _serial = serial();
        let d = scratch("lock");
        let held = OutputFolder::lock(&d, &[] as &[&Path]).unwrap();
        let e = OutputFolder::lock(&d, &[] as &[&Path]).unwrap_err();
        match &e {
            OutputError::Busy { folder, holder } => {
                assert_eq!(folder, &d);
                assert_eq!(holder, &format!("pid {}", std::process::id()));
            }
            other => panic!("expected Busy, got {other}"),
        }
        drop(held);
        OutputFolder::lock(&d, &[] as &[&Path]).unwrap();
    }
}
