//! The I/O of `navfuse imu-cal`, apart from the solver: a recording read from a file (either
//! text format), calibrated, and the `[imu.calibration]` snippet written atomically.

use crate::{calibrate, CalError, CalOptions, Estimate};
use navfuse_io::output::{AtomicFile, OutputError};
use navfuse_io::{ReadError, TextFormat};
use std::path::{Path, PathBuf};

/// Why a recording file gives no calibration snippet.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{}: no calibration: {source}", .path.display())]
    Calibration {
        path: PathBuf,
        #[source]
        source: CalError,
    },
    #[error("writing {}: {source}", .path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// A calibrated recording: the estimate, its snippet, and warnings about skipped rows.
pub struct Calibrated {
    pub estimate: Estimate,
    /// The `[imu.calibration]` section, naming the recording.
    pub snippet: String,
    pub warnings: Vec<String>,
}

/// Read `path` (in `format`, told apart by content when `None`), calibrate it with `opts`,
/// and write the snippet to `out_toml` (parent directories created) when given.
pub fn calibrate_file(
    path: &Path,
    format: Option<TextFormat>,
    opts: &CalOptions,
    out_toml: Option<&Path>,
) -> Result<Calibrated, RecordingError> {
    if let Some(p) = out_toml {
        navfuse_io::output::refuse_overwrite(&[("RECORDING", path)], &[("--out-toml", p)])?;
    }
    let mut samples = Vec::new();
    let skipped = navfuse_io::for_each_imu(path, format, |s| samples.push(s))?;
    let mut warnings = Vec::new();
    if skipped.count > 0 {
        warnings.push(format!(
            "{}: {} unreadable rows skipped (first: {})",
            path.display(),
            skipped.count,
            skipped.first.first().map_or("", String::as_str)
        ));
    }
    let estimate = calibrate(&samples, opts).map_err(|source| RecordingError::Calibration {
        path: path.to_path_buf(),
        source,
    })?;
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let snippet = estimate.toml_snippet(&name);
    if let Some(p) = out_toml {
        use std::io::Write;
        navfuse_io::output::create_parents(p)?;
        let out = AtomicFile::create(p)?;
        let mut f = out.file()?;
        f.write_all(snippet.as_bytes())
            .map_err(|source| RecordingError::Write {
                path: p.to_path_buf(),
                source,
            })?;
        out.commit(f)?;
    }
    Ok(Calibrated {
        estimate,
        snippet,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recording of one still pose gives no calibration, named by the file; a snippet that
    /// would replace the recording is refused before anything is read.
    #[test]
    fn one_pose_is_no_calibration_and_the_recording_is_never_overwritten() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("still.csv");
        let mut cfg = navfuse_sim::SimConfig::new(navfuse_sim::Scenario::static_(20.0));
        cfg.imu_errors = navfuse_sim::ImuErrors::mems();
        let run = navfuse_sim::simulate(&cfg).expect("simulate");
        let mut text = Vec::new();
        navfuse_sim::write_imu_csv(&mut text, &run.imu).expect("csv");
        std::fs::write(&path, text).expect("write");
        let opts = CalOptions::at(45f64.to_radians(), 0.0);
        let e = calibrate_file(&path, None, &opts, Some(&dir.path().join("cal.toml")))
            .err()
            .expect("one pose");
        let msg = e.to_string();
        assert!(msg.contains("still.csv: no calibration: "), "{msg}");
        assert!(matches!(e, RecordingError::Calibration { .. }), "{e:?}");
        assert!(!dir.path().join("cal.toml").exists());
        let e = calibrate_file(&path, None, &opts, Some(&path))
            .err()
            .expect("overwrite");
        assert!(matches!(e, RecordingError::Output(_)), "{e:?}");
    }
}
