//! ROS bags end to end: `navfuse info BAG` and `navfuse replay BAG` on the real Husky run.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{navfuse, scratch, shared_data};
use navfuse_core::units::DEG;

/// The Husky bag (no reference trajectory): what a plausible track means here.
/// * exit 0, the mounting from configs/ros-husky.toml said in the summary, no GNSS reset;
/// * odometer and NHC updates used (a few odometer rejections at the skid-steer's pivot
///   turns are allowed), GNSS positions nearly all accepted;
/// * the solution agrees with the fixes horizontally to SBAS grade (RMS under 3 m; 2.41 m measured), and its
///   ground speed with the wheel odometry (RMS under 0.15 m/s; 0.065 measured).
#[test]
fn husky_bag_replays_to_a_plausible_track() {
    let Some(data) = shared_data() else { return };
    let bag = data.join("real/ros1_husky/test1.bag");
    let bag_s = bag.to_str().unwrap();
    let info = navfuse(&["info", bag_s]);
    assert!(info.ok, "{}", info.stderr);
    assert!(info.stdout.contains("ROS 1 bag"), "{}", info.stdout);
    assert!(info.stdout.contains("/husky_velocity_controller/odom"));

    let dir = scratch("husky");
    let out = dir.join("s.csv");
    let cfg = common::config("ros-husky.toml");
    let r = navfuse(&[
        "replay",
        "--config",
        cfg.to_str().unwrap(),
        bag_s,
        "--out",
        out.to_str().unwrap(),
        "--out-rate",
        "10",
    ]);
    assert!(r.ok, "{}", r.stderr);
    let text = format!("{}{}", r.stdout, r.stderr);
    println!("{text}");
    let count = |label: &str| -> (u64, u64) {
        let line = text
            .lines()
            .find(|l| l.starts_with(label))
            .unwrap_or_else(|| panic!("no {label} line"));
        let nums: Vec<u64> = line
            .split(|c: char| !c.is_ascii_digit())
            .filter_map(|w| w.parse().ok())
            .collect();
        (nums[0], nums[1])
    };
    assert!(text.contains("IMU mounting: from the config"), "{text}");
    assert!(text.contains("topic /imu/data (sensor_msgs/Imu, 11865 messages) as imu"));
    assert!(text.contains("gnss resets: 0"), "{text}");
    let (gu, gr) = count("gnss position:");
    let (ou, or) = count("wheel speed:");
    let (nu, nr) = count("non-holonomic constraint:");
    assert!(gu >= 950 && gr <= 39, "gnss {gu} {gr}");
    assert!(ou >= 3700 && or <= 150, "odometer {ou} {or}");
    assert!(nu >= 2500 && nr <= 50, "nhc {nu} {nr}");

    let (sol, _) = navfuse_io::solution::read(&out).expect("solution");
    let log = navfuse_logs::read_log(&bag).expect("bag");
    let interp = |t: f64| -> Option<(f64, f64, f64)> {
        let i = sol.partition_point(|r| r.t_s < t);
        let (a, b) = (sol.get(i.checked_sub(1)?)?, sol.get(i)?);
        let w = (t - a.t_s) / (b.t_s - a.t_s);
        let v = |x: Option<navfuse_core::Vector3<f64>>, y: Option<navfuse_core::Vector3<f64>>| {
            x.zip(y).map(|(x, y)| x * (1.0 - w) + y * w)
        };
        let vel = v(a.vel_n_mps, b.vel_n_mps)?;
        Some((
            a.lat_rad + (b.lat_rad - a.lat_rad) * w,
            a.lon_rad + (b.lon_rad - a.lon_rad) * w,
            vel.x.hypot(vel.y),
        ))
    };
    let t_start = sol[0].t_s + 60.0;
    let (r_m, r_n) = navfuse_core::wgs84::radii(42.376 * DEG);
    let mut e2 = Vec::new();
    for g in log.gnss.iter().filter(|g| g.t_s > t_start) {
        if let Some((lat, lon, _)) = interp(g.t_s) {
            let dn = (lat - g.lat_rad) * r_m;
            let de = (lon - g.lon_rad) * r_n * g.lat_rad.cos();
            e2.push(dn * dn + de * de);
        }
    }
    let rms_fix = (e2.iter().sum::<f64>() / e2.len() as f64).sqrt();
    let mut s2 = Vec::new();
    for o in log.odo.iter().filter(|o| o.t_s > t_start) {
        if let Some((_, _, v)) = interp(o.t_s) {
            s2.push((v - o.speed_mps.abs()).powi(2));
        }
    }
    let rms_speed = (s2.iter().sum::<f64>() / s2.len() as f64).sqrt();
    let (f0, f1) = (&log.gnss[0], &log.gnss[log.gnss.len() - 1]);
    let closure =
        ((f1.lat_rad - f0.lat_rad) * r_m).hypot((f1.lon_rad - f0.lon_rad) * r_n * f0.lat_rad.cos());
    println!(
        "horizontal RMS against the fixes {rms_fix:.2} m over {} fixes; ground speed RMS against the odometry {rms_speed:.3} m/s over {}; first to last fix {closure:.1} m",
        e2.len(),
        s2.len()
    );
    assert!(e2.len() > 800 && s2.len() > 3000);
    assert!(rms_fix < 3.0, "{rms_fix}");
    assert!(rms_speed < 0.15, "{rms_speed}");
    assert!(sol
        .iter()
        .all(|r| r.lat_rad.is_finite() && r.height_m.is_finite()));
}

/// `--out FILE.mcap --with-inputs`: read back with the mcap crate, the file has the
/// Foxglove and ROS 2 channels with their schemas, one message per solution row on each,
/// equal to the CSV solution of the same replay, and every input message on its own topic.
#[test]
fn mcap_output_holds_the_solution_and_the_inputs() {
    let Some(data) = shared_data() else { return };
    let bag = data.join("real/ros1_husky/test1.bag");
    let dir = scratch("husky-mcap");
    let csv = dir.join("s.csv");
    let mcap_path = dir.join("s.mcap");
    let cfg = common::config("ros-husky.toml");
    for out in [&csv, &mcap_path] {
        let mut a = vec![
            "replay",
            "--config",
            cfg.to_str().unwrap(),
            bag.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--out-rate",
            "10",
        ];
        if out == &mcap_path {
            a.push("--with-inputs");
        }
        let r = navfuse(&a);
        assert!(r.ok, "{}", r.stderr);
    }
    // No temporary left beside the output.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 2, "{left:?}");
    let (sol, _) = navfuse_io::solution::read(&csv).unwrap();
    let bytes = std::fs::read(&mcap_path).unwrap();
    // Topic -> (schema name, schema encoding, message encoding, messages).
    type Channel = (String, String, String, Vec<Vec<u8>>);
    let mut per_topic: std::collections::BTreeMap<String, Channel> = Default::default();
    let mut status_enum: Vec<String> = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        if m.channel.topic == "/navfuse/status" && status_enum.is_empty() {
            let j: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            status_enum = j["properties"]["status"]["enum"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_string())
                .collect();
        }
        let e = per_topic.entry(m.channel.topic.clone()).or_insert((
            schema.name.clone(),
            schema.encoding.clone(),
            m.channel.message_encoding.clone(),
            Vec::new(),
        ));
        e.3.push(m.data.into_owned());
    }
    let want = [
        ("/navfuse/fix", "foxglove.LocationFix", "jsonschema", "json"),
        ("/tf", "foxglove.FrameTransform", "jsonschema", "json"),
        (
            "/navfuse/pose",
            "foxglove.PoseInFrame",
            "jsonschema",
            "json",
        ),
        ("/navfuse/status", "navfuse.Status", "jsonschema", "json"),
        ("/navfuse/odom", "nav_msgs/msg/Odometry", "ros2msg", "cdr"),
        (
            "/navfuse/navsatfix",
            "sensor_msgs/msg/NavSatFix",
            "ros2msg",
            "cdr",
        ),
        ("/imu/data", "sensor_msgs/Imu", "ros1msg", "ros1"),
        ("/fix", "sensor_msgs/NavSatFix", "ros1msg", "ros1"),
        (
            "/husky_velocity_controller/odom",
            "nav_msgs/Odometry",
            "ros1msg",
            "ros1",
        ),
    ];
    for (topic, schema, senc, menc) in want {
        let e = per_topic.get(topic).unwrap_or_else(|| panic!("no {topic}"));
        assert_eq!(
            (e.0.as_str(), e.1.as_str(), e.2.as_str()),
            (schema, senc, menc),
            "{topic}"
        );
    }
    assert_eq!(per_topic["/imu/data"].3.len(), 11865);
    assert_eq!(per_topic["/fix"].3.len(), 989);
    for t in [
        "/navfuse/fix",
        "/tf",
        "/navfuse/pose",
        "/navfuse/status",
        "/navfuse/odom",
        "/navfuse/navsatfix",
    ] {
        assert_eq!(per_topic[t].3.len(), sol.len(), "{t}");
    }
    // The map's fixes are the CSV rows.
    for (k, (msg, row)) in per_topic["/navfuse/fix"].3.iter().zip(&sol).enumerate() {
        let j: serde_json::Value = serde_json::from_slice(msg).unwrap();
        let lat = j["latitude"].as_f64().unwrap();
        let lon = j["longitude"].as_f64().unwrap();
        assert!(
            (lat - row.lat_rad / DEG).abs() < 1e-9 && (lon - row.lon_rad / DEG).abs() < 1e-9,
            "row {k}"
        );
        let t = j["timestamp"]["sec"].as_f64().unwrap()
            + j["timestamp"]["nsec"].as_f64().unwrap() * 1e-9;
        assert!((t - row.t_s).abs() < 1e-6, "row {k}");
    }
    // The ROS 2 NavSatFix decodes with the reader's own decoder and says the same.
    for (msg, row) in per_topic["/navfuse/navsatfix"]
        .3
        .iter()
        .zip(&sol)
        .step_by(97)
    {
        let mut w = navfuse_logs::ros::wire::Wire::new(msg, navfuse_logs::ros::wire::Encoding::Cdr)
            .unwrap();
        let f = navfuse_logs::ros::msgs::nav_sat_fix(&mut w).unwrap();
        assert!((f.latitude_deg - row.lat_rad / DEG).abs() < 1e-9);
        assert!((f.altitude_m - row.height_m).abs() < 1e-9);
    }
    // Odometry: the twist is the body-frame velocity: forward speed positive when driving.
    let mut fwd = 0;
    for msg in &per_topic["/navfuse/odom"].3 {
        let mut w = navfuse_logs::ros::wire::Wire::new(msg, navfuse_logs::ros::wire::Encoding::Cdr)
            .unwrap();
        let o = navfuse_logs::ros::msgs::odometry(&mut w).unwrap();
        assert_eq!(o.child_frame_id, "base_link");
        fwd += usize::from(o.linear[0] > 0.5);
    }
    assert!(fwd > sol.len() / 2, "{fwd} of {}", sol.len());
    // The status is plottable: test ratios are numbers on every row; and every status is
    // one its schema lists.
    for msg in per_topic["/navfuse/status"].3.iter().step_by(50) {
        let j: serde_json::Value = serde_json::from_slice(msg).unwrap();
        assert!(
            j["gnss_pos_test_ratio"].is_number() && j["status"].is_string(),
            "{j}"
        );
    }
    for msg in &per_topic["/navfuse/status"].3 {
        let j: serde_json::Value = serde_json::from_slice(msg).unwrap();
        let status = j["status"].as_str().unwrap();
        assert!(
            status_enum.iter().any(|s| s == status),
            "{status} not in {status_enum:?}"
        );
    }
    assert_eq!(status_enum, navfuse_io::schema::STATUS_VALUES);
}

/// The gnss-ins-sim car_mems set written as ROS bags the way a ROS driver would publish it
/// (IMU FLU, NavSatFix with its ENU covariance, a TwistWithCovarianceStamped ENU velocity),
/// in all three containers: the three replays are identical row for row, and they agree with
/// the CSV replay of the same data within the 1 mm and 0.001 deg (today to the bit),
/// with the same GNSS, zero-velocity and zero-rate counts. (Stamps read as `sec + nsec * 1e-9`
/// were a unit in the last place off the CSV's times, 1.4300000000000002 for 1.43, which moved
/// the 0.1 s zero-velocity schedule by a sample: 6.8 mm and 0.066 deg apart.)
#[test]
fn car_mems_through_ros_bags_replays_like_the_csv() {
    use navfuse_logs::ros::msgs::encode;
    use navfuse_logs::ros::wire::Encoding;
    let Some(data) = shared_data() else { return };
    let d = data.join("gnss-ins-sim/car_mems");
    let read = |name: &str| -> Vec<Vec<f64>> {
        std::fs::read_to_string(d.join(name))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|c| c.trim().parse().unwrap()).collect())
            .collect()
    };
    let (imu, gnss) = (read("imu.csv"), read("gnss.csv"));
    // (topic, ROS 1 type, t, payload by encoding), in time order.
    type Msg = (
        &'static str,
        &'static str,
        f64,
        Box<dyn Fn(Encoding) -> Vec<u8>>,
    );
    // The sensors' frames as tf says: the IMU at the base's origin and axes, the antenna
    // there too (the simulation has no lever arm): the summary must say tf gave them.
    let mut msgs: Vec<Msg> = vec![
        (
            "/tf_static",
            "tf2_msgs/TFMessage",
            0.0,
            Box::new(|e| {
                encode::tf_message(
                    e,
                    0.0,
                    "base_link",
                    "imu_link",
                    [0.0; 3],
                    [0.0, 0.0, 0.0, 1.0],
                )
            }),
        ),
        (
            "/tf_static",
            "tf2_msgs/TFMessage",
            0.0,
            Box::new(|e| {
                encode::tf_message(e, 0.0, "base_link", "gps", [0.0; 3], [0.0, 0.0, 0.0, 1.0])
            }),
        ),
    ];
    let (mut i, mut g) = (0, 0);
    while i < imu.len() || g < gnss.len() {
        if g < gnss.len() && (i >= imu.len() || gnss[g][0] <= imu[i][0]) {
            let r = gnss[g].clone();
            let t = r[0];
            let r2 = r.clone();
            msgs.push((
                "/fix",
                "sensor_msgs/NavSatFix",
                t,
                Box::new(move |e| {
                    encode::nav_sat_fix(e, t, "gps", 0, [r[1], r[2], r[3]], [r[8], r[7], r[9]])
                }),
            ));
            msgs.push((
                "/vel",
                "geometry_msgs/TwistWithCovarianceStamped",
                t,
                Box::new(move |e| {
                    encode::twist_with_covariance(
                        e,
                        t,
                        "gps",
                        [r2[5], r2[4], -r2[6]],
                        [r2[11], r2[10], r2[12]],
                    )
                }),
            ));
            g += 1;
        } else {
            // A message's rate holds over the interval ending at its stamp (as the reader
            // takes every IMU message, like the autopilot logs); the simulator's row k holds
            // over [t_k, t_k+1): row k is published at t_k+1. The first message, at t_0,
            // only starts the clock, as the CSV's first row does.
            let r = imu[i.saturating_sub(1)].clone();
            let t = imu[i][0];
            msgs.push((
                "/imu/data",
                "sensor_msgs/Imu",
                t,
                Box::new(move |e| {
                    encode::imu(e, t, "imu_link", [r[1], -r[2], -r[3]], [r[4], -r[5], -r[6]])
                }),
            ));
            i += 1;
        }
    }
    let dir = scratch("car-bags");
    // ROS 1 (bz2 chunks).
    let mut w = navfuse_logs::ros::BagWriter::new(navfuse_logs::ros::Chunks::Bz2);
    for (topic, ty, t, p) in &msgs {
        w.message(topic, ty, *t, &p(Encoding::Ros1));
    }
    let bag1 = dir.join("car.bag");
    std::fs::write(&bag1, w.finish()).unwrap();
    let ros2 = |ty: &str| ty.replacen('/', "/msg/", 1);
    // ROS 2 MCAP (the writer's default zstd chunks).
    let mcap_path = dir.join("car.mcap");
    {
        let f = std::io::BufWriter::new(std::fs::File::create(&mcap_path).unwrap());
        let mut m = mcap::Writer::new(f).unwrap();
        let mut ch = std::collections::BTreeMap::new();
        for (k, (topic, ty, t, p)) in msgs.iter().enumerate() {
            let id = *ch.entry(*topic).or_insert_with(|| {
                let s = m.add_schema(&ros2(ty), "ros2msg", b"").unwrap();
                m.add_channel(s, topic, "cdr", &Default::default()).unwrap()
            });
            let ns = (t * 1e9).round() as u64;
            m.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: id,
                    sequence: k as u32,
                    log_time: ns,
                    publish_time: ns,
                },
                &p(Encoding::Cdr),
            )
            .unwrap();
        }
        m.finish().unwrap();
    }
    // ROS 2 SQLite.
    let db3 = dir.join("car.db3");
    {
        let mut db = rusqlite::Connection::open(&db3).unwrap();
        let tx = db.transaction().unwrap();
        tx.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT, type TEXT, serialization_format TEXT, offered_qos_profiles TEXT);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER, timestamp INTEGER, data BLOB);",
        )
        .unwrap();
        let mut ids = std::collections::BTreeMap::new();
        for (topic, ty, t, p) in &msgs {
            let n = ids.len() as i64 + 1;
            let id = *ids.entry(*topic).or_insert_with(|| {
                tx.execute(
                    "INSERT INTO topics VALUES (?1, ?2, ?3, 'cdr', '')",
                    rusqlite::params![n, topic, ros2(ty)],
                )
                .unwrap();
                n
            });
            tx.execute(
                "INSERT INTO messages(topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
                rusqlite::params![id, (t * 1e9).round() as i64, p(Encoding::Cdr)],
            )
            .unwrap();
        }
        tx.commit().unwrap();
    }
    let cfg = common::config("gnss-ins-sim-car-mems.toml");
    // A config key wins over tf, and the summary says so.
    let own = dir.join("own.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(
        &own,
        text.replacen("[imu]\n", "[imu]\nmounting_rpy_deg = [0.0, 0.0, 0.0]\n", 1),
    )
    .unwrap();
    let r = navfuse(&[
        "replay",
        "--config",
        own.to_str().unwrap(),
        bag1.to_str().unwrap(),
        "--out",
        dir.join("own.csv").to_str().unwrap(),
        "--end",
        "100",
    ]);
    let text = format!("{}{}", r.stdout, r.stderr);
    assert!(r.ok, "{text}");
    assert!(
        text.contains(&format!(
            "setup imu.mounting_rpy_deg: from {}, over the bag",
            own.display()
        )) && text.contains("setup gnss.lever_arm_m: from the bag"),
        "{text}"
    );
    let (csv_sol, want) = car_mems_csv_replay(&d, &cfg, &dir);
    let mut first_bag: Option<Vec<navfuse_io::TrajectoryRow>> = None;
    for bag in [&bag1, &mcap_path, &db3] {
        let sol = assert_replays_like_the_csv(bag, &cfg, &dir, &csv_sol, &want);
        match &first_bag {
            None => first_bag = Some(sol),
            Some(f) => assert_eq!(f, &sol, "{}: not the rows of the ROS 1 bag", bag.display()),
        }
    }
}

/// The summary's GNSS, zero-velocity and zero-rate count lines.
fn aid_counts(s: &str) -> Vec<String> {
    s.lines()
        .filter(|l| {
            l.starts_with("gnss position:")
                || l.starts_with("gnss velocity:")
                || l.starts_with("zero-velocity")
                || l.starts_with("zero-rate")
        })
        .map(str::to_string)
        .collect()
}

/// The CSV replay of the car_mems set `d` with `cfg` at 10 Hz: its solution and its count
/// lines.
fn car_mems_csv_replay(
    d: &std::path::Path,
    cfg: &std::path::Path,
    dir: &std::path::Path,
) -> (Vec<navfuse_io::TrajectoryRow>, Vec<String>) {
    let csv_out = dir.join("csv.csv");
    let r = navfuse(&[
        "replay",
        "--config",
        cfg.to_str().unwrap(),
        "--imu",
        d.join("imu.csv").to_str().unwrap(),
        "--gnss",
        d.join("gnss.csv").to_str().unwrap(),
        "--out",
        csv_out.to_str().unwrap(),
        "--out-rate",
        "10",
    ]);
    assert!(r.ok, "{}", r.stderr);
    let (sol, _) = navfuse_io::solution::read(&csv_out).unwrap();
    (sol, aid_counts(&format!("{}{}", r.stdout, r.stderr)))
}

/// `navfuse replay BAG` of the car_mems set with `cfg` at 10 Hz agrees with its CSV replay
/// `csv_sol` / `want` (counts): the same rows and times, positions within 1 mm, attitude
/// within 0.001 deg, the same count lines, the sensors' frames from /tf_static. Its rows.
fn assert_replays_like_the_csv(
    bag: &std::path::Path,
    cfg: &std::path::Path,
    dir: &std::path::Path,
    csv_sol: &[navfuse_io::TrajectoryRow],
    want: &[String],
) -> Vec<navfuse_io::TrajectoryRow> {
    let out = dir.join("bag.csv");
    let r = navfuse(&[
        "replay",
        "--config",
        cfg.to_str().unwrap(),
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--out-rate",
        "10",
    ]);
    assert!(r.ok, "{}: {}", bag.display(), r.stderr);
    let text = format!("{}{}", r.stdout, r.stderr);
    let (sol, _) = navfuse_io::solution::read(&out).unwrap();
    assert_eq!(sol.len(), csv_sol.len(), "{}", bag.display());
    let (r_m, r_n) = navfuse_core::wgs84::radii(37.4 * DEG);
    let (mut dp, mut da) = (0.0f64, 0.0f64);
    for (a, b) in sol.iter().zip(csv_sol) {
        assert!((a.t_s - b.t_s).abs() < 1e-9);
        let dn = (a.lat_rad - b.lat_rad) * r_m;
        let de = (a.lon_rad - b.lon_rad) * r_n * a.lat_rad.cos();
        dp = dp.max((dn * dn + de * de + (a.height_m - b.height_m).powi(2)).sqrt());
        let (ra, rb) = (a.rpy_rad.unwrap(), b.rpy_rad.unwrap());
        for k in 0..3 {
            da = da.max(navfuse_core::wgs84::wrap_pi(ra[k] - rb[k]).abs() / DEG);
        }
    }
    println!(
        "{}: {} rows, largest position difference {dp:.2e} m, attitude {da:.2e} deg",
        bag.display(),
        sol.len()
    );
    assert!(
        text.contains(
            "setup imu.mounting_rpy_deg: from the bag (/tf_static base_link -> imu_link)"
        ) && text.contains(
            "setup gnss.lever_arm_m: from the bag (/tf_static base_link -> gps and -> imu_link)"
        ),
        "{text}"
    );
    assert_eq!(aid_counts(&text), want, "{}: {text}", bag.display());
    assert!(dp < 1e-3 && da < 1e-3, "{}: {dp} m {da} deg", bag.display());
    sol
}

/// A venv with Python's `rosbags` (made once per target dir), or why not.
fn rosbags_python() -> Result<std::path::PathBuf, String> {
    common::python_venv("rosbags-venv", "rosbags, numpy", &["rosbags"])
}

/// Round trip through an independent tool: tests/scripts/write_rosbags.py writes the
/// car_mems set with Python's `rosbags` (its own type stores and serialisers: CDR into a
/// ROS 2 bag with MCAP storage and one with SQLite3 storage, ROS 1 into a v2.0 bag with lz4
/// chunks; FLU/ENU, NavSatFix with its covariance, TwistWithCovarianceStamped velocity, both
/// sensor frames in one /tf_static message), and each replays like the CSV: within 1 mm and
/// 0.001 deg with the same counts (measured: identical rows).
#[test]
fn car_mems_written_by_python_rosbags_replays_like_the_csv() {
    let Some(data) = shared_data() else { return };
    let d = data.join("gnss-ins-sim/car_mems");
    let python = match rosbags_python() {
        Ok(p) => p,
        Err(why) => {
            println!("skipped: {why}");
            return;
        }
    };
    let dir = scratch("car-rosbags");
    let script = common::repo().join("tests/scripts/write_rosbags.py");
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(&d)
        .arg(dir.join("bags"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    println!("{j}");
    assert_eq!(j["counts"]["/imu/data"].as_u64(), Some(64400));
    assert_eq!(j["counts"]["/fix"].as_u64(), Some(644));
    assert_eq!(j["counts"]["/vel"].as_u64(), Some(644));
    let cfg = common::config("gnss-ins-sim-car-mems.toml");
    let (csv_sol, want) = car_mems_csv_replay(&d, &cfg, &dir);
    for kind in ["mcap", "db3", "bag"] {
        let bag = std::path::PathBuf::from(j["bags"][kind].as_str().unwrap());
        assert!(
            bag.extension().is_some_and(|e| e == kind),
            "{}",
            bag.display()
        );
        let sol = assert_replays_like_the_csv(&bag, &cfg, &dir, &csv_sol, &want);
        println!(
            "{kind}: rows identical to the CSV replay's: {}",
            sol == csv_sol
        );
    }
}

/// A venv with the Python MCAP readers (made once per target dir), or why not.
fn mcap_python() -> Result<std::path::PathBuf, String> {
    common::python_venv(
        "mcap-venv",
        "mcap, mcap_ros2, mcap_ros1",
        &["mcap", "mcap-ros2-support", "mcap-ros1-support"],
    )
}

/// The output MCAP read by independent tools: Python's mcap with mcap-ros2-support and
/// mcap-ros1-support decode every message, and the positions are the CSV solution's.
#[test]
fn mcap_output_decodes_with_the_python_readers() {
    let Some(data) = shared_data() else { return };
    let python = match mcap_python() {
        Ok(p) => p,
        Err(why) => {
            println!("skipped: {why}");
            return;
        }
    };
    let bag = data.join("real/ros1_husky/test1.bag");
    let dir = scratch("husky-python");
    let (csv, mcap_path) = (dir.join("s.csv"), dir.join("s.mcap"));
    let cfg = common::config("ros-husky.toml");
    for (out, extra) in [(&csv, None), (&mcap_path, Some("--with-inputs"))] {
        let mut a = vec![
            "replay",
            "--config",
            cfg.to_str().unwrap(),
            bag.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--out-rate",
            "10",
        ];
        a.extend(extra);
        let r = navfuse(&a);
        assert!(r.ok, "{}", r.stderr);
    }
    let script = common::repo().join("tests/scripts/check_mcap.py");
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(&mcap_path)
        .arg(&csv)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    println!("{j}");
    let rows = j["rows"].as_u64().unwrap();
    assert!(rows > 3900);
    for t in [
        "/navfuse/fix",
        "/tf",
        "/navfuse/pose",
        "/navfuse/status",
        "/navfuse/odom",
        "/navfuse/navsatfix",
    ] {
        assert_eq!(j["counts"][t].as_u64(), Some(rows), "{t}");
    }
    assert_eq!(j["counts"]["/imu/data"].as_u64(), Some(11865));
    assert_eq!(
        j["counts"]["/husky_velocity_controller/odom"].as_u64(),
        Some(3952)
    );
    assert!(j["failures"].as_object().unwrap().is_empty());
    assert!(j["max_fix_diff_deg"].as_f64().unwrap() < 1e-9);
    assert!(j["max_navsatfix_diff_deg"].as_f64().unwrap() < 1e-9);
}
