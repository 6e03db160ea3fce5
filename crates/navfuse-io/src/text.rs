//! Text input: plain or gzip (detected by its magic bytes, not the file name), decompressed on
//! a separate thread so that inflating overlaps parsing.

use crate::error::ReadError;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};

const CHUNK: usize = 256 * 1024;

/// Open a text file, transparently gunzipping it when it starts with the gzip magic.
pub fn open(path: &Path) -> Result<Box<dyn BufRead + Send>, ReadError> {
    let mut f = File::open(path).map_err(|e| ReadError::io(path, e))?;
    let mut magic = [0u8; 2];
    let n = read_fully(&mut f, &mut magic).map_err(|e| ReadError::io(path, e))?;
    let f = File::open(path).map_err(|e| ReadError::io(path, e))?;
    if n == 2 && magic == [0x1f, 0x8b] {
        Ok(Box::new(BufReader::with_capacity(
            CHUNK,
            ThreadedGunzip::spawn(f),
        )))
    } else {
        Ok(Box::new(BufReader::with_capacity(CHUNK, f)))
    }
}

fn read_fully(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// A reader fed by a decompression thread through a small bounded channel (memory stays at a
/// few chunks whatever the file size).
struct ThreadedGunzip {
    rx: Receiver<std::io::Result<Vec<u8>>>,
    buf: Vec<u8>,
    pos: usize,
}

impl ThreadedGunzip {
    fn spawn(f: File) -> Self {
        let (tx, rx) = sync_channel::<std::io::Result<Vec<u8>>>(4);
        std::thread::spawn(move || {
            let mut dec = flate2::read::MultiGzDecoder::new(BufReader::with_capacity(CHUNK, f));
            loop {
                let mut chunk = vec![0u8; CHUNK];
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
                    self.buf = chunk;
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

/// Iterates the lines of a text source, keeping the line number for error messages.
pub struct Lines {
    inner: Box<dyn BufRead + Send>,
    pub line_no: u64,
    buf: Vec<u8>,
}

impl Lines {
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        Ok(Lines {
            inner: open(path)?,
            line_no: 0,
            buf: Vec::with_capacity(256),
        })
    }

    /// The next line (number, text without terminator), or `None` at end of file.
    pub fn next_line(&mut self) -> std::io::Result<Option<(u64, &[u8])>> {
        self.buf.clear();
        if self.inner.read_until(b'\n', &mut self.buf)? == 0 {
            return Ok(None);
        }
        self.line_no += 1;
        while matches!(self.buf.last(), Some(b'\n' | b'\r')) {
            self.buf.pop();
        }
        Ok(Some((self.line_no, &self.buf)))
    }
}

/// Parse whitespace- or comma-separated numbers of one line into `out`; returns how many.
/// Fails on the first field that is not a number.
pub fn parse_fields(line: &[u8], out: &mut [f64]) -> Result<usize, String> {
    let text = std::str::from_utf8(line).map_err(|_| "line is not valid UTF-8".to_string())?;
    let mut n = 0;
    for field in text
        .split(|c: char| c.is_ascii_whitespace() || c == ',')
        .filter(|f| !f.is_empty())
    {
        if n == out.len() {
            return Err(format!("more than {} columns", out.len()));
        }
        out[n] = field
            .parse::<f64>()
            .map_err(|_| format!("column {} is not a number: {field:?}", n + 1))?;
        n += 1;
    }
    Ok(n)
}
