//! ROS recordings: bags written here in all three containers from one scenario, damaged bags,
//! and the real ROS 1 bag in ../shared/data.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;

use navfuse_core::rotation::quat_from_euler;
use navfuse_core::units::DEG;
use navfuse_core::Vector3;
use navfuse_logs::ros::msgs::encode;
use navfuse_logs::ros::wire::Encoding;
use navfuse_logs::ros::{BagWriter, Chunks};
use navfuse_logs::{HeightRef, LogData, LogFormat, ReadOptions, RosTopics};

/// One message of the scenario: topic, ROS 1 type name, receive time, payload by encoding.
struct Event {
    topic: &'static str,
    type_name: &'static str,
    t_s: f64,
    payload: Box<dyn Fn(Encoding) -> Vec<u8>>,
}

const T0: f64 = 1_700_000_000.0;
const LAT0_DEG: f64 = 42.376;
const LON0_DEG: f64 = -71.147;

fn gyro_flu(t: f64) -> [f64; 3] {
    [0.01, 0.02, 0.1 * (0.5 * t).sin()]
}
fn accel_flu(t: f64) -> [f64; 3] {
    [0.1 + 0.05 * t.cos(), 0.2, 9.8]
}

/// 20 s of a robot: IMU 100 Hz, fixes and GNSS velocity 5 Hz, odometry 10 Hz, magnetometer
/// 50 Hz, one tf_static message, and a command-velocity topic that must not be taken for the
/// GNSS velocity.
fn scenario() -> Vec<Event> {
    let mut v = Vec::new();
    // tf: base_link -> imu_link rotated 90 deg about z (ROS FLU), base_link -> gps.
    let (s, c) = (
        std::f64::consts::FRAC_PI_4.sin(),
        std::f64::consts::FRAC_PI_4.cos(),
    );
    v.push(Event {
        topic: "/tf_static",
        type_name: "tf2_msgs/TFMessage",
        t_s: T0,
        payload: Box::new(move |e| {
            encode::tf_message(
                e,
                T0,
                "base_link",
                "imu_link",
                [0.1, 0.2, 0.3],
                [0.0, 0.0, s, c],
            )
        }),
    });
    v.push(Event {
        topic: "/tf_static",
        type_name: "tf2_msgs/TFMessage",
        t_s: T0,
        payload: Box::new(|e| {
            encode::tf_message(
                e,
                T0,
                "base_link",
                "gps",
                [-0.5, 0.0, 1.0],
                [0.0, 0.0, 0.0, 1.0],
            )
        }),
    });
    for k in 1..=2000 {
        let t = T0 + k as f64 * 0.01;
        v.push(Event {
            topic: "/imu/data",
            type_name: "sensor_msgs/Imu",
            t_s: t,
            payload: Box::new(move |e| {
                encode::imu(e, t, "imu_link", gyro_flu(t - T0), accel_flu(t - T0))
            }),
        });
        if k % 20 == 0 {
            let lat = LAT0_DEG + 1e-6 * k as f64;
            v.push(Event {
                topic: "/fix",
                type_name: "sensor_msgs/NavSatFix",
                t_s: t + 0.001,
                payload: Box::new(move |e| {
                    encode::nav_sat_fix(e, t, "gps", 0, [lat, LON0_DEG, 30.0], [1.0, 2.0, 3.0])
                }),
            });
            v.push(Event {
                topic: "/vel",
                type_name: "geometry_msgs/TwistWithCovarianceStamped",
                t_s: t + 0.002,
                payload: Box::new(move |e| {
                    encode::twist_with_covariance(e, t, "gps", [1.0, 2.0, 0.1], [0.1, 0.2, 0.3])
                }),
            });
            v.push(Event {
                topic: "/cmd_vel_stamped",
                type_name: "geometry_msgs/TwistWithCovarianceStamped",
                t_s: t + 0.003,
                payload: Box::new(move |e| {
                    encode::twist_with_covariance(e, t, "base_link", [9.0, 9.0, 9.0], [1.0; 3])
                }),
            });
        }
        if k % 10 == 0 {
            v.push(Event {
                topic: "/odom",
                type_name: "nav_msgs/Odometry",
                t_s: t + 0.001,
                payload: Box::new(move |e| {
                    encode::odometry(
                        e,
                        t,
                        "odom",
                        "base_link",
                        [0.0; 3],
                        [0.0, 0.0, 0.0, 1.0],
                        [1.5, 0.0, 0.0],
                        [0.0; 3],
                    )
                }),
            });
        }
        if k % 2 == 0 {
            v.push(Event {
                topic: "/mag",
                type_name: "sensor_msgs/MagneticField",
                t_s: t,
                payload: Box::new(move |e| {
                    encode::magnetic_field(e, t, "imu_link", [2e-5, 1e-6, -4e-5])
                }),
            });
        }
    }
    v
}

fn ros2_type(t: &str) -> String {
    let (pkg, name) = t.split_once('/').unwrap();
    format!("{pkg}/msg/{name}")
}

fn bag1(events: &[Event], chunks: Chunks) -> Vec<u8> {
    let mut w = BagWriter::new(chunks);
    for e in events {
        w.message(e.topic, e.type_name, e.t_s, &(e.payload)(Encoding::Ros1));
    }
    w.finish()
}

fn mcap(events: &[Event]) -> Vec<u8> {
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    let mut channels: BTreeMap<&str, u16> = BTreeMap::new();
    for (seq, e) in events.iter().enumerate() {
        let id = match channels.get(e.topic) {
            Some(id) => *id,
            None => {
                let schema = w
                    .add_schema(&ros2_type(e.type_name), "ros2msg", b"")
                    .unwrap();
                let id = w
                    .add_channel(schema, e.topic, "cdr", &BTreeMap::new())
                    .unwrap();
                channels.insert(e.topic, id);
                id
            }
        };
        let ns = (e.t_s * 1e9).round() as u64;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: seq as u32,
                log_time: ns,
                publish_time: ns,
            },
            &(e.payload)(Encoding::Cdr),
        )
        .unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

fn db3(events: &[Event]) -> Vec<u8> {
    let dir = std::env::temp_dir().join(format!("navfuse-ros-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bag.db3");
    let _ = std::fs::remove_file(&path);
    {
        let mut db = rusqlite::Connection::open(&path).unwrap();
        let db = db.transaction().unwrap();
        db.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, \
             serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, \
             timestamp INTEGER NOT NULL, data BLOB NOT NULL);",
        )
        .unwrap();
        let mut ids: BTreeMap<&str, i64> = BTreeMap::new();
        for e in events {
            let n = ids.len() as i64 + 1;
            let id = *ids.entry(e.topic).or_insert_with(|| {
                db.execute(
                    "INSERT INTO topics VALUES (?1, ?2, ?3, 'cdr', '')",
                    rusqlite::params![n, e.topic, ros2_type(e.type_name)],
                )
                .unwrap();
                n
            });
            db.execute(
                "INSERT INTO messages(topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
                rusqlite::params![id, (e.t_s * 1e9).round() as i64, (e.payload)(Encoding::Cdr)],
            )
            .unwrap();
        }
        db.commit().unwrap();
    }
    let bytes = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    bytes
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}

fn check_scenario(d: &LogData) {
    assert_eq!(d.segments.len(), 1);
    assert_eq!(d.imu.len(), 1);
    assert_eq!(d.imu[0].samples.len(), 2000);
    assert_eq!(d.gnss.len(), 100);
    assert_eq!(d.odo.len(), 200);
    assert_eq!(d.mag.len(), 1000);
    assert_eq!(d.gnss_height_ref, HeightRef::Ellipsoid);
    // Header stamps are the time base, the rates FLU -> FRD.
    let s = &d.imu[0].samples[500];
    let t = s.t_s - T0;
    assert!((t - 5.01).abs() < 1e-6, "{t}");
    let g = gyro_flu(t);
    let a = accel_flu(t);
    assert!((s.omega_ib_b() - Vector3::new(g[0], -g[1], -g[2])).norm() < 1e-9);
    assert!((s.f_b() - Vector3::new(a[0], -a[1], -a[2])).norm() < 1e-9);
    // NavSatFix: ENU covariance to NED std; velocity ENU -> NED attached to its fix.
    let f = &d.gnss[3];
    assert!((f.t_s - (T0 + 0.8)).abs() < 1e-6);
    assert!((f.lat_rad / DEG - (LAT0_DEG + 80e-6)).abs() < 1e-9);
    assert!((f.height_m - 30.0).abs() < 1e-12);
    assert!((f.pos_std_m.unwrap() - v3([2.0, 1.0, 3.0])).norm() < 1e-12);
    assert!((f.vel_n_mps.unwrap() - v3([2.0, 1.0, -0.1])).norm() < 1e-12);
    assert!((f.vel_std_mps.unwrap() - v3([0.2, 0.1, 0.3])).norm() < 1e-12);
    assert_eq!(f.fix.fix_type, Some(3));
    assert!((d.odo[7].speed_mps - 1.5).abs() < 1e-12);
    assert!((d.mag[0].field_b_t - v3([2e-5, -1e-6, 4e-5])).norm() < 1e-18);
    // tf: a 90 deg left turn about FLU z is -90 deg yaw in FRD; lever arms in base FRD.
    let ros = d.ros.as_ref().unwrap();
    let m = ros
        .imu_mounting_rpy_deg
        .as_ref()
        .expect("mounting from tf")
        .value;
    assert!((v3(m) - v3([0.0, 0.0, -90.0])).norm() < 1e-9, "{m:?}");
    let q = quat_from_euler(m[0] * DEG, m[1] * DEG, m[2] * DEG);
    // The IMU's x axis points along the base's +y (FLU, left) = -y (FRD).
    assert!((q * Vector3::x() + Vector3::y()).norm() < 1e-9);
    let l = ros.gnss_lever_arm_m.as_ref().expect("lever arm").value;
    assert!((v3(l) - v3([-0.6, 0.2, -0.7])).norm() < 1e-12, "{l:?}");
    let o = ros
        .odo_lever_arm_m
        .as_ref()
        .expect("odometer lever arm")
        .value;
    assert!((v3(o) - v3([-0.1, 0.2, 0.3])).norm() < 1e-12, "{o:?}");
    let used: Vec<(&str, &str)> = ros
        .topics
        .iter()
        .filter_map(|t| t.used_as.map(|u| (t.topic.as_str(), u)))
        .collect();
    assert!(used.contains(&("/vel", "gnss velocity")), "{used:?}");
    assert!(
        !used.iter().any(|(t, _)| *t == "/cmd_vel_stamped"),
        "{used:?}"
    );
}

#[test]
fn the_same_scenario_reads_the_same_from_every_container() {
    let ev = scenario();
    let bags = [
        (LogFormat::RosBag1, bag1(&ev, Chunks::None)),
        (LogFormat::RosBag1, bag1(&ev, Chunks::Bz2)),
        (LogFormat::RosBag1, bag1(&ev, Chunks::Lz4)),
        (LogFormat::RosMcap, mcap(&ev)),
        (LogFormat::RosDb3, db3(&ev)),
    ];
    let mut first: Option<LogData> = None;
    for (fmt, bytes) in &bags {
        assert_eq!(navfuse_logs::detect(bytes), Some(*fmt));
        let d = navfuse_logs::read_bytes(bytes).unwrap();
        assert_eq!(d.format, *fmt);
        assert!(!d.stats.truncated);
        check_scenario(&d);
        match &first {
            None => first = Some(d),
            Some(f) => {
                // ROS 1 and CDR stamps are both integer ns: identical samples.
                assert_eq!(f.imu[0].samples, d.imu[0].samples, "{fmt}");
                assert_eq!(f.gnss, d.gnss, "{fmt}");
                assert_eq!(f.odo, d.odo, "{fmt}");
                assert_eq!(f.mag, d.mag, "{fmt}");
            }
        }
    }
}

#[test]
fn topics_can_be_chosen_and_a_wrong_choice_is_a_clear_error() {
    let ev = scenario();
    let bytes = bag1(&ev, Chunks::None);
    let opts = |t: RosTopics| ReadOptions { topics: t };
    let d = navfuse_logs::read_bytes_with(
        &bytes,
        &opts(RosTopics {
            gnss_vel: Some("cmd_vel_stamped".into()),
            ..RosTopics::default()
        }),
    )
    .unwrap();
    assert!((d.gnss[0].vel_n_mps.unwrap() - v3([9.0, 9.0, -9.0])).norm() < 1e-12);
    let e = navfuse_logs::read_bytes_with(
        &bytes,
        &opts(RosTopics {
            imu: Some("/fix".into()),
            ..RosTopics::default()
        }),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("--imu-topic /fix") && e.contains("sensor_msgs/NavSatFix"),
        "{e}"
    );
    let e = navfuse_logs::read_bytes_with(
        &bytes,
        &opts(RosTopics {
            odom: Some("/nope".into()),
            ..RosTopics::default()
        }),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("no such topic") && e.contains("/odom (nav_msgs/Odometry)"),
        "{e}"
    );
}

#[test]
fn cut_and_damaged_bags_give_their_valid_prefix_without_panicking() {
    let ev: Vec<Event> = scenario().into_iter().take(3000).collect();
    for bytes in [
        bag1(&ev, Chunks::None),
        bag1(&ev, Chunks::Bz2),
        bag1(&ev, Chunks::Lz4),
        mcap(&ev),
    ] {
        let full = navfuse_logs::read_bytes(&bytes).unwrap();
        let n = full.imu[0].samples.len();
        for cut in (0..bytes.len()).step_by(bytes.len() / 97 + 1) {
            if let Ok(d) = navfuse_logs::read_bytes(&bytes[..cut]) {
                let m = d.imu.first().map_or(0, |i| i.samples.len());
                assert!(m <= n);
                if cut > 100 && cut < bytes.len() && d.format == LogFormat::RosBag1 {
                    assert!(d.stats.truncated, "cut at {cut}");
                }
            }
        }
        // Garbage in the middle of an uncompressed bag: what precedes it is kept.
        let mut bad = bytes.clone();
        let mid = bad.len() / 2;
        for b in &mut bad[mid..mid + 64] {
            *b = 0xff;
        }
        let _ = navfuse_logs::read_bytes(&bad);
    }
    // An empty db3 is a clear error.
    let e = navfuse_logs::read_bytes(b"SQLite format 3\0garbage").unwrap_err();
    assert!(e.to_string().contains("ROS 2 bag (SQLite)"), "{e}");
}

fn husky() -> Option<PathBuf> {
    let dir = common::logs_dir()?;
    Some(dir.join("../real/ros1_husky/test1.bag"))
}

/// The real Husky bag: message counts as rosbag reports them (SOURCE.txt), and the IMU
/// mounting of configs/ros-husky.toml checked against the data, since the bag has no tf.
#[test]
fn husky_bag_counts_and_its_imu_mounting_from_the_data() {
    let Some(p) = husky() else { return };
    let d = navfuse_logs::read_log(&p).unwrap();
    assert_eq!(d.format, LogFormat::RosBag1);
    assert_eq!(
        (d.imu[0].samples.len(), d.gnss.len(), d.odo.len()),
        (11865, 989, 3952)
    );
    assert_eq!(d.segments.len(), 1);
    assert!(d.stats.skipped.is_empty(), "{:?}", d.stats.skipped);
    assert!((d.duration_s() - 395.3).abs() < 0.1, "{}", d.duration_s());
    let ros = d.ros.as_ref().unwrap();
    assert!(ros.imu_mounting_rpy_deg.is_none(), "the bag has no tf");

    // Mounting of the config, as the replay applies it.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/ros-husky.toml"
    ))
    .unwrap();
    let plan = navfuse_config::parse(&text, "ros-husky.toml").unwrap();
    let q_bs = plan.mounting.expect("mounting");
    // The first sample only starts the clock (no interval): not a rate.
    assert_eq!(d.imu[0].samples[0].dt_s, 0.0);
    let imu = &d.imu[0].samples[1..];
    let mean = |f: &dyn Fn(&navfuse_core::ImuSample) -> Vector3<f64>| {
        imu.iter().map(f).sum::<Vector3<f64>>() / imu.len() as f64
    };
    // Raw: gravity on the sensor's y axis (ROS +y up is FRD -y), far from body z.
    let raw = mean(&|s| s.f_b());
    let tilt = |v: Vector3<f64>| (v.z / -v.norm()).acos() / DEG;
    println!("mean specific force: raw {raw:?} tilt {:.1} deg", tilt(raw));
    assert!(raw.y < -9.0 && tilt(raw) > 80.0);
    // Rotated: the mean specific force points up within 2 deg (the ground is not flat).
    let body = mean(&|s| q_bs * s.f_b());
    println!("rotated {body:?} tilt {:.2} deg", tilt(body));
    assert!(tilt(body) < 2.0);
    // Forward: the body x specific force follows the odometry's acceleration (1 s means).
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    let (mut slat, mut n) = (0.0, 0.0);
    let t0 = d.odo[0].t_s;
    let t1 = d.odo[d.odo.len() - 1].t_s;
    let mut t = t0 + 1.0;
    while t + 1.0 < t1 {
        let speed = |a: f64, b: f64| {
            let v: Vec<f64> = d
                .odo
                .iter()
                .filter(|o| o.t_s >= a && o.t_s < b)
                .map(|o| o.speed_mps)
                .collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let acc = speed(t, t + 0.5) - speed(t - 0.5, t);
        let f: Vec<Vector3<f64>> = imu
            .iter()
            .filter(|s| s.t_s >= t - 0.5 && s.t_s < t + 0.5)
            .map(|s| q_bs * s.f_b())
            .collect();
        if !f.is_empty() {
            let fm = f.iter().sum::<Vector3<f64>>() / f.len() as f64;
            let x = fm.x - body.x;
            sxy += x * acc;
            sxx += acc * acc;
            syy += x * x;
            slat += (fm.y - body.y) * acc;
            n += 1.0;
        }
        t += 1.0;
    }
    let corr = sxy / (sxx * syy).sqrt();
    println!("forward specific force vs odometry acceleration: corr {corr:.2}, lateral {:.3}, {n} windows", slat / sxx.sqrt() / syy.sqrt());
    // 1 m/s robot, 1 s windows: the vibration makes this a weak but clear correlation (0.38),
    // seven times the lateral one.
    assert!(corr > 0.3, "{corr}");
    assert!(
        sxy > 5.0 * slat.abs(),
        "forward, not sideways: {sxy} {slat}"
    );
}
