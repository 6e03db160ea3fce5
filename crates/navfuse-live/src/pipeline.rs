//! Sources on their threads -> reorder window -> engine -> sinks.
//!
//! There is no filter thread: the source thread that read a sample takes the lock on the
//! reorder window, the engine and the row sinks and runs the filter itself, so a sample goes
//! from its port read to its JSON row without waking another thread. If another thread holds
//! that lock, the sample waits in an inbox that the holder empties before it lets go, so no
//! reader waits for the filter; aiding samples wait there for the next IMU sample (see `Hub`).
//! The calling thread keeps the once-a-second work (the status line; formatting and writing the
//! CSV rows the sample path left in memory) and watches the stop conditions.

use crate::config::{GnssTime, ImuDecoding, LiveConfig};
use crate::foxglove::{FoxgloveReport, FoxgloveSink};
use crate::mav_sink::{HeightDatum, MavlinkSink};
use crate::mav_source::MavlinkSource;
use crate::merge::ReorderWindow;
use crate::serial::{CounterValues, Counters, Lines, SerialSource};
use crate::ubx::UbxDecoder;
use crate::vectornav::VectorNavDecoder;
use crate::{ImuLineDecoder, LiveError, NmeaDecoder, Source};
use navfuse_config::Plan;
use navfuse_core::Sample;
use navfuse_filter::{Alignment, Event, OutputRate, SolutionRow, Stats, Status};
use navfuse_io::solution::{JsonLineWriter, OutRow, SolutionWriter};
use navfuse_session::{SegmentRecord, Session, SessionParams};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, TryLockError};
use std::time::{Duration, Instant};

/// Most samples the reorder window holds.
pub const WINDOW_CAPACITY: usize = 8192;
/// The solution file is written at least this often.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);
/// CSV rows the sample path lets wait for the once-a-second write before it writes them itself
/// (a run faster than real time, or the alignment's replay of its buffer).
pub const CSV_SPILL_ROWS: usize = 1024;
/// Samples that wait for a busy core before a source thread waits for it too: 2 s of a
/// 4 kHz stream, 40 s of a 200 Hz IMU (a few MB at most).
pub const INBOX_CAPACITY: usize = 8192;
/// JSON bytes a long batch lets gather before it writes them.
const JSON_BUFFER: usize = 1 << 16;
/// Buffer of the CSV file writer (bytes).
const CSV_BUFFER: usize = 1 << 16;
/// How often the calling thread looks at the stop conditions.
const TICK: Duration = Duration::from_millis(100);

/// When a run ends besides Ctrl-C.
#[derive(Clone, Copy, Debug, Default)]
pub struct Bounds {
    /// Wall-clock run time (s).
    pub duration_s: Option<f64>,
    /// Samples fed to the filter.
    pub max_samples: Option<u64>,
    /// Stop when no sample arrived from any source for this long (s, wall clock).
    pub idle_stop_s: Option<f64>,
}

/// One source's counters at the end of the run.
#[derive(Clone, Debug)]
pub struct SourceReport {
    pub name: String,
    pub counters: CounterValues,
    /// What else the source has to say (e.g. the MAVLink vehicle and stream requests).
    pub summary: Option<String>,
}

/// What a live run did.
#[derive(Clone, Debug, Default)]
pub struct LiveReport {
    pub stats: Stats,
    pub alignment: Option<Alignment>,
    pub events: Vec<Event>,
    pub states: usize,
    pub rows: u64,
    pub t_first: f64,
    pub t_last: f64,
    /// Samples fed to the filter.
    pub samples: u64,
    /// Samples the reorder window dropped as too late.
    pub late: u64,
    /// One per clock of the sender: more than one when it restarted (an autopilot reboot).
    pub segments: Vec<SegmentRecord>,
    pub sources: Vec<SourceReport>,
    pub wall_s: f64,
    /// Why the run ended.
    pub stop_reason: String,
    /// The Foxglove WebSocket sink's address and counters, when it ran.
    pub foxglove: Option<FoxgloveReport>,
}

/// A serial source, set up for host time when its samples are stamped on reception.
fn serial<D: crate::StreamDecoder + 'static>(
    name: &str,
    port: &str,
    baud: u32,
    decoder: D,
    host_time: bool,
) -> Box<dyn Source> {
    let s = SerialSource::new(name, port, baud, decoder);
    Box::new(if host_time { s.with_host_time() } else { s })
}

/// Open the sources of a live config (validated here too: it may have been built in code).
pub fn sources(cfg: &LiveConfig) -> Result<Vec<Box<dyn Source>>, LiveError> {
    let bad = |e: navfuse_config::ConfigError| LiveError::Config(e.in_file("live config", None));
    cfg.validate().map_err(bad)?;
    // Fix the host-time epoch before the first read.
    crate::host_time::epoch();
    let mut v: Vec<Box<dyn Source>> = Vec::new();
    if let Some(p) = &cfg.sources.imu_serial {
        let d = p.decoding().map_err(bad)?;
        v.push(match d {
            ImuDecoding::Csv(f) => serial(
                "imu_serial",
                &p.port,
                p.baud,
                Lines::new(ImuLineDecoder::with_format(f)),
                d.host_time(),
            ),
            ImuDecoding::VectorNav { rate_hz, latency_s } => serial(
                "imu_serial",
                &p.port,
                p.baud,
                Lines::new(VectorNavDecoder::new(rate_hz, latency_s)),
                true,
            ),
        });
    }
    if let Some(p) = &cfg.sources.gnss_nmea {
        let time = p.time().map_err(bad)?;
        v.push(serial(
            "gnss_nmea",
            &p.port,
            p.baud,
            Lines::new(NmeaDecoder::with_time(time)),
            matches!(time, GnssTime::Host { .. }),
        ));
    }
    if let Some(p) = &cfg.sources.gnss_ubx {
        let time = p.time().map_err(bad)?;
        v.push(serial(
            "gnss_ubx",
            &p.port,
            p.baud,
            UbxDecoder::with_time(time),
            matches!(time, GnssTime::Host { .. }),
        ));
    }
    if let Some(m) = &cfg.sources.mavlink {
        v.push(Box::new(MavlinkSource::open(m)?));
    }
    Ok(v)
}

/// Run the sources of `cfg` until `stop`, a bound, or idleness; returns the report.
/// `jsonl` receives one JSON line per solution row when the config asks for it, `status` a
/// one-line status once a second.
pub fn run<'a>(
    plan: &Plan,
    cfg: &LiveConfig,
    mut bounds: Bounds,
    stop: Arc<AtomicBool>,
    jsonl: Option<&'a mut (dyn Write + Send)>,
    mut status: Option<&'a mut dyn Write>,
) -> Result<LiveReport, LiveError> {
    if bounds.idle_stop_s.is_none() {
        bounds.idle_stop_s = cfg.merge.idle_stop_s;
    }
    let rate = cfg
        .sinks
        .out_rate_hz
        .map_or(OutputRate::Imu, OutputRate::Hz);
    let jsonl = if cfg.sinks.jsonl { jsonl } else { None };
    // NMEA and UBX give ellipsoidal heights, an autopilot's GPS_RAW_INT MSL altitudes.
    let datum = if cfg.sources.gnss_nmea.is_some() || cfg.sources.gnss_ubx.is_some() {
        HeightDatum::Ellipsoid
    } else {
        HeightDatum::Msl
    };
    let sink = cfg
        .sinks
        .mavlink
        .as_ref()
        .map(|c| MavlinkSink::open(c, datum))
        .transpose()?;
    let foxglove = cfg
        .sinks
        .foxglove
        .as_ref()
        .map(FoxgloveSink::open)
        .transpose()?;
    if let (Some(f), Some(w)) = (&foxglove, status.as_mut()) {
        // The address with the port the system chose when the config said port 0.
        let _ = writeln!(
            w,
            "live: foxglove WebSocket on ws://{} ({})",
            f.local_addr(),
            crate::foxglove::SUBPROTOCOL
        );
    }
    run_sources(
        plan,
        sources(cfg)?,
        Sinks {
            window_s: cfg.merge.window_s,
            rate,
            out: cfg.sinks.csv.clone(),
            jsonl,
            mavlink: sink,
            foxglove,
            status,
        },
        bounds,
        stop,
    )
}

/// Where the solution goes, and how samples are merged before the engine.
pub struct Sinks<'a> {
    /// Reorder window (s of sample time).
    pub window_s: f64,
    pub rate: OutputRate,
    /// The solution CSV.
    pub out: std::path::PathBuf,
    /// One JSON line per row, if given (written from the source threads, hence `Send`).
    pub jsonl: Option<&'a mut (dyn Write + Send)>,
    /// MAVLink to a ground station, if given.
    pub mavlink: Option<MavlinkSink>,
    /// The Foxglove WebSocket server, if given.
    pub foxglove: Option<FoxgloveSink>,
    /// A one-line status once a second (state, GNSS age, accepted/rejected, IMU rate), if given.
    pub status: Option<&'a mut dyn Write>,
}

/// Any set of sources -> the engine -> the sinks.
pub fn run_sources(
    plan: &Plan,
    sources: Vec<Box<dyn Source>>,
    sinks: Sinks<'_>,
    bounds: Bounds,
    stop: Arc<AtomicBool>,
) -> Result<LiveReport, LiveError> {
    let n = plan.nav.state_count();
    navfuse_filter::with_state_count!(n, N => drive::<N>(plan, sources, sinks, bounds, stop), _ => Err(LiveError::States(n)))
}

/// A lock that a panicking holder left behind is still the data: take it.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// JSON lines (the solution CSV's columns as keys, see [`JsonLineWriter`]): rows are formatted
/// into a reused buffer and written in one piece (then flushed) at the end of each batch of
/// samples that one read delivered, so a row is on its way as soon as its sample is filtered,
/// with one write per read.
struct JsonLines<'a> {
    out: &'a mut (dyn Write + Send),
    buf: Vec<u8>,
    writer: JsonLineWriter,
    /// A write failed: no more JSON lines (the run goes on, the CSV is the record).
    failed: bool,
}

impl JsonLines<'_> {
    fn row(&mut self, r: &OutRow) {
        if !self.failed {
            self.writer.write(r, &mut self.buf);
            if self.buf.len() >= JSON_BUFFER {
                // A long batch (the alignment's replay): out in pieces.
                self.flush();
            }
        }
    }

    fn flush(&mut self) {
        if self.buf.is_empty() {
            return;
        }
        if !self.failed
            && self
                .out
                .write_all(&self.buf)
                .and_then(|()| self.out.flush())
                .is_err()
        {
            self.failed = true;
        }
        self.buf.clear();
    }
}

/// The solution CSV. Rows wait in memory (as [`OutRow`]s) and are formatted and written by the
/// calling thread once a second, off the sample path; only when more than [`CSV_SPILL_ROWS`]
/// wait does the sample path write them itself.
/// The solution CSV, created at its first row: a run that never produces a solution leaves
/// no header-only file behind and does not truncate the file of an earlier run.
struct CsvOut {
    path: PathBuf,
    calibration: bool,
    writer: Option<SolutionWriter<BufWriter<std::fs::File>>>,
    /// The first error creating or writing the CSV.
    err: Option<std::io::Error>,
}

impl CsvOut {
    /// Format and write `rows` (emptying it), then flush.
    fn write_rows(&mut self, rows: &mut Vec<OutRow>) {
        if rows.is_empty() || self.err.is_some() {
            rows.clear();
            return;
        }
        if self.writer.is_none() {
            let opened = std::fs::File::create(&self.path).and_then(|f| {
                SolutionWriter::with_columns(
                    BufWriter::with_capacity(CSV_BUFFER, f),
                    self.calibration,
                )
            });
            match opened {
                Ok(w) => self.writer = Some(w),
                Err(e) => {
                    self.err = Some(e);
                    rows.clear();
                    return;
                }
            }
        }
        let Some(writer) = self.writer.as_mut() else {
            return;
        };
        for r in rows.drain(..) {
            if self.err.is_none() {
                if let Err(e) = writer.write(&r) {
                    self.err = Some(e);
                }
            }
        }
        if self.err.is_none() {
            if let Err(e) = writer.flush() {
                self.err = Some(e);
            }
        }
    }
}

/// What the filter's rows go to.
struct RowSinks<'a> {
    /// Rows not yet in the CSV.
    pending: Vec<OutRow>,
    csv: &'a Mutex<CsvOut>,
    json: Option<JsonLines<'a>>,
    mavlink: Option<MavlinkSink>,
    foxglove: Option<FoxgloveSink>,
    rows: u64,
    t_first: f64,
    t_last: f64,
    /// The newest row's state, for the status line.
    status: Status,
}

impl RowSinks<'_> {
    fn row(&mut self, r: &SolutionRow) {
        self.rows += 1;
        if self.t_first.is_nan() {
            self.t_first = r.t_s;
        }
        self.t_last = r.t_s;
        self.status = r.status;
        let out = navfuse_session::out_row(r);
        if let Some(j) = self.json.as_mut() {
            j.row(&out);
        }
        if let Some(m) = self.mavlink.as_mut() {
            m.row(&out, &r.rate_b_radps);
        }
        self.pending.push(out);
        if self.pending.len() >= CSV_SPILL_ROWS {
            lock(self.csv).write_rows(&mut self.pending);
        }
        if let Some(f) = self.foxglove.as_mut() {
            f.row(r);
        }
    }

    /// End of a batch: the JSON lines out.
    fn end_batch(&mut self) {
        if let Some(j) = self.json.as_mut() {
            j.flush();
        }
    }
}

/// The reorder window, the session and the row sinks, behind one lock. Whichever source
/// thread delivered a sample runs it through here, so a sample goes from its port read to its
/// solution row on one thread.
struct Core<'a, const N: usize> {
    window: ReorderWindow,
    /// The IMU edge, segments, engine: what a replay drives too.
    session: Session<N>,
    sinks: RowSinks<'a>,
    max_samples: Option<u64>,
    /// Samples fed to the engine.
    fed: u64,
    /// When the last batch a source delivered was done.
    last_rx: Instant,
    last_gnss_t: f64,
    /// IMU samples fed since the last status line.
    imu_in_second: u64,
}

impl<const N: usize> Core<'_, N> {
    fn limit_reached(&self) -> bool {
        self.max_samples.is_some_and(|m| self.fed >= m)
    }

    /// A sample from source `src`: into the window, and whatever it releases through the engine.
    fn take(&mut self, src: usize, s: Sample) {
        if self.limit_reached() {
            return;
        }
        self.window.push(src, s);
        while !self.limit_reached() {
            if self.window.take_restart() {
                self.new_segment();
            }
            let Some(s) = self.window.pop_ready() else {
                if self.window.take_restart() {
                    self.new_segment();
                    continue;
                }
                break;
            };
            self.feed(s);
        }
    }

    /// The sender's clock restarted: the segment's last rows, then a fresh engine that aligns
    /// again, as a replay does at a clock restart in a log.
    fn new_segment(&mut self) {
        let why = format!(
            "the sender's clock restarted (an autopilot reboot): segment {} starts, aligning again",
            self.session.closed().len() + 2
        );
        let Core { session, sinks, .. } = self;
        session.restart(&mut |r| sinks.row(r), Some(why));
    }

    /// Counters over all segments.
    fn stats(&self) -> Stats {
        self.session.stats()
    }

    /// The end of the run: whatever the window holds (the engine's last rows come with
    /// [`Session::finish`]).
    fn drain_window(&mut self) {
        while !self.limit_reached() {
            let Some(s) = self.window.drain() else {
                if self.window.take_restart() {
                    self.new_segment();
                    continue;
                }
                break;
            };
            self.feed(s);
        }
    }

    fn feed(&mut self, s: Sample) {
        self.fed += 1;
        match &s {
            Sample::Imu(_) => self.imu_in_second += 1,
            Sample::Gnss(g) => self.last_gnss_t = g.t_s,
            _ => {}
        }
        let Core { session, sinks, .. } = self;
        session.push(s, &mut |r| sinks.row(r));
    }
}

/// The core and the samples on their way to it. A source thread puts what one read gave into
/// the inbox and, if that held an IMU sample and the core is free, runs the inbox through the
/// core itself (the common case: no other thread is woken, the lowest latency). If another
/// thread holds the core, that one takes the samples when it is done, so a reader goes back to
/// its port at once even while the filter is busy (the alignment replaying its buffer), up to
/// [`INBOX_CAPACITY`] waiting samples. A source that loses what comes while it goes unread
/// ([`Source::loses_unread`], UDP) never runs the core: it wakes the calling thread, which does.
/// (A MAVLink link over UDP, which carries every sensor, once ran the core itself and went
/// unread for as long as the alignment's replay took: 400-440 datagrams, an IMU gap of
/// 1.5-2.2 s, lost at 20x real time in a debug build.)
///
/// IMU samples pace the filter: rows come with them, so aiding samples (GNSS, baro, mag) wait
/// for the next IMU delivery, or the calling thread's next look (at most [`TICK`]). IMU samples
/// that a GNSS epoch releases from the reorder window come out with the next IMU sample (one
/// IMU interval more on top of the window's wait).
struct Hub<'a, const N: usize> {
    core: Mutex<Core<'a, N>>,
    inbox: Mutex<Vec<(usize, Sample)>>,
    /// The calling thread: woken when the sample limit is reached, and by the IMU deliveries
    /// of sources that hand the core over ([`Source::loses_unread`]).
    caller: std::thread::Thread,
}

impl<const N: usize> Hub<'_, N> {
    /// Hand over samples from source `src`; `buf` is the thread's own batch buffer; with
    /// `handoff` the calling thread runs the core, never this one (unless the inbox is full).
    fn deliver(
        &self,
        src: usize,
        samples: impl Iterator<Item = Sample>,
        buf: &mut Vec<(usize, Sample)>,
        handoff: bool,
    ) {
        let (imu, full) = {
            let mut q = lock(&self.inbox);
            let before = q.len();
            q.extend(samples.map(|s| (src, s)));
            let imu = q[before..].iter().any(|(_, s)| matches!(s, Sample::Imu(_)));
            (imu, q.len() >= INBOX_CAPACITY)
        };
        if full {
            // The core is a whole inbox behind: this reader waits for it (and runs what came
            // meanwhile); its port's own buffer holds what arrives until then.
            self.drain(true, buf);
        } else if imu && handoff {
            self.caller.unpark();
        } else if imu {
            self.drain(false, buf);
        }
    }

    /// Run the inbox through the core if the core is free (or, with `wait`, once it is), and
    /// again while samples came in meanwhile from threads that found it busy.
    fn drain(&self, mut wait: bool, buf: &mut Vec<(usize, Sample)>) {
        loop {
            let mut c = if wait {
                lock(&self.core)
            } else {
                match self.core.try_lock() {
                    Ok(c) => c,
                    Err(TryLockError::Poisoned(p)) => p.into_inner(),
                    // The holder looks at the inbox after it lets go of the core.
                    Err(TryLockError::WouldBlock) => return,
                }
            };
            let mut taken = false;
            loop {
                std::mem::swap(&mut *lock(&self.inbox), buf);
                if buf.is_empty() {
                    break;
                }
                taken = true;
                for (i, s) in buf.drain(..) {
                    c.take(i, s);
                }
            }
            if taken {
                c.sinks.end_batch();
                // After the batch: one that ran long is the filter busy, not the sources idle.
                c.last_rx = Instant::now();
                if c.limit_reached() {
                    self.caller.unpark();
                }
            }
            drop(c);
            if lock(&self.inbox).is_empty() {
                return;
            }
            wait = false;
        }
    }
}

/// One source's thread: poll it; each sample, with the others the same read delivered, goes to
/// the hub.
fn read_source<const N: usize>(
    i: usize,
    src: &mut dyn Source,
    hub: &Hub<'_, N>,
    quit: &AtomicBool,
) {
    let mut buf = Vec::new();
    let handoff = src.loses_unread();
    while !quit.load(Ordering::Relaxed) {
        match src.poll() {
            Ok(Some(s)) => {
                let rest = std::iter::from_fn(|| src.ready());
                hub.deliver(i, std::iter::once(s).chain(rest), &mut buf, handoff);
            }
            Ok(None) if src.ended() => break,
            Ok(None) => {}
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

/// The error for the solution CSV at `out`.
fn write_err(out: &Path, e: std::io::Error) -> LiveError {
    LiveError::Write {
        path: out.display().to_string(),
        source: e,
    }
}

/// Fails if the solution CSV's directory does not exist.
fn check_out_dir(out: &Path) -> Result<(), LiveError> {
    // A live solution is CSV, flushed as rows come (a Parquet file is complete only at its
    // footer, which a run stopped by a signal or a power cut never writes).
    if navfuse_io::parquet_table::is_parquet_path(out) {
        return Err(write_err(
            out,
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "a live solution is written as CSV, row by row: give --out FILE.csv \
                 (a replay of the recorded run can write Parquet)",
            ),
        ));
    }
    // The file itself is created at the first row; its directory is checked now so that a
    // wrong path fails before the sensors are opened.
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(write_err(
            out,
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("directory {} does not exist", dir.display()),
            ),
        ));
    }
    Ok(())
}

impl<'a> RowSinks<'a> {
    /// The row sinks before the first row: nothing written, the state still aligning. The
    /// JSON lines carry the calibration columns when the CSV does (`calibration`).
    fn new<'w: 'a>(
        csv: &'a Mutex<CsvOut>,
        calibration: bool,
        jsonl: Option<&'a mut (dyn Write + Send + 'w)>,
        mavlink: Option<MavlinkSink>,
        foxglove: Option<FoxgloveSink>,
    ) -> Self {
        RowSinks {
            pending: Vec::new(),
            csv,
            json: jsonl.map(|out| JsonLines {
                out,
                buf: Vec::with_capacity(1024),
                writer: JsonLineWriter::new(calibration),
                failed: false,
            }),
            mavlink,
            foxglove,
            rows: 0,
            t_first: f64::NAN,
            t_last: f64::NAN,
            status: Status::Aligning,
        }
    }
}

impl<'a, const N: usize> Core<'a, N> {
    /// The sample path at the start: an empty reorder window for `n_sources` sources, a new
    /// session from the plan, nothing fed.
    fn new(
        plan: &Plan,
        n_sources: usize,
        window_s: f64,
        rate: OutputRate,
        max_samples: Option<u64>,
        sinks: RowSinks<'a>,
    ) -> Result<Self, LiveError> {
        let session = Session::<N>::new(SessionParams {
            nav: plan.nav,
            align: plan.align,
            initial: plan.initial.as_ref().map(|(_, i)| *i),
            rate,
            edge: plan.imu_edge(),
            smooth_grid_s: None,
        })?;
        Ok(Core {
            window: ReorderWindow::new(n_sources, window_s, WINDOW_CAPACITY),
            session,
            sinks,
            max_samples,
            fed: 0,
            last_rx: Instant::now(),
            last_gnss_t: f64::NAN,
            imu_in_second: 0,
        })
    }
}

/// What one status line shows, taken from the core under its lock.
struct StatusSnapshot {
    /// The newest row's time (s), NaN before the first row.
    t: f64,
    state: Status,
    /// The last GNSS fix's time (s), NaN before the first fix.
    gnss_t: f64,
    stats: Stats,
    /// Segments so far, the open one included.
    segments: usize,
    foxglove: Option<crate::foxglove::FoxgloveStats>,
    imu_hz: f64,
}

impl StatusSnapshot {
    /// Writes the status line (and the Foxglove line, if serving) to `w`.
    fn write(&self, w: &mut dyn Write) {
        let StatusSnapshot {
            t,
            state,
            gnss_t,
            stats,
            segments,
            foxglove,
            imu_hz,
        } = self;
        // A status line that cannot be written is not worth stopping the run for.
        // Before the first row and the first fix there is no time or age to show.
        let t_text = if t.is_finite() {
            format!("{t:.2} s")
        } else {
            "- (no solution yet)".to_string()
        };
        let age = t - gnss_t;
        let age_text = if age.is_finite() {
            format!("{age:.1} s")
        } else {
            "- (no fix yet)".to_string()
        };
        // After a reboot of the sender the segment is said: times start again.
        let segment = if *segments > 1 {
            format!(", segment {segments} (the sender's clock restarted)")
        } else {
            String::new()
        };
        let _ = writeln!(
            w,
            "live: t {t_text}, {}, gnss age {age_text}, gnss {} used / {} rejected, imu {imu_hz:.0} Hz{segment}",
            state.as_str(),
            stats.gnss_pos_used,
            stats.gnss_pos_rejected,
        );
        if let Some(f) = foxglove {
            let _ = writeln!(w, "live: foxglove {}", f.describe());
        }
    }
}

/// The once-a-second work short of printing: the rows the sample path left in memory go to the
/// CSV, and what the status line shows is taken. `since_flush`: the time since the last one.
fn flush<const N: usize>(
    hub: &Hub<'_, N>,
    csv: &Mutex<CsvOut>,
    rows: &mut Vec<OutRow>,
    buf: &mut Vec<(usize, Sample)>,
    since_flush: Duration,
) -> StatusSnapshot {
    let mut c = lock(&hub.core);
    let snap = StatusSnapshot {
        t: c.sinks.t_last,
        state: c.sinks.status,
        gnss_t: c.last_gnss_t,
        stats: c.stats(),
        segments: c.session.closed().len() + 1,
        foxglove: c.sinks.foxglove.as_ref().map(FoxgloveSink::stats),
        imu_hz: c.imu_in_second as f64 / since_flush.as_secs_f64(),
    };
    c.imu_in_second = 0;
    // Take the waiting rows; hold the CSV before letting the sample path go on, so
    // that a spill of theirs cannot overtake these rows.
    std::mem::swap(&mut c.sinks.pending, rows);
    let mut csv = lock(csv);
    drop(c);
    csv.write_rows(rows);
    drop(csv);
    hub.drain(false, buf);
    snap
}

/// The calling thread's loop while the sources run: the status line and the CSV once a second,
/// and the stop conditions. Returns why it stopped.
fn watch<const N: usize>(
    hub: &Hub<'_, N>,
    csv: &Mutex<CsvOut>,
    threads: &[std::thread::ScopedJoinHandle<'_, Option<String>>],
    bounds: &Bounds,
    stop: &AtomicBool,
    wall: Instant,
    mut status: Option<&mut dyn Write>,
) -> &'static str {
    let mut rows: Vec<OutRow> = Vec::new();
    let mut buf = Vec::new();
    let mut last_flush = Instant::now();
    loop {
        if stop.load(Ordering::SeqCst) {
            return "interrupted";
        }
        if bounds
            .duration_s
            .is_some_and(|d| wall.elapsed().as_secs_f64() >= d)
        {
            return "duration reached";
        }
        let (limit, idle_s) = {
            let c = lock(&hub.core);
            (c.limit_reached(), c.last_rx.elapsed().as_secs_f64())
        };
        // Samples handed over while this thread held the core, or by a source that never runs
        // it, are this thread's to run.
        hub.drain(false, &mut buf);
        if limit {
            return "sample limit reached";
        }
        if bounds.idle_stop_s.is_some_and(|d| idle_s >= d) {
            return "no data from any source";
        }
        if threads.iter().all(|t| t.is_finished()) {
            return "all sources ended";
        }
        let since_flush = last_flush.elapsed();
        if since_flush >= FLUSH_EVERY {
            last_flush = Instant::now();
            let snap = flush(hub, csv, &mut rows, &mut buf, since_flush);
            if let Some(w) = status.as_mut() {
                snap.write(&mut **w);
            }
            continue;
        }
        std::thread::park_timeout(TICK.min(FLUSH_EVERY - since_flush));
    }
}

/// The sources as the report names them: taken before they move to their threads, with what
/// their threads returned.
struct SourceBook {
    names: Vec<String>,
    counters: Vec<Arc<Counters>>,
    summaries: Vec<Option<String>>,
}

impl SourceBook {
    /// One report per source, its counters read now.
    fn reports(self) -> Vec<SourceReport> {
        self.names
            .into_iter()
            .zip(self.counters)
            .zip(self.summaries)
            .map(|((name, c), summary)| SourceReport {
                name,
                counters: c.get(),
                summary,
            })
            .collect()
    }
}

/// After the source threads have ended: the samples still waiting run, the session finishes,
/// the last rows reach the sinks, and the report is put together.
fn finish<const N: usize>(
    hub: Hub<'_, N>,
    csv: &Mutex<CsvOut>,
    out: &Path,
    sources: SourceBook,
    reason: &str,
    wall: Instant,
) -> Result<LiveReport, LiveError> {
    let Hub { core, inbox, .. } = hub;
    let mut core = core.into_inner().unwrap_or_else(PoisonError::into_inner);
    for (i, s) in inbox.into_inner().unwrap_or_else(PoisonError::into_inner) {
        core.take(i, s);
    }
    core.drain_window();
    let Core {
        session,
        mut sinks,
        fed,
        window,
        ..
    } = core;
    let segments = session.finish(&mut |r| sinks.row(r));
    sinks.end_batch();
    let stats = segments
        .iter()
        .fold(Stats::default(), |a, s| a.merged(&s.stats));
    let mut csv = lock(csv);
    csv.write_rows(&mut sinks.pending);
    // The clients get their last messages and a close frame.
    let foxglove = sinks.foxglove.take().map(|f| FoxgloveReport {
        addr: f.local_addr(),
        stats: f.close(),
    });
    if let Some(e) = csv.err.take() {
        return Err(write_err(out, e));
    }
    Ok(LiveReport {
        stats,
        alignment: segments.iter().find_map(|s| s.alignment),
        events: segments.iter().flat_map(|s| s.events.clone()).collect(),
        segments,
        states: N,
        rows: sinks.rows,
        t_first: sinks.t_first,
        t_last: sinks.t_last,
        samples: fed,
        late: window.late,
        sources: sources.reports(),
        wall_s: wall.elapsed().as_secs_f64(),
        stop_reason: reason.to_string(),
        foxglove,
    })
}

fn drive<const N: usize>(
    plan: &Plan,
    sources: Vec<Box<dyn Source>>,
    sinks: Sinks<'_>,
    bounds: Bounds,
    stop: Arc<AtomicBool>,
) -> Result<LiveReport, LiveError> {
    let Sinks {
        window_s,
        rate,
        out,
        jsonl,
        mavlink,
        foxglove,
        status,
    } = sinks;
    let out: &Path = &out;
    let wall = Instant::now();
    check_out_dir(out)?;
    let calibration = plan.nav.cal.enabled();
    let csv = Mutex::new(CsvOut {
        path: out.to_path_buf(),
        calibration,
        writer: None,
        err: None,
    });
    let row_sinks = RowSinks::new(&csv, calibration, jsonl, mavlink, foxglove);
    let core = Core::<N>::new(
        plan,
        sources.len(),
        window_s,
        rate,
        bounds.max_samples,
        row_sinks,
    )?;
    let hub = Hub {
        core: Mutex::new(core),
        inbox: Mutex::new(Vec::new()),
        caller: std::thread::current(),
    };
    let names: Vec<String> = sources.iter().map(|s| s.name().to_string()).collect();
    let counters: Vec<Arc<Counters>> = sources.iter().map(|s| s.counters()).collect();
    let quit = AtomicBool::new(false);

    let (reason, summaries) = std::thread::scope(|scope| {
        let threads: Vec<_> = sources
            .into_iter()
            .enumerate()
            .map(|(i, mut src)| {
                let (hub, quit) = (&hub, &quit);
                scope.spawn(move || {
                    read_source(i, src.as_mut(), hub, quit);
                    src.summary()
                })
            })
            .collect();
        let reason = watch(&hub, &csv, &threads, &bounds, &stop, wall, status);
        quit.store(true, Ordering::Relaxed);
        let summaries: Vec<Option<String>> = threads
            .into_iter()
            .map(|t| t.join().ok().flatten())
            .collect();
        (reason, summaries)
    });
    let sources = SourceBook {
        names,
        counters,
        summaries,
    };
    finish(hub, &csv, out, sources, reason, wall)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use navfuse_core::strapdown::NavState;
    use navfuse_core::units::DEG;

    #[test]
    fn a_live_solution_is_csv_and_a_parquet_name_is_refused_before_the_sources_open() {
        let dir = std::env::temp_dir();
        for name in ["live.parquet", "LIVE.PARQUET"] {
            let e = check_out_dir(&dir.join(name)).expect_err("Parquet refused");
            assert!(e.to_string().contains("give --out FILE.csv"), "{e}");
        }
        check_out_dir(&dir.join("live.csv")).expect("a CSV is written");
    }

    fn row(t_s: f64, height_m: f64) -> SolutionRow {
        let v = Vector3::new(0.25, -1.0e-7, 3.0);
        SolutionRow {
            t_s,
            nav: NavState {
                lat_rad: 45.123456789 * DEG,
                lon_rad: -7.5 * DEG,
                height_m,
                v_n: Vector3::new(1.0, -0.000012345, 1.0e-300),
                q_nb: nalgebra::UnitQuaternion::from_euler_angles(0.1, -0.2, 2.9),
            },
            accel_bias: v,
            gyro_bias: v,
            gyro_scale: v,
            accel_scale: v,
            pos_std_m: Vector3::new(1.0, 2.5e10, f64::INFINITY),
            vel_std_mps: v,
            att_std_rad: v,
            accel_bias_std: v,
            gyro_bias_std: v,
            rate_b_radps: v,
            cal: Default::default(),
            cal_std: Default::default(),
            gnss_pos_test_ratio: 0.5,
            gnss_vel_test_ratio: f64::NAN,
            status: Status::DeadReckoning,
        }
    }

    /// What a consumer of the JSON lines reads, computed here from the filter's row: the
    /// values the lines carried before the schema (time, position, velocity, attitude,
    /// position std, status), now under the CSV's column names; non-finite is null.
    fn expected(r: &SolutionRow) -> Vec<(&'static str, serde_json::Value)> {
        let (roll, pitch, yaw) = navfuse_core::rotation::euler_from_quat(&r.nav.q_nb);
        let num = |x: f64| {
            if x.is_finite() {
                serde_json::json!(x)
            } else {
                serde_json::Value::Null
            }
        };
        vec![
            ("time_s", num(r.t_s)),
            ("lat_deg", num(r.nav.lat_rad / DEG)),
            ("lon_deg", num(r.nav.lon_rad / DEG)),
            ("height_m", num(r.nav.height_m)),
            ("vel_n_mps", num(r.nav.v_n.x)),
            ("vel_e_mps", num(r.nav.v_n.y)),
            ("vel_d_mps", num(r.nav.v_n.z)),
            ("roll_deg", num(roll / DEG)),
            ("pitch_deg", num(pitch / DEG)),
            ("yaw_deg", num(yaw / DEG)),
            ("pos_std_n_m", num(r.pos_std_m.x)),
            ("pos_std_e_m", num(r.pos_std_m.y)),
            ("pos_std_d_m", num(r.pos_std_m.z)),
            ("gnss_pos_test_ratio", num(r.gnss_pos_test_ratio)),
            ("gnss_vel_test_ratio", num(r.gnss_vel_test_ratio)),
            ("status", serde_json::json!(r.status.as_str())),
        ]
    }

    /// The JSON lines as `navfuse run` writes them (through [`JsonLines`], one write per
    /// batch): one object per row on one line, the solution CSV's header as the keys in file
    /// order, the filter row's values, the CSV's cells as numbers.
    #[test]
    fn json_lines_are_the_csv_columns_with_the_row_s_values() {
        let rows = [
            row(0.0025, 300.0),
            row(1234.5, f64::NAN),
            row(-0.0, -1.0e-9),
        ];
        let mut sink: Vec<u8> = Vec::new();
        {
            let mut j = JsonLines {
                out: &mut sink,
                buf: Vec::new(),
                writer: JsonLineWriter::new(false),
                failed: false,
            };
            for r in &rows {
                j.row(&navfuse_session::out_row(r));
            }
            j.flush();
        }
        let mut csv = SolutionWriter::new(Vec::new()).expect("header");
        for r in &rows {
            csv.write(&navfuse_session::out_row(r)).expect("csv row");
        }
        let csv = String::from_utf8(csv.finish().expect("csv")).expect("utf-8");
        let mut csv_lines = csv.lines();
        let header: Vec<&str> = csv_lines.next().expect("header").split(',').collect();
        assert_eq!(header, navfuse_io::solution::COLUMNS);
        let text = String::from_utf8(sink).expect("utf-8");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), rows.len());
        assert!(text.ends_with('\n'));
        for ((line, r), csv_line) in lines.iter().zip(&rows).zip(csv_lines) {
            let v: serde_json::Value = serde_json::from_str(line).expect(line);
            for (k, x) in expected(r) {
                assert_eq!(v[k], x, "{k} in {line}");
            }
            // The keys in the order they were written: the CSV's header.
            let names: Vec<&str> = line
                .match_indices("\":")
                .map(|(i, _)| &line[line[..i].rfind('"').map_or(0, |j| j + 1)..i])
                .collect();
            assert_eq!(names, header, "{line}");
            // Every value is the CSV cell, digit for digit (serde_json's default float parser
            // may be 1 ulp off, so the text is compared): null for an empty cell.
            let body = line.strip_prefix('{').and_then(|b| b.strip_suffix('}'));
            let values: Vec<&str> = body
                .expect("an object")
                .split(',')
                .map(|kv| kv.split_once(':').expect("key:value").1)
                .collect();
            let cells: Vec<&str> = csv_line.split(',').collect();
            assert_eq!(values.len(), cells.len(), "{line}");
            for ((name, cell), value) in header.iter().zip(cells).zip(values) {
                let expected = match (cell.is_empty(), *name == "status") {
                    (true, _) => "null".to_string(),
                    (false, true) => format!("\"{cell}\""),
                    (false, false) => cell.to_string(),
                };
                assert_eq!(value, expected, "{name} in {line}");
            }
        }
    }
}
