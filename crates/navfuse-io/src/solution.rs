//! The solution CSV and the JSON lines: the columns of [`crate::schema`], in its order (the
//! same as Parquet: [`crate::parquet_table`]).
//! Values are SI except where the column name carries another unit. A value that does not
//! exist yet (a test ratio before the first GNSS epoch) is an empty cell (CSV) or `null`
//! (JSON), never `NaN`.

use crate::csvfmt;
use crate::error::{ReadError, SkipLog};
use crate::schema::{self, Column, Get, RowView};
use crate::trajectory::TrajectoryRow;
use nalgebra::Vector3;
use std::io::Write;
use std::path::Path;

/// Column names, in file order (the names of [`schema::SOLUTION`]).
pub const COLUMNS: [&str; 34] = schema::SOLUTION_NAMES;

/// Extra columns of a run that estimates calibration states (after [`COLUMNS`]; the names of
/// [`schema::CALIBRATION`]). The time offset is on top of the configured `[gnss] delay_s`; the
/// odometer scale `k` means measured = (1 + k) true; baro altitude = height + offset; the
/// magnetometer heading offset is on top of the declination.
pub const CAL_COLUMNS: [&str; 14] = schema::CALIBRATION_NAMES;

/// Calibration values and their std, for [`CAL_COLUMNS`].
#[derive(Clone, Copy, Debug, Default)]
pub struct CalOut {
    pub lever_arm_m: Vector3<f64>,
    pub gnss_time_offset_s: f64,
    pub odo_scale: f64,
    pub baro_offset_m: f64,
    pub mag_heading_offset_rad: f64,
    pub lever_arm_std_m: Vector3<f64>,
    pub gnss_time_offset_std_s: f64,
    pub odo_scale_std: f64,
    pub baro_offset_std_m: f64,
    pub mag_heading_offset_std_rad: f64,
}

/// One row as the writer takes it (the filter's row, flattened to output units here).
#[derive(Clone, Copy, Debug)]
pub struct OutRow {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    pub v_n: Vector3<f64>,
    pub q_nb: navfuse_core::UnitQuaternion<f64>,
    pub accel_bias: Vector3<f64>,
    pub gyro_bias: Vector3<f64>,
    pub pos_std_m: Vector3<f64>,
    pub vel_std_mps: Vector3<f64>,
    pub att_std_rad: Vector3<f64>,
    pub accel_bias_std: Vector3<f64>,
    pub gyro_bias_std: Vector3<f64>,
    pub gnss_pos_test_ratio: f64,
    pub gnss_vel_test_ratio: f64,
    /// aligning / nominal / dead_reckoning / degraded.
    pub status: &'static str,
    pub cal: CalOut,
}

/// Writes solution rows with shortest round-trip float formatting (ryu).
pub struct SolutionWriter<W: Write> {
    out: W,
    line: Vec<u8>,
    fmt: ryu::Buffer,
    cal_columns: bool,
}

impl<W: Write> SolutionWriter<W> {
    pub fn new(out: W) -> std::io::Result<Self> {
        Self::with_columns(out, false)
    }

    /// The documented columns, plus [`CAL_COLUMNS`] when `calibration` is set.
    pub fn with_columns(mut out: W, calibration: bool) -> std::io::Result<Self> {
        let mut header = COLUMNS.join(",");
        if calibration {
            header.push(',');
            header.push_str(&CAL_COLUMNS.join(","));
        }
        out.write_all(header.as_bytes())?;
        out.write_all(b"\n")?;
        Ok(SolutionWriter {
            out,
            line: Vec::with_capacity(512),
            fmt: ryu::Buffer::new(),
            cal_columns: calibration,
        })
    }

    #[inline]
    fn num(&mut self, x: f64) {
        if x.is_finite() {
            // No rounding: ryu prints the shortest string that reads back to the same f64.
            self.line
                .extend_from_slice(self.fmt.format_finite(x).as_bytes());
        }
        self.line.push(b',');
    }

    /// The cells of `cols`, each followed by a comma.
    #[inline(always)]
    fn cells(&mut self, cols: &[Column], v: &RowView<'_>) {
        for c in cols {
            match c.get {
                Get::Num(f) => self.num(f(v)),
                Get::Text(f) => {
                    self.line.extend_from_slice(f(v).as_bytes());
                    self.line.push(b',');
                }
            }
        }
    }

    pub fn write(&mut self, r: &OutRow) -> std::io::Result<()> {
        self.line.clear();
        let v = RowView::new(r);
        self.cells(&schema::SOLUTION, &v);
        if self.cal_columns {
            self.cells(&schema::CALIBRATION, &v);
        }
        self.line.pop();
        self.line.push(b'\n');
        self.out.write_all(&self.line)
    }

    /// Flush the destination (rows written so far reach it).
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// A solution file's writer: Parquet when the file's name ends in `.parquet`
/// ([`crate::parquet_table::ParquetSolutionWriter`]), else CSV ([`SolutionWriter`]). The same
/// columns and values either way.
pub enum SolutionFileWriter<W: Write + Send> {
    Csv(SolutionWriter<W>),
    /// Boxed: its column buffers and writer state are a few hundred bytes.
    Parquet(Box<crate::parquet_table::ParquetSolutionWriter<W>>),
}

impl<W: Write + Send> SolutionFileWriter<W> {
    /// The writer for the file `path`, writing to `out` (the file, or its temporary).
    pub fn for_path(path: &Path, out: W, calibration: bool) -> std::io::Result<Self> {
        Ok(if crate::parquet_table::is_parquet_path(path) {
            Self::Parquet(Box::new(
                crate::parquet_table::ParquetSolutionWriter::with_columns(out, calibration)?,
            ))
        } else {
            Self::Csv(SolutionWriter::with_columns(out, calibration)?)
        })
    }

    #[inline]
    pub fn write(&mut self, r: &OutRow) -> std::io::Result<()> {
        match self {
            Self::Csv(w) => w.write(r),
            Self::Parquet(w) => w.write(r),
        }
    }

    pub fn finish(self) -> std::io::Result<W> {
        match self {
            Self::Csv(w) => w.finish(),
            Self::Parquet(w) => w.finish(),
        }
    }
}

/// Solution rows as JSON lines: one object per row, on one line, with the CSV's column names
/// as keys in file order and the same values (the same shortest round-trip digits); a cell the
/// CSV leaves empty is `null`.
pub struct JsonLineWriter {
    fmt: ryu::Buffer,
    calibration: bool,
}

impl JsonLineWriter {
    /// The columns of [`SolutionWriter::with_columns`] with the same `calibration`.
    pub fn new(calibration: bool) -> Self {
        JsonLineWriter {
            fmt: ryu::Buffer::new(),
            calibration,
        }
    }

    #[inline(always)]
    fn cells(&mut self, cols: &[Column], v: &RowView<'_>, out: &mut Vec<u8>) {
        for c in cols {
            out.push(b'"');
            out.extend_from_slice(c.name.as_bytes());
            out.extend_from_slice(b"\":");
            match c.get {
                Get::Num(f) => {
                    let x = f(v);
                    if x.is_finite() {
                        out.extend_from_slice(self.fmt.format_finite(x).as_bytes());
                    } else {
                        out.extend_from_slice(b"null");
                    }
                }
                Get::Text(f) => {
                    // The text columns hold fixed words (`status`): nothing to escape.
                    out.push(b'"');
                    out.extend_from_slice(f(v).as_bytes());
                    out.push(b'"');
                }
            }
            out.push(b',');
        }
    }

    /// Append row `r` as one line (ending in a newline) to `out`.
    pub fn write(&mut self, r: &OutRow, out: &mut Vec<u8>) {
        let v = RowView::new(r);
        out.push(b'{');
        self.cells(&schema::SOLUTION, &v, out);
        if self.calibration {
            self.cells(&schema::CALIBRATION, &v, out);
        }
        out.pop();
        out.extend_from_slice(b"}\n");
    }
}

/// Read a solution CSV back (for evaluate and report). Any trajectory CSV of the column
/// vocabulary reads (see [`csvfmt::read_trajectory`]).
pub fn read(path: &Path) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    csvfmt::read_trajectory(path).map(|t| (t.rows, t.skipped))
}

/// [`read`] over bytes held in memory.
pub fn read_bytes(bytes: &[u8]) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    csvfmt::read_trajectory_bytes(bytes).map(|t| (t.rows, t.skipped))
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::rotation::euler_from_quat;
    use navfuse_core::units::{DEG, DEG_PER_H};
    use proptest::prelude::*;

    /// The writer as it was before the schema: every value listed by hand, in file order.
    /// The schema-driven writer must give the same bytes.
    fn reference_line(r: &OutRow, cal_columns: bool) -> Vec<u8> {
        let mut line = Vec::new();
        let mut fmt = ryu::Buffer::new();
        let mut num = |line: &mut Vec<u8>, x: f64| {
            if x.is_finite() {
                line.extend_from_slice(fmt.format_finite(x).as_bytes());
            }
            line.push(b',');
        };
        let (roll, pitch, yaw) = euler_from_quat(&r.q_nb);
        num(&mut line, r.t_s);
        num(&mut line, r.lat_rad / DEG);
        num(&mut line, r.lon_rad / DEG);
        num(&mut line, r.height_m);
        for x in r.v_n.iter() {
            num(&mut line, *x);
        }
        for x in [roll, pitch, yaw] {
            num(&mut line, x / DEG);
        }
        for x in r.accel_bias.iter() {
            num(&mut line, *x);
        }
        for x in r.gyro_bias.iter() {
            num(&mut line, *x / DEG_PER_H);
        }
        for x in r.pos_std_m.iter().chain(r.vel_std_mps.iter()) {
            num(&mut line, *x);
        }
        for x in r.att_std_rad.iter() {
            num(&mut line, *x / DEG);
        }
        num(&mut line, r.gnss_pos_test_ratio);
        num(&mut line, r.gnss_vel_test_ratio);
        line.extend_from_slice(r.status.as_bytes());
        line.push(b',');
        for x in r.accel_bias_std.iter() {
            num(&mut line, *x);
        }
        for x in r.gyro_bias_std.iter() {
            num(&mut line, *x / DEG_PER_H);
        }
        if cal_columns {
            let c = &r.cal;
            for x in c.lever_arm_m.iter() {
                num(&mut line, *x);
            }
            num(&mut line, c.gnss_time_offset_s);
            num(&mut line, c.odo_scale);
            num(&mut line, c.baro_offset_m);
            num(&mut line, c.mag_heading_offset_rad / DEG);
            for x in c.lever_arm_std_m.iter() {
                num(&mut line, *x);
            }
            num(&mut line, c.gnss_time_offset_std_s);
            num(&mut line, c.odo_scale_std);
            num(&mut line, c.baro_offset_std_m);
            num(&mut line, c.mag_heading_offset_std_rad / DEG);
        }
        line.pop();
        line.push(b'\n');
        line
    }

    /// A value that is sometimes not finite, sometimes tiny or huge.
    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![
            8 => -1.0e3..1.0e3f64,
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => -1.0e-300..1.0e-300f64,
            1 => any::<f64>(),
        ]
    }

    fn row_from(x: &[f64], angles: [f64; 3], status: &'static str) -> OutRow {
        let v = |k: usize| Vector3::new(x[k], x[k + 1], x[k + 2]);
        OutRow {
            t_s: x[0],
            lat_rad: x[1],
            lon_rad: x[2],
            height_m: x[3],
            v_n: v(4),
            q_nb: navfuse_core::UnitQuaternion::from_euler_angles(angles[0], angles[1], angles[2]),
            accel_bias: v(7),
            gyro_bias: v(10),
            pos_std_m: v(13),
            vel_std_mps: v(16),
            att_std_rad: v(19),
            accel_bias_std: v(22),
            gyro_bias_std: v(25),
            gnss_pos_test_ratio: x[28],
            gnss_vel_test_ratio: x[29],
            status,
            cal: CalOut {
                lever_arm_m: v(30),
                gnss_time_offset_s: x[33],
                odo_scale: x[34],
                baro_offset_m: x[35],
                mag_heading_offset_rad: x[36],
                lever_arm_std_m: v(37),
                gnss_time_offset_std_s: x[40],
                odo_scale_std: x[41],
                baro_offset_std_m: x[42],
                mag_heading_offset_std_rad: x[43],
            },
        }
    }

    fn rows() -> impl Strategy<Value = (OutRow, bool)> {
        (
            proptest::collection::vec(value(), 44),
            [-3.2..3.2f64, -1.6..1.6f64, -3.2..3.2f64],
            prop::sample::select(vec!["aligning", "nominal", "dead_reckoning", "degraded"]),
            any::<bool>(),
        )
            .prop_map(|(x, a, s, cal)| (row_from(&x, a, s), cal))
    }

    proptest! {
        #[test]
        fn csv_rows_are_the_hand_listed_writer_s_bytes((r, cal) in rows()) {
            let mut w = SolutionWriter::with_columns(Vec::new(), cal).expect("header");
            w.write(&r).expect("write");
            w.write(&r).expect("write");
            let bytes = w.finish().expect("finish");
            let header_end = bytes.iter().position(|&b| b == b'\n').expect("header") + 1;
            let line = reference_line(&r, cal);
            prop_assert_eq!(&bytes[header_end..header_end + line.len()], &line[..]);
            prop_assert_eq!(&bytes[header_end + line.len()..], &line[..]);
        }

        /// A JSON line holds the CSV row: the header's names as keys, in order, and each
        /// value the CSV cell's number (`null` for an empty cell) or text.
        #[test]
        fn json_lines_hold_the_csv_row((r, cal) in rows()) {
            let mut w = SolutionWriter::with_columns(Vec::new(), cal).expect("header");
            w.write(&r).expect("write");
            let csv = String::from_utf8(w.finish().expect("finish")).expect("utf-8");
            let mut lines = csv.lines();
            let names: Vec<&str> = lines.next().expect("header").split(',').collect();
            let cells: Vec<&str> = lines.next().expect("row").split(',').collect();
            let mut out = Vec::new();
            let mut j = JsonLineWriter::new(cal);
            j.write(&r, &mut out);
            j.write(&r, &mut out);
            let text = String::from_utf8(out).expect("utf-8");
            prop_assert!(text.ends_with('\n'));
            let json: Vec<&str> = text.lines().collect();
            prop_assert_eq!(json.len(), 2);
            prop_assert_eq!(json[0], json[1]);
            // Parsed by hand (this crate has no JSON parser; the live crate's test parses
            // the same lines with serde_json): `{"k":v,...}`, no commas inside the values.
            let body = json[0].strip_prefix('{').and_then(|b| b.strip_suffix('}'));
            let pairs: Vec<&str> = body.expect("an object").split(',').collect();
            prop_assert_eq!(pairs.len(), names.len());
            for ((pair, name), cell) in pairs.iter().zip(&names).zip(&cells) {
                let (k, v) = pair.split_once(':').expect("key:value");
                prop_assert_eq!(k, format!("\"{name}\""));
                let expected = if cell.is_empty() {
                    "null".to_string()
                } else if *name == "status" {
                    format!("\"{cell}\"")
                } else {
                    cell.to_string()
                };
                prop_assert_eq!(v, expected);
            }
        }
    }

    /// A solution as Parquet, read back as CSV text: the CSV writer's bytes.
    fn parquet_as_csv(rows: &[OutRow], cal: bool) -> (Vec<u8>, Vec<u8>) {
        let mut csv = SolutionWriter::with_columns(Vec::new(), cal).expect("header");
        let mut pq = crate::parquet_table::ParquetSolutionWriter::with_columns(
            tempfile::NamedTempFile::new().expect("temp"),
            cal,
        )
        .expect("schema");
        for r in rows {
            csv.write(r).expect("write");
            pq.write(r).expect("write");
        }
        let file = pq.finish().expect("finish");
        let mut text = Vec::new();
        std::io::Read::read_to_end(
            &mut crate::parquet_table::ParquetAsCsv::open(file.path()).expect("open"),
            &mut text,
        )
        .expect("read");
        (csv.finish().expect("finish"), text)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Parquet holds what the CSV holds: every value to the bit (the shortest round-trip
        /// digits of both match), a non-finite one as a null (an empty cell), the status.
        #[test]
        fn parquet_reads_back_as_the_csv_bytes(rows in proptest::collection::vec(rows(), 1..40)) {
            let cal = rows[0].1;
            let rows: Vec<OutRow> = rows.into_iter().map(|(r, _)| r).collect();
            let (csv, text) = parquet_as_csv(&rows, cal);
            prop_assert_eq!(String::from_utf8_lossy(&text), String::from_utf8_lossy(&csv));
        }
    }

    #[test]
    fn parquet_rows_span_row_groups_and_read_where_a_csv_does() {
        use parquet::file::reader::{FileReader, SerializedFileReader};
        let n = crate::parquet_table::ROW_GROUP_ROWS + 5;
        let statuses = ["aligning", "nominal", "dead_reckoning", "degraded"];
        let rows: Vec<OutRow> = (0..n)
            .map(|k| {
                let x: Vec<f64> = (0..44).map(|j| (k * 44 + j) as f64 * 1e-3 + 0.1).collect();
                let mut r = row_from(&x, [0.1, -0.2, 1.3], statuses[k / 7 % 4]);
                if k % 3 == 0 {
                    r.gnss_pos_test_ratio = f64::NAN; // a null
                }
                r
            })
            .collect();
        let (csv, text) = parquet_as_csv(&rows, false);
        assert!(text == csv, "the Parquet table differs from the CSV");
        // The file: two row groups, the schema's columns, OPTIONAL (nullable for pyarrow).
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("sol.parquet");
        let mut w = SolutionFileWriter::for_path(
            &path,
            std::fs::File::create(&path).expect("create"),
            false,
        )
        .expect("schema");
        assert!(matches!(w, SolutionFileWriter::Parquet(_)));
        for r in &rows {
            w.write(r).expect("write");
        }
        w.finish().expect("finish");
        let reader = SerializedFileReader::new(std::fs::File::open(&path).expect("open"))
            .expect("a Parquet file");
        assert_eq!(reader.metadata().num_row_groups(), 2);
        assert_eq!(reader.metadata().file_metadata().num_rows(), n as i64);
        let descr = reader.metadata().file_metadata().schema_descr_ptr();
        let names: Vec<&str> = descr.columns().iter().map(|c| c.name()).collect();
        assert_eq!(names, COLUMNS);
        assert!(descr.columns().iter().all(|c| c.max_def_level() == 1));
        // Every reader of the column vocabulary takes it as it takes the CSV.
        let csv_path = dir.path().join("sol.csv");
        std::fs::write(&csv_path, &csv).expect("write");
        let (from_pq, skip_pq) = read(&path).expect("read Parquet");
        let (from_csv, skip_csv) = read(&csv_path).expect("read CSV");
        assert_eq!(from_pq.len(), n);
        assert_eq!(format!("{from_pq:?}"), format!("{from_csv:?}"));
        assert_eq!(format!("{skip_pq:?}"), format!("{skip_csv:?}"));
    }

    #[test]
    fn a_cut_or_foreign_parquet_file_is_a_clear_error() {
        let dir = tempfile::tempdir().expect("dir");
        let whole = dir.path().join("whole.parquet");
        let mut w = crate::parquet_table::ParquetSolutionWriter::with_columns(
            std::fs::File::create(&whole).expect("create"),
            false,
        )
        .expect("schema");
        let x: Vec<f64> = (0..44).map(|j| j as f64).collect();
        for _ in 0..100 {
            w.write(&row_from(&x, [0.0; 3], "nominal")).expect("write");
        }
        w.finish().expect("finish");
        let bytes = std::fs::read(&whole).expect("read");
        for cut in [4, 40, bytes.len() / 2, bytes.len() - 3] {
            let p = dir.path().join(format!("cut{cut}.parquet"));
            std::fs::write(&p, &bytes[..cut]).expect("write");
            let e = read(&p).expect_err("a cut file");
            assert!(e.to_string().contains("Parquet"), "{e}");
        }
    }

    #[test]
    fn header_is_the_schema_s_names() {
        for cal in [false, true] {
            let w = SolutionWriter::with_columns(Vec::new(), cal).expect("header");
            let text = String::from_utf8(w.finish().expect("finish")).expect("utf-8");
            let names: Vec<&str> = schema::columns(cal).map(|c| c.name).collect();
            assert_eq!(text, format!("{}\n", names.join(",")));
        }
        assert_eq!(COLUMNS.len() + CAL_COLUMNS.len(), 48);
    }
}
