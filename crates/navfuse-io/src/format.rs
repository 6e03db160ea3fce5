//! Which of the two text layouts a file is in: told apart by content, so that users need not
//! say.

use crate::error::ReadError;
use std::path::Path;

/// The text layouts of IMU, GNSS and reference files.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TextFormat {
    /// KF-GINS text: numbers only (IMU increments, GNSS positions, `.nav` truth; `.gz`
    /// accepted).
    KfGins,
    /// CSV with a header row of named columns (navfuse_io::columns).
    Csv,
}

impl TextFormat {
    /// The name the command line uses for it.
    pub fn name(self) -> &'static str {
        match self {
            TextFormat::KfGins => "kf-gins",
            TextFormat::Csv => "csv",
        }
    }

    /// The format of `path`: CSV when its first line that is neither blank nor a `#` comment
    /// starts with a letter (a header), KF-GINS otherwise.
    pub fn detect(path: &Path) -> Result<Self, ReadError> {
        let mut lines = crate::text::Lines::open(path)?;
        while let Some((_, line)) = lines.next_line().map_err(|e| ReadError::io(path, e))? {
            let l = String::from_utf8_lossy(line);
            let l = l.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            return Ok(if l.starts_with(|c: char| c.is_ascii_alphabetic()) {
                TextFormat::Csv
            } else {
                TextFormat::KfGins
            });
        }
        Err(ReadError::Format {
            path: path.to_path_buf(),
            msg: "the file is empty".into(),
        })
    }
}

/// Stream every IMU sample of `path` (in `format`, told apart by content when `None`) into
/// `f`, in file order; the rows skipped as unreadable are counted in the returned log. The
/// CSV rate columns are held forward (as `navfuse allan` and `imu-cal` read recordings).
pub fn for_each_imu(
    path: &Path,
    format: Option<TextFormat>,
    mut f: impl FnMut(navfuse_core::ImuSample),
) -> Result<crate::SkipLog, ReadError> {
    let format = match format {
        Some(t) => t,
        None => TextFormat::detect(path)?,
    };
    Ok(match format {
        TextFormat::KfGins => {
            let mut r = crate::kfgins::ImuReader::open(path)?;
            for s in r.by_ref() {
                f(s?);
            }
            r.skipped
        }
        TextFormat::Csv => {
            let mut r = crate::csvfmt::ImuCsvReader::open(path, crate::csvfmt::RateHold::Forward)?;
            for s in r.by_ref() {
                f(s?);
            }
            r.skipped
        }
    })
}

#[cfg(test)]
mod tests {
    use super::TextFormat;

    #[test]
    fn a_header_makes_a_csv_and_numbers_make_kf_gins() {
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            ("# comment\n\ntime_s,lat_deg\n1,2\n", Some(TextFormat::Csv)),
            ("91620.0 0.1 0.2\n", Some(TextFormat::KfGins)),
            ("\n# only a comment\n", None),
        ];
        for (k, (text, want)) in cases.into_iter().enumerate() {
            let p = dir.path().join(format!("f{k}.txt"));
            std::fs::write(&p, text).unwrap();
            assert_eq!(TextFormat::detect(&p).ok(), want, "{text:?}");
        }
    }
}
