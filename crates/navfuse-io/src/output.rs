//! Output files are written to a temporary name beside the target and renamed on success, so
//! a failed run never leaves a half-written file that looks complete.
//!
//! One policy for where outputs go, in every command: a missing parent directory of an output
//! file, or a missing output directory (`--out-dir`), is created ([`create_parents`],
//! [`create_out_dir`]); directories created for a run that then fails are removed again
//! when they are still empty.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Why an output could not be placed or written, or would replace an input.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{} is a file, not a directory: give a directory to write into", .0.display())]
    NotADirectory(PathBuf),
    #[error("{} is a directory: give the file to write (a name inside it)", .0.display())]
    IsADirectory(PathBuf),
    #[error("{} is not a file path", .0.display())]
    NotAFile(PathBuf),
    #[error("{what} {}: {source}", .path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{output_flag} {} is the same file as the input {input_flag} {}: refusing to \
         overwrite an input; give {output_flag} another path",
        .output.display(),
        .input.display()
    )]
    OverwritesInput {
        output_flag: String,
        output: PathBuf,
        input_flag: String,
        input: PathBuf,
    },
    #[error(
        "{flag} {} and {other_flag} {} are the same file: give each output its own path",
        .path.display(),
        .other.display()
    )]
    SameOutput {
        flag: String,
        path: PathBuf,
        other_flag: String,
        other: PathBuf,
    },
}

impl OutputError {
    fn io<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> Self + 'a {
        move |source| OutputError::Io {
            what,
            path: path.to_path_buf(),
            source,
        }
    }
}

type Result<T> = std::result::Result<T, OutputError>;

/// Temporary files not yet moved into place, removed by the SIGINT/SIGTERM handler.
static OPEN_TMP: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// Directories created for outputs not yet committed, removed (when empty) by the handler.
static CREATED_DIRS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Create the missing directories above the output file `path` (the policy of every
/// command). Returns the directories created, outermost first.
pub fn create_parents(path: &Path) -> Result<Vec<PathBuf>> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => create_out_dir(dir),
        _ => Ok(Vec::new()),
    }
}

/// Create the output directory `dir` and any missing directory above it. Returns the
/// directories created, outermost first.
pub fn create_out_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    if dir.exists() && !dir.is_dir() {
        return Err(OutputError::NotADirectory(dir.to_path_buf()));
    }
    let mut missing = Vec::new();
    let mut d = Some(dir);
    while let Some(p) = d.filter(|p| !p.as_os_str().is_empty() && !p.exists()) {
        missing.push(p.to_path_buf());
        d = p.parent();
    }
    missing.reverse();
    std::fs::create_dir_all(dir).map_err(OutputError::io("creating the directory", dir))?;
    if let Ok(mut v) = CREATED_DIRS.lock() {
        v.extend(missing.iter().cloned());
    }
    Ok(missing)
}

/// Remove directories made by [`create_parents`] for an output that was not written, innermost
/// first, each only when empty.
fn remove_created(dirs: &[PathBuf]) {
    for d in dirs.iter().rev() {
        let _ = std::fs::remove_dir(d);
    }
    if let Ok(mut v) = CREATED_DIRS.lock() {
        v.retain(|p| !dirs.contains(p));
    }
}

/// The directories made for an output that is now written stay.
fn keep_created(dirs: &[PathBuf]) {
    if let Ok(mut v) = CREATED_DIRS.lock() {
        v.retain(|p| !dirs.contains(p));
    }
}

/// Directories where a library (the report's figures and tracks) writes its own
/// `.NAME.PID.tmp` temporaries: the signal handler removes this process's ones there too.
static LIBRARY_TMP_DIRS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// See [`LIBRARY_TMP_DIRS`].
pub fn watch_library_temporaries(dir: &Path) {
    if let Ok(mut v) = LIBRARY_TMP_DIRS.lock() {
        v.push(dir.to_path_buf());
    }
}

/// This process's `.NAME.PID.tmp` files in `dir`.
fn remove_library_temporaries(dir: &Path) {
    let suffix = format!(".{}.tmp", std::process::id());
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if name.starts_with('.') && name.ends_with(&suffix) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

fn forget(tmp: &Path) {
    if let Ok(mut v) = OPEN_TMP.lock() {
        v.retain(|p| p != tmp);
    }
}

/// Remove every temporary output of this process and the directories made for them (the
/// work of a SIGINT/SIGTERM handler, which the binary installs: an interrupted run leaves
/// nothing behind). Safe to call from any thread.
pub fn remove_temporaries() {
    if let Ok(v) = OPEN_TMP.lock() {
        for p in v.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
    if let Ok(v) = LIBRARY_TMP_DIRS.lock() {
        for d in v.iter() {
            remove_library_temporaries(d);
        }
    }
    if let Ok(v) = CREATED_DIRS.lock() {
        for d in v.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
    }
}

/// An output written under a temporary name beside its target and renamed into place by
/// [`AtomicFile::commit`]; dropped uncommitted, the temporary (and any directory made for it)
/// is removed.
pub struct AtomicFile {
    tmp: PathBuf,
    target: PathBuf,
    committed: bool,
    /// Directories created for this output (removed again, when empty, if it is not written).
    created: Vec<PathBuf>,
}

impl AtomicFile {
    /// A temporary file beside `target`, whose missing parent directories are created.
    pub fn create(target: &Path) -> Result<Self> {
        // Before any work: the rename at the end would fail on a directory.
        if target.is_dir() {
            return Err(OutputError::IsADirectory(target.to_path_buf()));
        }
        let name = target
            .file_name()
            .ok_or_else(|| OutputError::NotAFile(target.to_path_buf()))?;
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".{}.tmp", std::process::id()));
        let tmp = target.with_file_name(tmp_name);
        let created = create_parents(target)?;
        if let Ok(mut v) = OPEN_TMP.lock() {
            v.push(tmp.clone());
        }
        Ok(AtomicFile {
            tmp,
            target: target.to_path_buf(),
            committed: false,
            created,
        })
    }

    pub fn file(&self) -> Result<File> {
        File::create(&self.tmp).map_err(OutputError::io("creating", &self.tmp))
    }

    /// Flush to disk and move into place.
    pub fn commit(mut self, file: File) -> Result<()> {
        file.sync_all()
            .map_err(OutputError::io("writing", &self.tmp))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.target)
            .map_err(OutputError::io("renaming to", &self.target))?;
        self.committed = true;
        forget(&self.tmp);
        keep_created(&self.created);
        Ok(())
    }
}

/// A complete output still under its temporary name: [`Pending::commit`] moves it into place
/// once the run is known to have produced a solution; dropped, it is removed.
#[must_use = "an output is only written by commit()"]
pub struct Pending {
    tmp: AtomicFile,
    file: File,
}

impl Pending {
    pub fn new(tmp: AtomicFile, file: File) -> Self {
        Pending { tmp, file }
    }

    pub fn commit(self) -> Result<()> {
        self.tmp.commit(self.file)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
            forget(&self.tmp);
            remove_created(&self.created);
        }
    }
}

/// A file a command reads or writes, with the flag that named it (for the error message).
pub type Named<'a> = (&'a str, &'a Path);

/// Refuse a run whose outputs would replace one of its inputs, or each other, before anything
/// is written. Two paths are the same file when they name the same device and inode (hard
/// links, and symlinks, which are followed) or canonicalise to the same path. Outputs that do
/// not exist yet cannot be an input.
pub fn refuse_overwrite(inputs: &[Named], outputs: &[Named]) -> Result<()> {
    for (k, (oflag, out)) in outputs.iter().enumerate() {
        for (iflag, input) in inputs {
            if same_file(out, input) {
                return Err(OutputError::OverwritesInput {
                    output_flag: oflag.to_string(),
                    output: out.to_path_buf(),
                    input_flag: iflag.to_string(),
                    input: input.to_path_buf(),
                });
            }
        }
        for (oflag2, out2) in &outputs[..k] {
            if out == out2 || same_file(out, out2) {
                return Err(OutputError::SameOutput {
                    flag: oflag.to_string(),
                    path: out.to_path_buf(),
                    other_flag: oflag2.to_string(),
                    other: out2.to_path_buf(),
                });
            }
        }
    }
    Ok(())
}

/// Whether `a` and `b` are one file (both must exist).
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if ma.dev() == mb.dev() && ma.ino() == mb.ino() {
            return true;
        }
    }
    #[cfg(not(unix))]
    let _ = (ma, mb);
    matches!(
        (std::fs::canonicalize(a), std::fs::canonicalize(b)),
        (Ok(x), Ok(y)) if x == y
    )
}
