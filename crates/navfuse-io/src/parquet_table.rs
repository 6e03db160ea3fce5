//! Solutions as Parquet, and flat Parquet tables read back as CSV text.
//!
//! [`ParquetSolutionWriter`] writes what [`crate::solution::SolutionWriter`] writes, as a
//! Parquet file (`navfuse replay ... --out FILE.parquet`, and each solution of the Python
//! fleet): the columns of [`crate::schema`] in the CSV's order, numbers as DOUBLE and the
//! status as UTF8 text, every column optional. A cell the CSV leaves empty (a non-finite
//! value) is a null, so pyarrow and pandas read the same table from either file, to the bit.
//! The rows come one at a time: they are held per column up to [`ROW_GROUP_ROWS`] and then
//! written as a row group, so memory stays bounded on a long log. Like the batch table, it
//! uses the low-level column writer of the `parquet` crate (no arrow), uncompressed: doubles
//! of a filter's state barely compress, and every reader takes an uncompressed file.
//!
//! [`ParquetAsCsv`] reads any flat Parquet table (numbers, booleans, text; uncompressed,
//! snappy, LZ4 or gzip) as the CSV text of the same table, one row group at a time:
//! [`crate::text::open`] hands it to every CSV reader of the column vocabulary, so a Parquet
//! solution, truth or reference reads wherever a CSV does.

use crate::error::ReadError;
use crate::schema::{self, Get, RowView};
use crate::solution::OutRow;
use parquet::basic::Type as Physical;
use parquet::column::reader::ColumnReader;
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType};
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::ColumnPath;
use std::fs::File;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Rows per row group: 32,768 rows of the 48 columns are about 16 MB held before a write.
pub const ROW_GROUP_ROWS: usize = 1 << 15;

/// The four bytes a Parquet file starts (and ends) with.
pub const MAGIC: &[u8; 4] = b"PAR1";

/// Whether `path` names a Parquet file by its extension (`.parquet`, any case): the solution
/// writers choose the format by it.
pub fn is_parquet_path(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("parquet"))
}

pub(crate) fn parquet_err(e: parquet::errors::ParquetError) -> std::io::Error {
    std::io::Error::other(format!("writing Parquet: {e}"))
}

/// One column's values for the row group being filled: the non-null values and the
/// definition level of every row (1 a value, 0 a null).
#[derive(Default)]
struct ColumnBuf {
    nums: Vec<f64>,
    texts: Vec<ByteArray>,
    defs: Vec<i16>,
}

/// Solution rows as Parquet (see the module's documentation).
pub struct ParquetSolutionWriter<W: Write + Send> {
    file: SerializedFileWriter<W>,
    calibration: bool,
    bufs: Vec<ColumnBuf>,
    rows: usize,
    /// The last status word and its bytes: a status repeats for thousands of rows, and a
    /// `ByteArray` clone shares its bytes instead of copying them.
    status: Option<(&'static str, ByteArray)>,
}

impl<W: Write + Send> ParquetSolutionWriter<W> {
    /// The documented columns, plus [`crate::solution::CAL_COLUMNS`] when `calibration` is set.
    pub fn with_columns(out: W, calibration: bool) -> std::io::Result<Self> {
        let mut message = String::from("message navfuse_solution {\n");
        for c in schema::columns(calibration) {
            match c.get {
                Get::Num(_) => message.push_str(&format!("  OPTIONAL DOUBLE {};\n", c.name)),
                Get::Text(_) => {
                    message.push_str(&format!("  OPTIONAL BYTE_ARRAY {} (UTF8);\n", c.name))
                }
            }
        }
        message.push('}');
        let schema =
            Arc::new(parquet::schema::parser::parse_message_type(&message).map_err(parquet_err)?);
        // Dictionaries only for the status (a handful of words): on the numbers they cost a
        // hash per value and rarely pay, filter states being all distinct.
        let mut props = WriterProperties::builder()
            .set_dictionary_enabled(false)
            .set_statistics_enabled(EnabledStatistics::Chunk);
        for c in schema::columns(calibration) {
            if matches!(c.get, Get::Text(_)) {
                props = props.set_column_dictionary_enabled(ColumnPath::from(c.name), true);
            }
        }
        let file =
            SerializedFileWriter::new(out, schema, Arc::new(props.build())).map_err(parquet_err)?;
        let n = schema::columns(calibration).count();
        Ok(ParquetSolutionWriter {
            file,
            calibration,
            bufs: (0..n).map(|_| ColumnBuf::default()).collect(),
            rows: 0,
            status: None,
        })
    }

    pub fn write(&mut self, r: &OutRow) -> std::io::Result<()> {
        let v = RowView::new(r);
        for (c, buf) in schema::columns(self.calibration).zip(&mut self.bufs) {
            match c.get {
                Get::Num(f) => {
                    let x = f(&v);
                    if x.is_finite() {
                        buf.nums.push(x);
                    }
                    buf.defs.push(i16::from(x.is_finite()));
                }
                Get::Text(f) => {
                    let word = f(&v);
                    let bytes = match &self.status {
                        Some((w, b)) if *w == word => b.clone(),
                        _ => {
                            let b = ByteArray::from(word);
                            self.status = Some((word, b.clone()));
                            b
                        }
                    };
                    buf.texts.push(bytes);
                    buf.defs.push(1);
                }
            }
        }
        self.rows += 1;
        if self.rows == ROW_GROUP_ROWS {
            self.write_group()?;
        }
        Ok(())
    }

    /// The rows held so far as one row group.
    fn write_group(&mut self) -> std::io::Result<()> {
        if self.rows == 0 {
            return Ok(());
        }
        let mut group = self.file.next_row_group().map_err(parquet_err)?;
        for (c, buf) in schema::columns(self.calibration).zip(&mut self.bufs) {
            let Some(mut col) = group.next_column().map_err(parquet_err)? else {
                return Err(std::io::Error::other(
                    "the Parquet schema has fewer columns than the solution",
                ));
            };
            match c.get {
                Get::Num(_) => {
                    col.typed::<DoubleType>()
                        .write_batch(&buf.nums, Some(&buf.defs), None)
                }
                Get::Text(_) => {
                    col.typed::<ByteArrayType>()
                        .write_batch(&buf.texts, Some(&buf.defs), None)
                }
            }
            .map_err(parquet_err)?;
            col.close().map_err(parquet_err)?;
            buf.nums.clear();
            buf.texts.clear();
            buf.defs.clear();
        }
        group.close().map_err(parquet_err)?;
        self.rows = 0;
        Ok(())
    }

    /// The last row group and the footer; the destination back.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.write_group()?;
        self.file.into_inner().map_err(parquet_err)
    }
}

/// One column of a row group as read.
enum Cells {
    F64(Vec<f64>),
    F32(Vec<f32>),
    I64(Vec<i64>),
    I32(Vec<i32>),
    Bool(Vec<bool>),
    Text(Vec<ByteArray>),
}

/// A flat Parquet table as CSV text (see the module's documentation): the header row, then
/// each row group's rows. A null is an empty cell; a number is written in its shortest
/// round-trip form (reads back to the same value); text is quoted when it must be.
pub struct ParquetAsCsv {
    path: PathBuf,
    reader: SerializedFileReader<File>,
    next_group: usize,
    header_done: bool,
    text: Vec<u8>,
    pos: usize,
}

impl ParquetAsCsv {
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let file = File::open(path).map_err(|e| ReadError::io(path, e))?;
        let reader = SerializedFileReader::new(file).map_err(|e| format_err(path, e))?;
        let schema = reader.metadata().file_metadata().schema_descr_ptr();
        for c in schema.columns() {
            if c.max_rep_level() > 0 || c.path().parts().len() > 1 {
                return Err(ReadError::Format {
                    path: path.to_path_buf(),
                    msg: format!(
                        "Parquet column {} is nested; only flat tables are read",
                        c.path()
                    ),
                });
            }
            if matches!(
                c.physical_type(),
                Physical::INT96 | Physical::FIXED_LEN_BYTE_ARRAY
            ) {
                return Err(ReadError::Format {
                    path: path.to_path_buf(),
                    msg: format!(
                        "Parquet column {} is {:?}; numbers, booleans and text are read",
                        c.name(),
                        c.physical_type()
                    ),
                });
            }
        }
        Ok(ParquetAsCsv {
            path: path.to_path_buf(),
            reader,
            next_group: 0,
            header_done: false,
            text: Vec::new(),
            pos: 0,
        })
    }

    /// The next piece of text (the header, or one row group); false at the end.
    fn fill(&mut self) -> Result<bool, ReadError> {
        self.text.clear();
        self.pos = 0;
        let meta = self.reader.metadata();
        let schema = meta.file_metadata().schema_descr();
        if !self.header_done {
            self.header_done = true;
            let names: Vec<String> = schema.columns().iter().map(|c| quote(c.name())).collect();
            self.text.extend_from_slice(names.join(",").as_bytes());
            self.text.push(b'\n');
            return Ok(true);
        }
        if self.next_group >= meta.num_row_groups() {
            return Ok(false);
        }
        let k = self.next_group;
        self.next_group += 1;
        let rows = usize::try_from(meta.row_group(k).num_rows()).unwrap_or(0);
        let group = self
            .reader
            .get_row_group(k)
            .map_err(|e| format_err(&self.path, e))?;
        let mut cols = Vec::with_capacity(schema.num_columns());
        for j in 0..schema.num_columns() {
            let optional = schema.column(j).max_def_level() > 0;
            let reader = group
                .get_column_reader(j)
                .map_err(|e| format_err(&self.path, e))?;
            let (defs, cells) =
                read_column(reader, rows, optional).map_err(|e| format_err(&self.path, e))?;
            cols.push((defs, cells, 0usize));
        }
        let mut fmt = ryu::Buffer::new();
        for row in 0..rows {
            for (j, (defs, cells, next)) in cols.iter_mut().enumerate() {
                if j > 0 {
                    self.text.push(b',');
                }
                if defs.as_ref().is_some_and(|d| d.get(row) != Some(&1)) {
                    continue;
                }
                let i = *next;
                *next += 1;
                cell(&mut self.text, cells, i, &mut fmt);
            }
            self.text.push(b'\n');
        }
        Ok(true)
    }
}

/// Every value of one column chunk: its definition levels (optional columns) and values.
fn read_column(
    reader: ColumnReader,
    rows: usize,
    optional: bool,
) -> parquet::errors::Result<(Option<Vec<i16>>, Cells)> {
    macro_rules! all {
        ($r:expr, $variant:ident) => {{
            let mut r = $r;
            let (mut defs, mut values) = (Vec::new(), Vec::new());
            let mut got = 0;
            while got < rows {
                let (n, _, _) =
                    r.read_records(rows - got, optional.then_some(&mut defs), None, &mut values)?;
                if n == 0 {
                    return Err(parquet::errors::ParquetError::General(format!(
                        "a row group holds {got} of its {rows} rows"
                    )));
                }
                got += n;
            }
            (optional.then_some(defs), Cells::$variant(values))
        }};
    }
    Ok(match reader {
        ColumnReader::DoubleColumnReader(r) => all!(r, F64),
        ColumnReader::FloatColumnReader(r) => all!(r, F32),
        ColumnReader::Int64ColumnReader(r) => all!(r, I64),
        ColumnReader::Int32ColumnReader(r) => all!(r, I32),
        ColumnReader::BoolColumnReader(r) => all!(r, Bool),
        ColumnReader::ByteArrayColumnReader(r) => all!(r, Text),
        _ => {
            return Err(parquet::errors::ParquetError::General(
                "a column of a type that is not read".into(),
            ))
        }
    })
}

/// Value `i` of a column as a CSV cell.
fn cell(out: &mut Vec<u8>, cells: &Cells, i: usize, fmt: &mut ryu::Buffer) {
    let mut float = |x: f64| {
        if x.is_finite() {
            out.extend_from_slice(fmt.format_finite(x).as_bytes());
        }
    };
    match cells {
        Cells::F64(v) => v.get(i).copied().map_or((), &mut float),
        Cells::F32(v) => v.get(i).map_or((), |x| float(f64::from(*x))),
        Cells::I64(v) => v
            .get(i)
            .map_or((), |x| out.extend_from_slice(x.to_string().as_bytes())),
        Cells::I32(v) => v
            .get(i)
            .map_or((), |x| out.extend_from_slice(x.to_string().as_bytes())),
        Cells::Bool(v) => v.get(i).map_or((), |x| {
            out.extend_from_slice(if *x { b"true" } else { b"false" })
        }),
        Cells::Text(v) => v.get(i).map_or((), |x| {
            out.extend_from_slice(quote(&String::from_utf8_lossy(x.data())).as_bytes())
        }),
    }
}

/// A CSV cell's text, quoted when it holds a comma, a quote, a line break or a `#` first
/// (the readers take a leading `#` for a comment line).
fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) || s.starts_with('#') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn format_err(path: &Path, e: parquet::errors::ParquetError) -> ReadError {
    let mut msg = format!("reading Parquet: {e}");
    if msg.contains("Disabled feature") {
        msg.push_str(
            " (the file's compression codec: navfuse reads uncompressed, snappy, LZ4 and \
             gzip Parquet; write it with one of those, e.g. compression=\"snappy\")",
        );
    }
    ReadError::Format {
        path: path.to_path_buf(),
        msg,
    }
}

impl Read for ParquetAsCsv {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        while self.pos == self.text.len() {
            if !self.fill().map_err(std::io::Error::other)? {
                return Ok(0);
            }
        }
        let n = buf.len().min(self.text.len() - self.pos);
        buf[..n].copy_from_slice(&self.text[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::basic::{Compression, GzipLevel};

    /// A two-column table written with `codec`, read back as CSV text.
    fn round_trip(codec: Compression) -> String {
        let schema = Arc::new(
            parquet::schema::parser::parse_message_type(
                "message t { OPTIONAL DOUBLE time_s; REQUIRED BYTE_ARRAY name (UTF8); }",
            )
            .expect("schema"),
        );
        let props = WriterProperties::builder().set_compression(codec).build();
        let file = tempfile::NamedTempFile::new().expect("temp");
        let mut w = SerializedFileWriter::new(file.reopen().expect("reopen"), schema, props.into())
            .expect("writer");
        let mut group = w.next_row_group().expect("group");
        let mut col = group.next_column().expect("column").expect("time_s");
        col.typed::<DoubleType>()
            .write_batch(&[0.5, 1e-300], Some(&[1, 0, 1]), None)
            .expect("write");
        col.close().expect("close");
        let mut col = group.next_column().expect("column").expect("name");
        let names: Vec<ByteArray> = ["a", "b,\"c\"", "#d"].map(ByteArray::from).to_vec();
        col.typed::<ByteArrayType>()
            .write_batch(&names, None, None)
            .expect("write");
        col.close().expect("close");
        group.close().expect("group");
        w.close().expect("footer");
        let mut text = String::new();
        ParquetAsCsv::open(file.path())
            .expect("open")
            .read_to_string(&mut text)
            .expect("read");
        text
    }

    /// What pandas, pyarrow, polars and DuckDB write by default reads as navfuse's own
    /// uncompressed file does; a null is an empty cell, text is quoted where it must be.
    #[test]
    fn compressed_tables_read_as_uncompressed_ones() {
        let want = "time_s,name\n0.5,a\n,\"b,\"\"c\"\"\"\n1e-300,\"#d\"\n";
        assert_eq!(round_trip(Compression::UNCOMPRESSED), want);
        for codec in [
            Compression::SNAPPY,
            Compression::LZ4_RAW,
            Compression::GZIP(GzipLevel::default()),
        ] {
            assert_eq!(round_trip(codec), want, "{codec:?}");
        }
    }
}
