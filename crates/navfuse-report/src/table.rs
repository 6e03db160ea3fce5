//! The solution CSV read back column by column, every column of the solution schema
//! ([`navfuse_io::schema::SOLUTION`]) included (the `status` text, the test ratios and the bias
//! sigmas that [`navfuse_io::solution::read`] leaves out). Columns are found by any name of the
//! column vocabulary
//! ([`navfuse_io::columns`]: `t_s` for `time_s`, `alt_m` for `height_m`, `roll_rad` for
//! `roll_deg`...) and converted to the solution's units; an empty cell is `NaN` here.

use crate::error::ReportError;
use nalgebra::Vector3;
use navfuse_core::units::{DEG, DEG_PER_H};
use navfuse_io::columns;
use navfuse_io::schema::SOLUTION;
use navfuse_io::{SkipLog, TrajectoryRow, Vertical};
use std::path::{Path, PathBuf};

/// The `status` column.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Status {
    Aligning,
    /// GNSS disagreed with the attitude: the filter is aligning again.
    Realigning,
    Nominal,
    /// No accepted GNSS for 3 s: the solution coasts on the IMU.
    DeadReckoning,
    Degraded,
    /// A value this reader does not know (a newer writer).
    Other,
}

impl Status {
    pub const ALL: [Status; 6] = [
        Status::Aligning,
        Status::Realigning,
        Status::Nominal,
        Status::DeadReckoning,
        Status::Degraded,
        Status::Other,
    ];

    pub fn parse(cell: &[u8]) -> Status {
        match cell {
            b"aligning" => Status::Aligning,
            b"realigning" => Status::Realigning,
            b"nominal" => Status::Nominal,
            b"dead_reckoning" => Status::DeadReckoning,
            b"degraded" => Status::Degraded,
            _ => Status::Other,
        }
    }

    /// The name as the solution CSV writes it.
    pub fn name(self) -> &'static str {
        match self {
            Status::Aligning => "aligning",
            Status::Realigning => "realigning",
            Status::Nominal => "nominal",
            Status::DeadReckoning => "dead_reckoning",
            Status::Degraded => "degraded",
            Status::Other => "other",
        }
    }
}

/// Column names by role: the schema's names ([`navfuse_io::schema`]).
pub mod names {
    use navfuse_io::schema::*;

    pub const TIME: &str = TIME_S.name;
    pub const LAT: &str = LAT_DEG.name;
    pub const LON: &str = LON_DEG.name;
    pub const HEIGHT: &str = HEIGHT_M.name;
    pub const VEL: [&str; 3] = [VEL_N_MPS.name, VEL_E_MPS.name, VEL_D_MPS.name];
    pub const RPY: [&str; 3] = [ROLL_DEG.name, PITCH_DEG.name, YAW_DEG.name];
    pub const ACCEL_BIAS: [&str; 3] = [
        ACCEL_BIAS_X_MPS2.name,
        ACCEL_BIAS_Y_MPS2.name,
        ACCEL_BIAS_Z_MPS2.name,
    ];
    pub const GYRO_BIAS: [&str; 3] = [
        GYRO_BIAS_X_DPH.name,
        GYRO_BIAS_Y_DPH.name,
        GYRO_BIAS_Z_DPH.name,
    ];
    pub const POS_STD: [&str; 3] = [POS_STD_N_M.name, POS_STD_E_M.name, POS_STD_D_M.name];
    pub const VEL_STD: [&str; 3] = [VEL_STD_N_MPS.name, VEL_STD_E_MPS.name, VEL_STD_D_MPS.name];
    pub const ATT_STD: [&str; 3] = [ROLL_STD_DEG.name, PITCH_STD_DEG.name, YAW_STD_DEG.name];
    pub const POS_TEST_RATIO: &str = GNSS_POS_TEST_RATIO.name;
    pub const VEL_TEST_RATIO: &str = GNSS_VEL_TEST_RATIO.name;
    // The `&str` shadows the glob-imported column of the same name.
    pub const STATUS: &str = navfuse_io::schema::STATUS.name;
    pub const ACCEL_BIAS_STD: [&str; 3] = [
        ACCEL_BIAS_STD_X_MPS2.name,
        ACCEL_BIAS_STD_Y_MPS2.name,
        ACCEL_BIAS_STD_Z_MPS2.name,
    ];
    pub const GYRO_BIAS_STD: [&str; 3] = [
        GYRO_BIAS_STD_X_DPH.name,
        GYRO_BIAS_STD_Y_DPH.name,
        GYRO_BIAS_STD_Z_DPH.name,
    ];
}

/// A whole solution CSV, column-major, in the file's units (degrees, deg/h).
#[derive(Clone, Debug)]
pub struct SolutionTable {
    pub path: PathBuf,
    /// One entry per [`SOLUTION`] column: `None` when the file has no such column (and for
    /// `status`, which lives in [`SolutionTable::status`]).
    cols: Vec<Option<Vec<f64>>>,
    /// `None` when the file has no `status` column.
    pub status: Option<Vec<Status>>,
    /// Rows that could not be read (no time, a cell that is not a number).
    pub skipped: SkipLog,
    /// What the height column holds: `height_m`, an `alt_m` on another datum, or nothing.
    pub vertical: Vertical,
}

/// A column's place in [`SOLUTION`], by its name.
fn index(name: &str) -> Option<usize> {
    SOLUTION.iter().position(|c| c.name == name)
}

impl SolutionTable {
    /// Read a solution CSV (gzip accepted), or any trajectory CSV of the vocabulary. Needs a
    /// time, `lat_deg` and `lon_deg`; without a height the height column is all `NaN`.
    pub fn read(path: &Path) -> Result<SolutionTable, ReportError> {
        let inner = navfuse_io::text::open(path)?;
        let mut rdr = csv::ReaderBuilder::new()
            .flexible(true)
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(inner);
        let headers = rdr
            .byte_headers()
            .map_err(|e| ReportError::Format {
                path: path.to_path_buf(),
                msg: format!("cannot read the header row: {e}"),
            })?
            .clone();
        // File column of each schema column, and the factor to the solution's unit.
        let heads = || headers.iter().map(|h| std::str::from_utf8(h).unwrap_or(""));
        let found: Vec<Option<(usize, f64)>> = SOLUTION
            .iter()
            .map(|c| c.name)
            .map(|n| match columns::by_canonical(n) {
                Some(q) => {
                    let f = q.find(heads()).or_else(|| {
                        // An altitude on another datum stands in for the height in plots.
                        (n == names::HEIGHT)
                            .then(|| columns::ALT.find(heads()))
                            .flatten()
                    });
                    f.map(|f| (f.index, f.to_si / q.canonical_to_si()))
                }
                None => heads()
                    .position(|h| h.trim().eq_ignore_ascii_case(n))
                    .map(|i| (i, 1.0)),
            })
            .collect();
        let file_col: Vec<Option<usize>> = found.iter().map(|f| f.map(|f| f.0)).collect();
        let vertical = match index(names::HEIGHT).and_then(|i| file_col[i]) {
            None => Vertical::None,
            Some(c) if columns::HEIGHT.find(heads()).is_some_and(|f| f.index == c) => {
                Vertical::Ellipsoid
            }
            Some(_) => Vertical::OtherDatum,
        };
        let scale: Vec<f64> = found.iter().map(|f| f.map_or(1.0, |f| f.1)).collect();
        let required = [names::TIME, names::LAT, names::LON];
        let missing: Vec<String> = required
            .iter()
            .copied()
            .filter(|n| index(n).and_then(|i| file_col[i]).is_none())
            .map(|n| columns::by_canonical(n).map_or(n.to_string(), |q| q.describe()))
            .collect();
        if !missing.is_empty() {
            return Err(ReportError::Format {
                path: path.to_path_buf(),
                msg: format!(
                    "not a solution CSV: missing column(s) {}",
                    missing.join(", ")
                ),
            });
        }
        let status_idx = index(names::STATUS);
        let mut cols: Vec<Option<Vec<f64>>> = file_col
            .iter()
            .enumerate()
            .map(|(i, c)| (c.is_some() && Some(i) != status_idx).then(Vec::new))
            .collect();
        let status_col = status_idx.and_then(|i| file_col[i]);
        let mut status = status_col.map(|_| Vec::new());
        let mut skipped = SkipLog::default();
        let mut rec = csv::ByteRecord::new();
        let mut row = vec![f64::NAN; SOLUTION.len()];
        let required_idx: Vec<usize> = required.iter().filter_map(|n| index(n)).collect();
        loop {
            match rdr.read_byte_record(&mut rec) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => {
                    let line = e.position().map_or(0, |p| p.line());
                    return Err(ReportError::Format {
                        path: path.to_path_buf(),
                        msg: format!("line {line}: {e}"),
                    });
                }
            }
            let line = rec.position().map_or(0, |p| p.line());
            let parsed = (|| -> Result<(), String> {
                for (i, c) in file_col.iter().enumerate() {
                    row[i] = f64::NAN;
                    let Some(c) = *c else { continue };
                    if Some(i) == status_idx {
                        continue;
                    }
                    let cell = rec.get(c).unwrap_or(b"");
                    if cell.is_empty() {
                        continue;
                    }
                    let s = std::str::from_utf8(cell).map_err(|_| "not UTF-8".to_string())?;
                    row[i] = s
                        .parse::<f64>()
                        .map_err(|_| format!("{} is not a number: {s:?}", SOLUTION[i].name))?
                        * scale[i];
                }
                for &i in &required_idx {
                    if !row[i].is_finite() {
                        let cell = file_col[i].and_then(|c| rec.get(c)).unwrap_or(b"");
                        let name = SOLUTION[i].name;
                        return Err(if cell.is_empty() {
                            format!("empty {name}")
                        } else {
                            format!("{name} is not finite: {}", String::from_utf8_lossy(cell))
                        });
                    }
                }
                Ok(())
            })();
            if let Err(msg) = parsed {
                skipped.push(|| format!("{}:{line}: {msg}", path.display()));
                continue;
            }
            for (i, c) in cols.iter_mut().enumerate() {
                if let Some(c) = c {
                    c.push(row[i]);
                }
            }
            if let (Some(s), Some(c)) = (status.as_mut(), status_col) {
                s.push(Status::parse(rec.get(c).unwrap_or(b"")));
            }
        }
        // The columns grew by doubling: up to half of each is spare.
        cols.iter_mut().flatten().for_each(Vec::shrink_to_fit);
        Ok(SolutionTable {
            path: path.to_path_buf(),
            cols,
            status,
            skipped,
            vertical,
        })
    }

    pub fn len(&self) -> usize {
        self.t_s().len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A column by its [`SOLUTION`] name; `None` when the file lacks it.
    pub fn col(&self, name: &str) -> Option<&[f64]> {
        index(name).and_then(|i| self.cols[i].as_deref())
    }

    /// A column that has at least one value.
    pub fn col_with_values(&self, name: &str) -> Option<&[f64]> {
        self.col(name).filter(|c| c.iter().any(|x| x.is_finite()))
    }

    pub fn t_s(&self) -> &[f64] {
        self.col(names::TIME).unwrap_or(&[])
    }

    /// Three columns at once, when all are present.
    pub fn triple(&self, n: [&str; 3]) -> Option<[&[f64]; 3]> {
        Some([self.col(n[0])?, self.col(n[1])?, self.col(n[2])?])
    }

    /// The rows as trajectory rows (SI, radians), for scoring and for the map tracks.
    pub fn trajectory(&self) -> Vec<TrajectoryRow> {
        let t = self.t_s();
        let lat = self.col(names::LAT).unwrap_or(&[]);
        let lon = self.col(names::LON).unwrap_or(&[]);
        let h = self.col(names::HEIGHT);
        let v3 = |n: [&str; 3], scale: f64, i: usize| -> Option<Vector3<f64>> {
            let [a, b, c] = self.triple(n)?;
            let v = Vector3::new(a[i], b[i], c[i]);
            v.iter().all(|x| x.is_finite()).then(|| v * scale)
        };
        (0..t.len())
            .map(|i| TrajectoryRow {
                t_s: t[i],
                lat_rad: lat[i] * DEG,
                lon_rad: lon[i] * DEG,
                height_m: h.map_or(f64::NAN, |h| h[i]),
                vel_n_mps: v3(names::VEL, 1.0, i),
                rpy_rad: v3(names::RPY, DEG, i),
                accel_bias_mps2: v3(names::ACCEL_BIAS, 1.0, i),
                gyro_bias_radps: v3(names::GYRO_BIAS, DEG_PER_H, i),
                pos_std_m: v3(names::POS_STD, 1.0, i),
                vel_std_mps: v3(names::VEL_STD, 1.0, i),
                att_std_rad: v3(names::ATT_STD, DEG, i),
            })
            .collect()
    }

    /// Maximal runs of one status: `(status, first row, last row)`.
    pub fn status_runs(&self) -> Vec<(Status, usize, usize)> {
        let Some(s) = &self.status else {
            return Vec::new();
        };
        let mut out: Vec<(Status, usize, usize)> = Vec::new();
        for (i, &st) in s.iter().enumerate() {
            match out.last_mut() {
                Some((last, _, end)) if *last == st => *end = i,
                _ => out.push((st, i, i)),
            }
        }
        out
    }

    /// Time spans `[t_first, t_last]` of the dead-reckoning runs.
    pub fn dead_reckoning_spans(&self) -> Vec<(f64, f64)> {
        let t = self.t_s();
        self.status_runs()
            .into_iter()
            .filter(|r| r.0 == Status::DeadReckoning)
            .map(|(_, a, b)| (t[a], t[b]))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The filter writes each status by its name, the solution schema lists those names
    /// (the Foxglove/ROS status schema's enum is that list), and this reader knows each one:
    /// a status added to the filter must reach all three (`realigning` once missed the enum).
    #[test]
    fn every_status_the_filter_writes_is_in_the_schema_and_read_back() {
        let filter: Vec<&str> = navfuse_filter::Status::ALL
            .iter()
            .map(|s| s.as_str())
            .collect();
        assert_eq!(filter, navfuse_io::schema::STATUS_VALUES);
        for name in navfuse_io::schema::STATUS_VALUES {
            let s = Status::parse(name.as_bytes());
            assert_ne!(s, Status::Other, "{name}");
            assert_eq!(s.name(), name);
        }
        let read: Vec<&str> = Status::ALL
            .iter()
            .filter(|s| **s != Status::Other)
            .map(|s| s.name())
            .collect();
        assert_eq!(read, navfuse_io::schema::STATUS_VALUES);
    }

    #[test]
    fn every_role_name_is_a_solution_column() {
        let mut all = vec![
            names::TIME,
            names::LAT,
            names::LON,
            names::HEIGHT,
            names::POS_TEST_RATIO,
            names::VEL_TEST_RATIO,
            names::STATUS,
        ];
        for t in [
            names::VEL,
            names::RPY,
            names::ACCEL_BIAS,
            names::GYRO_BIAS,
            names::POS_STD,
            names::VEL_STD,
            names::ATT_STD,
            names::ACCEL_BIAS_STD,
            names::GYRO_BIAS_STD,
        ] {
            all.extend(t);
        }
        for n in all {
            assert!(index(n).is_some(), "{n} is not in schema::SOLUTION");
        }
        assert_eq!(
            SOLUTION.len(),
            34,
            "a new solution column: teach the report about it"
        );
    }

    #[test]
    fn reads_columns_status_and_empty_cells() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("s.csv");
        let names: Vec<&str> = SOLUTION.iter().map(|c| c.name).collect();
        let mut text = names.join(",");
        text.push('\n');
        for (k, st) in [
            "aligning",
            "nominal",
            "dead_reckoning",
            "dead_reckoning",
            "nominal",
        ]
        .iter()
        .enumerate()
        {
            let mut cells: Vec<String> = (0..SOLUTION.len()).map(|i| format!("{i}")).collect();
            cells[0] = format!("{}", k as f64 * 0.1);
            cells[index(names::STATUS).expect("status")] = st.to_string();
            cells[index(names::POS_TEST_RATIO).expect("ratio")] = String::new();
            text.push_str(&cells.join(","));
            text.push('\n');
        }
        text.push_str("x,1,2,3\n");
        std::fs::write(&p, text).expect("write");
        let t = SolutionTable::read(&p).expect("read");
        assert_eq!(t.len(), 5);
        assert_eq!(t.skipped.count, 1);
        assert_eq!(t.col(names::LAT).expect("lat")[2], 1.0);
        assert!(t.col(names::POS_TEST_RATIO).expect("ratio")[0].is_nan());
        assert!(t.col_with_values(names::POS_TEST_RATIO).is_none());
        assert_eq!(
            t.status_runs(),
            vec![
                (Status::Aligning, 0, 0),
                (Status::Nominal, 1, 1),
                (Status::DeadReckoning, 2, 3),
                (Status::Nominal, 4, 4)
            ]
        );
        assert_eq!(t.dead_reckoning_spans(), vec![(0.2, 0.30000000000000004)]);
        let rows = t.trajectory();
        assert!((rows[1].lat_rad - DEG).abs() < 1e-15);
        assert!(rows[1].rpy_rad.is_some());
    }
}
