//! ROS bags end to end: `navfuse info BAG` and `navfuse replay BAG` on the real Husky run.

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
    let mut per_topic: std::collections::BTreeMap<String, (String, String, String, Vec<Vec<u8>>)> =
        Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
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
    // The status is plottable: test ratios are numbers on every row.
    for msg in per_topic["/navfuse/status"].3.iter().step_by(50) {
        let j: serde_json::Value = serde_json::from_slice(msg).unwrap();
        assert!(
            j["gnss_pos_test_ratio"].is_number() && j["status"].is_string(),
            "{j}"
        );
    }
}
