//! `navfuse run` live pipeline over pseudo-terminals: the sample drive streamed into two ptys
//! (IMU CSV lines, and NMEA sentences or UBX NAV-PVT frames generated from gnss.csv) must give
//! the offline replay's solution of the same data; so must gnss-ins-sim's car drive sent in a
//! device's own CSV layout (reordered fields, deg/s, g, a millisecond time); junk bytes and bad
//! frames in the GNSS stream are survived and counted; a GNSS port that goes away and comes back
//! is reopened while the filter coasts; a VectorNav sensor without time of its own, paced in
//! real time, runs on host time; NMEA's horizontal-only velocity does as well as UBX's full one
//! on gnss-ins-sim's car; the Foxglove WebSocket sink streams the solution to an independent
//! client (Python's `websockets`). Loopback only (pty pairs, 127.0.0.1), bounded in time.

mod common;

use navfuse_core::units::{DEG, STANDARD_GRAVITY};
use navfuse_core::Sample;
use navfuse_live::config::{
    ImuSerialConfig, LiveConfig, MergeConfig, NmeaConfig, Sinks, Sources, UbxConfig,
};
use navfuse_live::nmea::{with_checksum, KNOT_MPS};
use navfuse_live::serialport::{SerialPort, TTYPort};
use navfuse_live::vectornav::{sentence, Check};
use navfuse_live::{Bounds, Counters, LineDecoder, NmeaDecoder, RxTime, StreamDecoder, UbxDecoder};
use std::collections::VecDeque;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// imu.csv rows (header first) and gnss.csv rows (without header).
fn sample_car() -> (Vec<String>, Vec<String>) {
    let d = repo().join("data/sample-car");
    let mut imu = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(d.join("imu.csv.gz")).expect("imu"))
        .read_to_string(&mut imu)
        .expect("gunzip");
    let gnss = std::fs::read_to_string(d.join("gnss.csv")).expect("gnss");
    (
        imu.lines().map(str::to_string).collect(),
        gnss.lines().skip(1).map(str::to_string).collect(),
    )
}

fn hms(t: f64) -> String {
    let cs = (t * 100.0).round() as u64;
    let (s, c) = (cs / 100, cs % 100);
    format!("{:02}{:02}{:02}.{:02}", s / 3600, (s / 60) % 60, s % 60, c)
}

fn ddmm(deg: f64, pos: char, neg: char, wd: usize) -> String {
    let a = deg.abs();
    let d = a.floor();
    let m = (a - d) * 60.0;
    format!(
        "{:0wd$}{:010.7},{}",
        d as u32,
        m,
        if deg >= 0.0 { pos } else { neg }
    )
}

/// One NMEA epoch (GGA, RMC, GST) per gnss.csv row, time of day = t_s (offset 0).
fn nmea_epochs(gnss: &[String]) -> Vec<(f64, Vec<String>)> {
    gnss.iter()
        .map(|row| {
            let c: Vec<f64> = row.split(',').map(|x| x.parse().expect("number")).collect();
            let (t, lat, lon, h, vn, ve) = (c[0], c[1], c[2], c[3], c[4], c[5]);
            let (sn, se, sd) = (c[7], c[8], c[9]);
            let tt = hms(t);
            let (la, lo) = (ddmm(lat, 'N', 'S', 2), ddmm(lon, 'E', 'W', 3));
            let sog = vn.hypot(ve) / KNOT_MPS;
            let cog = ve.atan2(vn).to_degrees().rem_euclid(360.0);
            let gga = format!("$GPGGA,{tt},{la},{lo},1,12,0.8,{h:.3},M,0.0,M,,");
            let rmc = format!("$GPRMC,{tt},A,{la},{lo},{sog:.4},{cog:.3},010126,,,A");
            let gst = format!("$GPGST,{tt},1.0,{sn:.2},{se:.2},0.0,{sn:.2},{se:.2},{sd:.2}");
            (
                t,
                vec![
                    with_checksum(&gga),
                    with_checksum(&rmc),
                    with_checksum(&gst),
                ],
            )
        })
        .collect()
}

/// A NAV-PVT payload (92 bytes, UBX protocol 23) for one gnss.csv row: iTOW = t_s, 3D fix,
/// the row's std as hAcc, vAcc and sAcc.
fn nav_pvt(row: &str) -> Vec<u8> {
    let c: Vec<f64> = row.split(',').map(|x| x.parse().expect("number")).collect();
    let (t, lat, lon, h, vn, ve, vd) = (c[0], c[1], c[2], c[3], c[4], c[5], c[6]);
    let (sn, sd, svn) = (c[7], c[9], c[10]);
    let mut p = vec![0u8; 92];
    let mut put = |at: usize, b: &[u8]| p[at..at + b.len()].copy_from_slice(b);
    let i32e = |x: f64, k: f64| ((x * k).round() as i32).to_le_bytes();
    put(0, &((t * 1e3).round() as u32).to_le_bytes());
    put(20, &[3, 0x01, 0, 12]); // 3D fix, gnssFixOK, 12 satellites
    put(24, &i32e(lon, 1e7));
    put(28, &i32e(lat, 1e7));
    put(32, &i32e(h, 1e3));
    put(36, &i32e(h, 1e3));
    put(40, &((sn * 1e3).round() as u32).to_le_bytes());
    put(44, &((sd * 1e3).round() as u32).to_le_bytes());
    put(48, &i32e(vn, 1e3));
    put(52, &i32e(ve, 1e3));
    put(56, &i32e(vd, 1e3));
    put(60, &i32e(vn.hypot(ve), 1e3));
    put(68, &((svn * 1e3).round() as u32).to_le_bytes()); // sAcc: the file's std_vn
    p
}

/// One NAV-PVT frame per gnss.csv row.
fn ubx_epochs(gnss: &[String]) -> Vec<(f64, Vec<u8>)> {
    gnss.iter()
        .map(|row| {
            let t: f64 = row
                .split(',')
                .next()
                .and_then(|x| x.parse().ok())
                .expect("t");
            (t, navfuse_live::ubx::frame(0x01, 0x07, &nav_pvt(row)))
        })
        .collect()
}

/// The GNSS protocol streamed.
#[derive(Clone, Copy, PartialEq)]
enum Proto {
    Nmea,
    Ubx,
}

/// Decode the epochs' bytes as the live source does, and write what comes out as a GNSS CSV
/// for the offline replay (shortest round-trip formatting, so both runs read the same values),
/// leaving out epochs inside `gap`. Returns the epochs written.
fn offline_gnss(
    proto: Proto,
    epochs: &[(f64, Vec<u8>)],
    gap: Option<(f64, f64)>,
    out: &Path,
) -> usize {
    let c = Counters::default();
    let mut q = VecDeque::new();
    let mut nmea = NmeaDecoder::new(0.0);
    let mut ubx = UbxDecoder::new(0.0);
    for (t, bytes) in epochs {
        if gap.is_some_and(|(a, b)| *t >= a && *t < b) {
            continue;
        }
        match proto {
            Proto::Nmea => {
                for line in String::from_utf8_lossy(bytes).lines() {
                    if let Ok(Some(s)) = nmea.decode(line, RxTime::at(0.0)) {
                        q.push_back(s);
                    }
                }
            }
            Proto::Ubx => ubx.feed(bytes, RxTime::at(0.0), &c, &mut q),
        }
    }
    // NMEA's last epoch is complete only at end of stream.
    if let Some(g) = nmea.flush() {
        q.push_back(Sample::Gnss(g));
    }
    let mut s = String::from(
        "t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,std_n,std_e,std_d,std_vn,std_ve,std_vd,fix_type,num_sats\n",
    );
    let mut n = 0;
    let small = |v: Option<u8>| v.map_or(String::new(), |v| v.to_string());
    for smp in q {
        let Sample::Gnss(g) = smp else { continue };
        // A down component the receiver does not measure is left empty, as the reader wants.
        let opt = |v: Option<navfuse_core::Vector3<f64>>, axes: navfuse_core::VelAxes| {
            v.map_or(",,".to_string(), |v| {
                let d = if axes.measures(2) {
                    v.z.to_string()
                } else {
                    String::new()
                };
                format!("{},{},{d}", v.x, v.y)
            })
        };
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{}\n",
            g.t_s,
            g.lat_rad / DEG,
            g.lon_rad / DEG,
            g.height_m,
            opt(g.vel_n_mps, g.vel_axes),
            opt(g.pos_std_m, navfuse_core::VelAxes::Ned),
            opt(g.vel_std_mps, g.vel_axes),
            small(g.fix.fix_type),
            small(g.fix.num_sats),
        ));
        n += 1;
    }
    std::fs::write(out, s).expect("write gnss");
    n
}

/// A tiny xorshift generator (deterministic junk).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// The epochs' bytes with junk put in front of sentences or frames (and now and then a whole
/// bad record: a sentence or frame whose checksum is wrong). Returns the bytes per epoch, the
/// junk byte count and the bad records written.
fn with_junk(proto: Proto, epochs: &[(f64, Vec<u8>)]) -> (Vec<(f64, Vec<u8>)>, u64, u64) {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let (mut junk, mut bad) = (0u64, 0u64);
    // UBX junk has sync-1 bytes but never a full sync, so nothing waits for a false frame.
    let alphabet: &[u8] = match proto {
        Proto::Nmea => &[b'$', b'\n', 0xff, 0x00, b'*', b'G', b'\r', b','],
        Proto::Ubx => &[0xb5, 0xb5, 0x00, 0xff, b'$', 0x01, 0x07, b'\n'],
    };
    let bad_record: Vec<u8> = match proto {
        Proto::Nmea => b"$GPGGA,000000.00,bad*7F\r\n".to_vec(),
        Proto::Ubx => {
            let mut f = navfuse_live::ubx::frame(0x01, 0x07, &[0u8; 92]);
            let n = f.len();
            f[n - 1] ^= 0x5a;
            f
        }
    };
    let out = epochs
        .iter()
        .map(|(t, bytes)| {
            let records: Vec<Vec<u8>> = match proto {
                Proto::Nmea => bytes
                    .split_inclusive(|&b| b == b'\n')
                    .map(<[u8]>::to_vec)
                    .collect(),
                Proto::Ubx => vec![bytes.clone()],
            };
            let mut v = Vec::new();
            for r in records {
                let n = (rng.next() % 24) as usize;
                v.extend((0..n).map(|_| alphabet[(rng.next() % alphabet.len() as u64) as usize]));
                junk += n as u64;
                if rng.next().is_multiple_of(10) {
                    v.extend_from_slice(&bad_record);
                    junk += bad_record.len() as u64;
                    bad += 1;
                }
                v.extend_from_slice(&r);
            }
            (*t, v)
        })
        .collect();
    (out, junk, bad)
}

fn write_all(port: &mut TTYPort, mut b: &[u8], deadline: Instant) {
    while !b.is_empty() {
        assert!(Instant::now() < deadline, "writer timed out");
        match port.write(b) {
            Ok(n) => b = &b[n..],
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => panic!("pty write: {e}"),
        }
    }
}

/// Where the GNSS port goes away: epochs in `[from, to)` are not sent; at `from` the pty is
/// closed and its path removed, at `to` a new pty appears under the same path.
#[derive(Clone, Copy)]
struct Gap {
    from: f64,
    to: f64,
}

/// A pty pair whose slave is reached through a symlink that can be pointed at a new pair.
fn linked_pair(link: &Path) -> (TTYPort, TTYPort) {
    let (m, s) = TTYPort::pair().expect("pty");
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(s.name().expect("name"), link).expect("symlink");
    (m, s)
}

/// Stream the drive into the two pty masters in time order, then keep the masters open until
/// `done` is dropped.
fn stream(
    mut imu_pty: TTYPort,
    gnss: (TTYPort, TTYPort),
    imu: Vec<(f64, String)>,
    epochs: Vec<(f64, Vec<u8>)>,
    gap: Option<(Gap, PathBuf)>,
    done: std::sync::mpsc::Receiver<()>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let deadline = Instant::now() + Duration::from_secs(50);
        let mut gnss = Some(gnss);
        let mut e = epochs.into_iter().peekable();
        let mut gnss_upto = |t: f64, gnss: &mut Option<(TTYPort, TTYPort)>| {
            while e.peek().is_some_and(|(tg, _)| *tg <= t) {
                let (tg, bytes) = e.next().expect("peeked");
                if let Some((g, link)) = &gap {
                    if tg >= g.from && tg < g.to {
                        if gnss.is_some() {
                            // What the device sent before it goes away must have had the time
                            // to be read: closing the pty discards unread bytes, and a reader
                            // woken a millisecond late (a loaded machine) lost the last epochs.
                            std::thread::sleep(Duration::from_millis(100));
                            // The device goes away: both ends closed, the path gone.
                            *gnss = None;
                            let _ = std::fs::remove_file(link);
                            // Away for a while in wall time too, so opens fail meanwhile.
                            std::thread::sleep(Duration::from_millis(500));
                        }
                        continue;
                    }
                    if gnss.is_none() {
                        // It comes back under the same path; give the reader's backoff
                        // (at most 2 s between tries) time to find it before writing.
                        *gnss = Some(linked_pair(link));
                        std::thread::sleep(Duration::from_secs(3));
                    }
                }
                if let Some((m, _)) = gnss.as_mut() {
                    write_all(m, &bytes, deadline);
                }
            }
        };
        for (t, line) in &imu {
            write_all(&mut imu_pty, format!("{line}\n").as_bytes(), deadline);
            gnss_upto(*t, &mut gnss);
        }
        // Epochs after the last IMU row (the file merge drops them; the live run must too).
        gnss_upto(f64::INFINITY, &mut gnss);
        let _ = done.recv_timeout(Duration::from_secs(50));
    })
}

struct Run {
    report: navfuse_live::LiveReport,
    live_csv: PathBuf,
    offline_csv: PathBuf,
    gnss_epochs: usize,
    junk_bytes: u64,
    bad_records: u64,
    offline_imu_samples: u64,
    _dir: tempfile::TempDir,
}

/// A drive to stream: the sensor setup, the IMU rows as the offline replay reads them (header
/// first), and what the IMU port carries and how the live source is told to read it.
struct Drive {
    config: PathBuf,
    imu: Vec<String>,
    gnss: Vec<String>,
    /// (data time, line) per streamed line; the time places the GNSS epochs between lines.
    imu_lines: Vec<(f64, String)>,
    /// The `[sources.imu_serial]` keys past port and baud.
    imu_source: ImuSerialConfig,
}

fn row_time(row: &str) -> f64 {
    row.split(',')
        .next()
        .and_then(|x| x.parse().ok())
        .unwrap_or(f64::NEG_INFINITY)
}

/// The sample drive, its IMU rows streamed as they are (the default line format).
fn sample_car_drive() -> Drive {
    let (imu, gnss) = sample_car();
    Drive {
        config: repo().join("data/sample-car/config.toml"),
        imu_lines: imu.iter().map(|r| (row_time(r), r.clone())).collect(),
        imu,
        gnss,
        imu_source: ImuSerialConfig::default(),
    }
}

fn run(proto: Proto, junk: bool, gap: Option<Gap>) -> Run {
    run_drive(sample_car_drive(), proto, junk, gap)
}

fn run_drive(drive: Drive, proto: Proto, junk: bool, gap: Option<Gap>) -> Run {
    let dir = tempfile::tempdir().expect("tempdir");
    let Drive {
        config,
        imu,
        gnss,
        imu_lines,
        imu_source,
    } = drive;
    let clean: Vec<(f64, Vec<u8>)> = match proto {
        Proto::Nmea => nmea_epochs(&gnss)
            .into_iter()
            .map(|(t, v)| (t, v.concat().into_bytes()))
            .collect(),
        Proto::Ubx => ubx_epochs(&gnss),
    };
    let gnss_csv = dir.path().join("gnss_live.csv");
    let gnss_epochs = offline_gnss(proto, &clean, gap.map(|g| (g.from, g.to)), &gnss_csv);
    let (epochs, junk_bytes, bad_records) = if junk {
        with_junk(proto, &clean)
    } else {
        (clean, 0, 0)
    };
    let imu_csv = dir.path().join("imu.csv");
    std::fs::write(&imu_csv, imu.join("\n") + "\n").expect("imu");

    // Offline replay of the same inputs.
    let offline_csv = dir.path().join("offline.csv");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_navfuse"))
        .arg("replay")
        .arg("--config")
        .arg(&config)
        .arg("--imu")
        .arg(&imu_csv)
        .arg("--gnss")
        .arg(&gnss_csv)
        .args(["--out-rate", "10", "--quiet", "--out"])
        .arg(&offline_csv)
        .output()
        .expect("run navfuse");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let offline_imu_samples = String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| {
            l.strip_prefix("imu samples: ")
                .and_then(|n| n.trim().parse().ok())
        })
        .expect("summary has the imu sample count");

    // Live run over two pty pairs; the GNSS one through a path that may go away.
    let (imu_master, imu_slave) = TTYPort::pair().expect("pty");
    let gnss_link = dir.path().join("gnss-tty");
    let gnss_pair = linked_pair(&gnss_link);
    let gnss_port = gnss_link.display().to_string();
    let live_csv = dir.path().join("live.csv");
    let mut sources = Sources {
        imu_serial: Some(ImuSerialConfig {
            port: imu_slave.name().expect("name"),
            baud: 115_200,
            ..imu_source
        }),
        ..Sources::default()
    };
    match proto {
        Proto::Nmea => {
            sources.gnss_nmea = Some(NmeaConfig {
                port: gnss_port,
                baud: 9600,
                time_offset_s: 0.0,
                ..NmeaConfig::default()
            })
        }
        Proto::Ubx => {
            sources.gnss_ubx = Some(UbxConfig {
                port: gnss_port,
                baud: 115_200,
                time_offset_s: 0.0,
                ..UbxConfig::default()
            })
        }
    }
    let cfg = LiveConfig {
        sources,
        // Streamed faster than real time: order by the sources' progress, not a 0.2 s window.
        merge: MergeConfig {
            window_s: 1.0e6,
            // Longer than the 3 s the writer waits for a reopen.
            idle_stop_s: Some(if gap.is_some() { 5.0 } else { 2.0 }),
        },
        sinks: Sinks {
            csv: live_csv.clone(),
            jsonl: false,
            out_rate_hz: Some(10.0),
            ..Sinks::default()
        },
    };
    let plan = navfuse_config::load(&config).expect("config");
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let writer = stream(
        imu_master,
        gnss_pair,
        imu_lines,
        epochs,
        gap.map(|g| (g, gnss_link.clone())),
        done_rx,
    );
    let mut status = Vec::new();
    let report = navfuse_live::run(
        &plan,
        &cfg,
        Bounds {
            duration_s: Some(50.0),
            ..Bounds::default()
        },
        Arc::new(AtomicBool::new(false)),
        None,
        Some(&mut status),
    )
    .expect("live run");
    // One status line a second: state, GNSS age, accepted/rejected, IMU rate.
    let status = String::from_utf8(status).expect("status text");
    let lines: Vec<&str> = status.lines().collect();
    println!(
        "{} status lines in {:.1} s, last: {}",
        lines.len(),
        report.wall_s,
        lines.last().unwrap_or(&"")
    );
    assert!(
        lines.len() as f64 >= report.wall_s.floor() - 1.0,
        "{} status lines in {:.1} s:\n{status}",
        lines.len(),
        report.wall_s
    );
    for l in &lines {
        assert!(
            l.starts_with("live: t ")
                && l.contains(" s, ")
                && l.contains("gnss age")
                && l.contains(" used / ")
                && l.ends_with(" Hz"),
            "{l}"
        );
    }
    drop(done_tx);
    writer.join().expect("writer");
    drop(imu_slave);
    Run {
        report,
        live_csv,
        offline_csv,
        gnss_epochs,
        junk_bytes,
        bad_records,
        offline_imu_samples,
        _dir: dir,
    }
}

/// (t_s, lat_deg, lon_deg, height_m) of a solution CSV.
fn positions(p: &Path) -> Vec<[f64; 4]> {
    std::fs::read_to_string(p)
        .expect("solution")
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l
                .split(',')
                .take(4)
                .map(|x| x.parse().expect("number"))
                .collect();
            [c[0], c[1], c[2], c[3]]
        })
        .collect()
}

fn assert_same_solution(r: &Run) {
    let live = positions(&r.live_csv);
    let offline = positions(&r.offline_csv);
    assert!(offline.len() > 2000, "offline rows {}", offline.len());
    assert_eq!(live.len(), offline.len(), "row counts");
    let r_e = 6.378e6;
    let mut worst = 0.0f64;
    for (a, b) in live.iter().zip(&offline) {
        assert_eq!(a[0], b[0], "row times");
        let dn = (a[1] - b[1]) * DEG * r_e;
        let de = (a[2] - b[2]) * DEG * r_e * (a[1] * DEG).cos();
        let dd = a[3] - b[3];
        worst = worst.max((dn * dn + de * de + dd * dd).sqrt());
    }
    println!(
        "live vs offline: {} rows, worst position difference {worst:.3e} m",
        live.len()
    );
    assert!(
        worst < 1e-3,
        "live vs offline position differs by {worst} m"
    );
}

#[test]
fn live_ptys_match_offline_replay() {
    let r = run(Proto::Nmea, false, None);
    let rep = &r.report;
    assert_eq!(rep.stop_reason, "no data from any source");
    assert_eq!(rep.late, 0);
    assert_eq!(rep.stats.imu_samples, r.offline_imu_samples);
    let gnss = &rep.sources[1].counters;
    assert_eq!(gnss.samples as usize, r.gnss_epochs);
    assert_eq!(gnss.bad_lines, 0);
    assert_eq!(rep.sources[0].counters.bad_lines, 0);
    assert_same_solution(&r);
}

#[test]
fn live_nmea_junk_is_skipped_and_counted() {
    let r = run(Proto::Nmea, true, None);
    let rep = &r.report;
    let gnss = &rep.sources[1].counters;
    assert!(r.junk_bytes > 1000, "junk {}", r.junk_bytes);
    assert!(gnss.bad_lines > 0);
    assert!(
        gnss.corrupt_bytes > r.junk_bytes / 2,
        "{} of {}",
        gnss.corrupt_bytes,
        r.junk_bytes
    );
    assert!(gnss.corrupt_bytes <= r.junk_bytes);
    // Junk only between sentences: every epoch survives, so the solution is unchanged.
    assert_eq!(gnss.samples as usize, r.gnss_epochs);
    assert_same_solution(&r);
}

/// UBX NAV-PVT with junk between frames and bad-checksum frames: every junk byte is counted,
/// every bad frame is counted, every good epoch is used, and the solution is the offline one.
#[test]
fn live_ubx_nav_pvt_matches_offline_replay_through_junk() {
    let r = run(Proto::Ubx, true, None);
    let rep = &r.report;
    let gnss = &rep.sources[1].counters;
    println!(
        "ubx: {} epochs, {} junk bytes, {} bad frames; counted {} corrupt bytes, {} bad frames",
        gnss.samples, r.junk_bytes, r.bad_records, gnss.corrupt_bytes, gnss.bad_lines
    );
    assert!(r.junk_bytes > 1000 && r.bad_records > 10);
    assert_eq!(gnss.samples as usize, r.gnss_epochs);
    assert_eq!(gnss.bad_lines, r.bad_records);
    assert_eq!(gnss.corrupt_bytes, r.junk_bytes);
    assert_eq!(rep.late, 0);
    assert_eq!(rep.stats.imu_samples, r.offline_imu_samples);
    assert_same_solution(&r);
}

/// The GNSS device disappears for 30 s of the drive and comes back under the same path: the
/// source reopens it with backoff, the filter coasts (dead reckoning) meanwhile, and the result
/// is the offline replay of the same data with that stretch of GNSS missing.
#[test]
fn live_gnss_port_closed_and_reopened_while_coasting() {
    let gap = Gap {
        from: 150.0,
        to: 180.0,
    };
    let r = run(Proto::Ubx, false, Some(gap));
    let rep = &r.report;
    let gnss = &rep.sources[1].counters;
    println!(
        "reopen: {} reopens, {} failed opens, {} epochs",
        gnss.reopens, gnss.open_failures, gnss.samples
    );
    assert!(gnss.reopens >= 1, "{gnss:?}");
    assert!(gnss.open_failures >= 1, "{gnss:?}");
    assert_eq!(gnss.samples as usize, r.gnss_epochs);
    let status = statuses(&r.live_csv);
    let in_gap: Vec<&(f64, String)> = status
        .iter()
        .filter(|(t, _)| *t > gap.from + 5.0 && *t < gap.to - 0.5)
        .collect();
    assert!(!in_gap.is_empty());
    assert!(
        in_gap.iter().all(|(_, s)| s == "dead_reckoning"),
        "{:?}",
        in_gap.iter().find(|(_, s)| s != "dead_reckoning")
    );
    assert!(status
        .iter()
        .filter(|(t, _)| *t > gap.to + 10.0)
        .all(|(_, s)| s != "dead_reckoning"));
    assert_same_solution(&r);
}

/// (t_s, status) of a solution CSV.
fn statuses(p: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(p).expect("solution");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let k = header
        .iter()
        .position(|h| *h == "status")
        .expect("status column");
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (c[0].parse().expect("t"), c[k].to_string())
        })
        .collect()
}

/// gnss-ins-sim's car drive (../shared/data), its IMU rows streamed as they are.
fn car_mems_drive(data: &Path) -> Drive {
    let d = data.join("gnss-ins-sim/car_mems");
    let read = |f: &str| std::fs::read_to_string(d.join(f)).expect("car_mems");
    let imu: Vec<String> = read("imu.csv").lines().map(str::to_string).collect();
    let gnss: Vec<String> = read("gnss.csv")
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect();
    Drive {
        config: repo().join("configs/gnss-ins-sim-car-mems.toml"),
        imu_lines: imu.iter().map(|r| (row_time(r), r.clone())).collect(),
        imu,
        gnss,
        imu_source: ImuSerialConfig::default(),
    }
}

/// gnss-ins-sim's car drive (../shared/data) as a device with its own line layout:
/// semicolon-separated, a sequence number first, accel (g) and gyro (deg/s) fields out of order,
/// the device time in whole milliseconds in the middle, a status word last.
fn car_mems_reordered(data: &Path) -> Drive {
    let Drive { imu, gnss, .. } = car_mems_drive(data);
    let mut lines = vec![(
        f64::NEG_INFINITY,
        "n;az_g;gx_dps;ay_g;t_ms;gy_dps;ax_g;gz_dps;status".to_string(),
    )];
    let (dps, g) = (|x: f64| x / DEG, |x: f64| x / STANDARD_GRAVITY);
    for (k, row) in imu.iter().skip(1).enumerate() {
        let c: Vec<f64> = row.split(',').map(|x| x.parse().expect("number")).collect();
        let t_ms = (c[0] * 1e3).round();
        // Whole milliseconds give back the very same seconds (so row times compare equal).
        assert_eq!(t_ms / 1e3, c[0], "{row}");
        lines.push((
            c[0],
            format!(
                "{k};{};{};{};{t_ms};{};{};{};ok",
                g(c[6]),
                dps(c[1]),
                g(c[5]),
                dps(c[2]),
                g(c[4]),
                dps(c[3])
            ),
        ));
    }
    // What a user writes in [sources.imu_serial] for this device.
    let imu_source: ImuSerialConfig = toml::from_str(
        r#"
        port = ""
        baud = 0
        separator = "semicolon"
        field_count = 9
        gyro_unit = "deg/s"
        accel_unit = "g"
        time_unit = "ms"
        [columns]
        time = 4
        gyro_x = 2
        gyro_y = 5
        gyro_z = 7
        accel_x = 6
        accel_y = 3
        accel_z = 1
        "#,
    )
    .expect("imu_serial keys");
    Drive {
        config: repo().join("configs/gnss-ins-sim-car-mems.toml"),
        imu,
        gnss,
        imu_lines: lines,
        imu_source,
    }
}

/// A CSV IMU whose fields are in another order and other units, with a millisecond device
/// time: the live solution is the offline replay of the original file.
#[test]
fn live_csv_layout_reordered_deg_g_ms_matches_offline_replay() {
    let Some(data) = common::shared_data() else {
        return;
    };
    let drive = car_mems_reordered(&data);
    let rows = drive.imu.len() as u64 - 1;
    let r = run_drive(drive, Proto::Nmea, false, None);
    let rep = &r.report;
    assert_eq!(rep.stop_reason, "no data from any source");
    assert_eq!(rep.late, 0);
    let imu = &rep.sources[0].counters;
    // The header is skipped, every data line decodes.
    assert_eq!(imu.bad_lines, 0);
    assert_eq!(imu.samples, rows);
    assert_eq!(rep.stats.imu_samples, r.offline_imu_samples);
    assert_eq!(rep.sources[1].counters.samples as usize, r.gnss_epochs);
    assert_same_solution(&r);
}

/// Issue 25, item 11: no source invents a component it does not measure. NMEA's RMC gives
/// speed and course over ground, nothing vertical; the car climbs and descends at up to
/// 1.4 m/s, so a down velocity of 0 weighed at the config's 0.05 m/s got whole velocity
/// epochs rejected (their good horizontal part with them). Streamed as GGA/RMC/GST, car_mems
/// must now be as accurate horizontally as the same epochs sent as UBX NAV-PVT (within 5%),
/// and a horizontal velocity update is a 2-dof one that the gate keeps.
#[test]
fn issue_25_nmea_horizontal_velocity_is_as_good_as_ubx() {
    let Some(data) = common::shared_data() else {
        return;
    };
    let truth = data.join("gnss-ins-sim/car_mems/truth.csv");
    let horizontal = |r: &Run| {
        let s = common::evaluate(&r.live_csv, &truth, &[]);
        common::num(&s, &["horizontal_m", "rms"])
    };
    let nmea = run_drive(car_mems_drive(&data), Proto::Nmea, false, None);
    let ubx = run_drive(car_mems_drive(&data), Proto::Ubx, false, None);
    for (name, r) in [("nmea", &nmea), ("ubx", &ubx)] {
        let st = &r.report.stats;
        println!(
            "car_mems over a pty as {name}: {} epochs; velocity {} used, {} rejected; \
             position {} used, {} rejected; horizontal rms {:.3} m",
            r.gnss_epochs,
            st.gnss_vel_used,
            st.gnss_vel_rejected,
            st.gnss_pos_used,
            st.gnss_pos_rejected,
            horizontal(r)
        );
        assert_eq!(r.report.stop_reason, "no data from any source");
        assert_same_solution(r);
    }
    let (h_nmea, h_ubx) = (horizontal(&nmea), horizontal(&ubx));
    assert!(
        h_nmea <= 1.05 * h_ubx,
        "NMEA horizontal rms {h_nmea:.3} m, UBX {h_ubx:.3} m"
    );
    // The white noise is as stated: a consistent filter rejects (next to) nothing.
    let st = &nmea.report.stats;
    assert!(
        st.gnss_vel_rejected * 100 <= st.gnss_vel_used,
        "{} of {} NMEA velocity epochs rejected",
        st.gnss_vel_rejected,
        st.gnss_vel_used + st.gnss_vel_rejected
    );
}

/// Linear interpolation in a table of (x, y) sorted by x; `None` outside it.
fn interp(table: &[(f64, f64)], x: f64) -> Option<f64> {
    let i = table.partition_point(|p| p.0 <= x);
    if i == 0 || i == table.len() {
        return None;
    }
    let ((x0, y0), (x1, y1)) = (table[i - 1], table[i]);
    Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
}

/// A VectorNav VN-100 sending `$VNIMU` at 100 Hz (some with the CRC, some damaged) over a pty,
/// paced in real time, with NMEA GNSS arriving 100 ms after each epoch's time of validity; both
/// sources on host time. The sample drive from 50 s to 85 s: 10 s at rest, then driving off.
/// Host time cannot reproduce the replay exactly, so the solution is held against the truth.
#[test]
fn live_vectornav_on_host_time_aligns_and_tracks_the_truth() {
    const T0: f64 = 50.0;
    const T1: f64 = 85.0;
    const GNSS_LATENCY_S: f64 = 0.1;
    let dir = tempfile::tempdir().expect("tempdir");
    let (imu, gnss) = sample_car();
    let truth_text =
        std::fs::read_to_string(repo().join("data/sample-car/truth.csv")).expect("truth");
    // t, lat, lon (deg), roll, pitch, yaw (rad) at 10 Hz from 0 s.
    let truth: Vec<[f64; 6]> = truth_text
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            [c[0], c[1], c[2], c[7] * DEG, c[8] * DEG, c[9] * DEG]
        })
        .collect();
    // The magnetometer sees a field pointing to true north and down (the filter takes the
    // declination as 0 when none is configured), turned into the body by the true attitude,
    // since the filter uses it for heading.
    let field_n_gauss = navfuse_core::Vector3::new(0.23, 0.0, 0.42);
    let mag_b = |t: f64| {
        let r = &truth[((t * 10.0).round() as usize).min(truth.len() - 1)];
        let q_nb = navfuse_core::rotation::quat_from_euler(r[3], r[4], r[5]);
        q_nb.inverse() * field_n_gauss
    };
    // (data time to write at, IMU?, bytes).
    let mut events: Vec<(f64, bool, Vec<u8>)> = Vec::new();
    let mut corrupt = 0u64;
    let mut sentences = 0u64;
    for row in imu.iter().skip(1) {
        let c: Vec<f64> = row.split(',').map(|x| x.parse().expect("number")).collect();
        if !(T0..T1).contains(&c[0]) {
            continue;
        }
        let m = mag_b(c[0]);
        let body = format!(
            "VNIMU,{:+.4},{:+.4},{:+.4},{:+.5},{:+.5},{:+.5},{:+.7},{:+.7},{:+.7},+25.0,+101.300",
            m.x, m.y, m.z, c[4], c[5], c[6], c[1], c[2], c[3]
        );
        let check = if sentences % 3 == 2 {
            Check::Crc16
        } else {
            Check::Checksum8
        };
        let mut bytes = Vec::new();
        if sentences >= 150 && sentences % 100 == 0 {
            // The same sentence with one field damaged in transit, its check unchanged.
            let good = sentence(&body, check);
            bytes.extend(good.replacen("+25.0", "+26.0", 1).into_bytes());
            corrupt += 1;
        }
        bytes.extend(sentence(&body, check).into_bytes());
        events.push((c[0], true, bytes));
        sentences += 1;
    }
    for (t, v) in nmea_epochs(&gnss) {
        if (T0..T1).contains(&t) {
            events.push((t + GNSS_LATENCY_S, false, v.concat().into_bytes()));
        }
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0));

    let (mut imu_master, imu_slave) = TTYPort::pair().expect("pty");
    let (mut gnss_master, gnss_slave) = TTYPort::pair().expect("pty");
    let live_csv = dir.path().join("live.csv");
    let text = format!(
        r#"
        [sources.imu_serial]
        port = "{}"
        baud = 115200
        protocol = "vectornav"
        rate_hz = 100.0
        latency_s = 0.0
        [sources.gnss_nmea]
        port = "{}"
        baud = 9600
        time_base = "host"
        latency_s = {GNSS_LATENCY_S}
        [merge]
        window_s = 0.5
        idle_stop_s = 2.0
        [sinks]
        csv = "{}"
        out_rate_hz = 10.0
        "#,
        imu_slave.name().expect("name"),
        gnss_slave.name().expect("name"),
        live_csv.display()
    );
    let cfg = LiveConfig::parse(&text, "vectornav.toml").expect("live config");
    let plan = navfuse_config::load(&repo().join("data/sample-car/config.toml")).expect("config");

    // The writer: each record at its data time (from T0) in host time; when each IMU sentence
    // went out, as (host time, data time).
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let writer = std::thread::spawn(move || {
        // Time for the reader to open its port (what waited before is dropped).
        let start = Instant::now() + Duration::from_millis(300);
        let deadline = start + Duration::from_secs_f64(T1 - T0 + 10.0);
        let mut sent = Vec::new();
        for (t, is_imu, bytes) in &events {
            let due = start + Duration::from_secs_f64(t - T0);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            if *is_imu {
                write_all(&mut imu_master, bytes, deadline);
                sent.push((navfuse_live::host_time::now_s(), *t));
            } else {
                write_all(&mut gnss_master, bytes, deadline);
            }
        }
        let _ = done_rx.recv_timeout(Duration::from_secs(20));
        sent
    });
    let report = navfuse_live::run(
        &plan,
        &cfg,
        Bounds {
            duration_s: Some(T1 - T0 + 15.0),
            ..Bounds::default()
        },
        Arc::new(AtomicBool::new(false)),
        None,
        None,
    )
    .expect("live run");
    drop(done_tx);
    let sent = writer.join().expect("writer");
    drop((imu_slave, gnss_slave));

    let vn = &report.sources[0].counters;
    let gnss_c = &report.sources[1].counters;
    println!(
        "vectornav: {sentences} sentences sent ({corrupt} damaged), {} lines, {} samples, {} bad; \
         gnss {} epochs; filter imu samples {}, duplicates {}, gaps {}; wall {:.1} s, {}",
        vn.lines,
        vn.samples,
        vn.bad_lines,
        gnss_c.samples,
        report.stats.imu_samples,
        report.stats.imu_duplicates,
        report.stats.imu_gaps,
        report.wall_s,
        report.stop_reason
    );
    assert_eq!(report.stop_reason, "no data from any source");
    assert!(corrupt >= 20, "{corrupt}");
    // Every damaged sentence counted, none decoded; the good ones (less the few written before
    // the port was open) decoded into IMU, magnetometer and barometer samples.
    assert_eq!(vn.bad_lines, corrupt);
    assert!(vn.samples >= 3 * (sentences * 98 / 100), "{vn:?}");
    assert_eq!(vn.samples % 3, 0);
    // Everything decoded reached the filter but the first GNSS epoch, which the reorder window
    // may find late: NMEA's first epoch is only known complete when the next one starts, a GNSS
    // period after its time. The filter's IMU count leaves out the samples before it started.
    assert!(report.late <= 1, "{} late", report.late);
    assert_eq!(report.samples + report.late, vn.samples + gnss_c.samples);
    assert!(report.stats.imu_samples >= sentences * 95 / 100);
    // Host stamps never repeat, even when the filter kept the reader busy.
    assert_eq!(report.stats.imu_duplicates, 0);
    assert!(gnss_c.samples >= 33, "{gnss_c:?}");
    // Levelled at rest and the heading from the sentences' magnetometer (the sample setup
    // leaves magnetometer aiding on).
    assert!(
        matches!(
            report.alignment.map(|a| a.method),
            Some(navfuse_filter::AlignMethod::Magnetometer { .. })
        ),
        "{:?}",
        report.alignment
    );
    common::assert_no_nan(&live_csv);

    // Host time -> data time through the writer's record, then against the truth.
    let lat: Vec<(f64, f64)> = truth.iter().map(|r| (r[0], r[1])).collect();
    let lon: Vec<(f64, f64)> = truth.iter().map(|r| (r[0], r[2])).collect();
    let status = statuses(&live_csv);
    let r_e = 6.378e6;
    let mut errors = Vec::new();
    for (p, (_, st)) in positions(&live_csv).iter().zip(&status) {
        if st == "aligning" {
            continue;
        }
        let Some(t) = interp(&sent, p[0]) else {
            continue;
        };
        let (Some(la), Some(lo)) = (interp(&lat, t), interp(&lon, t)) else {
            continue;
        };
        let dn = (p[1] - la) * DEG * r_e;
        let de = (p[2] - lo) * DEG * r_e * (la * DEG).cos();
        errors.push((t, dn.hypot(de)));
    }
    let last = status.last().map(|s| s.1.clone()).unwrap_or_default();
    let worst = errors.iter().map(|e| e.1).fold(0.0, f64::max);
    let rms = (errors.iter().map(|e| e.1 * e.1).sum::<f64>() / errors.len().max(1) as f64).sqrt();
    let tail = errors
        .iter()
        .filter(|e| e.0 > T1 - 10.0)
        .map(|e| e.1)
        .fold(0.0, f64::max);
    println!(
        "vectornav: {} rows navigating, horizontal error vs truth rms {rms:.2} m, max {worst:.2} m, \
         max over the last 10 s {tail:.2} m; last status {last}",
        errors.len()
    );
    assert_eq!(last, "nominal");
    // Aligned before the drive's last 10 s, and tracking.
    assert!(errors.iter().any(|e| e.0 < T1 - 10.0), "aligned too late");
    // GNSS noise is 1.5 m per axis; host time adds the jitter of the reads.
    assert!(tail < 3.0, "horizontal error {tail} m");
    assert!(rms < 3.0, "horizontal rms {rms} m");
}

/// `[imu.calibration]` reaches live through the same raw-to-body conversion as replay: with a
/// calibration in the config, live over ptys still gives the offline replay's solution (and
/// that solution is not the uncalibrated one).
#[test]
fn live_applies_the_imu_calibration_as_replay_does() {
    let mut drive = sample_car_drive();
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = dir.path().join("calibrated.toml");
    let text = std::fs::read_to_string(&drive.config).expect("config")
        + "\n[imu.calibration]\naccel_bias_mps2 = [0.02, -0.01, 0.03]\n\
           accel_scale_ppm = [2000.0, -1000.0, 500.0]\n\
           gyro_bias_dph = [20.0, -10.0, 5.0]\n\
           gyro_misalignment_deg = [[0.0, 0.1, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]\n";
    std::fs::write(&cfg, text).expect("write config");
    drive.config = cfg;
    let r = run_drive(drive, Proto::Nmea, false, None);
    assert_eq!(r.report.stats.imu_samples, r.offline_imu_samples);
    assert_same_solution(&r);
    let plain = run(Proto::Nmea, false, None);
    let (a, b) = (positions(&r.live_csv), positions(&plain.live_csv));
    let moved = a
        .iter()
        .zip(&b)
        .map(|(p, q)| {
            let dn = (p[1] - q[1]) * DEG * 6.378e6;
            let de = (p[2] - q[2]) * DEG * 6.378e6 * (p[1] * DEG).cos();
            (dn * dn + de * de).sqrt()
        })
        .fold(0.0f64, f64::max);
    println!("the calibration moves the live solution by up to {moved:.3} m");
    assert!(moved > 0.01, "the calibration changed nothing ({moved} m)");
}

/// Stream the IMU lines and the GNSS epochs into the two pty masters at `speed` times real
/// time; returns when the last byte was written, and the masters (kept open until the run
/// has ended, as a device that stays connected).
fn paced_stream(
    mut imu_pty: TTYPort,
    mut gnss_pty: TTYPort,
    imu: Vec<(f64, String)>,
    epochs: Vec<(f64, Vec<u8>)>,
    speed: f64,
) -> std::thread::JoinHandle<(Instant, TTYPort, TTYPort)> {
    std::thread::spawn(move || {
        let deadline = Instant::now() + Duration::from_secs(60);
        let start = Instant::now();
        let t0 = imu.first().map_or(0.0, |l| l.0);
        let mut e = epochs.into_iter().peekable();
        for (t, line) in &imu {
            let due = start + Duration::from_secs_f64(((t - t0) / speed).max(0.0));
            let now = Instant::now();
            if due > now + Duration::from_millis(2) {
                std::thread::sleep(due - now);
            }
            write_all(&mut imu_pty, format!("{line}\n").as_bytes(), deadline);
            while let Some((_, bytes)) = e.next_if(|(tg, _)| tg <= t) {
                write_all(&mut gnss_pty, &bytes, deadline);
            }
        }
        (Instant::now(), imu_pty, gnss_pty)
    })
}

/// Issue 20: the Foxglove WebSocket sink of `navfuse run`. An independent client (Python's
/// `websockets`, tests/scripts/foxglove_client.py) connects to the sink on a free loopback
/// port, subscribes to every advertised channel and decodes what comes, while the sample drive
/// streams into two ptys (IMU lines, NMEA) at 20x real time: every message fits the JSON schema
/// its channel advertised, the positions are the solution CSV's at the same times, the first
/// message came while the drive was still streaming, every message the sink sent arrived, and
/// the run stops by itself (3 s without data), closing the connection.
#[test]
fn issue_20_foxglove_websocket_sink_streams_the_solution_to_a_client() {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    let python = match common::python_venv(
        "websockets-venv",
        "websockets.sync.client",
        &["websockets>=12"],
    ) {
        Ok(p) => p,
        Err(why) => {
            println!("skipped: {why}");
            return;
        }
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let (imu, gnss) = sample_car();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("free port")
        .port();
    let (imu_master, imu_slave) = TTYPort::pair().expect("pty");
    let (gnss_master, gnss_slave) = TTYPort::pair().expect("pty");
    let csv = dir.path().join("live.csv");
    let live = dir.path().join("live.toml");
    std::fs::write(
        &live,
        format!(
            "[sources.imu_serial]\nport = \"{}\"\nbaud = 115200\n\n\
             [sources.gnss_nmea]\nport = \"{}\"\nbaud = 9600\ntime_offset_s = 0.0\n\n\
             # Faster than real time: order by the sources' progress.\n\
             [merge]\nwindow_s = 1000000.0\n\n\
             [sinks]\ncsv = \"{}\"\nout_rate_hz = 10.0\n\n\
             [sinks.foxglove]\nlisten = \"127.0.0.1:{port}\"\nrate_hz = 10.0\n",
            imu_slave.name().expect("name"),
            gnss_slave.name().expect("name"),
            csv.display()
        ),
    )
    .expect("live toml");
    let mut run = Command::new(env!("CARGO_BIN_EXE_navfuse"))
        .arg("run")
        .arg("--config")
        .arg(repo().join("data/sample-car/config.toml"))
        .arg("--live")
        .arg(&live)
        .args(["--idle-stop-s", "3", "--duration-s", "90"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("navfuse run");
    let mut client = Command::new(&python)
        .arg(repo().join("tests/scripts/foxglove_client.py"))
        .args(["--url", &format!("ws://127.0.0.1:{port}")])
        .args(["--max-wall-s", "80"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("client");
    // The client's lines, each with the moment it came.
    let (tx, rx) = std::sync::mpsc::channel();
    let out = client.stdout.take().expect("client stdout");
    let reader = std::thread::spawn(move || {
        for l in std::io::BufReader::new(out).lines().map_while(Result::ok) {
            let _ = tx.send((Instant::now(), l));
        }
    });
    let kill = |run: &mut std::process::Child, client: &mut std::process::Child| {
        let _ = run.kill();
        let _ = client.kill();
    };
    match rx.recv_timeout(Duration::from_secs(60)) {
        Ok((_, l)) if l == "subscribed" => {}
        other => {
            kill(&mut run, &mut client);
            panic!("the client did not subscribe: {other:?}");
        }
    }
    let imu_lines: Vec<(f64, String)> = imu[1..].iter().map(|r| (row_time(r), r.clone())).collect();
    let epochs: Vec<(f64, Vec<u8>)> = nmea_epochs(&gnss)
        .into_iter()
        .map(|(t, v)| (t, v.concat().into_bytes()))
        .collect();
    let (streamed, _imu_master, _gnss_master) =
        paced_stream(imu_master, gnss_master, imu_lines, epochs, 20.0)
            .join()
            .expect("writer");
    // The run ends 3 s after the last sample; bounded here.
    let end = Instant::now() + Duration::from_secs(60);
    let status = loop {
        match run.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) if Instant::now() < end => std::thread::sleep(Duration::from_millis(50)),
            _ => {
                kill(&mut run, &mut client);
                break None;
            }
        }
    };
    let out = run.wait_with_output().expect("navfuse output");
    let summary = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    println!("{summary}");
    assert!(
        status.is_some_and(|s| s.success()),
        "navfuse run: {status:?} {stderr}"
    );
    let end = Instant::now() + Duration::from_secs(20);
    while client.try_wait().ok().flatten().is_none() {
        if Instant::now() > end {
            let _ = client.kill();
            panic!("the client did not end after the run closed the connection");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    reader.join().expect("reader");
    let lines: Vec<(Instant, String)> = rx.try_iter().collect();
    let first = lines
        .iter()
        .find(|(_, l)| l == "first")
        .map(|(t, _)| *t)
        .expect("a message arrived");
    assert!(
        first < streamed,
        "the first message came after the drive had been streamed"
    );
    let report: serde_json::Value =
        serde_json::from_str(&lines.last().expect("report").1).expect("client report");
    assert_eq!(report["subprotocol"], "foxglove.websocket.v1");
    assert_eq!(
        (report["first_op"].as_str(), report["second_op"].as_str()),
        (Some("serverInfo"), Some("advertise"))
    );
    assert_eq!(report["errors"], serde_json::json!([]), "{report}");
    assert_eq!(report["closed"], true, "the run closed the connection");
    let counts: Vec<(String, u64)> = report["counts"]
        .as_object()
        .expect("counts")
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().expect("count")))
        .collect();
    let topics: Vec<&str> = counts.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        topics,
        ["/navfuse/fix", "/navfuse/pose", "/navfuse/status", "/tf"]
    );
    let n = counts[0].1;
    assert!(counts.iter().all(|(_, c)| *c == n), "{counts:?}");
    assert!(
        stderr.contains(&format!(
            "live: foxglove WebSocket on ws://127.0.0.1:{port}"
        )),
        "{stderr}"
    );
    // The summary's counters: every row offered was sent or dropped (counted), and every
    // message sent arrived.
    let note = summary
        .lines()
        .find(|l| l.contains(&format!("foxglove: ws://127.0.0.1:{port}, ")))
        .unwrap_or_else(|| panic!("no foxglove line in the summary:\n{summary}"));
    let v = common::numbers(
        note.split(", ")
            .skip(1)
            .collect::<Vec<_>>()
            .join(", ")
            .as_str(),
    );
    let (clients, rows, sent, dropped) = (v[0], v[4], v[5], v[6]);
    println!(
        "foxglove client: {n} rows x 4 messages received; sink: {clients} client, {rows} rows, \
         {sent} sent, {dropped} dropped"
    );
    assert_eq!(clients, 1.0, "{note}");
    assert_eq!(sent, 4.0 * n as f64, "{note}");
    assert_eq!(sent + dropped, 4.0 * rows, "{note}");
    // The solution CSV's rows at the messages' times, position for position.
    let sol = positions(&csv);
    assert!(sol.len() > 1500, "{} rows", sol.len());
    assert!(
        dropped <= 0.01 * 4.0 * rows && n as f64 >= 0.9 * sol.len() as f64,
        "{n} of {} rows came ({note})",
        sol.len()
    );
    let mut worst = 0.0f64;
    for f in report["fixes"].as_array().expect("fixes") {
        let f: Vec<f64> = f
            .as_array()
            .expect("fix")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect();
        let t = f[0] * 1e-9;
        let row = sol
            .iter()
            .find(|r| (r[0] - t).abs() < 1e-6)
            .unwrap_or_else(|| panic!("no CSV row at {t} s"));
        let dn = (f[1] - row[1]) * DEG * 6.378e6;
        let de = (f[2] - row[2]) * DEG * 6.378e6 * (row[1] * DEG).cos();
        worst = worst.max((dn * dn + de * de + (f[3] - row[3]).powi(2)).sqrt());
    }
    println!("foxglove LocationFix vs the CSV: worst position difference {worst:.2e} m");
    assert!(worst < 1e-6, "{worst} m");
    // The sample drive navigates: its rows are "nominal" once aligned.
    let statuses = report["statuses"].as_array().expect("statuses");
    assert!(
        statuses.contains(&serde_json::json!("nominal")),
        "{statuses:?}"
    );
    drop((imu_slave, gnss_slave));
}
