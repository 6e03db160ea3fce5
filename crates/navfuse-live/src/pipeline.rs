//! Sources on their threads -> bounded channel -> reorder window -> engine -> sinks.

use crate::config::LiveConfig;
use crate::mav_sink::MavlinkSink;
use crate::mav_source::MavlinkSource;
use crate::merge::ReorderWindow;
use crate::serial::{CounterValues, Counters, Lines, SerialSource};
use crate::ubx::UbxDecoder;
use crate::{ImuLineDecoder, LiveError, NmeaDecoder, Source};
use navfuse_config::Plan;
use navfuse_core::Sample;
use navfuse_filter::{Alignment, Engine, Event, OutputRate, SolutionRow, Stats};
use navfuse_io::solution::{OutRow, SolutionWriter};
use std::cell::RefCell;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, RecvTimeoutError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Samples the channel between the source threads and the filter holds.
pub const CHANNEL_CAPACITY: usize = 1024;
/// Most samples the reorder window holds.
pub const WINDOW_CAPACITY: usize = 8192;
/// The solution file is flushed at least this often.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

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
    pub sources: Vec<SourceReport>,
    pub wall_s: f64,
    /// Why the run ended.
    pub stop_reason: String,
}

/// Open the sources of a live config.
pub fn sources(cfg: &LiveConfig) -> Result<Vec<Box<dyn Source>>, LiveError> {
    let mut v: Vec<Box<dyn Source>> = Vec::new();
    if let Some(p) = &cfg.sources.imu_serial {
        v.push(Box::new(SerialSource::new(
            "imu_serial",
            &p.port,
            p.baud,
            Lines::new(ImuLineDecoder::new()),
        )));
    }
    if let Some(p) = &cfg.sources.gnss_nmea {
        v.push(Box::new(SerialSource::new(
            "gnss_nmea",
            &p.port,
            p.baud,
            Lines::new(NmeaDecoder::new(p.time_offset_s)),
        )));
    }
    if let Some(p) = &cfg.sources.gnss_ubx {
        v.push(Box::new(SerialSource::new(
            "gnss_ubx",
            &p.port,
            p.baud,
            UbxDecoder::new(p.time_offset_s),
        )));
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
    jsonl: Option<&'a mut dyn Write>,
    status: Option<&'a mut dyn Write>,
) -> Result<LiveReport, LiveError> {
    if bounds.idle_stop_s.is_none() {
        bounds.idle_stop_s = cfg.merge.idle_stop_s;
    }
    let rate = cfg
        .sinks
        .out_rate_hz
        .map_or(OutputRate::Imu, OutputRate::Hz);
    let jsonl = if cfg.sinks.jsonl { jsonl } else { None };
    let sink = cfg
        .sinks
        .mavlink
        .as_ref()
        .map(MavlinkSink::open)
        .transpose()?;
    run_sources(
        plan,
        sources(cfg)?,
        Sinks {
            window_s: cfg.merge.window_s,
            rate,
            out: cfg.sinks.csv.clone(),
            jsonl,
            mavlink: sink,
            status,
        },
        bounds,
        stop,
    )
}

/// A `Write` shared between the solution writer and the periodic flush.
#[derive(Clone)]
struct Shared(Rc<RefCell<BufWriter<std::fs::File>>>);

impl Write for Shared {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(b)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.borrow_mut().flush()
    }
}

/// Where the solution goes, and how samples are merged before the engine.
pub struct Sinks<'a> {
    /// Reorder window (s of sample time).
    pub window_s: f64,
    pub rate: OutputRate,
    /// The solution CSV.
    pub out: std::path::PathBuf,
    /// One JSON line per row, if given.
    pub jsonl: Option<&'a mut dyn Write>,
    /// MAVLink to a ground station, if given.
    pub mavlink: Option<MavlinkSink>,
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
        mut jsonl,
        mut mavlink,
        mut status,
    } = sinks;
    let out: &Path = &out;
    let wall = Instant::now();
    let write_err = |e: std::io::Error| LiveError::Write {
        path: out.display().to_string(),
        source: e,
    };
    let file = std::fs::File::create(out).map_err(write_err)?;
    let shared = Shared(Rc::new(RefCell::new(BufWriter::new(file))));
    let mut writer =
        SolutionWriter::with_columns(shared.clone(), plan.nav.cal.enabled()).map_err(write_err)?;
    let init = plan.initial.as_ref().map(|(_, i)| *i);
    let mut engine = Engine::<N>::new(&plan.nav, plan.align, init.as_ref(), rate)?;

    // Source threads.
    let (tx, rx) = sync_channel::<(usize, Sample)>(CHANNEL_CAPACITY);
    let quit = Arc::new(AtomicBool::new(false));
    let mut names = Vec::new();
    let mut counters: Vec<Arc<Counters>> = Vec::new();
    let mut threads = Vec::new();
    let n_sources = sources.len();
    for (i, mut src) in sources.into_iter().enumerate() {
        names.push(src.name().to_string());
        counters.push(src.counters());
        let (tx, quit) = (tx.clone(), quit.clone());
        threads.push(std::thread::spawn(move || {
            while !quit.load(Ordering::Relaxed) {
                match src.poll() {
                    Ok(Some(s)) => {
                        if tx.send((i, s)).is_err() {
                            break;
                        }
                    }
                    Ok(None) => {}
                    Err(_) => std::thread::sleep(Duration::from_millis(100)),
                }
            }
            src.summary()
        }));
    }
    drop(tx);

    let mut window = ReorderWindow::new(n_sources, window_s, WINDOW_CAPACITY);
    let mut report = LiveReport {
        t_first: f64::NAN,
        t_last: f64::NAN,
        ..LiveReport::default()
    };
    let mut io_err: Option<std::io::Error> = None;
    let mut jsonl_err: Option<std::io::Error> = None;
    // The newest row's time and state, for the status line.
    let last_row = std::cell::Cell::new((f64::NAN, navfuse_filter::Status::Aligning));
    let mut emit = |r: &SolutionRow| {
        last_row.set((r.t_s, r.status));
        report.rows += 1;
        if report.t_first.is_nan() {
            report.t_first = r.t_s;
        }
        report.t_last = r.t_s;
        if io_err.is_none() {
            if let Err(e) = writer.write(&to_out(r)) {
                io_err = Some(e);
            }
        }
        if let Some(m) = mavlink.as_mut() {
            m.row(r);
        }
        if let Some(j) = jsonl.as_mut() {
            if jsonl_err.is_none() {
                if let Err(e) = writeln!(j, "{}", json_row(r)) {
                    jsonl_err = Some(e);
                }
            }
        }
    };
    let mounting = plan.mounting;
    let mut fed = 0u64;
    let mount = |s: Sample| match (s, mounting) {
        (Sample::Imu(mut m), Some(q_bs)) => {
            m.dtheta_b = q_bs * m.dtheta_b;
            m.dvel_b = q_bs * m.dvel_b;
            Sample::Imu(m)
        }
        (s, _) => s,
    };
    let mut flush_err: Option<std::io::Error> = None;
    let mut last_rx = Instant::now();
    let mut last_flush = Instant::now();
    let (mut last_gnss_t, mut imu_in_second) = (f64::NAN, 0u64);
    let reason = loop {
        if stop.load(Ordering::SeqCst) {
            break "interrupted";
        }
        if bounds
            .duration_s
            .is_some_and(|d| wall.elapsed().as_secs_f64() >= d)
        {
            break "duration reached";
        }
        if bounds.max_samples.is_some_and(|m| fed >= m) {
            break "sample limit reached";
        }
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok((i, s)) => {
                last_rx = Instant::now();
                window.push(i, s);
                while bounds.max_samples.is_none_or(|m| fed < m) {
                    let Some(s) = window.pop_ready() else { break };
                    fed += 1;
                    match &s {
                        Sample::Imu(_) => imu_in_second += 1,
                        Sample::Gnss(g) => last_gnss_t = g.t_s,
                        _ => {}
                    }
                    engine.push(mount(s), &mut emit);
                }
            }
            Err(RecvTimeoutError::Timeout) => {
                if bounds
                    .idle_stop_s
                    .is_some_and(|d| last_rx.elapsed().as_secs_f64() >= d)
                {
                    break "no data from any source";
                }
            }
            Err(RecvTimeoutError::Disconnected) => break "all sources ended",
        }
        if last_flush.elapsed() >= FLUSH_EVERY {
            let second = last_flush.elapsed().as_secs_f64();
            last_flush = Instant::now();
            if let Some(w) = status.as_mut() {
                let (t, state) = last_row.get();
                let st = engine.stats();
                // A status line that cannot be written is not worth stopping the run for.
                let _ = writeln!(
                    w,
                    "live: t {t:.2} s, {}, gnss age {:.1} s, gnss {} used / {} rejected, imu {:.0} Hz",
                    state.as_str(),
                    t - last_gnss_t,
                    st.gnss_pos_used,
                    st.gnss_pos_rejected,
                    imu_in_second as f64 / second
                );
            }
            imu_in_second = 0;
            if let Err(e) = shared.0.borrow_mut().flush() {
                flush_err.get_or_insert(e);
            }
        }
    };
    quit.store(true, Ordering::Relaxed);
    drop(rx);
    while bounds.max_samples.is_none_or(|m| fed < m) {
        let Some(s) = window.drain() else { break };
        fed += 1;
        engine.push(mount(s), &mut emit);
    }
    engine.finish(&mut emit);
    let summaries: Vec<Option<String>> = threads
        .into_iter()
        .map(|t| t.join().ok().flatten())
        .collect();
    if let Some(e) = io_err.or(flush_err) {
        return Err(write_err(e));
    }
    writer.finish().map_err(write_err)?;
    shared.0.borrow_mut().flush().map_err(write_err)?;
    report.stats = engine.stats();
    report.alignment = engine.alignment;
    report.events = engine.events().to_vec();
    report.states = N;
    report.samples = fed;
    report.late = window.late;
    report.sources = names
        .into_iter()
        .zip(counters)
        .zip(summaries)
        .map(|((name, c), summary)| SourceReport {
            name,
            counters: c.get(),
            summary,
        })
        .collect();
    report.wall_s = wall.elapsed().as_secs_f64();
    report.stop_reason = reason.to_string();
    Ok(report)
}

/// A filter row as the solution writer takes it (shared by replay and live sinks).
pub fn to_out(r: &SolutionRow) -> OutRow {
    OutRow {
        t_s: r.t_s,
        lat_rad: r.nav.lat_rad,
        lon_rad: r.nav.lon_rad,
        height_m: r.nav.height_m,
        v_n: r.nav.v_n,
        q_nb: r.nav.q_nb,
        accel_bias: r.accel_bias,
        gyro_bias: r.gyro_bias,
        pos_std_m: r.pos_std_m,
        vel_std_mps: r.vel_std_mps,
        att_std_rad: r.att_std_rad,
        accel_bias_std: r.accel_bias_std,
        gyro_bias_std: r.gyro_bias_std,
        gnss_pos_test_ratio: r.gnss_pos_test_ratio,
        gnss_vel_test_ratio: r.gnss_vel_test_ratio,
        status: r.status.as_str(),
        cal: navfuse_io::solution::CalOut {
            lever_arm_m: r.cal.lever_arm_b,
            gnss_time_offset_s: r.cal.time_offset_s,
            odo_scale: r.cal.odo_scale,
            baro_offset_m: r.cal.baro_offset_m,
            mag_heading_offset_rad: r.cal.mag_heading_rad,
            lever_arm_std_m: r.cal_std.lever_arm_b,
            gnss_time_offset_std_s: r.cal_std.time_offset_s,
            odo_scale_std: r.cal_std.odo_scale,
            baro_offset_std_m: r.cal_std.baro_offset_m,
            mag_heading_offset_std_rad: r.cal_std.mag_heading_rad,
        },
    }
}

/// One solution row as a JSON object (units in the key names, as in the CSV).
fn json_row(r: &SolutionRow) -> serde_json::Value {
    use navfuse_core::units::DEG;
    let (roll, pitch, yaw) = navfuse_core::rotation::euler_from_quat(&r.nav.q_nb);
    let num = |x: f64| {
        if x.is_finite() {
            serde_json::json!(x)
        } else {
            serde_json::Value::Null
        }
    };
    serde_json::json!({
        "t_s": num(r.t_s),
        "lat_deg": num(r.nav.lat_rad / DEG),
        "lon_deg": num(r.nav.lon_rad / DEG),
        "height_m": num(r.nav.height_m),
        "vel_ned_mps": [num(r.nav.v_n.x), num(r.nav.v_n.y), num(r.nav.v_n.z)],
        "rpy_deg": [num(roll / DEG), num(pitch / DEG), num(yaw / DEG)],
        "pos_std_m": [num(r.pos_std_m.x), num(r.pos_std_m.y), num(r.pos_std_m.z)],
        "status": r.status.as_str(),
    })
}
