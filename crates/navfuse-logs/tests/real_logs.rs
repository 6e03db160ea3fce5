//! Every reference log in ../shared/data/logs, read and compared with the CSV exports made
//! with pyulog / pymavlink that sit beside it, and with the pymavlink message counts in its
//! summary.json.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::f64::consts::PI;

use common::{assert_close, cases, sig9, Case, Csv};
use navfuse_logs::{info, LogFormat, SkipReason};

const DEG: f64 = PI / 180.0;

/// What each log gives (committed, so a change in behaviour shows as a diff). The relation of
/// each number to the export is asserted in `sample_counts_match_exports`.
struct Golden {
    log: &'static str,
    /// Name of the IMU the export's imu.csv holds.
    imu_name: &'static str,
    imu: usize,
    imu_instances: usize,
    gnss: usize,
    onboard: usize,
    segments: usize,
}

#[rustfmt::skip]
const GOLDEN: &[Golden] = &[
    Golden { log: "ap_copter_cuavv5_a", imu_name: "IMU[0]", imu: 699, imu_instances: 2, gnss: 140, onboard: 206, segments: 1 },
    Golden { log: "ap_copter_cuavv5_b", imu_name: "IMU[0]", imu: 717, imu_instances: 2, gnss: 172, onboard: 32, segments: 1 },
    Golden { log: "ap_copter_matekh743", imu_name: "IMU[0]", imu: 746, imu_instances: 2, gnss: 147, onboard: 293, segments: 1 },
    Golden { log: "ap_copter_tlog_2013", imu_name: "RAW_IMU", imu: 791, imu_instances: 1, gnss: 781, onboard: 1177, segments: 1 },
    Golden { log: "ap_copter_tlog_bruno", imu_name: "RAW_IMU", imu: 1154, imu_instances: 2, gnss: 1043, onboard: 1043, segments: 3 },
    Golden { log: "ap_copter_tlog_phoenix", imu_name: "RAW_IMU", imu: 784, imu_instances: 3, gnss: 781, onboard: 772, segments: 2 },
    Golden { log: "ap_quadplane_sitl_tlog", imu_name: "RAW_IMU", imu: 794, imu_instances: 2, gnss: 798, onboard: 804, segments: 1 },
    Golden { log: "px4_auavx21_bench", imu_name: "sensor_combined[0]", imu: 17070, imu_instances: 1, gnss: 0, onboard: 0, segments: 1 },
    Golden { log: "px4_fmuv5_roboto", imu_name: "sensor_combined[0]", imu: 1737, imu_instances: 1, gnss: 19, onboard: 0, segments: 1 },
    Golden { log: "px4_sitl_groundtruth", imu_name: "sensor_combined[0]", imu: 2028, imu_instances: 1, gnss: 190, onboard: 130, segments: 1 },
    Golden { log: "px4_sitl_mission", imu_name: "sensor_combined[0]", imu: 7783, imu_instances: 1, gnss: 583, onboard: 109, segments: 1 },
];

fn golden(name: &str) -> &'static Golden {
    GOLDEN
        .iter()
        .find(|g| g.log == name)
        .unwrap_or_else(|| panic!("no golden entry for log {name}: add one"))
}

fn primary_imu(c: &Case) -> &navfuse_logs::ImuInstance {
    let g = golden(&c.name);
    c.data
        .imu
        .iter()
        .find(|i| i.name == g.imu_name)
        .unwrap_or_else(|| panic!("{}: no IMU {}", c.name, g.imu_name))
}

/// Fix type of the exports (MAVLink / ArduPilot / PX4 scale) on the navfuse-core scale.
fn expected_fix(raw: f64) -> u8 {
    match raw as u8 {
        0 | 1 => 0,
        2 => 2,
        3 => 3,
        4 => 6,
        5 => 7,
        6 => 8,
        other => panic!("unexpected fix type {other} in an export"),
    }
}

#[test]
fn every_log_has_a_golden_entry_and_the_right_format() {
    let Some(cases) = cases() else { return };
    assert!(!cases.is_empty());
    for c in cases {
        let g = golden(&c.name);
        let want = match c.ext() {
            "ulg" => LogFormat::Ulog,
            "bin" => LogFormat::DataFlash,
            "tlog" => LogFormat::Tlog,
            e => panic!("{}: unexpected extension {e}", c.name),
        };
        assert_eq!(c.data.format, want, "{}", c.name);
        assert_eq!(navfuse_logs::detect_file(&c.file).unwrap(), Some(want));
        assert_eq!(
            c.data.imu.len(),
            g.imu_instances,
            "{}: IMU instances",
            c.name
        );
        assert_eq!(c.data.segments.len(), g.segments, "{}: segments", c.name);
        assert!(c.data.firmware.is_some(), "{}: firmware", c.name);
        assert!(c.data.vehicle.is_some(), "{}: vehicle", c.name);
    }
}

#[test]
fn sample_counts_match_exports() {
    let Some(cases) = cases() else { return };
    for c in cases {
        let g = golden(&c.name);
        let imu = primary_imu(c);
        assert_eq!(imu.samples.len(), g.imu, "{}: IMU samples", c.name);
        assert_eq!(c.data.gnss.len(), g.gnss, "{}: GNSS epochs", c.name);
        assert_eq!(
            c.data.onboard.len(),
            g.onboard,
            "{}: onboard estimates",
            c.name
        );

        let ex_imu = c.imu.as_ref().map_or(0, Csv::len);
        let ex_gps = c.gps.as_ref().map_or(0, Csv::len);
        let stats = &c.data.stats;
        let glitch = c.name == "ap_quadplane_sitl_tlog";
        // IMU: every export row, except one out-of-order RAW_IMU inside the 1.4 s clock
        // glitch of the quadplane SITL (dropped as inconsistent with the log clock).
        assert_eq!(
            g.imu + usize::from(glitch),
            ex_imu,
            "{}: IMU vs export",
            c.name
        );
        match c.data.format {
            LogFormat::Tlog => {
                // GPS_RAW_INT rows with time_usec = 0 (before the first fix) carry no time;
                // the quadplane glitch repeats one fix out of order.
                let gps = c.gps.as_ref().unwrap();
                let zero_t = (0..gps.len())
                    .filter(|&r| gps.get(r, "t_s") == Some(0.0))
                    .count();
                assert_eq!(stats.skipped_records(SkipReason::NoTime) as usize, zero_t);
                assert_eq!(
                    g.gnss + zero_t + usize::from(glitch),
                    ex_gps,
                    "{}: GNSS vs export",
                    c.name
                );
                // GLOBAL_POSITION_INT rows with lat = lon = 0 are not an estimate; the glitch
                // holds three.
                let est = c.est.as_ref().unwrap();
                let no_pos = (0..est.len())
                    .filter(|&r| {
                        est.get(r, "lat_deg") == Some(0.0) && est.get(r, "lon_deg") == Some(0.0)
                    })
                    .count();
                assert_eq!(
                    stats.skipped_records(SkipReason::NoPosition) as usize,
                    no_pos
                );
                assert_eq!(
                    g.onboard + no_pos + 3 * usize::from(glitch),
                    est.len(),
                    "{}: estimates vs export",
                    c.name
                );
            }
            LogFormat::DataFlash => {
                assert_eq!(g.gnss, ex_gps, "{}: GNSS vs export", c.name);
                // The export puts POS onto XKF1 times; ours are the POS records themselves.
                assert_eq!(
                    g.onboard as u64, stats.decoded["POS"],
                    "{}: onboard = POS",
                    c.name
                );
            }
            LogFormat::Ulog => {
                assert_eq!(g.gnss, ex_gps, "{}: GNSS vs export", c.name);
                let gpos = stats.decoded.get("vehicle_global_position[0]").copied();
                match gpos {
                    // Our estimates are vehicle_global_position's own epochs.
                    Some(n) => assert_eq!(g.onboard as u64, n, "{}", c.name),
                    // Without it, vehicle_local_position with a global reference, like the
                    // export's rows that have a latitude.
                    None => {
                        let est = c.est.as_ref().unwrap();
                        let with_lat = (0..est.len())
                            .filter(|&r| est.get(r, "lat_deg").is_some())
                            .count();
                        assert_eq!(g.onboard, with_lat, "{}: estimates vs export", c.name);
                    }
                }
            }
            // The logs here are autopilot logs; ROS bags are tested in tests/ros.rs.
            LogFormat::RosBag1 | LogFormat::RosMcap | LogFormat::RosDb3 => {
                panic!("{}: not an autopilot log", c.name)
            }
        }
    }
}

#[test]
fn first_and_last_imu_samples_match_export() {
    let Some(cases) = cases() else { return };
    for c in cases {
        let imu = primary_imu(c);
        let ex = c.imu.as_ref().unwrap();
        let rows = [(0, 0), (imu.samples.len() - 1, ex.len() - 1)];
        for (i, r) in rows {
            let s = &imu.samples[i];
            let what = |q: &str| format!("{} IMU sample {i} {q}", c.name);
            assert_close(&what("t_s"), s.t_s, ex.get(r, "t_s").unwrap(), 1.5e-6);
            let w = s.omega_ib_b();
            let f = s.f_b();
            for (k, col) in ["gx_rads", "gy_rads", "gz_rads"].iter().enumerate() {
                let e = ex.get(r, col).unwrap();
                assert_close(&what(col), w[k], e, 2e-7 * e.abs() + 1e-9);
            }
            for (k, col) in ["ax_mps2", "ay_mps2", "az_mps2"].iter().enumerate() {
                let e = ex.get(r, col).unwrap();
                assert_close(&what(col), f[k], e, 2e-7 * e.abs() + 1e-9);
            }
            assert!(s.is_finite() && s.dt_s > 0.0, "{}", what("dt"));
        }
    }
}

#[test]
fn first_and_last_gnss_fixes_match_export() {
    let Some(cases) = cases() else { return };
    for c in cases {
        if c.data.gnss.is_empty() {
            assert!(c.gps.is_none(), "{}: export has GPS, we have none", c.name);
            continue;
        }
        let ex = c.gps.as_ref().unwrap();
        for i in [0, c.data.gnss.len() - 1] {
            let g = &c.data.gnss[i];
            // The export row with the same time (tlog exports keep rows we drop).
            let (r, dt) = ex.nearest(g.t_s);
            let what = |q: &str| format!("{} GNSS fix {i} {q}", c.name);
            assert_close(&what("t_s"), dt, 0.0, 1.5e-6);
            // Integer 1e-7 deg and mm in the logs; 9 significant digits in the exports.
            let (lat, lon, alt) = (
                ex.get(r, "lat_deg").unwrap(),
                ex.get(r, "lon_deg").unwrap(),
                ex.get(r, "alt_m").unwrap(),
            );
            assert_close(&what("lat"), g.lat_rad / DEG, lat, sig9(lat).max(1e-7));
            assert_close(&what("lon"), g.lon_rad / DEG, lon, sig9(lon).max(1e-7));
            assert_close(&what("alt"), g.height_m, alt, sig9(alt).max(1e-5));
            let v = g.vel_n_mps.unwrap();
            assert_close(&what("vn"), v.x, ex.get(r, "vn_mps").unwrap(), 1e-6);
            assert_close(&what("ve"), v.y, ex.get(r, "ve_mps").unwrap(), 1e-6);
            match ex.get(r, "vd_mps") {
                Some(vd) => assert_close(&what("vd"), v.z, vd, 1e-6),
                // No vertical velocity in GPS_RAW_INT: a horizontal-only velocity.
                None => {
                    assert_eq!(g.vel_axes, navfuse_core::VelAxes::Horizontal);
                    assert_eq!(g.vel_ned_mps(), None);
                }
            }
            assert_eq!(
                g.fix.fix_type,
                Some(expected_fix(ex.get(r, "fix_type").unwrap())),
                "{}",
                what("fix")
            );
            assert_eq!(
                g.fix.num_sats.map(f64::from),
                ex.get(r, "nsat"),
                "{}",
                what("nsat")
            );
            let hdop = ex.get(r, "hdop").unwrap();
            assert_close(
                &what("hdop"),
                g.fix.hdop.unwrap(),
                hdop,
                1e-6 * hdop.abs() + 1e-9,
            );
            if let Some(eph) = ex.get(r, "eph_m").filter(|e| *e < 655.0) {
                let std = g
                    .pos_std_m
                    .unwrap_or_else(|| panic!("{}", what("no pos std")));
                assert_close(&what("eph"), std.x, eph, 1e-6 * eph + 1e-9);
            }
        }
    }
}

#[test]
fn onboard_estimates_match_export() {
    let Some(cases) = cases() else { return };
    for c in cases {
        if c.data.onboard.is_empty() {
            let est = c.est.as_ref().unwrap();
            let with_lat = (0..est.len())
                .filter(|&r| est.get(r, "lat_deg").is_some())
                .count();
            assert_eq!(
                with_lat, 0,
                "{}: export has positions, we have none",
                c.name
            );
            continue;
        }
        let ex = c.est.as_ref().unwrap();
        // How the export's epochs relate to ours (see sample_counts_match_exports): tlog and
        // PX4 local-position logs share epochs with the export. The DataFlash export puts POS
        // linearly onto XKF1 epochs and the PX4 global-position export puts
        // vehicle_global_position onto vehicle_local_position epochs: there the export is
        // interpolated back to our epoch (inside its span) for the position, and velocity and
        // attitude are compared with the nearest export epoch, which for DataFlash is the very
        // XKF1 record we paired.
        let shared = c.data.format == LogFormat::Tlog || c.name == "px4_sitl_groundtruth";
        let (pos_tol_deg, alt_tol, att_dt, vel_tol, att_tol): (f64, f64, f64, f64, f64) =
            match c.data.format {
                _ if shared => (1e-7, 1e-3, 1.5e-6, 1e-6, 1e-6),
                LogFormat::DataFlash => (3e-7, 0.05, 0.06, 1e-6, 1e-6),
                _ => (3e-7, 0.05, 0.06, 0.05, 0.01),
            };
        let inside: Vec<usize> = (0..c.data.onboard.len())
            .filter(|&i| shared || ex.interpolate(c.data.onboard[i].t_s, "lat_deg").is_some())
            .collect();
        assert!(inside.len() > c.data.onboard.len() / 2, "{}", c.name);
        let with_att = c
            .data
            .onboard
            .iter()
            .filter(|e| e.roll_rad.is_some())
            .count();
        // Most epochs have an attitude within MATCH_TOL (phoenix, a 1 Hz telemetry log with
        // gaps, has the fewest: 88 %).
        assert!(
            with_att * 10 >= c.data.onboard.len() * 8,
            "{}: {with_att} with attitude",
            c.name
        );
        for i in [
            inside[0],
            inside[inside.len() / 2],
            inside[inside.len() - 1],
        ] {
            let e = &c.data.onboard[i];
            let what = |q: &str| format!("{} estimate {i} (t {:.3}) {q}", c.name, e.t_s);
            let (lat, lon, alt) = if shared {
                let (r, dt) = ex.nearest_with(e.t_s, "lat_deg");
                assert_close(&what("t_s"), dt, 0.0, 1.5e-6);
                (
                    ex.get(r, "lat_deg").unwrap(),
                    ex.get(r, "lon_deg").unwrap(),
                    ex.get(r, "alt_m").unwrap(),
                )
            } else {
                let f = |col| ex.interpolate(e.t_s, col).unwrap();
                (f("lat_deg"), f("lon_deg"), f("alt_m"))
            };
            assert_close(
                &what("lat"),
                e.lat_rad / DEG,
                lat,
                pos_tol_deg.max(sig9(lat)),
            );
            assert_close(
                &what("lon"),
                e.lon_rad / DEG,
                lon,
                pos_tol_deg.max(sig9(lon)),
            );
            assert_close(&what("alt"), e.height_m, alt, alt_tol.max(sig9(alt)));

            let (r, dt) = ex.nearest(e.t_s);
            assert_close(&what("attitude t_s"), dt, 0.0, att_dt);
            match e.vel_n_mps {
                Some(v) => {
                    for (k, col) in ["vn_mps", "ve_mps", "vd_mps"].iter().enumerate() {
                        let x = ex.get(r, col).unwrap();
                        assert_close(&what(col), v[k], x, vel_tol.max(sig9(x)));
                    }
                }
                // PX4 flags its velocity invalid (v_xy_valid / v_z_valid) before GNSS is
                // fused; the export prints it anyway.
                None => assert_eq!(c.data.format, LogFormat::Ulog, "{}", what("no velocity")),
            }
            // The exports pair ATTITUDE with GLOBAL_POSITION_INT by nearest time over the
            // whole file, which goes wrong where reboots make times repeat (bruno's first boot
            // gets the attitude of the last message in the file); bruno_frames_and_reboots
            // checks those against the raw messages instead.
            if c.data.segments.len() > 1 {
                continue;
            }
            let att = [e.roll_rad, e.pitch_rad, e.yaw_rad];
            for (k, col) in ["roll_rad", "pitch_rad", "yaw_rad"].iter().enumerate() {
                let Some(a) = att[k] else { continue };
                let x = ex.get(r, col).unwrap();
                let d = (a - x + PI).rem_euclid(2.0 * PI) - PI;
                assert_close(&what(col), d, 0.0, att_tol.max(sig9(x)));
            }
        }
    }
}

#[test]
fn imu_is_body_frd() {
    let Some(cases) = cases() else { return };
    for c in cases {
        for inst in &c.data.imu {
            let mut f: Vec<[f64; 3]> = inst.samples.iter().map(|s| s.f_b().into()).collect();
            let med = |k: usize, f: &mut Vec<[f64; 3]>| {
                f.sort_by(|a, b| a[k].total_cmp(&b[k]));
                f[f.len() / 2][k]
            };
            let z = med(2, &mut f);
            // Mostly level and hovering or at rest: specific force points up, i.e. -z in FRD.
            assert!(
                (-10.5..-9.0).contains(&z),
                "{} {}: median f_z {z}",
                c.name,
                inst.name
            );
            assert!(
                med(0, &mut f).abs() < 2.0 && med(1, &mut f).abs() < 2.0,
                "{} {}",
                c.name,
                inst.name
            );
        }
    }
}

#[test]
fn stats_account_for_every_byte() {
    let Some(cases) = cases() else { return };
    for c in cases {
        let s = &c.data.stats;
        assert_eq!(s.bytes_total, std::fs::metadata(&c.file).unwrap().len());
        assert_eq!(
            s.bytes_in_records + s.bytes_skipped(),
            s.bytes_total,
            "{}",
            c.name
        );
        // Segments tile the samples.
        for (k, inst) in c.data.imu.iter().enumerate() {
            let n: usize = c.data.segments.iter().map(|g| g.imu[k].len()).sum();
            assert_eq!(n, inst.samples.len(), "{}", c.name);
        }
        let n: usize = c.data.segments.iter().map(|g| g.gnss.len()).sum();
        assert_eq!(n, c.data.gnss.len(), "{}", c.name);
        // Time increases within each segment.
        for g in &c.data.segments {
            let t: Vec<f64> = c.data.gnss[g.gnss.clone()].iter().map(|x| x.t_s).collect();
            assert!(t.windows(2).all(|w| w[1] > w[0]), "{}", c.name);
            for (k, inst) in c.data.imu.iter().enumerate() {
                let s = &inst.samples[g.imu[k].clone()];
                assert!(s.windows(2).all(|w| w[1].t_s > w[0].t_s), "{}", c.name);
                assert!(s.iter().all(|x| x.t_s >= g.t_start_s && x.t_s <= g.t_end_s));
            }
        }
    }
}

/// pymavlink's counts (summary.json) against ours, per message type.
#[test]
fn message_counts_match_pymavlink() {
    let Some(cases) = cases() else { return };
    for c in cases.iter().filter(|c| c.data.format != LogFormat::Ulog) {
        let theirs = c.summary["message_counts"].as_object().unwrap();
        let ours = &c.data.stats.decoded;
        for (name, n) in theirs {
            let n = n.as_u64().unwrap();
            let got = ours.get(name).copied().unwrap_or(0);
            match name.as_str() {
                // pymavlink's name for bytes it could not frame.
                "BAD_DATA" => assert_eq!(got, 0),
                // The mavlink crate rejects COMMAND_ACKs whose `result` is outside its enum.
                "COMMAND_ACK" => {
                    let rejected = c.data.stats.skipped_records(SkipReason::Malformed);
                    assert_eq!(got + rejected, n, "{} {name}", c.name);
                }
                _ => assert_eq!(got, n, "{} {name}", c.name),
            }
        }
        for name in ours.keys() {
            assert!(
                theirs.contains_key(name),
                "{}: {name} not in pymavlink's counts",
                c.name
            );
        }
    }
}

/// Same counts from ardupilot-binlog's own reader (which frames by itself).
#[test]
fn dataflash_counts_match_ardupilot_binlog_reader() {
    let Some(cases) = cases() else { return };
    for c in cases
        .iter()
        .filter(|c| c.data.format == LogFormat::DataFlash)
    {
        let mut theirs = std::collections::BTreeMap::<String, u64>::new();
        for e in ardupilot_binlog::File::open(&c.file)
            .unwrap()
            .entries()
            .unwrap()
        {
            *theirs.entry(e.unwrap().name).or_default() += 1;
        }
        assert_eq!(&theirs, &c.data.stats.decoded, "{}", c.name);
    }
}

#[test]
fn ulog_topics_match_pyulog() {
    let Some(cases) = cases() else { return };
    for c in cases.iter().filter(|c| c.data.format == LogFormat::Ulog) {
        let Some(topics) = c.summary["topics"].as_array() else {
            continue;
        };
        let theirs: std::collections::BTreeSet<&str> =
            topics.iter().filter_map(|t| t.as_str()).collect();
        let ours: std::collections::BTreeSet<&str> =
            c.data.stats.decoded.keys().map(String::as_str).collect();
        assert_eq!(ours, theirs, "{}", c.name);
        assert_eq!(c.data.stats.bytes_skipped(), 0, "{}", c.name);
        assert!(!c.data.stats.truncated, "{}", c.name);
    }
}

/// The bruno tlog: MAVLink v2 with 3 boots and 4,731 bytes pymavlink could not frame.
#[test]
fn bruno_frames_and_reboots() {
    let Some(cases) = cases() else { return };
    let Some(c) = cases.iter().find(|c| c.name == "ap_copter_tlog_bruno") else {
        return;
    };
    let s = &c.data.stats;
    // Frames with a good checksum, as pymavlink counts "valid" messages. Bruno has none of
    // the COMMAND_ACKs the crate rejects, so every one of them decoded.
    assert_eq!(s.records, 27_520);
    assert_eq!(s.skipped_records(SkipReason::Malformed), 0);
    assert_eq!(s.skipped[&SkipReason::Resync].bytes, 4_731);
    assert_eq!(
        c.summary["tlog_bytes"]["bytes_skipped_resync"].as_u64(),
        Some(4_731)
    );
    assert!(!s.truncated);

    let seg = &c.data.segments;
    assert_eq!(seg.len(), 3);
    let starts: Vec<f64> = seg.iter().map(|g| g.t_start_s).collect();
    let ends: Vec<f64> = seg.iter().map(|g| g.t_end_s).collect();
    // Each boot's clock starts near 30-40 s (telemetry reconnects after boot).
    for (a, e) in starts.iter().zip([39.182, 31.601, 31.459]) {
        assert_close("segment start", *a, e, 1e-3);
    }
    for (a, e) in ends.iter().zip([562.188, 519.608, 171.461]) {
        assert_close("segment end", *a, e, 1e-3);
    }
    // The export's IMU times go backwards exactly where our segments start.
    let imu = primary_imu(c);
    let ex = c.imu.as_ref().unwrap();
    let back: Vec<usize> = (1..ex.len())
        .filter(|&r| ex.get(r, "t_s").unwrap() < ex.get(r - 1, "t_s").unwrap())
        .collect();
    let k = c.data.imu.iter().position(|i| i.name == imu.name).unwrap();
    let seg_starts: Vec<usize> = seg[1..].iter().map(|g| g.imu[k].start).collect();
    assert_eq!(seg_starts, back);

    // Attitude is paired within a boot: GLOBAL_POSITION_INT at 561.182 s of the first boot
    // with the ATTITUDE of the same time_boot_ms (file offset 538924; decoded by hand:
    // roll -0.00172952, pitch 0.00957479, yaw -1.72188282 rad).
    let e = c.data.onboard[seg[0].onboard.clone()]
        .iter()
        .find(|e| (e.t_s - 561.182).abs() < 1e-6)
        .unwrap();
    assert_close("roll", e.roll_rad.unwrap(), -0.001_729_521_9, 1e-9);
    assert_close("pitch", e.pitch_rad.unwrap(), 0.009_574_792_3, 1e-9);
    assert_close("yaw", e.yaw_rad.unwrap(), -1.721_882_82, 1e-8);
}

/// The other counts of valid frames CRATES.md quotes, and where the crate's rejections are.
#[test]
fn tlog_valid_frame_counts() {
    let Some(cases) = cases() else { return };
    for (name, frames, rejected) in [
        ("ap_copter_tlog_2013", 19_359, 0),
        ("ap_copter_tlog_phoenix", 29_475, 0),
        ("ap_quadplane_sitl_tlog", 23_894, 3),
    ] {
        let Some(c) = cases.iter().find(|c| c.name == name) else {
            continue;
        };
        let s = &c.data.stats;
        let bad = s.skipped_records(SkipReason::Malformed);
        assert_eq!(bad, rejected, "{name}: frames the crate rejects");
        assert_eq!(
            s.records + bad,
            frames,
            "{name}: frames with a good checksum"
        );
    }
}

#[test]
fn info_summarises_each_log() {
    let Some(cases) = cases() else { return };
    for c in cases {
        let i = info(&c.data);
        let text = i.to_string();
        assert!(i.duration_s > 0.0, "{}", c.name);
        assert_eq!(i.segments.len(), c.data.segments.len());
        assert_eq!(i.imu.len(), c.data.imu.len());
        assert_eq!(i.gnss.samples, c.data.gnss.len());
        assert!(text.contains(&c.data.format.to_string()));
        let slow = primary_imu(c).nominal_rate_hz < 50.0;
        assert_eq!(
            slow,
            i.warnings
                .iter()
                .any(|w| w.contains("too slow for strapdown")),
            "{}: {text}",
            c.name
        );
        if c.data.segments.len() > 1 {
            assert!(i.warnings.iter().any(|w| w.contains("segments")));
        }
    }
}

/// The parameters each log carries: counts and the values issue 23 names (ArduPilot's board
/// trim in radians, PX4's GNSS delay in ms), so the readers' parameter decoding is pinned.
#[test]
fn parameters_are_read_from_every_format() {
    let Some(all) = cases() else { return };
    for c in all {
        let p = &c.data.params;
        let names = [
            "AHRS_TRIM_X",
            "AHRS_TRIM_Y",
            "AHRS_ORIENTATION",
            "GPS_DELAY_MS",
            "EKF2_GPS_DELAY",
            "SENS_BOARD_ROT",
            "GPS_POS1_X",
            "EKF2_GPS_POS_X",
        ];
        let shown: Vec<String> = names
            .iter()
            .filter_map(|n| p.get(n).map(|v| format!("{n}={v}")))
            .collect();
        let changed = p.iter().filter(|(_, v)| !v.changes.is_empty()).count();
        println!(
            "{}: {} parameters ({changed} changed): {}",
            c.name,
            p.len(),
            shown.join(" ")
        );
        // Every log but the bruno tlog (its ground station never read the list) has the
        // whole list.
        if c.name != "ap_copter_tlog_bruno" {
            assert!(p.len() > 250, "{}: only {} parameters", c.name, p.len());
        }
        let deg = |n: &str| p.get(n).map(|v| v / DEG);
        match c.name.as_str() {
            "ap_copter_cuavv5_a" | "ap_copter_cuavv5_b" => {
                assert!((deg("AHRS_TRIM_X").unwrap() + 2.673).abs() < 0.001);
            }
            "ap_copter_matekh743" => {
                assert!((deg("AHRS_TRIM_X").unwrap() + 3.848).abs() < 0.001);
                assert!((deg("AHRS_TRIM_Y").unwrap() - 1.713).abs() < 0.001);
            }
            n if n.starts_with("px4_") && n != "px4_auavx21_bench" => {
                assert_eq!(p.get("EKF2_GPS_DELAY"), Some(110.0), "{n}");
            }
            _ => {}
        }
    }
}
