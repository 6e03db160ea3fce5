//! The batch summary table (issue 21): one row per log of a batch replay, written as CSV and
//! as Parquet by `navfuse replay LOG... --out-dir DIR` (`DIR/summary.csv`,
//! `DIR/summary.parquet`), with the same columns, units and types as the Python fleet's
//! `summary.parquet` (`navfuse.fleet`), so that the two paths can be compared row for row.
//!
//! A log that failed is a row with its error and empty (null) figures: a batch never loses a
//! log. Columns (units in the names):
//!
//! | column | type | meaning |
//! |---|---|---|
//! | `log` | text | the log's path as given |
//! | `duration_s` | float | time from the first to the last solution row (s) |
//! | `imu_samples` | integer | IMU samples used |
//! | `gnss_used` | integer | GNSS position updates applied |
//! | `gnss_rejected` | integer | GNSS position updates rejected by the gate |
//! | `gnss_resets` | integer | resets of position/velocity to GNSS after rejections |
//! | `covariance_resets` | integer | covariance resets (numerical failure recovered) |
//! | `vs_onboard_m` | float | horizontal RMS against the autopilot's own estimate (m); empty when the log has none |
//! | `warnings` | text | the replay's warnings joined by `; ` (a cut log, skipped bytes) |
//! | `error` | text | why the log failed; empty when it replayed |
//! | `solution` | text | the solution file written for the log; empty when it failed |
//!
//! In the CSV an empty cell is a null; floats are written in Rust's shortest round-trip form,
//! so a value read back is the value written, to the bit. The Parquet file is flat (one row
//! group, optional columns: BYTE_ARRAY/UTF8, INT64, DOUBLE), uncompressed: the low-level
//! column writer of the `parquet` crate, without arrow (a table of one row per log needs no
//! columnar engine, and arrow would add minutes of cold compile).

use crate::parquet_table::parquet_err;
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;

/// The table's columns, in order (the Python fleet's `navfuse.fleet.COLUMNS`).
pub const COLUMNS: [&str; 11] = [
    "log",
    "duration_s",
    "imu_samples",
    "gnss_used",
    "gnss_rejected",
    "gnss_resets",
    "covariance_resets",
    "vs_onboard_m",
    "warnings",
    "error",
    "solution",
];

/// The figures of a log that replayed.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchFigures {
    pub duration_s: f64,
    pub imu_samples: u64,
    pub gnss_used: u64,
    pub gnss_rejected: u64,
    pub gnss_resets: u64,
    pub covariance_resets: u64,
    /// None when the log carries no onboard estimate to compare with.
    pub vs_onboard_m: Option<f64>,
    pub warnings: Vec<String>,
    pub solution: String,
}

impl BatchFigures {
    /// The warnings cell: the warnings joined by `; `.
    pub fn warnings_text(&self) -> String {
        self.warnings.join("; ")
    }
}

/// One row: a log and what became of it.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchSummaryRow {
    pub log: String,
    /// The figures, or the error (the message as the CLI prints it).
    pub result: Result<BatchFigures, String>,
}

/// One cell, typed as its column.
enum Cell {
    Text(Option<String>),
    Int(Option<u64>),
    Float(Option<f64>),
}

impl BatchSummaryRow {
    /// The row's cells in [`COLUMNS`] order. A failed log's warnings are an empty text (as
    /// the fleet's), its figures and solution nulls.
    fn cells(&self) -> [Cell; 11] {
        let f = self.result.as_ref().ok();
        [
            Cell::Text(Some(self.log.clone())),
            Cell::Float(f.map(|f| f.duration_s)),
            Cell::Int(f.map(|f| f.imu_samples)),
            Cell::Int(f.map(|f| f.gnss_used)),
            Cell::Int(f.map(|f| f.gnss_rejected)),
            Cell::Int(f.map(|f| f.gnss_resets)),
            Cell::Int(f.map(|f| f.covariance_resets)),
            Cell::Float(f.and_then(|f| f.vs_onboard_m)),
            Cell::Text(Some(f.map(BatchFigures::warnings_text).unwrap_or_default())),
            Cell::Text(self.result.as_ref().err().cloned()),
            Cell::Text(f.map(|f| f.solution.clone())),
        ]
    }
}

/// The table as CSV (a header of [`COLUMNS`], one record per row, nulls as empty cells).
pub fn write_csv<W: Write>(out: W, rows: &[BatchSummaryRow]) -> std::io::Result<W> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(COLUMNS)?;
    for r in rows {
        let cells = r.cells().map(|c| match c {
            Cell::Text(t) => t.unwrap_or_default(),
            Cell::Int(i) => i.map(|i| i.to_string()).unwrap_or_default(),
            // Display is the shortest form that parses back to the same f64.
            Cell::Float(x) => x.map(|x| x.to_string()).unwrap_or_default(),
        });
        w.write_record(&cells)?;
    }
    w.into_inner().map_err(|e| e.into_error())
}

/// The Parquet physical type of each column, in [`COLUMNS`] order.
const PARQUET_TYPES: [&str; 11] = [
    "BYTE_ARRAY",
    "DOUBLE",
    "INT64",
    "INT64",
    "INT64",
    "INT64",
    "INT64",
    "DOUBLE",
    "BYTE_ARRAY",
    "BYTE_ARRAY",
    "BYTE_ARRAY",
];

/// The Parquet schema: every column optional (a failed log's row holds nulls), text as UTF8.
fn parquet_schema() -> String {
    let mut s = String::from("message navfuse_batch_summary {\n");
    for (name, ty) in COLUMNS.iter().zip(PARQUET_TYPES) {
        let utf8 = if ty == "BYTE_ARRAY" { " (UTF8)" } else { "" };
        s.push_str(&format!("  OPTIONAL {ty} {name}{utf8};\n"));
    }
    s.push('}');
    s
}

/// The table as Parquet (one row group).
pub fn write_parquet<W: Write + Send>(out: W, rows: &[BatchSummaryRow]) -> std::io::Result<W> {
    let schema = Arc::new(
        parquet::schema::parser::parse_message_type(&parquet_schema()).map_err(parquet_err)?,
    );
    let props = Arc::new(WriterProperties::builder().build());
    let mut file = SerializedFileWriter::new(out, schema, props).map_err(parquet_err)?;
    let table: Vec<[Cell; 11]> = rows.iter().map(BatchSummaryRow::cells).collect();
    let mut group = file.next_row_group().map_err(parquet_err)?;
    for k in 0..COLUMNS.len() {
        let Some(mut col) = group.next_column().map_err(parquet_err)? else {
            return Err(std::io::Error::other(
                "the Parquet schema has fewer columns than the table",
            ));
        };
        // Definition level 1 is a value, 0 a null; the values hold only the non-null ones.
        let mut defs = Vec::with_capacity(table.len());
        let (mut texts, mut ints, mut floats) = (Vec::new(), Vec::new(), Vec::new());
        for row in &table {
            let present = match &row[k] {
                Cell::Text(t) => t.as_deref().map(|t| texts.push(ByteArray::from(t))),
                Cell::Int(i) => i.map(|i| ints.push(i64::try_from(i).unwrap_or(i64::MAX))),
                Cell::Float(x) => x.map(|x| floats.push(x)),
            };
            defs.push(i16::from(present.is_some()));
        }
        match PARQUET_TYPES[k] {
            "BYTE_ARRAY" => col
                .typed::<ByteArrayType>()
                .write_batch(&texts, Some(&defs), None),
            "INT64" => col
                .typed::<Int64Type>()
                .write_batch(&ints, Some(&defs), None),
            _ => col
                .typed::<DoubleType>()
                .write_batch(&floats, Some(&defs), None),
        }
        .map_err(parquet_err)?;
        col.close().map_err(parquet_err)?;
    }
    group.close().map_err(parquet_err)?;
    file.into_inner().map_err(parquet_err)
}

/// Both tables into `dir`: `summary.csv` and `summary.parquet` (see [`TABLE_STEM`]).
pub fn write_tables(dir: &Path, rows: &[BatchSummaryRow]) -> std::io::Result<()> {
    let file = |ext: &str| {
        let p = dir.join(format!("{TABLE_STEM}.{ext}"));
        std::fs::File::create(&p)
            .map(std::io::BufWriter::new)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", p.display())))
    };
    write_csv(file("csv")?, rows)?.flush()?;
    write_parquet(file("parquet")?, rows)?.flush()?;
    Ok(())
}

/// The tables' file stem in a batch's output directory. A log of that name would have its
/// solution written over by the table: the batch refuses that log (its row says why).
pub const TABLE_STEM: &str = "summary";

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::{Field, RowAccessor};

    fn rows() -> Vec<BatchSummaryRow> {
        vec![
            BatchSummaryRow {
                log: "a/one.ulg".into(),
                result: Ok(BatchFigures {
                    duration_s: 31.123456789012345,
                    imu_samples: 7750,
                    gnss_used: 590,
                    gnss_rejected: 2,
                    gnss_resets: 0,
                    covariance_resets: 1,
                    vs_onboard_m: Some(0.1 + 0.2),
                    warnings: vec!["the log is cut".into(), "12 bytes, skipped".into()],
                    solution: "out/one.csv".into(),
                }),
            },
            BatchSummaryRow {
                log: "b/no-onboard, \"quoted\".tlog".into(),
                result: Ok(BatchFigures {
                    duration_s: 1e-3,
                    imu_samples: 3,
                    gnss_used: 0,
                    gnss_rejected: 0,
                    gnss_resets: 0,
                    covariance_resets: 0,
                    vs_onboard_m: None,
                    warnings: vec![],
                    solution: "out/two.csv".into(),
                }),
            },
            BatchSummaryRow {
                log: "c/corrupt.ulg".into(),
                result: Err("c/corrupt.ulg: not a ULog file".into()),
            },
        ]
    }

    #[test]
    fn csv_holds_every_value_to_the_bit_and_nulls_as_empty_cells() {
        let bytes = write_csv(Vec::new(), &rows()).unwrap();
        let mut r = csv::Reader::from_reader(&bytes[..]);
        assert_eq!(r.headers().unwrap().iter().collect::<Vec<_>>(), COLUMNS);
        let recs: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        assert_eq!(recs.len(), 3);
        assert_eq!(&recs[0][0], "a/one.ulg");
        assert_eq!(recs[0][1].parse::<f64>().unwrap(), 31.123456789012345);
        assert_eq!(recs[0][7].parse::<f64>().unwrap(), 0.1 + 0.2);
        assert_eq!(&recs[0][8], "the log is cut; 12 bytes, skipped");
        assert_eq!(&recs[1][0], "b/no-onboard, \"quoted\".tlog");
        assert_eq!(&recs[1][7], "");
        assert_eq!(&recs[2][9], "c/corrupt.ulg: not a ULog file");
        assert!((1..=8).all(|k| recs[2][k].is_empty()));
        assert_eq!(&recs[2][10], "");
    }

    #[test]
    fn parquet_reads_back_with_its_types_and_nulls() {
        let mut file = tempfile::tempfile().unwrap();
        write_parquet(&mut file, &rows()).unwrap();
        let reader = SerializedFileReader::new(file).unwrap();
        let fields = reader.metadata().file_metadata().schema().get_fields();
        let names: Vec<&str> = fields.iter().map(|f| f.name()).collect();
        assert_eq!(names, COLUMNS);
        let got: Vec<_> = reader
            .get_row_iter(None)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert_eq!(got.len(), 3);
        assert_eq!(got[0].get_string(0).unwrap(), "a/one.ulg");
        assert_eq!(got[0].get_double(1).unwrap(), 31.123456789012345);
        assert_eq!(got[0].get_long(2).unwrap(), 7750);
        assert_eq!(got[0].get_long(6).unwrap(), 1);
        assert_eq!(got[0].get_double(7).unwrap(), 0.1 + 0.2);
        assert_eq!(got[1].get_column_iter().nth(7).unwrap().1, &Field::Null);
        assert_eq!(got[2].get_string(8).unwrap(), "");
        assert_eq!(
            got[2].get_string(9).unwrap(),
            "c/corrupt.ulg: not a ULog file"
        );
        let nulls = got[2]
            .get_column_iter()
            .filter(|(_, f)| **f == Field::Null)
            .count();
        assert_eq!(nulls, 8, "{:?}", got[2]);
    }
}
