//! A serial port as a line source: open (and reopen with backoff), read with a short timeout,
//! cut lines, decode, count what does not decode.

use crate::{LiveError, Source};
use navfuse_core::Sample;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Longest line kept (bytes); a longer one is corrupt (NMEA allows 82).
pub const MAX_LINE: usize = 512;
/// Port read timeout, which is also the longest `poll` waits.
pub const READ_TIMEOUT: Duration = Duration::from_millis(100);
const BACKOFF_MIN: Duration = Duration::from_millis(100);
const BACKOFF_MAX: Duration = Duration::from_secs(2);

/// One line of text -> at most one sample. `Err(())` marks the line corrupt (the caller only
/// counts it, so there is nothing more to say).
#[allow(clippy::result_unit_err)]
pub trait LineDecoder: Send {
    fn decode(&mut self, line: &str) -> Result<Option<Sample>, ()>;
    /// A start-of-sentence byte: a line is cut at its last occurrence and the bytes before it
    /// counted as corrupt (junk glued in front of a sentence). 0 = none.
    fn start(&self) -> u8 {
        0
    }
    /// End of stream: anything still assembling.
    fn finish(&mut self) -> Option<Sample> {
        None
    }
}

/// A source's running counters.
#[derive(Debug, Default)]
pub struct Counters {
    pub bytes: AtomicU64,
    pub lines: AtomicU64,
    pub samples: AtomicU64,
    /// Lines that did not decode (bad checksum, wrong field count, not numbers...).
    pub bad_lines: AtomicU64,
    /// Bytes skipped: bad lines, junk before a start byte, over-long lines, cut lines.
    pub corrupt_bytes: AtomicU64,
    /// Successful opens after the first (the port had closed).
    pub reopens: AtomicU64,
    pub open_failures: AtomicU64,
}

/// A plain copy of [`Counters`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CounterValues {
    pub bytes: u64,
    pub lines: u64,
    pub samples: u64,
    pub bad_lines: u64,
    pub corrupt_bytes: u64,
    pub reopens: u64,
    pub open_failures: u64,
}

impl Counters {
    pub fn get(&self) -> CounterValues {
        CounterValues {
            bytes: self.bytes.load(Relaxed),
            lines: self.lines.load(Relaxed),
            samples: self.samples.load(Relaxed),
            bad_lines: self.bad_lines.load(Relaxed),
            corrupt_bytes: self.corrupt_bytes.load(Relaxed),
            reopens: self.reopens.load(Relaxed),
            open_failures: self.open_failures.load(Relaxed),
        }
    }
}

/// A serial port (or pty) read as lines through a [`LineDecoder`].
pub struct SerialSource<D> {
    name: String,
    path: String,
    baud: u32,
    decoder: D,
    port: Option<Box<dyn serialport::SerialPort>>,
    opened_once: bool,
    next_try: Instant,
    backoff: Duration,
    line: Vec<u8>,
    overlong: bool,
    ready: VecDeque<Sample>,
    buf: Vec<u8>,
    counters: Arc<Counters>,
    /// The last open/read error, for messages.
    pub last_error: Option<String>,
}

impl<D: LineDecoder> SerialSource<D> {
    pub fn new(name: &str, path: &str, baud: u32, decoder: D) -> Self {
        SerialSource {
            name: name.to_string(),
            path: path.to_string(),
            baud,
            decoder,
            port: None,
            opened_once: false,
            next_try: Instant::now(),
            backoff: BACKOFF_MIN,
            line: Vec::with_capacity(MAX_LINE),
            overlong: false,
            ready: VecDeque::new(),
            buf: vec![0; 4096],
            counters: Arc::new(Counters::default()),
            last_error: None,
        }
    }

    fn try_open(&mut self) {
        let now = Instant::now();
        if now < self.next_try {
            std::thread::sleep((self.next_try - now).min(READ_TIMEOUT));
            return;
        }
        match serialport::new(&self.path, self.baud)
            .timeout(READ_TIMEOUT)
            .open()
        {
            Ok(p) => {
                if self.opened_once {
                    self.counters.reopens.fetch_add(1, Relaxed);
                }
                self.opened_once = true;
                self.backoff = BACKOFF_MIN;
                self.port = Some(p);
            }
            Err(e) => {
                self.counters.open_failures.fetch_add(1, Relaxed);
                self.last_error = Some(e.to_string());
                self.next_try = now + self.backoff;
                self.backoff = (self.backoff * 2).min(BACKOFF_MAX);
            }
        }
    }

    fn closed(&mut self, why: String) {
        self.port = None;
        self.last_error = Some(why);
        self.corrupt(self.line.len());
        self.line.clear();
        self.overlong = false;
        self.next_try = Instant::now() + self.backoff;
    }

    fn corrupt(&self, n: usize) {
        self.counters.corrupt_bytes.fetch_add(n as u64, Relaxed);
    }

    /// Feed received bytes (public so decoders can be driven without a port).
    pub fn feed(&mut self, bytes: &[u8]) {
        self.counters.bytes.fetch_add(bytes.len() as u64, Relaxed);
        for &b in bytes {
            if b == b'\n' {
                if self.overlong {
                    self.corrupt(self.line.len() + 1);
                    self.counters.bad_lines.fetch_add(1, Relaxed);
                } else {
                    self.line_done();
                }
                self.line.clear();
                self.overlong = false;
            } else if self.line.len() < MAX_LINE {
                self.line.push(b);
            } else {
                self.overlong = true;
                self.corrupt(1);
            }
        }
    }

    fn line_done(&mut self) {
        let mut line = std::mem::take(&mut self.line);
        while line.last() == Some(&b'\r') {
            line.pop();
        }
        let start = self.decoder.start();
        let mut body: &[u8] = &line;
        if start != 0 {
            match line.iter().rposition(|&b| b == start) {
                Some(i) => {
                    self.corrupt(i);
                    body = &line[i..];
                }
                None => {
                    if !line.is_empty() {
                        self.corrupt(line.len());
                        self.counters.bad_lines.fetch_add(1, Relaxed);
                    }
                    self.line = line;
                    return;
                }
            }
        }
        if !body.is_empty() {
            self.counters.lines.fetch_add(1, Relaxed);
            match std::str::from_utf8(body)
                .map_err(|_| ())
                .and_then(|s| self.decoder.decode(s))
            {
                Ok(Some(s)) => {
                    self.counters.samples.fetch_add(1, Relaxed);
                    self.ready.push_back(s);
                }
                Ok(None) => {}
                Err(()) => {
                    self.counters.bad_lines.fetch_add(1, Relaxed);
                    self.corrupt(body.len());
                }
            }
        }
        self.line = line;
    }

    /// Samples decoded by [`SerialSource::feed`] and not yet taken.
    pub fn take_ready(&mut self) -> Option<Sample> {
        self.ready.pop_front()
    }
}

impl<D: LineDecoder> Source for SerialSource<D> {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll(&mut self) -> Result<Option<Sample>, LiveError> {
        if let Some(s) = self.ready.pop_front() {
            return Ok(Some(s));
        }
        let Some(port) = self.port.as_mut() else {
            self.try_open();
            return Ok(None);
        };
        let mut buf = std::mem::take(&mut self.buf);
        let r = port.read(&mut buf);
        match r {
            Ok(0) => self.closed("port closed".into()),
            Ok(n) => self.feed(&buf[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::Interrupted
                ) => {}
            Err(e) => self.closed(e.to_string()),
        }
        self.buf = buf;
        Ok(self.ready.pop_front())
    }

    fn counters(&self) -> Arc<Counters> {
        self.counters.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmea::{with_checksum, NmeaDecoder};

    #[test]
    fn junk_before_a_sentence_is_cut_and_counted() {
        let mut s = SerialSource::new("gnss", "/nonexistent", 9600, NmeaDecoder::new(0.0));
        let gga = with_checksum("$GPGGA,000000.00,3724.0,N,12206.0,W,1,8,1.0,10.0,M,0.0,M,,");
        let mut bytes = b"\xff\x00junk$$x".to_vec();
        bytes.extend_from_slice(gga.as_bytes());
        bytes.extend_from_slice(b"no start byte here\r\n");
        s.feed(&bytes);
        let c = s.counters().get();
        assert_eq!(c.bad_lines, 1);
        assert_eq!(c.corrupt_bytes, 9 + 18);
        assert_eq!(c.lines, 1);
    }
}
