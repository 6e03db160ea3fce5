//! Paths the reference logs do not exercise, on small logs built here: a PX4 telemetry log
//! (HIGHRES_IMU, raw-count RAW_IMU) and a ULog without sensor_combined.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use mavlink::dialects::ardupilotmega::{
    GpsFixType, HighresImuUpdatedFlags, MavAutopilot, MavMessage, MavType, GPS_RAW_INT_DATA,
    HEARTBEAT_DATA, HIGHRES_IMU_DATA, RAW_IMU_DATA,
};
use mavlink::{write_versioned_msg, MavHeader, MavlinkVersion};
use navfuse_logs::{read_bytes, ImuKind, LogFormat, SkipReason};

fn tlog(msgs: &[(u64, MavMessage)]) -> Vec<u8> {
    let mut b = Vec::new();
    for (k, (stamp_us, m)) in msgs.iter().enumerate() {
        b.extend_from_slice(&stamp_us.to_be_bytes());
        let header = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: k as u8,
        };
        write_versioned_msg(&mut b, MavlinkVersion::V2, header, m).unwrap();
    }
    b
}

#[test]
fn px4_telemetry_uses_highres_imu_and_refuses_raw_counts() {
    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        ..Default::default()
    });
    let mut msgs = vec![(1_700_000_000_000_000, hb)];
    for k in 0..50u64 {
        let t_us = 10_000_000 + k * 20_000; // 50 Hz
        msgs.push((
            1_700_000_000_000_000 + t_us,
            MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                time_usec: t_us,
                xacc: 0.1,
                yacc: -0.2,
                zacc: -9.81,
                xgyro: 0.01,
                ygyro: 0.02,
                zgyro: -0.03,
                xmag: 0.2,
                ymag: 0.0,
                zmag: 0.4,
                abs_pressure: 1013.25,
                pressure_alt: 12.5,
                temperature: 25.0,
                // Every field new, as PX4 sends them (magnetometer and pressure are read only
                // when flagged).
                fields_updated: HighresImuUpdatedFlags::from_bits_truncate(0x1fff),
                ..Default::default()
            }),
        ));
        msgs.push((
            1_700_000_000_000_000 + t_us,
            MavMessage::RAW_IMU(RAW_IMU_DATA {
                time_usec: t_us,
                zacc: 4000,
                ..Default::default()
            }),
        ));
        if k % 10 == 0 {
            msgs.push((
                1_700_000_000_000_000 + t_us,
                MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                    time_usec: t_us,
                    lat: 473_977_420,
                    lon: 85_455_940,
                    alt: 488_000,
                    eph: 120,
                    vel: 250,
                    cog: 9_000,
                    fix_type: GpsFixType::GPS_FIX_TYPE_RTK_FIXED,
                    satellites_visible: 12,
                    h_acc: 800,
                    v_acc: 1_500,
                    vel_acc: 300,
                    ..Default::default()
                }),
            ));
        }
    }
    let d = read_bytes(&tlog(&msgs)).unwrap();
    assert_eq!(d.format, LogFormat::Tlog);
    assert_eq!(d.vehicle.as_deref(), Some("quadrotor"));
    assert_eq!(d.firmware.as_deref(), Some("PX4 (version not in log)"));
    assert_eq!(d.imu.len(), 1);
    let imu = &d.imu[0];
    assert_eq!(imu.name, "HIGHRES_IMU[0]");
    assert_eq!(imu.kind, ImuKind::Snapshot);
    assert_eq!(imu.samples.len(), 50);
    assert!((imu.nominal_rate_hz - 50.0).abs() < 1e-6);
    let s = imu.samples[10];
    assert!((s.t_s - 10.2).abs() < 1e-9);
    assert!((s.dt_s - 0.02).abs() < 1e-9);
    assert!((s.f_b().z - -9.81).abs() < 1e-5);
    assert!((s.omega_ib_b().y - 0.02).abs() < 1e-7);
    assert_eq!(d.stats.skipped_records(SkipReason::UnscaledRawImu), 50);
    // Gauss -> tesla, hPa -> Pa, degC -> K.
    assert!((d.mag[0].field_b_t.z - 0.4e-4).abs() < 1e-9);
    assert!((d.baro[0].pressure_pa.unwrap() - 101_325.0).abs() < 0.01);
    assert!((d.baro[0].temperature_k.unwrap() - 298.15).abs() < 1e-4);
    // GPS_RAW_INT: mm, cm/s, cdeg; fix 6 (RTK fixed) -> 8 on the core scale.
    assert_eq!(d.gnss.len(), 5);
    let g = d.gnss[0];
    assert!((g.lat_rad.to_degrees() - 47.397742).abs() < 1e-9);
    assert!((g.height_m - 488.0).abs() < 1e-9);
    // No vertical velocity in GPS_RAW_INT: north and east only (issue 25, item 11).
    assert_eq!(g.vel_axes, navfuse_core::VelAxes::Horizontal);
    let v = g.vel_n_mps.unwrap();
    assert!(v.x.abs() < 1e-9 && (v.y - 2.5).abs() < 1e-9);
    let vs = g.vel_std_mps.unwrap();
    assert!((vs.x - 0.3).abs() < 1e-12 && (vs.y - 0.3).abs() < 1e-12);
    let ps = g.pos_std_m.unwrap();
    assert!((ps.x - 0.8).abs() < 1e-12 && (ps.z - 1.5).abs() < 1e-12);
    assert_eq!(g.fix.fix_type, Some(8));
    assert_eq!(g.fix.hdop, Some(1.2));
    assert_eq!(d.segments.len(), 1);
}

fn ulog_record(ty: u8, body: &[u8]) -> Vec<u8> {
    let mut r = (body.len() as u16).to_le_bytes().to_vec();
    r.push(ty);
    r.extend_from_slice(body);
    r
}

fn ulog_sample(msg_id: u16, t_us: u64, xyz: [f32; 3]) -> Vec<u8> {
    let mut body = msg_id.to_le_bytes().to_vec();
    body.extend_from_slice(&t_us.to_le_bytes());
    for v in xyz {
        body.extend_from_slice(&v.to_le_bytes());
    }
    ulog_record(b'D', &body)
}

/// Without sensor_combined, each sensor_gyro sample is paired with the latest sensor_accel of
/// the same instance.
#[test]
fn ulog_without_sensor_combined_pairs_gyro_with_accel() {
    let mut b = b"ULog\x01\x12\x35\x01".to_vec();
    b.extend_from_slice(&0u64.to_le_bytes());
    b.extend(ulog_record(b'B', &[0u8; 40]));
    b.extend(ulog_record(
        b'F',
        b"sensor_gyro:uint64_t timestamp;float x;float y;float z",
    ));
    b.extend(ulog_record(
        b'F',
        b"sensor_accel:uint64_t timestamp;float x;float y;float z",
    ));
    let sub = |id: u16, name: &[u8]| {
        let mut s = vec![0u8];
        s.extend_from_slice(&id.to_le_bytes());
        s.extend_from_slice(name);
        ulog_record(b'A', &s)
    };
    b.extend(sub(0, b"sensor_gyro"));
    b.extend(sub(1, b"sensor_accel"));
    for k in 0..100u64 {
        let t = 5_000_000 + k * 4_000;
        b.extend(ulog_sample(1, t - 1_000, [0.0, 0.5, -9.8]));
        b.extend(ulog_sample(0, t, [0.1, 0.0, 0.0]));
    }
    let d = read_bytes(&b).unwrap();
    assert_eq!(d.imu.len(), 1);
    let imu = &d.imu[0];
    assert_eq!(imu.name, "sensor_gyro+sensor_accel[0]");
    assert_eq!(imu.samples.len(), 100);
    assert!((imu.nominal_rate_hz - 250.0).abs() < 1e-6);
    let s = imu.samples[50];
    assert!((s.omega_ib_b().x - 0.1).abs() < 1e-7);
    assert!((s.f_b().z - -9.8).abs() < 1e-5);
    assert!(!d.stats.truncated && d.stats.bytes_skipped() == 0);
}

/// Issue 24: a tlog whose GPS_RAW_INT carries `yaw` (cdeg: 0 none, 36000 north, UINT16_MAX
/// a yaw receiver that cannot give one now) and `hdg_acc` (1e-5 deg).
#[test]
fn issue_24_tlog_gps_raw_int_yaw() {
    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        ..Default::default()
    });
    let t0 = 1_700_000_000_000_000u64;
    let mut msgs = vec![(t0, hb)];
    for (k, (yaw, acc)) in [
        (36000u16, 25_000u32),
        (9_050, 0),
        (0, 0),
        (u16::MAX, 0),
        (18_000, 40_000),
    ]
    .into_iter()
    .enumerate()
    {
        let t_us = 1_000_000 + k as u64 * 200_000;
        msgs.push((
            t0 + t_us,
            MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: t_us,
                lat: 473_977_420,
                lon: 85_455_940,
                alt: 488_000,
                eph: 120,
                vel: 250,
                cog: 9_000,
                fix_type: GpsFixType::GPS_FIX_TYPE_RTK_FIXED,
                satellites_visible: 12,
                yaw,
                hdg_acc: acc,
                ..Default::default()
            }),
        ));
    }
    let d = read_bytes(&tlog(&msgs)).unwrap();
    assert_eq!(d.gnss.len(), 5);
    let h: Vec<_> = d.gnss.iter().map(|g| g.heading).collect();
    let h0 = h[0].expect("north");
    assert!(h0.heading_rad.abs() < 1e-12 && h0.valid, "{h0:?}");
    assert!((h0.std_rad.unwrap().to_degrees() - 0.25).abs() < 1e-12);
    assert_eq!(h0.of, navfuse_core::HeadingOf::Body);
    let h1 = h[1].expect("90.5 deg");
    assert!((h1.heading_rad.to_degrees() - 90.5).abs() < 1e-9 && h1.std_rad.is_none());
    assert_eq!(h[2], None, "0 is no yaw");
    assert!(!h[3].expect("unable now").valid);
    let h4 = h[4].expect("south");
    assert!((h4.heading_rad.abs().to_degrees() - 180.0).abs() < 1e-9 && h4.valid);
}

/// Issue 24: a ULog whose vehicle_gps_position carries `heading` (rad, the vehicle's; NaN
/// without a dual-antenna fix) and `heading_offset`.
#[test]
fn issue_24_ulog_gps_heading() {
    let mut b = b"ULog\x01\x12\x35\x01".to_vec();
    b.extend_from_slice(&0u64.to_le_bytes());
    b.extend(ulog_record(b'B', &[0u8; 40]));
    b.extend(ulog_record(
        b'F',
        b"vehicle_gps_position:uint64_t timestamp;int32_t lat;int32_t lon;int32_t alt;float eph;float epv;uint8_t fix_type;uint8_t satellites_used;float heading;float heading_offset",
    ));
    let mut s = vec![0u8];
    s.extend_from_slice(&0u16.to_le_bytes());
    s.extend_from_slice(b"vehicle_gps_position");
    b.extend(ulog_record(b'A', &s));
    for (k, heading) in [0.5f32, f32::NAN, -3.0, 1.25].into_iter().enumerate() {
        let mut body = 0u16.to_le_bytes().to_vec();
        body.extend_from_slice(&(5_000_000 + k as u64 * 200_000).to_le_bytes());
        body.extend_from_slice(&473_977_420i32.to_le_bytes());
        body.extend_from_slice(&85_455_940i32.to_le_bytes());
        body.extend_from_slice(&488_000i32.to_le_bytes());
        body.extend_from_slice(&0.8f32.to_le_bytes());
        body.extend_from_slice(&1.5f32.to_le_bytes());
        body.extend_from_slice(&[6u8, 14]);
        body.extend_from_slice(&heading.to_le_bytes());
        body.extend_from_slice(&(std::f32::consts::FRAC_PI_2).to_le_bytes());
        b.extend(ulog_record(b'D', &body));
    }
    let d = read_bytes(&b).unwrap();
    assert_eq!(d.gnss.len(), 4);
    let h: Vec<_> = d.gnss.iter().map(|g| g.heading).collect();
    let h0 = h[0].expect("heading");
    assert!((h0.heading_rad - 0.5).abs() < 1e-7 && h0.valid && h0.std_rad.is_none());
    assert_eq!(h0.of, navfuse_core::HeadingOf::Body);
    assert_eq!(h[1], None, "NaN is no heading");
    assert!((h[2].unwrap().heading_rad + 3.0).abs() < 1e-7);
    assert!((h[3].unwrap().heading_rad - 1.25).abs() < 1e-7);
    assert!((d.gnss[0].lat_rad.to_degrees() - 47.397742).abs() < 1e-9);
}

/// A DataFlash record: header, type, payload.
fn df_record(ty: u8, payload: &[u8]) -> Vec<u8> {
    let mut r = vec![0xA3, 0x95, ty];
    r.extend_from_slice(payload);
    r
}

/// A DataFlash FMT record defining `ty` as `name` with `format` and `labels`.
fn df_fmt(ty: u8, len: u8, name: &str, format: &str, labels: &str) -> Vec<u8> {
    let pad = |s: &str, n: usize| {
        let mut v = s.as_bytes().to_vec();
        v.resize(n, 0);
        v
    };
    let mut p = vec![ty, len];
    p.extend(pad(name, 4));
    p.extend(pad(format, 16));
    p.extend(pad(labels, 64));
    df_record(128, &p)
}

/// Issue 24: a DataFlash log whose GPS records carry `Yaw` (deg, the vehicle's) and whose GPA
/// records carry `YAcc` (deg): a yaw with a non-zero accuracy is a heading; ArduPilot logs
/// both as 0 without one.
#[test]
fn issue_24_dataflash_gps_yaw() {
    let mut b = df_fmt(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Labels");
    // GPS: TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U
    b.extend(df_fmt(
        130,
        3 + 8 + 1 + 1 + 4 + 2 + 1 + 4 + 4 + 4 + 4 * 5 + 1,
        "GPS",
        "QBBIHBfLLfffffB",
        "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U",
    ));
    // GPA: TimeUS,I,VDop,HAcc,VAcc,SAcc,YAcc
    b.extend(df_fmt(
        131,
        3 + 8 + 1 + 4 * 5,
        "GPA",
        "QBfffff",
        "TimeUS,I,VDop,HAcc,VAcc,SAcc,YAcc",
    ));
    for (k, (yaw, yacc)) in [(12.5f32, 0.3f32), (0.0, 0.0), (200.0, 0.0), (359.0, 0.5)]
        .into_iter()
        .enumerate()
    {
        let t_us = 2_000_000u64 + k as u64 * 200_000;
        let mut p = t_us.to_le_bytes().to_vec();
        p.extend_from_slice(&[0, 6]); // instance 0, RTK fixed
        p.extend_from_slice(&(100_000u32 + k as u32 * 200).to_le_bytes());
        p.extend_from_slice(&2200u16.to_le_bytes());
        p.push(14);
        p.extend_from_slice(&0.7f32.to_le_bytes());
        p.extend_from_slice(&473_977_420i32.to_le_bytes());
        p.extend_from_slice(&85_455_940i32.to_le_bytes());
        for v in [488.0f32, 2.0, 90.0, 0.0, yaw] {
            p.extend_from_slice(&v.to_le_bytes());
        }
        p.push(1);
        b.extend(df_record(130, &p));
        let mut a = t_us.to_le_bytes().to_vec();
        a.push(0);
        for v in [1.0f32, 0.05, 0.08, 0.1, yacc] {
            a.extend_from_slice(&v.to_le_bytes());
        }
        b.extend(df_record(131, &a));
    }
    let d = read_bytes(&b).unwrap();
    assert_eq!(d.format, LogFormat::DataFlash);
    assert_eq!(d.gnss.len(), 4);
    let h: Vec<_> = d.gnss.iter().map(|g| g.heading).collect();
    let h0 = h[0].expect("yaw with accuracy");
    assert!(
        (h0.heading_rad.to_degrees() - 12.5).abs() < 1e-5 && h0.valid,
        "{h0:?}"
    );
    assert!((h0.std_rad.unwrap().to_degrees() - 0.3).abs() < 1e-6);
    assert_eq!(h0.of, navfuse_core::HeadingOf::Body);
    assert_eq!(h[1], None, "0 and 0: no yaw");
    assert_eq!(h[2], None, "a yaw without accuracy is not a measured one");
    let h3 = h[3].expect("359 deg");
    assert!((h3.heading_rad.to_degrees() + 1.0).abs() < 1e-4, "{h3:?}");
    assert_eq!(d.gnss[0].pos_std_m.map(|s| s.x), Some(0.05f32 as f64));
}
