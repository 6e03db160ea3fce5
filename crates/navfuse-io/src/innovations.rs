//! The innovation log: one row per aiding update, in the order the filter made them.
//!
//! Columns: `time_s` (the measurement's time of validity), `source` (`gnss_pos`, `gnss_vel`,
//! `zupt`, `zaru`, `nhc`, `odo`, `mag`, `baro`, `gnss_heading`), `dof` (the measurement's dimension), `nis`
//! (normalised innovation squared), `test_ratio` (NIS over the source's chi-square gate;
//! above 1 is rejected) and `accepted` (1 or 0). A numerical rejection has no NIS: its `nis`
//! and `test_ratio` cells are empty.

use crate::error::{ReadError, SkipLog};
use std::io::Write;
use std::path::Path;

/// Column names, in file order.
pub const COLUMNS: [&str; 6] = ["time_s", "source", "dof", "nis", "test_ratio", "accepted"];

/// One row of the log.
#[derive(Clone, Debug, PartialEq)]
pub struct InnovationRow {
    pub t_s: f64,
    pub source: String,
    pub dof: usize,
    /// `NaN` where the cell is empty.
    pub nis: f64,
    pub test_ratio: f64,
    pub accepted: bool,
}

/// Writes rows with shortest round-trip float formatting (ryu), as the solution writer does.
pub struct InnovationWriter<W: Write> {
    out: W,
    line: Vec<u8>,
    fmt: ryu::Buffer,
}

impl<W: Write> InnovationWriter<W> {
    pub fn new(mut out: W) -> std::io::Result<Self> {
        out.write_all(COLUMNS.join(",").as_bytes())?;
        out.write_all(b"\n")?;
        Ok(InnovationWriter {
            out,
            line: Vec::with_capacity(96),
            fmt: ryu::Buffer::new(),
        })
    }

    fn num(&mut self, x: f64) {
        if x.is_finite() {
            self.line
                .extend_from_slice(self.fmt.format_finite(x).as_bytes());
        }
        self.line.push(b',');
    }

    pub fn write(
        &mut self,
        t_s: f64,
        source: &str,
        dof: usize,
        nis: f64,
        test_ratio: f64,
        accepted: bool,
    ) -> std::io::Result<()> {
        self.line.clear();
        self.num(t_s);
        self.line.extend_from_slice(source.as_bytes());
        self.line.push(b',');
        self.line.extend_from_slice(dof.to_string().as_bytes());
        self.line.push(b',');
        self.num(nis);
        self.num(test_ratio);
        self.line.push(if accepted { b'1' } else { b'0' });
        self.line.push(b'\n');
        self.out.write_all(&self.line)
    }

    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Read a log back; malformed lines are skipped and counted.
pub fn read(path: &Path) -> Result<(Vec<InnovationRow>, SkipLog), ReadError> {
    let mut lines = crate::text::Lines::open(path)?;
    let mut rows = Vec::new();
    let mut skip = SkipLog::default();
    let mut header = true;
    while let Some((no, line)) = lines.next_line().map_err(|e| ReadError::io(path, e))? {
        let text = String::from_utf8_lossy(line);
        let text = text.trim();
        if text.is_empty() {
            continue;
        }
        if header {
            header = false;
            if text != COLUMNS.join(",") {
                return Err(ReadError::Format {
                    path: path.to_path_buf(),
                    msg: format!(
                        "not an innovation log: the header is {text:?}, expected {:?}",
                        COLUMNS.join(",")
                    ),
                });
            }
            continue;
        }
        match parse_row(text) {
            Some(r) => rows.push(r),
            None => skip.push(|| format!("line {no}: {text}")),
        }
    }
    Ok((rows, skip))
}

fn parse_row(text: &str) -> Option<InnovationRow> {
    let c: Vec<&str> = text.split(',').collect();
    if c.len() != COLUMNS.len() {
        return None;
    }
    let num = |s: &str| -> Option<f64> {
        if s.is_empty() {
            Some(f64::NAN)
        } else {
            s.parse().ok()
        }
    };
    Some(InnovationRow {
        t_s: c[0].parse().ok()?,
        source: c[1].to_string(),
        dof: c[2].parse().ok()?,
        nis: num(c[3])?,
        test_ratio: num(c[4])?,
        accepted: match c[5] {
            "1" => true,
            "0" => false,
            _ => return None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_back_as_written() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("inn.csv");
        let mut w =
            InnovationWriter::new(std::fs::File::create(&p).expect("create")).expect("header");
        w.write(1.5, "gnss_pos", 3, 2.25, 0.1, true).expect("row");
        w.write(2.0, "zupt", 3, f64::INFINITY, f64::INFINITY, false)
            .expect("row");
        w.finish().expect("finish");
        let text = std::fs::read_to_string(&p).expect("read");
        assert_eq!(
            text,
            "time_s,source,dof,nis,test_ratio,accepted\n1.5,gnss_pos,3,2.25,0.1,1\n2.0,zupt,3,,,0\n"
        );
        let (rows, skip) = read(&p).expect("reads");
        assert_eq!(skip.count, 0);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].source, "gnss_pos");
        assert!(rows[1].nis.is_nan() && !rows[1].accepted);
    }
}
