//! Output files are written to a temporary name beside the target and renamed on success, so
//! a failed run never leaves a half-written file that looks complete.

use anyhow::{Context, Result};
use std::fs::File;
use std::path::{Path, PathBuf};

pub struct AtomicFile {
    tmp: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl AtomicFile {
    pub fn create(target: &Path) -> Result<Self> {
        let name = target
            .file_name()
            .with_context(|| format!("{} is not a file path", target.display()))?;
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".{}.tmp", std::process::id()));
        let tmp = target.with_file_name(tmp_name);
        Ok(AtomicFile {
            tmp,
            target: target.to_path_buf(),
            committed: false,
        })
    }

    pub fn file(&self) -> Result<File> {
        File::create(&self.tmp).with_context(|| format!("creating {}", self.tmp.display()))
    }

    /// Flush to disk and move into place.
    pub fn commit(mut self, file: File) -> Result<()> {
        file.sync_all()
            .with_context(|| format!("writing {}", self.tmp.display()))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.target)
            .with_context(|| format!("renaming to {}", self.target.display()))?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}
