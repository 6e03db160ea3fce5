//! Text input: plain or gzip (detected by its magic bytes, not the file name), decompressed on
//! a separate thread so that inflating overlaps parsing.
//!
//! The hot path of long replays is here: [`Lines`] hands out lines as slices of one reusable
//! buffer (no copy or allocation per line), found with a vectorised newline search, and
//! [`parse_fields`] splits a line on bytes and hands each field to the standard float parser.
//! Decompressed chunks travel in a small ring of recycled buffers, so memory stays at a few
//! chunks whatever the file size.

use crate::error::ReadError;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

const CHUNK: usize = 256 * 1024;

/// Bytes read from input files so far by this process (compressed bytes for gzip files), for
/// a progress bar: a caller that knows its files' sizes gets the fraction done.
static BYTES_READ: AtomicU64 = AtomicU64::new(0);

/// See [`BYTES_READ`].
pub fn bytes_read() -> u64 {
    BYTES_READ.load(Ordering::Relaxed)
}

/// A file whose reads are counted in [`BYTES_READ`].
struct Counted(File);

impl Read for Counted {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.0.read(buf)?;
        BYTES_READ.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}
/// Decompressed chunks in flight between the inflating thread and the reader.
const IN_FLIGHT: usize = 4;

/// Open a text file, transparently gunzipping it when it starts with the gzip magic; a
/// Parquet file reads as the CSV text of its table ([`crate::parquet_table::ParquetAsCsv`]).
pub fn open(path: &Path) -> Result<Box<dyn BufRead + Send>, ReadError> {
    Ok(Box::new(BufReader::with_capacity(
        CHUNK,
        open_unbuffered(path, true)?,
    )))
}

/// [`open`] without the buffer, for readers that keep their own ([`Lines`]). With `threaded`
/// a gzip file is inflated on a thread of its own; without, by the caller (for readers that
/// already run on a thread of their own).
fn open_unbuffered(path: &Path, threaded: bool) -> Result<Box<dyn Read + Send>, ReadError> {
    let mut f = File::open(path).map_err(|e| ReadError::io(path, e))?;
    // Two bytes, then two more only when they may start a Parquet file: a pipe's first bytes
    // are consumed by this look (its producer starts it with a comment line).
    let mut magic = [0u8; 4];
    let mut n = read_fully(&mut f, &mut magic[..2]).map_err(|e| ReadError::io(path, e))?;
    if n == 2 && magic[..2] == crate::parquet_table::MAGIC[..2] {
        n += read_fully(&mut f, &mut magic[2..]).map_err(|e| ReadError::io(path, e))?;
        if n == 4 && &magic == crate::parquet_table::MAGIC {
            // A Parquet table (a solution written as Parquet): read as the CSV of that table.
            return Ok(Box::new(crate::parquet_table::ParquetAsCsv::open(path)?));
        }
    }
    let f = Counted(File::open(path).map_err(|e| ReadError::io(path, e))?);
    if n >= 2 && magic[..2] == [0x1f, 0x8b] {
        if threaded {
            Ok(Box::new(ThreadedGunzip::spawn(f)))
        } else {
            Ok(Box::new(flate2::read::MultiGzDecoder::new(
                BufReader::with_capacity(CHUNK, f),
            )))
        }
    } else {
        Ok(Box::new(f))
    }
}

/// Bytes held in memory as a text source, gunzipped when they start with the gzip magic (the
/// in-memory twin of [`open`], for fuzzing and for callers that already hold the file).
pub fn from_bytes(bytes: &[u8]) -> Box<dyn Read + Send> {
    let cur = std::io::Cursor::new(bytes.to_vec());
    if bytes.starts_with(&[0x1f, 0x8b]) {
        Box::new(flate2::read::MultiGzDecoder::new(cur))
    } else {
        Box::new(cur)
    }
}

fn read_fully(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// A reader fed by a decompression thread through a small bounded channel; emptied chunks go
/// back to the thread for reuse, so the whole file passes through `IN_FLIGHT + 2` buffers.
struct ThreadedGunzip {
    rx: Receiver<std::io::Result<Vec<u8>>>,
    recycle: SyncSender<Vec<u8>>,
    buf: Vec<u8>,
    pos: usize,
}

impl ThreadedGunzip {
    fn spawn(f: impl Read + Send + 'static) -> Self {
        let (tx, rx) = sync_channel::<std::io::Result<Vec<u8>>>(IN_FLIGHT);
        let (recycle, returned) = sync_channel::<Vec<u8>>(IN_FLIGHT + 2);
        std::thread::spawn(move || {
            let mut dec = flate2::read::MultiGzDecoder::new(BufReader::with_capacity(CHUNK, f));
            loop {
                let mut chunk = returned.try_recv().unwrap_or_default();
                chunk.resize(CHUNK, 0);
                match read_fully(&mut dec, &mut chunk) {
                    Ok(0) => break,
                    Ok(n) => {
                        chunk.truncate(n);
                        if tx.send(Ok(chunk)).is_err() {
                            break;
                        }
                    }
                    Err(e) => {
                        let _ = tx.send(Err(e));
                        break;
                    }
                }
            }
        });
        ThreadedGunzip {
            rx,
            recycle,
            buf: Vec::new(),
            pos: 0,
        }
    }
}

impl Read for ThreadedGunzip {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        if self.pos >= self.buf.len() {
            match self.rx.recv() {
                Ok(Ok(chunk)) => {
                    let done = std::mem::replace(&mut self.buf, chunk);
                    // The thread may have finished; then the buffer is simply dropped.
                    let _ = self.recycle.try_send(done);
                    self.pos = 0;
                }
                Ok(Err(e)) => return Err(e),
                Err(_) => return Ok(0),
            }
        }
        let n = out.len().min(self.buf.len() - self.pos);
        out[..n].copy_from_slice(&self.buf[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

/// Iterates the lines of a text source, keeping the line number for error messages. Lines are
/// slices of one internal buffer (it grows only for a line longer than it).
pub struct Lines {
    inner: Box<dyn Read + Send>,
    pub line_no: u64,
    buf: Vec<u8>,
    /// Unconsumed bytes are `buf[start..end]`.
    start: usize,
    end: usize,
    eof: bool,
}

impl Lines {
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        Ok(Self::new(open_unbuffered(path, true)?))
    }

    /// [`Lines::open`] inflating a gzip file on the calling thread.
    pub fn open_inline(path: &Path) -> Result<Self, ReadError> {
        Ok(Self::new(open_unbuffered(path, false)?))
    }

    /// Lines of bytes held in memory (see [`from_bytes`]).
    pub fn from_bytes(bytes: &[u8]) -> Self {
        Self::new(from_bytes(bytes))
    }

    /// Lines of any byte source.
    pub fn new(inner: Box<dyn Read + Send>) -> Self {
        Lines {
            inner,
            line_no: 0,
            buf: vec![0; CHUNK],
            start: 0,
            end: 0,
            eof: false,
        }
    }

    /// The next line (number, text without its `\n` and trailing `\r`s), or `None` at end of
    /// file. The last line needs no terminator.
    pub fn next_line(&mut self) -> std::io::Result<Option<(u64, &[u8])>> {
        let (a, b) = loop {
            let pending = &self.buf[self.start..self.end];
            if let Some(i) = memchr::memchr(b'\n', pending) {
                let line = (self.start, self.start + i);
                self.start += i + 1;
                break line;
            }
            if self.eof {
                if self.start == self.end {
                    return Ok(None);
                }
                let line = (self.start, self.end);
                self.start = self.end;
                break line;
            }
            self.refill()?;
        };
        self.line_no += 1;
        let mut line = &self.buf[a..b];
        while let [rest @ .., b'\r'] = line {
            line = rest;
        }
        Ok(Some((self.line_no, line)))
    }

    /// Move the partial line to the front and read more after it (doubling the buffer when
    /// the partial line fills it).
    fn refill(&mut self) -> std::io::Result<()> {
        if self.start > 0 {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
        if self.end == self.buf.len() {
            self.buf.resize(2 * self.buf.len(), 0);
        }
        loop {
            match self.inner.read(&mut self.buf[self.end..]) {
                Ok(0) => {
                    self.eof = true;
                    return Ok(());
                }
                Ok(n) => {
                    self.end += n;
                    return Ok(());
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }
}

/// Field separators: ASCII whitespace and the comma.
#[inline]
fn is_separator(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b',' | b'\n' | b'\r' | b'\x0c')
}

/// Parse whitespace- or comma-separated numbers of one line into `out`; returns how many.
/// Fails on the first field that is not a number.
pub fn parse_fields(line: &[u8], out: &mut [f64]) -> Result<usize, String> {
    let text = std::str::from_utf8(line).map_err(|_| "line is not valid UTF-8".to_string())?;
    let bytes = text.as_bytes();
    let mut n = 0;
    let mut i = 0;
    loop {
        while i < bytes.len() && is_separator(bytes[i]) {
            i += 1;
        }
        if i == bytes.len() {
            return Ok(n);
        }
        let start = i;
        while i < bytes.len() && !is_separator(bytes[i]) {
            i += 1;
        }
        // Separators are ASCII, so both ends are character boundaries.
        let field = &text[start..i];
        if n == out.len() {
            return Err(format!("more than {} columns", out.len()));
        }
        out[n] = match parse_simple(field.as_bytes()) {
            Some(x) => x,
            None => field
                .parse::<f64>()
                .map_err(|_| format!("column {} is not a number: {field:?}", n + 1))?,
        };
        n += 1;
    }
}

/// Exact powers of ten (every one up to 1e22 is representable).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The common decimal forms `[+-]digits[.digits][(e|E)[+-]digits]` whose significand `w`
/// fits in 53 bits and whose decimal exponent `q` is within +-22: then `w` and `10^|q|` are
/// both exact doubles and one correctly rounded multiplication or division gives the
/// correctly rounded value (Clinger's fast path, which `str::parse` also takes first), so the
/// result is identical to `str::parse`. Anything else returns `None` and goes to
/// `str::parse`.
#[inline]
fn parse_simple(b: &[u8]) -> Option<f64> {
    let mut i = 0;
    let neg = match b.first() {
        Some(b'-') => {
            i = 1;
            true
        }
        Some(b'+') => {
            i = 1;
            false
        }
        _ => false,
    };
    let mut w: u64 = 0;
    let mut digits = 0u32;
    let mut frac = 0i32;
    let int_start = i;
    while let Some(&c) = b.get(i) {
        if !c.is_ascii_digit() {
            break;
        }
        w = w.wrapping_mul(10).wrapping_add(u64::from(c - b'0'));
        digits += u32::from(w != 0);
        i += 1;
    }
    let mut any = i > int_start;
    if b.get(i) == Some(&b'.') {
        i += 1;
        let frac_start = i;
        while let Some(&c) = b.get(i) {
            if !c.is_ascii_digit() {
                break;
            }
            w = w.wrapping_mul(10).wrapping_add(u64::from(c - b'0'));
            digits += u32::from(w != 0);
            i += 1;
        }
        frac = (i - frac_start) as i32;
        any |= i > frac_start;
    }
    // At most 19 significant digits cannot have wrapped; 53 bits for the fast path.
    if !any || digits > 19 || w > 1 << 53 {
        return None;
    }
    let mut q = -frac;
    if let Some(b'e' | b'E') = b.get(i) {
        i += 1;
        let eneg = match b.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let exp_start = i;
        let mut e = 0i32;
        while let Some(&c) = b.get(i) {
            if !c.is_ascii_digit() || i - exp_start >= 4 {
                break;
            }
            e = 10 * e + i32::from(c - b'0');
            i += 1;
        }
        if i == exp_start {
            return None;
        }
        q += if eneg { -e } else { e };
    }
    if i != b.len() || !(-22..=22).contains(&q) {
        return None;
    }
    let m = w as f64;
    let x = if q >= 0 {
        m * POW10[q as usize]
    } else {
        m / POW10[(-q) as usize]
    };
    Some(if neg { -x } else { x })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines_of(bytes: &[u8], buf_len: usize) -> Vec<(u64, Vec<u8>)> {
        let mut l = Lines::new(Box::new(std::io::Cursor::new(bytes.to_vec())));
        l.buf.truncate(buf_len);
        let mut out = Vec::new();
        while let Some((n, line)) = l.next_line().expect("in memory") {
            out.push((n, line.to_vec()));
        }
        out
    }

    /// What `BufRead::read_until` plus trimming gave before: the reference behaviour.
    fn reference(bytes: &[u8]) -> Vec<(u64, Vec<u8>)> {
        let mut r = std::io::Cursor::new(bytes);
        let mut out = Vec::new();
        let mut buf = Vec::new();
        let mut n = 0;
        loop {
            buf.clear();
            if r.read_until(b'\n', &mut buf).expect("in memory") == 0 {
                return out;
            }
            n += 1;
            while matches!(buf.last(), Some(b'\n' | b'\r')) {
                buf.pop();
            }
            out.push((n, buf.clone()));
        }
    }

    #[test]
    fn lines_match_read_until_for_any_buffer_size() {
        let text = b"a b\r\n\nlong line with several fields 1 2 3\r\r\nno terminator".to_vec();
        for len in [1, 2, 3, 5, 8, 64, 1 << 16] {
            assert_eq!(lines_of(&text, len), reference(&text), "buffer {len}");
        }
        assert!(lines_of(b"", 4).is_empty());
        assert_eq!(lines_of(b"\n", 4), vec![(1, vec![])]);
    }

    /// The fast path gives exactly what `str::parse` gives, or defers to it.
    #[test]
    fn simple_floats_parse_exactly_as_std() {
        let fixed = [
            "0",
            "-0",
            "+0",
            "0.0",
            "-0.000000000000e+00",
            "1",
            "1.",
            ".5",
            "-.5",
            "5e-324",
            "456250.009412029",
            "-2.927193297846e-07",
            "7.718089999890e-08",
            "-4.896401839758e-02",
            "30.4447848039",
            "114.4718693113",
            "9007199254740992",
            "9007199254740993",
            "12345678901234567890",
            "1e22",
            "1e23",
            "1e-22",
            "1e-23",
            "123.456e+5",
            "1E5",
            "1e",
            "e5",
            ".",
            "-",
            "+",
            "1e+",
            "1.5e-3x",
            "inf",
            "NaN",
            "0x10",
            "1_0",
            "00000000000000000001e-5",
            "0.0000000000000000000000001",
            "99999999999999999999",
            "1e9999",
            "1e-9999",
        ];
        for f in fixed {
            // Where the fast path declines, std decides.
            if let Some(x) = parse_simple(f.as_bytes()) {
                let y: f64 = f.parse().expect("std accepts what the fast path accepts");
                assert_eq!(x.to_bits(), y.to_bits(), "{f}");
            }
        }
        // A deterministic sweep over the shapes of the data files.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for _ in 0..200_000 {
            let r = next();
            let mant = r % 10_000_000_000_000_000;
            let s = format!("{mant}");
            let point = (next() % (s.len() as u64 + 1)) as usize;
            let e = (next() % 60) as i32 - 30;
            let sign = if r & 1 == 0 { "-" } else { "" };
            let text = match next() % 3 {
                0 => format!("{sign}{}.{}", &s[..point], &s[point..]),
                1 => format!("{sign}{}.{}e{e:+03}", &s[..point], &s[point..]),
                _ => format!("{sign}{s}E{e}"),
            };
            let y: f64 = text.parse().expect("valid decimal");
            if let Some(x) = parse_simple(text.as_bytes()) {
                assert_eq!(x.to_bits(), y.to_bits(), "{text}");
            }
        }
    }

    #[test]
    fn fields_split_on_whitespace_and_commas() {
        let mut v = [0.0; 4];
        assert_eq!(parse_fields(b"  1.5,\t-2e-3 , 7 ", &mut v), Ok(3));
        assert_eq!(v[..3], [1.5, -2e-3, 7.0]);
        assert_eq!(
            parse_fields(b"1 2 x", &mut v),
            Err("column 3 is not a number: \"x\"".to_string())
        );
        assert_eq!(
            parse_fields(b"1 2 3 4 5", &mut v),
            Err("more than 4 columns".to_string())
        );
        assert_eq!(
            parse_fields(b"1 \xff", &mut v),
            Err("line is not valid UTF-8".to_string())
        );
        assert_eq!(parse_fields(b"", &mut v), Ok(0));
    }
}
