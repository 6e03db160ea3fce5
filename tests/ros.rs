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
