//! Soak (issue 9 section 6): one hour of simulated 400 Hz MEMS IMU and 5 Hz GNSS through the
//! live path, as fast as it goes: IMU rows as serial CSV lines through `SerialSource` and
//! `ImuLineDecoder`, GNSS epochs arriving 50 ms after their time of validity, the reorder
//! window, the engine, the waiting CSV rows and the solution writer of `navfuse run`
//! (`navfuse_live::pipeline::run_sources`). The resident set size is read from
//! /proc/self/status as the IMU source sends; after the warm-up it must not grow by more than
//! [`RSS_GROWTH_BOUND_KB`].
//!
//! `NAVFUSE_SOAK_S` sets the simulated duration (default 3600 s).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use navfuse_core::{GnssSample, ImuSample, Sample};
use navfuse_filter::OutputRate;
use navfuse_live::pipeline::run_sources;
use navfuse_live::pipeline::Sinks;
use navfuse_live::{Bounds, Counters, ImuLineDecoder, Lines, LiveError, SerialSource, Source};
use navfuse_sim::{simulate, GnssConfig, ImuErrors, Scenario, SimConfig};
use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const IMU_RATE_HZ: f64 = 400.0;
const GNSS_RATE_HZ: f64 = 5.0;
/// A GNSS epoch reaches the filter this long (IMU time) after its time of validity.
const GNSS_LATENCY_S: f64 = 0.05;
/// The IMU source waits for a GNSS epoch that is this much overdue: at hundreds of times real
/// time a descheduled GNSS thread would otherwise fall behind the reorder window (0.2 s) and
/// its epochs be dropped as late, which is a property of the acceleration, not of the path.
const GNSS_WAIT_S: f64 = 0.1;
const WINDOW_S: f64 = 0.2;
/// RSS is compared from this simulated time on: by then the filter has aligned and every
/// buffer (reorder window, waiting CSV rows, writer) has reached its working size.
const WARM_UP_S: f64 = 300.0;
/// Allowed RSS growth after the warm-up. A leak of one 8-byte word per IMU sample over the
/// remaining 55 minutes would be 1.32 M x 8 B = 10.6 MB; 4 MB catches that and leaves room
/// for allocator noise (a freed block not reused, a thread-local cache).
const RSS_GROWTH_BOUND_KB: u64 = 4 * 1024;
/// How often (simulated time) the RSS is recorded.
const RSS_EVERY_S: f64 = 600.0;

const CONFIG: &str = r#"
[imu]
gyro_arw_deg_per_sqrt_h = 0.3
accel_vrw_mps_per_sqrt_h = 0.1
gyro_bias_std_dph = 2.0
gyro_bias_corr_time_s = 300.0
accel_bias_std_mps2 = 0.0002
accel_bias_corr_time_s = 300.0
gyro_bias_initial_std_dph = 20.0
accel_bias_initial_std_mps2 = 0.1
rate_hz = 400.0

[gnss]
pos_std_m = [1.5, 1.5, 3.0]
vel_std_mps = [0.1, 0.1, 0.15]
"#;

fn vm_rss_kb() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS line")
}

fn f64_load(a: &AtomicU64) -> f64 {
    f64::from_bits(a.load(Ordering::Acquire))
}

/// The simulated IMU as the serial line protocol: row j is stamped at the start of increment
/// j and carries its mean rates (the decoder's forward hold turns them back into increment j
/// when row j+1 arrives). A last row closes the final increment.
struct ImuLines {
    imu: Vec<ImuSample>,
    next: usize,
    port: SerialSource<Lines<ImuLineDecoder>>,
    text: String,
    clock: Arc<AtomicU64>,
    /// Time of validity of the next GNSS epoch not yet sent (infinite when all are).
    gnss_next: Arc<AtomicU64>,
    rss: Arc<Mutex<Vec<(f64, u64)>>>,
    next_rss_t: f64,
}

impl ImuLines {
    /// Start time of the next line.
    fn next_t(&self) -> f64 {
        match self.imu.get(self.next) {
            Some(s) => s.t_s - s.dt_s,
            // The closing line.
            None => self.imu.last().map_or(f64::INFINITY, |s| s.t_s),
        }
    }

    fn send_line(&mut self) {
        self.text.clear();
        let n = self.imu.len();
        let (t, w, f) = if self.next < n {
            let s = &self.imu[self.next];
            (s.t_s - s.dt_s, s.dtheta_b / s.dt_s, s.dvel_b / s.dt_s)
        } else {
            let s = &self.imu[n - 1];
            (s.t_s, s.dtheta_b * 0.0, s.dvel_b * 0.0)
        };
        // `{}` prints the shortest text that parses back to the same f64.
        writeln!(
            self.text,
            "{},{},{},{},{},{},{}",
            t, w.x, w.y, w.z, f.x, f.y, f.z
        )
        .expect("format");
        self.port.feed(self.text.as_bytes());
        self.next += 1;
        self.clock.store(t.to_bits(), Ordering::Release);
        if t >= self.next_rss_t || self.next > n {
            self.rss.lock().expect("rss").push((t, vm_rss_kb()));
            self.next_rss_t += RSS_EVERY_S;
        }
    }
}

impl Source for ImuLines {
    fn name(&self) -> &str {
        "imu_lines"
    }

    fn poll(&mut self) -> Result<Option<Sample>, LiveError> {
        if let Some(s) = self.port.take_ready() {
            return Ok(Some(s));
        }
        if self.next > self.imu.len() {
            std::thread::sleep(Duration::from_millis(5));
            return Ok(None);
        }
        if self.next_t() > f64_load(&self.gnss_next) + GNSS_LATENCY_S + GNSS_WAIT_S {
            std::thread::yield_now();
            return Ok(None);
        }
        self.send_line();
        Ok(self.port.take_ready())
    }

    fn counters(&self) -> Arc<Counters> {
        Source::counters(&self.port)
    }
}

/// GNSS epochs released once the IMU stream is [`GNSS_LATENCY_S`] past them.
struct LateGnss {
    gnss: Vec<GnssSample>,
    next: usize,
    clock: Arc<AtomicU64>,
    gnss_next: Arc<AtomicU64>,
    counters: Arc<Counters>,
}

impl Source for LateGnss {
    fn name(&self) -> &str {
        "gnss_sim"
    }

    fn poll(&mut self) -> Result<Option<Sample>, LiveError> {
        // The epoch returned last time has been handed over now (the source thread does that
        // before it polls again), ahead of any IMU line sent later: only now may the IMU
        // source move past it.
        let t_next = self.gnss.get(self.next).map_or(f64::INFINITY, |n| n.t_s);
        self.gnss_next.store(t_next.to_bits(), Ordering::Release);
        match self.gnss.get(self.next) {
            Some(g) if f64_load(&self.clock) >= g.t_s + GNSS_LATENCY_S => {
                let g = *g;
                self.next += 1;
                self.counters.samples.fetch_add(1, Ordering::Relaxed);
                Ok(Some(Sample::Gnss(g)))
            }
            Some(_) => {
                // Not due: the IMU source waits for this thread when it must, so a short
                // sleep costs nothing but leaves the cores to the IMU and the filter.
                std::thread::sleep(Duration::from_micros(100));
                Ok(None)
            }
            None => {
                std::thread::sleep(Duration::from_millis(5));
                Ok(None)
            }
        }
    }

    fn counters(&self) -> Arc<Counters> {
        self.counters.clone()
    }
}

#[test]
fn soak_one_hour_400hz_live_path_memory_flat() {
    let duration_s: f64 = std::env::var("NAVFUSE_SOAK_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3600.0);
    let t_sim = Instant::now();
    let mut cfg = SimConfig::new(Scenario::car(duration_s));
    cfg.imu_rate_hz = IMU_RATE_HZ;
    cfg.imu_errors = ImuErrors::mems();
    let mut gnss_cfg = GnssConfig::standalone();
    gnss_cfg.rate_hz = GNSS_RATE_HZ;
    cfg.gnss = Some(gnss_cfg);
    cfg.truth_rate_hz = 1.0;
    // Position is integrated at the IMU interval rather than 1 ms: four times faster, and
    // exactness of the truth does not matter here.
    cfg.integration.max_ode_step_s = 1.0 / IMU_RATE_HZ;
    cfg.seed = 11;
    let run = simulate(&cfg).expect("simulate");
    let truth_end = *run.truth.last().expect("truth");
    let (imu, mut gnss) = (run.imu, run.gnss);
    // An epoch is sent once the IMU is past it by the latency: drop those the IMU never passes.
    let t_end = imu.last().expect("imu").t_s;
    gnss.retain(|g| g.t_s + GNSS_LATENCY_S <= t_end);
    drop(run.truth);
    let (n_imu, n_gnss) = (imu.len(), gnss.len());
    let sim_wall = t_sim.elapsed();

    let plan = navfuse_config::parse(CONFIG, "soak.toml").expect("config");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("soak.csv");
    let clock = Arc::new(AtomicU64::new(f64::NEG_INFINITY.to_bits()));
    let gnss_next = Arc::new(AtomicU64::new(
        gnss.first().map_or(f64::INFINITY, |g| g.t_s).to_bits(),
    ));
    // The input held in memory for the whole run, to tell it apart from the pipeline's own.
    let input_kb = (n_imu * std::mem::size_of::<ImuSample>()
        + n_gnss * std::mem::size_of::<GnssSample>())
        / 1024;
    let rss = Arc::new(Mutex::new(Vec::new()));
    let rss_before = vm_rss_kb();
    let sources: Vec<Box<dyn Source>> = vec![
        Box::new(ImuLines {
            imu,
            next: 0,
            port: SerialSource::new(
                "imu_lines",
                "/nonexistent",
                921_600,
                Lines::new(ImuLineDecoder::new()),
            ),
            text: String::with_capacity(256),
            clock: clock.clone(),
            gnss_next: gnss_next.clone(),
            rss: rss.clone(),
            next_rss_t: 0.0,
        }),
        Box::new(LateGnss {
            gnss,
            next: 0,
            clock,
            gnss_next,
            counters: Arc::new(Counters::default()),
        }),
    ];
    let bounds = Bounds {
        idle_stop_s: Some(0.5),
        ..Bounds::default()
    };
    let sinks = Sinks {
        window_s: WINDOW_S,
        rate: OutputRate::Hz(10.0),
        out: out.clone(),
        jsonl: None,
        mavlink: None,
        foxglove: None,
        status: None,
    };
    let report = run_sources(
        &plan,
        sources,
        sinks,
        bounds,
        Arc::new(AtomicBool::new(false)),
    )
    .expect("live run");
    let rss_after = vm_rss_kb();
    let rss = rss.lock().expect("rss").clone();

    println!(
        "soak: {duration_s} s simulated ({n_imu} IMU, {n_gnss} GNSS) made in {:.1} s, live path \
         {:.1} s wall ({:.0}x real time), {} rows, stop: {}",
        sim_wall.as_secs_f64(),
        report.wall_s,
        duration_s / report.wall_s,
        report.rows,
        report.stop_reason
    );
    println!(
        "soak: RSS before the run {rss_before} kB, after it (input freed) {rss_after} kB; the \
         simulated input held during the run is {input_kb} kB"
    );
    for (t, kb) in &rss {
        println!(
            "soak: RSS at t = {t:6.0} s: {kb} kB ({} kB without the input)",
            kb.saturating_sub(input_kb as u64)
        );
    }

    // Everything went through, in order, nothing late or corrupt.
    assert_eq!(report.late, 0);
    assert_eq!(report.samples as usize, n_imu + 1 + n_gnss, "{report:?}");
    let imu_c = &report.sources[0].counters;
    assert_eq!(imu_c.bad_lines, 0);
    assert_eq!(imu_c.samples as usize, n_imu + 1);
    assert!(
        report.stats.gnss_pos_used as usize > n_gnss * 9 / 10,
        "{:?}",
        report.stats
    );
    let expected_rows = (duration_s * 10.0) as u64;
    assert!(report.rows + 20 >= expected_rows, "{} rows", report.rows);

    // The filter ran the whole hour: the last row is where the truth is.
    let (rows, _) = navfuse_io::solution::read(&out).expect("solution");
    let last = rows.last().expect("rows");
    assert!(
        (last.t_s - truth_end.t_s).abs() < 0.2,
        "{} vs {}",
        last.t_s,
        truth_end.t_s
    );
    let d = navfuse_core::wgs84::ned_offset(
        truth_end.lat_rad,
        truth_end.lon_rad,
        truth_end.height_m,
        last.lat_rad,
        last.lon_rad,
        last.height_m,
    );
    assert!(d.x.hypot(d.y) < 5.0, "final horizontal error {d:?}");

    // Memory: flat after the warm-up.
    let base = rss
        .iter()
        .find(|(t, _)| *t >= WARM_UP_S.min(duration_s / 2.0))
        .map(|r| r.1)
        .expect("an RSS sample after the warm-up");
    let end = rss.last().expect("rss").1.max(rss_after);
    assert!(
        end <= base + RSS_GROWTH_BOUND_KB,
        "RSS grew from {base} kB to {end} kB (bound {RSS_GROWTH_BOUND_KB} kB)"
    );
}

/// Every sample of a merged list, one per poll, as fast as the pipeline takes them; after a
/// poll that came late (the filter ran long on this thread) it pauses, so that the calling
/// thread's idle check lands right after the long batch.
struct Listed {
    samples: std::vec::IntoIter<Sample>,
    last_poll: Option<Instant>,
    counters: Arc<Counters>,
}

impl Source for Listed {
    fn name(&self) -> &str {
        "listed"
    }

    fn poll(&mut self) -> Result<Option<Sample>, LiveError> {
        if self
            .last_poll
            .is_some_and(|t| t.elapsed() > Duration::from_millis(50))
        {
            std::thread::sleep(Duration::from_millis(30));
        }
        self.last_poll = Some(Instant::now());
        match self.samples.next() {
            Some(s) => {
                self.counters.samples.fetch_add(1, Ordering::Relaxed);
                Ok(Some(s))
            }
            None => {
                std::thread::sleep(Duration::from_millis(5));
                Ok(None)
            }
        }
    }

    fn counters(&self) -> Arc<Counters> {
        self.counters.clone()
    }
}

/// Regression (issue 5, found by the soak once the filter ran on the source thread): the
/// alignment decision replays a minute of buffered samples through the yaw bank in one push,
/// far longer than the idle bound here. That is the filter busy, not the sources idle: the run
/// must go on to the last sample.
#[test]
fn issue5_long_alignment_batch_is_not_idle_sources() {
    let mut cfg = SimConfig::new(Scenario::car(150.0));
    cfg.imu_rate_hz = IMU_RATE_HZ;
    cfg.imu_errors = ImuErrors::mems();
    let mut gnss_cfg = GnssConfig::standalone();
    gnss_cfg.rate_hz = GNSS_RATE_HZ;
    cfg.gnss = Some(gnss_cfg);
    cfg.truth_rate_hz = 1.0;
    cfg.integration.max_ode_step_s = 1.0 / IMU_RATE_HZ;
    cfg.seed = 12;
    let run = simulate(&cfg).expect("simulate");
    let mut samples: Vec<Sample> = run.imu.iter().map(|s| Sample::Imu(*s)).collect();
    samples.extend(run.gnss.iter().map(|g| Sample::Gnss(*g)));
    // GNSS before IMU at equal times, as the merge orders them.
    samples.sort_by(|a, b| {
        let rank = |s: &Sample| u8::from(matches!(s, Sample::Imu(_)));
        a.t_s().total_cmp(&b.t_s()).then(rank(a).cmp(&rank(b)))
    });
    let n = samples.len() as u64;

    let plan = navfuse_config::parse(CONFIG, "soak.toml").expect("config");
    let dir = tempfile::tempdir().expect("tempdir");
    let report = run_sources(
        &plan,
        vec![Box::new(Listed {
            samples: samples.into_iter(),
            last_poll: None,
            counters: Arc::new(Counters::default()),
        })],
        Sinks {
            window_s: WINDOW_S,
            rate: OutputRate::Hz(10.0),
            out: dir.path().join("sol.csv"),
            jsonl: None,
            mavlink: None,
            foxglove: None,
            status: None,
        },
        Bounds {
            idle_stop_s: Some(0.2),
            ..Bounds::default()
        },
        Arc::new(AtomicBool::new(false)),
    )
    .expect("live run");
    println!(
        "{} of {n} samples in {:.2} s wall, alignment {:?}, stop: {}",
        report.samples,
        report.wall_s,
        report.alignment.map(|a| a.method),
        report.stop_reason
    );
    assert!(report.alignment.is_some());
    assert_eq!(report.stop_reason, "no data from any source");
    assert_eq!(report.samples, n);
}
