//! `navfuse run` live pipeline over pseudo-terminals: the sample drive streamed into two ptys
//! (IMU CSV lines, NMEA sentences generated from gnss.csv) must give the offline replay's
//! solution of the same data, and junk bytes in the NMEA stream are survived and counted.
//! Loopback only (pty pairs), bounded in time.

use navfuse_core::units::DEG;
use navfuse_core::Sample;
use navfuse_live::config::{LiveConfig, MergeConfig, NmeaConfig, PortConfig, Sinks, Sources};
use navfuse_live::nmea::{with_checksum, KNOT_MPS};
use navfuse_live::serialport::{SerialPort, TTYPort};
use navfuse_live::{Bounds, LineDecoder, NmeaDecoder};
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

/// The GNSS the live decoder sees, written as gnss.csv for the offline replay (shortest
/// round-trip formatting, so both runs read the same rounded NMEA values).
fn offline_gnss(epochs: &[(f64, Vec<String>)], out: &Path) -> usize {
    let mut d = NmeaDecoder::new(0.0);
    let mut s = String::from("t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,std_n,std_e,std_d\n");
    let mut n = 0;
    let mut push = |g: navfuse_core::GnssSample| {
        let v = g.vel_n_mps.expect("velocity");
        let p = g.pos_std_m.expect("std");
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            g.t_s,
            g.lat_rad / DEG,
            g.lon_rad / DEG,
            g.height_m,
            v.x,
            v.y,
            v.z,
            p.x,
            p.y,
            p.z
        ));
        n += 1;
    };
    for (_, sentences) in epochs {
        for line in sentences {
            if let Ok(Some(Sample::Gnss(g))) = d.decode(line) {
                push(g);
            }
        }
    }
    if let Some(g) = d.flush() {
        push(g);
    }
    std::fs::write(out, s).expect("write gnss");
    n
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

/// Stream the drive into the two pty masters in time order (junk between NMEA sentences when
/// `junk` is set), then keep the masters open until `done` is dropped.
fn stream(
    mut imu_pty: TTYPort,
    mut gnss_pty: TTYPort,
    imu: Vec<String>,
    epochs: Vec<(f64, Vec<String>)>,
    junk: bool,
    done: std::sync::mpsc::Receiver<()>,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let deadline = Instant::now() + Duration::from_secs(50);
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            rng
        };
        let mut junk_bytes = 0u64;
        let mut e = epochs.into_iter().peekable();
        let mut gnss_upto = |t: f64, gnss_pty: &mut TTYPort, junk_bytes: &mut u64| {
            while e.peek().is_some_and(|(tg, _)| *tg <= t) {
                let (_, sentences) = e.next().expect("peeked");
                for s in sentences {
                    if junk {
                        let n = (next() % 24) as usize;
                        let bytes: Vec<u8> = (0..n)
                            .map(|_| {
                                [b'$', b'\n', 0xff, 0x00, b'*', b'G', b'\r', b',']
                                    [(next() % 8) as usize]
                            })
                            .collect();
                        *junk_bytes += n as u64;
                        write_all(gnss_pty, &bytes, deadline);
                        if next() % 10 == 0 {
                            let bad = "$GPGGA,000000.00,bad*7F\r\n";
                            *junk_bytes += bad.len() as u64;
                            write_all(gnss_pty, bad.as_bytes(), deadline);
                        }
                    }
                    write_all(gnss_pty, s.as_bytes(), deadline);
                }
            }
        };
        for row in &imu {
            write_all(&mut imu_pty, format!("{row}\n").as_bytes(), deadline);
            let t: f64 = row
                .split(',')
                .next()
                .and_then(|x| x.parse().ok())
                .unwrap_or(f64::NEG_INFINITY);
            gnss_upto(t, &mut gnss_pty, &mut junk_bytes);
        }
        // Epochs after the last IMU row (the file merge drops them; the live run must too).
        gnss_upto(f64::INFINITY, &mut gnss_pty, &mut junk_bytes);
        let _ = done.recv_timeout(Duration::from_secs(50));
        junk_bytes
    })
}

struct Run {
    report: navfuse_live::LiveReport,
    live_csv: PathBuf,
    offline_csv: PathBuf,
    gnss_epochs: usize,
    junk_bytes: u64,
    offline_imu_samples: u64,
    _dir: tempfile::TempDir,
}

fn run(junk: bool) -> Run {
    let dir = tempfile::tempdir().expect("tempdir");
    let (imu, gnss) = sample_car();
    let epochs = nmea_epochs(&gnss);
    let gnss_csv = dir.path().join("gnss_nmea.csv");
    let gnss_epochs = offline_gnss(&epochs, &gnss_csv);
    let imu_csv = dir.path().join("imu.csv");
    std::fs::write(&imu_csv, imu.join("\n") + "\n").expect("imu");
    let config = repo().join("data/sample-car/config.toml");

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

    // Live run over two pty pairs.
    let (imu_master, imu_slave) = TTYPort::pair().expect("pty");
    let (gnss_master, gnss_slave) = TTYPort::pair().expect("pty");
    let live_csv = dir.path().join("live.csv");
    let cfg = LiveConfig {
        sources: Sources {
            imu_serial: Some(PortConfig {
                port: imu_slave.name().expect("name"),
                baud: 115_200,
            }),
            gnss_nmea: Some(NmeaConfig {
                port: gnss_slave.name().expect("name"),
                baud: 9600,
                time_offset_s: 0.0,
            }),
        },
        // Streamed faster than real time: order by the sources' progress, not a 0.2 s window.
        merge: MergeConfig {
            window_s: 1.0e6,
            idle_stop_s: Some(2.0),
        },
        sinks: Sinks {
            csv: live_csv.clone(),
            jsonl: false,
            out_rate_hz: Some(10.0),
        },
    };
    let plan = navfuse_config::load(&config).expect("config");
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let writer = stream(imu_master, gnss_master, imu, epochs, junk, done_rx);
    let report = navfuse_live::run(
        &plan,
        &cfg,
        Bounds {
            duration_s: Some(50.0),
            ..Bounds::default()
        },
        Arc::new(AtomicBool::new(false)),
        None,
    )
    .expect("live run");
    drop(done_tx);
    let junk_bytes = writer.join().expect("writer");
    drop((imu_slave, gnss_slave));
    Run {
        report,
        live_csv,
        offline_csv,
        gnss_epochs,
        junk_bytes,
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
    assert!(
        worst < 1e-3,
        "live vs offline position differs by {worst} m"
    );
}

#[test]
fn live_ptys_match_offline_replay() {
    let r = run(false);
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
    let r = run(true);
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
