//! CSV writers: exact headers, the interval-start timing convention, and enough digits that a
//! reader gets the increments back.

use nalgebra::Vector3;
use navfuse_core::units::DEG;
use navfuse_sim::csv::{GNSS_HEADER, GNSS_HEADER_NO_VEL, IMU_HEADER, TRUTH_HEADER};
use navfuse_sim::{
    simulate, write_gnss_csv, write_imu_csv, write_truth_csv, GnssConfig, ImuErrors, Scenario,
    SimConfig,
};

fn rows(buf: &[u8]) -> (String, Vec<Vec<f64>>) {
    let text = String::from_utf8(buf.to_vec()).expect("utf-8");
    let mut lines = text.lines();
    let header = lines.next().expect("header").to_string();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().expect("number"))
                .collect()
        })
        .collect();
    (header, rows)
}

#[test]
fn csv_round_trip() {
    let mut cfg = SimConfig::new(Scenario::car(120.0));
    cfg.imu_errors = ImuErrors::mems();
    cfg.gnss = Some(GnssConfig::standalone());
    cfg.seed = 4;
    let run = simulate(&cfg).expect("valid");

    let mut buf = Vec::new();
    write_imu_csv(&mut buf, &run.imu).expect("write");
    let (header, imu) = rows(&buf);
    assert_eq!(header, IMU_HEADER);
    assert_eq!(header, "t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z");
    assert_eq!(imu.len(), run.imu.len());
    assert_eq!(imu[0][0], 0.0);
    for (r, s) in imu.iter().zip(&run.imu) {
        assert_eq!(r.len(), 7);
        assert!((r[0] - (s.t_s - s.dt_s)).abs() < 1e-9);
        let g = Vector3::new(r[1], r[2], r[3]) * s.dt_s;
        let f = Vector3::new(r[4], r[5], r[6]) * s.dt_s;
        assert!((g - s.dtheta_b).norm() <= 1e-11 * s.dtheta_b.norm() + 1e-20);
        assert!((f - s.dvel_b).norm() <= 1e-11 * s.dvel_b.norm());
    }

    let mut buf = Vec::new();
    write_gnss_csv(&mut buf, &run.gnss).expect("write");
    let (header, gnss) = rows(&buf);
    assert_eq!(header, GNSS_HEADER);
    assert_eq!(
        header,
        "t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,std_n,std_e,std_d,std_vn,std_ve,std_vd"
    );
    assert_eq!(gnss.len(), 121);
    for (r, g) in gnss.iter().zip(&run.gnss) {
        assert_eq!(r.len(), 13);
        assert_eq!(r[0], g.t_s);
        assert!((r[1] - g.lat_rad / DEG).abs() < 1e-12 && (r[2] - g.lon_rad / DEG).abs() < 1e-12);
        assert!((r[3] - g.height_m).abs() < 1e-6);
        assert!((Vector3::new(r[4], r[5], r[6]) - g.vel_n_mps.expect("vel")).norm() < 1e-6);
        assert_eq!(&r[7..], &[1.5, 1.5, 3.0, 0.1, 0.1, 0.15]);
    }
    let no_vel: Vec<_> = run
        .gnss
        .iter()
        .map(|g| navfuse_core::GnssSample {
            vel_n_mps: None,
            vel_std_mps: None,
            vel_axes: navfuse_core::VelAxes::Ned,
            ..*g
        })
        .collect();
    let mut buf = Vec::new();
    write_gnss_csv(&mut buf, &no_vel).expect("write");
    let (header, gnss) = rows(&buf);
    assert_eq!(header, GNSS_HEADER_NO_VEL);
    assert!(gnss.iter().all(|r| r.len() == 7));

    let mut buf = Vec::new();
    write_truth_csv(&mut buf, &run.truth).expect("write");
    let (header, truth) = rows(&buf);
    assert_eq!(header, TRUTH_HEADER);
    assert_eq!(
        header,
        "t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,roll_deg,pitch_deg,yaw_deg,accel_bias_x,accel_bias_y,accel_bias_z,gyro_bias_x,gyro_bias_y,gyro_bias_z"
    );
    assert_eq!(truth.len(), 1201);
    for (r, t) in truth.iter().zip(&run.truth) {
        assert_eq!(r.len(), 16);
        assert!((r[1] - t.lat_rad / DEG).abs() < 1e-12);
        assert!((r[9] - t.yaw_rad / DEG).abs() < 1e-9 && r[9] > -180.0 && r[9] <= 180.0);
        assert!(
            (Vector3::new(r[10], r[11], r[12]) - t.accel_bias_b).norm()
                < 1e-9 * t.accel_bias_b.norm()
        );
        assert!(
            (Vector3::new(r[13], r[14], r[15]) - t.gyro_bias_b).norm()
                < 1e-9 * t.gyro_bias_b.norm()
        );
    }
    // The first truth row is the start of the scenario: heading 30 deg, at rest.
    assert_eq!(&truth[0][4..10], &[0.0, 0.0, 0.0, 0.0, 0.0, 30.0]);
}

#[test]
fn csv_dir_writes_three_files() {
    let mut cfg = SimConfig::new(Scenario::static_(2.0));
    cfg.gnss = Some(GnssConfig::new(1.0, Vector3::repeat(1.0)));
    let run = simulate(&cfg).expect("valid");
    let dir = std::env::temp_dir().join(format!("navfuse-sim-csv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    run.write_csv_dir(&dir).expect("write");
    for (name, lines) in [("imu.csv", 201), ("gnss.csv", 4), ("truth.csv", 22)] {
        let text = std::fs::read_to_string(dir.join(name)).expect("read");
        assert_eq!(text.lines().count(), lines, "{name}");
    }
    std::fs::remove_dir_all(&dir).expect("cleanup");
}
