//! A serial port as a source: open (and reopen with backoff), read with a short timeout,
//! decode (lines through [`Lines`], binary frames through their own [`StreamDecoder`]), count
//! what does not decode.
//!
//! On Unix the read timeout is the terminal's own (`VMIN = 0`, `VTIME` = [`READ_TIMEOUT`]): one
//! blocking `read` per arrival, rather than the `ppoll` + `read` pair of `serialport`'s reader.
//!
//! Every read is handed to the decoder with its [`RxTime`] (when its bytes arrived, host
//! time), for the protocols whose samples are stamped on reception.

pub use crate::host_time::RxTime;
use crate::{LiveError, Source};
use navfuse_core::Sample;
use std::collections::VecDeque;
use std::io::Write as _;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Longest line kept (bytes); a longer one is corrupt (NMEA allows 82).
pub const MAX_LINE: usize = 512;
/// Port read timeout, which is also the longest `poll` waits.
pub const READ_TIMEOUT: Duration = Duration::from_millis(100);
const BACKOFF_MIN: Duration = Duration::from_millis(100);
const BACKOFF_MAX: Duration = Duration::from_secs(2);

/// One line of text -> samples (usually at most one). `Err(())` marks the line corrupt (the
/// caller only counts it, so there is nothing more to say).
#[allow(clippy::result_unit_err)]
pub trait LineDecoder: Send {
    /// Decode one line that arrived in the read `rx` (used by host-time decoders only).
    fn decode(&mut self, line: &str, rx: RxTime) -> Result<Option<Sample>, ()>;
    /// A further sample the last decoded line carried (a VectorNav sentence's magnetometer
    /// after its IMU sample); called until `None`.
    fn more(&mut self) -> Option<Sample> {
        None
    }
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
    /// Lines or frames received.
    pub lines: AtomicU64,
    pub samples: AtomicU64,
    /// Lines or frames that did not decode (bad checksum, wrong field count, not numbers...).
    pub bad_lines: AtomicU64,
    /// Bytes skipped: bad lines, junk before a start byte, over-long lines, cut lines.
    pub corrupt_bytes: AtomicU64,
    /// Successful opens after the first (the port had closed).
    pub reopens: AtomicU64,
    pub open_failures: AtomicU64,
    /// Frames dropped by the per-source rate limit.
    pub rate_dropped: AtomicU64,
    /// Datagrams or frames dropped as over the size limit.
    pub size_dropped: AtomicU64,
    /// MAVLink 2 frames whose signature did not verify (wrong key, replayed timestamp).
    pub bad_signatures: AtomicU64,
    /// Unsigned frames rejected because signing is required.
    pub unsigned_rejected: AtomicU64,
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
    pub rate_dropped: u64,
    pub size_dropped: u64,
    pub bad_signatures: u64,
    pub unsigned_rejected: u64,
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
            rate_dropped: self.rate_dropped.load(Relaxed),
            size_dropped: self.size_dropped.load(Relaxed),
            bad_signatures: self.bad_signatures.load(Relaxed),
            unsigned_rejected: self.unsigned_rejected.load(Relaxed),
        }
    }
}

/// Bytes from a port -> samples. Implemented by [`Lines`] (text protocols) and by binary
/// protocols (UBX); the port handling is the same for all of them.
pub trait StreamDecoder: Send {
    /// Decode bytes received in the read `rx`: samples go to `out`, what does not decode is
    /// counted in `c`.
    fn feed(&mut self, bytes: &[u8], rx: RxTime, c: &Counters, out: &mut VecDeque<Sample>);
    /// The port closed: a partly received record is lost (count it).
    fn reset(&mut self, c: &Counters);
}

/// A line protocol: cuts lines (at most [`MAX_LINE`] bytes) and hands them to a [`LineDecoder`].
pub struct Lines<D> {
    decoder: D,
    line: Vec<u8>,
    overlong: bool,
}

impl<D: LineDecoder> Lines<D> {
    pub fn new(decoder: D) -> Self {
        Lines {
            decoder,
            line: Vec::with_capacity(MAX_LINE),
            overlong: false,
        }
    }

    fn line_done(&mut self, rx: RxTime, c: &Counters, out: &mut VecDeque<Sample>) {
        let mut line = std::mem::take(&mut self.line);
        while line.last() == Some(&b'\r') {
            line.pop();
        }
        let start = self.decoder.start();
        let mut body: &[u8] = &line;
        if start != 0 {
            match line.iter().rposition(|&b| b == start) {
                Some(i) => {
                    corrupt(c, i);
                    body = &line[i..];
                }
                None => {
                    if !line.is_empty() {
                        corrupt(c, line.len());
                        c.bad_lines.fetch_add(1, Relaxed);
                    }
                    self.line = line;
                    return;
                }
            }
        }
        if !body.is_empty() {
            c.lines.fetch_add(1, Relaxed);
            match std::str::from_utf8(body)
                .map_err(|_| ())
                .and_then(|s| self.decoder.decode(s, rx))
            {
                Ok(Some(s)) => {
                    c.samples.fetch_add(1, Relaxed);
                    out.push_back(s);
                    while let Some(s) = self.decoder.more() {
                        c.samples.fetch_add(1, Relaxed);
                        out.push_back(s);
                    }
                }
                Ok(None) => {}
                Err(()) => {
                    c.bad_lines.fetch_add(1, Relaxed);
                    corrupt(c, body.len());
                }
            }
        }
        self.line = line;
    }
}

fn corrupt(c: &Counters, n: usize) {
    c.corrupt_bytes.fetch_add(n as u64, Relaxed);
}

impl<D: LineDecoder> StreamDecoder for Lines<D> {
    fn feed(&mut self, bytes: &[u8], rx: RxTime, c: &Counters, out: &mut VecDeque<Sample>) {
        for &b in bytes {
            if b == b'\n' {
                if self.overlong {
                    corrupt(c, self.line.len() + 1);
                    c.bad_lines.fetch_add(1, Relaxed);
                } else {
                    self.line_done(rx, c, out);
                }
                self.line.clear();
                self.overlong = false;
            } else if self.line.len() < MAX_LINE {
                self.line.push(b);
            } else {
                self.overlong = true;
                corrupt(c, 1);
            }
        }
    }

    fn reset(&mut self, c: &Counters) {
        corrupt(c, self.line.len());
        self.line.clear();
        self.overlong = false;
    }
}

/// What one [`Port::read`] gave.
pub enum Read {
    Data(usize),
    /// Nothing within the timeout (or the port is closed and not yet due for a reopen).
    Nothing,
    /// The port went away; it is reopened with backoff by later calls.
    Closed,
}

#[cfg(unix)]
type NativePort = serialport::TTYPort;
#[cfg(windows)]
type NativePort = serialport::COMPort;

/// What one read of an open port gave.
enum Got {
    Data(usize),
    /// Nothing within the timeout.
    Nothing,
}

/// Let a read return after [`READ_TIMEOUT`] without data (`VMIN = 0`, `VTIME` in tenths of a
/// second), so that a read is the only system call per arrival.
#[cfg(unix)]
fn set_read_timeout(port: &NativePort) -> std::io::Result<()> {
    use nix::sys::termios::{tcgetattr, tcsetattr, SetArg, SpecialCharacterIndices};
    use std::os::fd::AsRawFd;
    let fd = port.as_raw_fd();
    let mut t = tcgetattr(fd)?;
    t.control_chars[SpecialCharacterIndices::VMIN as usize] = 0;
    t.control_chars[SpecialCharacterIndices::VTIME as usize] =
        (READ_TIMEOUT.as_millis() / 100).clamp(1, 255) as u8;
    tcsetattr(fd, SetArg::TCSANOW, &t)?;
    Ok(())
}

#[cfg(unix)]
fn read_port(port: &mut NativePort, buf: &mut [u8]) -> std::io::Result<Got> {
    use nix::poll::{poll, PollFd, PollFlags};
    use std::os::fd::AsRawFd;
    let fd = port.as_raw_fd();
    match nix::unistd::read(fd, buf)? {
        0 => {
            // The timeout ran out, or the line hung up (a hung-up terminal reads 0 at once):
            // a poll that does not wait tells which.
            let mut p = [PollFd::new(fd, PollFlags::POLLIN)];
            poll(&mut p, 0)?;
            let gone = PollFlags::POLLHUP | PollFlags::POLLERR | PollFlags::POLLNVAL;
            if p[0].revents().is_some_and(|r| r.intersects(gone)) {
                Err(std::io::ErrorKind::BrokenPipe.into())
            } else {
                Ok(Got::Nothing)
            }
        }
        n => Ok(Got::Data(n)),
    }
}

#[cfg(windows)]
fn set_read_timeout(_: &NativePort) -> std::io::Result<()> {
    Ok(())
}

#[cfg(windows)]
fn read_port(port: &mut NativePort, buf: &mut [u8]) -> std::io::Result<Got> {
    use std::io::Read as _;
    match port.read(buf)? {
        0 => Err(std::io::ErrorKind::BrokenPipe.into()),
        n => Ok(Got::Data(n)),
    }
}

/// A serial port (or pty) that is opened lazily and reopened with exponential backoff
/// whenever it fails, counting opens in [`Counters`].
pub struct Port {
    path: String,
    baud: u32,
    port: Option<NativePort>,
    opened_once: bool,
    /// Drop what waited in the port before it was opened (host-time sources: when it
    /// arrived is unknown).
    discard_on_open: bool,
    next_try: Instant,
    backoff: Duration,
    counters: Arc<Counters>,
    /// The last open/read error, for messages.
    pub last_error: Option<String>,
}

impl Port {
    pub fn new(path: &str, baud: u32, counters: Arc<Counters>) -> Self {
        Port {
            path: path.to_string(),
            baud,
            port: None,
            opened_once: false,
            discard_on_open: false,
            next_try: Instant::now(),
            backoff: BACKOFF_MIN,
            counters,
            last_error: None,
        }
    }

    pub fn is_open(&self) -> bool {
        self.port.is_some()
    }

    fn try_open(&mut self) {
        let now = Instant::now();
        if now < self.next_try {
            std::thread::sleep((self.next_try - now).min(READ_TIMEOUT));
            return;
        }
        let discard = self.discard_on_open;
        let opened = serialport::new(&self.path, self.baud)
            .timeout(READ_TIMEOUT)
            .open_native()
            .map_err(|e| e.to_string())
            .and_then(|p| set_read_timeout(&p).map(|()| p).map_err(|e| e.to_string()))
            .and_then(|p| {
                if discard {
                    use serialport::SerialPort as _;
                    p.clear(serialport::ClearBuffer::Input)
                        .map_err(|e| e.to_string())?;
                }
                Ok(p)
            });
        match opened {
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
                self.last_error = Some(e);
                self.next_try = now + self.backoff;
                self.backoff = (self.backoff * 2).min(BACKOFF_MAX);
            }
        }
    }

    fn closed(&mut self, why: String) -> Read {
        self.port = None;
        self.last_error = Some(why);
        self.next_try = Instant::now() + self.backoff;
        Read::Closed
    }

    /// Read what is there, waiting at most [`READ_TIMEOUT`]; (re)opens the port when due.
    pub fn read(&mut self, buf: &mut [u8]) -> Read {
        let Some(port) = self.port.as_mut() else {
            self.try_open();
            return Read::Nothing;
        };
        match read_port(port, buf) {
            Ok(Got::Data(n)) => {
                self.counters.bytes.fetch_add(n as u64, Relaxed);
                Read::Data(n)
            }
            Ok(Got::Nothing) => Read::Nothing,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                Read::Nothing
            }
            Err(e) => self.closed(e.to_string()),
        }
    }

    /// Write all of `b` if the port is open; a failure closes it (to be reopened).
    pub fn write(&mut self, b: &[u8]) {
        if let Some(port) = self.port.as_mut() {
            if let Err(e) = port.write_all(b) {
                self.closed(e.to_string());
            }
        }
    }
}

/// A serial port (or pty) read through a [`StreamDecoder`].
pub struct SerialSource<D> {
    name: String,
    decoder: D,
    port: Port,
    ready: VecDeque<Sample>,
    buf: Vec<u8>,
    counters: Arc<Counters>,
    /// When the last read of the port returned: the next read's bytes came after it.
    last_read: Instant,
}

impl<D: StreamDecoder> SerialSource<D> {
    pub fn new(name: &str, path: &str, baud: u32, decoder: D) -> Self {
        let counters = Arc::new(Counters::default());
        SerialSource {
            name: name.to_string(),
            decoder,
            port: Port::new(path, baud, counters.clone()),
            ready: VecDeque::new(),
            buf: vec![0; 4096],
            counters,
            last_read: Instant::now(),
        }
    }

    /// For a source stamped with host time: what waited in the port before it was (re)opened
    /// is dropped, since when it arrived is unknown.
    pub fn with_host_time(mut self) -> Self {
        self.port.discard_on_open = true;
        self
    }

    /// Feed bytes received now (public so decoders can be driven without a port).
    pub fn feed(&mut self, bytes: &[u8]) {
        self.feed_at(bytes, RxTime::at(crate::host_time::now_s()));
    }

    /// Feed bytes received in the read `rx`.
    pub fn feed_at(&mut self, bytes: &[u8], rx: RxTime) {
        self.counters.bytes.fetch_add(bytes.len() as u64, Relaxed);
        self.decoder
            .feed(bytes, rx, &self.counters, &mut self.ready);
    }

    /// Samples decoded by [`SerialSource::feed`] and not yet taken.
    pub fn take_ready(&mut self) -> Option<Sample> {
        self.ready.pop_front()
    }

    /// The last open/read error, for messages.
    pub fn last_error(&self) -> Option<&str> {
        self.port.last_error.as_deref()
    }
}

impl<D: StreamDecoder> Source for SerialSource<D> {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll(&mut self) -> Result<Option<Sample>, LiveError> {
        if let Some(s) = self.ready.pop_front() {
            return Ok(Some(s));
        }
        let got = self.port.read(&mut self.buf);
        let now = Instant::now();
        let rx = RxTime {
            after_s: crate::host_time::host_time_s(self.last_read),
            by_s: crate::host_time::host_time_s(now),
        };
        self.last_read = now;
        match got {
            Read::Data(n) => self
                .decoder
                .feed(&self.buf[..n], rx, &self.counters, &mut self.ready),
            Read::Closed => self.decoder.reset(&self.counters),
            Read::Nothing => {}
        }
        Ok(self.ready.pop_front())
    }

    fn ready(&mut self) -> Option<Sample> {
        self.ready.pop_front()
    }

    fn counters(&self) -> Arc<Counters> {
        self.counters.clone()
    }

    /// The port, and why it last failed to open or read, when it did.
    fn summary(&self) -> Option<String> {
        self.port
            .last_error
            .as_ref()
            .map(|e| format!("port {}: last error: {e}", self.port.path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmea::{with_checksum, NmeaDecoder};

    #[test]
    fn junk_before_a_sentence_is_cut_and_counted() {
        let mut s = SerialSource::new(
            "gnss",
            "/nonexistent",
            9600,
            Lines::new(NmeaDecoder::new(0.0)),
        );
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
