//! The MAVLink source and sink against a fake vehicle / ground station on 127.0.0.1: vehicle
//! selection, stream requests with their fallback, the flood and size limits, signing, and the
//! solution going out. Every loop is bounded in time; nothing leaves the loopback interface.
// REQUEST_DATA_STREAM is the deprecated fallback the source must send: the test looks for it.
#![allow(deprecated)]

use mavlink::dialects::ardupilotmega::{
    GpsFixType, HighresImuUpdatedFlags, MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult,
    MavState, MavType, COMMAND_ACK_DATA, GLOBAL_POSITION_INT_DATA, GPS_RAW_INT_DATA,
    HEARTBEAT_DATA, HIGHRES_IMU_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, SigningConfig as MavSigning, SigningData};
use navfuse_core::{Sample, UnitQuaternion, Vector3};
use navfuse_live::config::{MavlinkConfig, MavlinkSinkConfig, SigningConfig};
use navfuse_live::{HeightDatum, MavlinkSink, MavlinkSource, Source};
use navfuse_logs::mavmsg::{self, Frame};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

const KEY: [u8; 32] = [7; 32];

fn cfg() -> MavlinkConfig {
    MavlinkConfig {
        connection: "udpin:127.0.0.1:0".into(),
        target_system: 0,
        target_component: 0,
        system_id: 254,
        component_id: 191,
        imu_rate_hz: 200.0,
        gnss_rate_hz: 5.0,
        max_frames_per_s: 5000.0,
        max_datagram_bytes: 2048,
        record_tlog: None,
        signing: None,
    }
}

/// A fake autopilot: a loopback socket sending to the source.
struct Vehicle {
    sock: UdpSocket,
    to: SocketAddr,
    sysid: u32,
    seq: u8,
    signing: Option<SigningData>,
}

impl Vehicle {
    fn new(to: SocketAddr, sysid: u32) -> Self {
        let sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
        sock.set_read_timeout(Some(Duration::from_millis(20)))
            .expect("timeout");
        Vehicle {
            sock,
            to,
            sysid,
            seq: 0,
            signing: None,
        }
    }

    fn frame(&mut self, msg: &MavMessage) -> Vec<u8> {
        let mut b = Vec::new();
        let h = MavHeader {
            system_id: self.sysid,
            component_id: 1,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        mavlink::write_versioned_msg_signed(
            &mut b,
            MavlinkVersion::V2,
            h,
            msg,
            self.signing.as_ref(),
        )
        .expect("encode");
        b
    }

    fn send(&mut self, msg: &MavMessage) {
        let f = self.frame(msg);
        self.sock.send_to(&f, self.to).expect("send");
    }

    fn heartbeat(&mut self) {
        self.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }));
    }

    fn imu(&mut self, t_s: f64) {
        self.send(&MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
            time_usec: (t_s * 1e6) as u64,
            zacc: -9.8,
            fields_updated: HighresImuUpdatedFlags::from_bits_truncate(0x3f),
            ..HIGHRES_IMU_DATA::DEFAULT
        }));
    }

    /// Messages the source sent us.
    fn received(&self) -> Vec<MavMessage> {
        let mut out = Vec::new();
        let mut buf = [0u8; 2048];
        while let Ok((n, _)) = self.sock.recv_from(&mut buf) {
            out.extend(decode_all(&buf[..n]));
        }
        out
    }
}

/// Every message in a datagram (framed as the tlog reader does).
fn decode_all(mut b: &[u8]) -> Vec<MavMessage> {
    let mut out = Vec::new();
    while let Frame::Good { len, version } = mavmsg::check_frame(b) {
        out.extend(mavmsg::parse(&b[..len], version));
        b = &b[len..];
    }
    out
}

/// Poll the source for `d`, collecting samples.
fn pump(src: &mut MavlinkSource, d: Duration) -> Vec<Sample> {
    let end = Instant::now() + d;
    let mut v = Vec::new();
    while Instant::now() < end {
        if let Ok(Some(s)) = src.poll() {
            v.push(s);
        }
    }
    v
}

fn imu_count(v: &[Sample]) -> usize {
    v.iter().filter(|s| matches!(s, Sample::Imu(_))).count()
}

#[test]
fn picks_the_vehicle_heard_and_ignores_other_systems() {
    let mut c = cfg();
    c.target_system = 2;
    let mut src = MavlinkSource::open(&c).expect("open");
    let to = src.local_addr().expect("addr");
    let mut other = Vehicle::new(to, 1);
    let mut ours = Vehicle::new(to, 2);
    other.heartbeat();
    ours.heartbeat();
    pump(&mut src, Duration::from_millis(200));
    for k in 0..10 {
        other.imu(k as f64 * 0.01);
        ours.imu(k as f64 * 0.01);
    }
    let got = pump(&mut src, Duration::from_millis(300));
    assert_eq!(imu_count(&got), 10);
    assert_eq!(src.status.vehicle.load(Relaxed), 2);
    assert_eq!(src.status.other_system.load(Relaxed), 10);
}

#[test]
fn requests_message_intervals_then_falls_back_to_data_streams() {
    // A vehicle that never acknowledges: three rounds of SET_MESSAGE_INTERVAL, then the
    // REQUEST_DATA_STREAM fallback; the 1 Hz HEARTBEAT throughout.
    let mut src = MavlinkSource::open(&cfg()).expect("open");
    let mut v = Vehicle::new(src.local_addr().expect("addr"), 1);
    let mut seen = Vec::new();
    let end = Instant::now() + Duration::from_secs(6);
    while Instant::now() < end
        && !seen
            .iter()
            .any(|m| matches!(m, MavMessage::REQUEST_DATA_STREAM(_)))
    {
        v.heartbeat();
        pump(&mut src, Duration::from_millis(100));
        seen.extend(v.received());
    }
    let intervals: Vec<(f32, f32)> = seen
        .iter()
        .filter_map(|m| match m {
            MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                Some((c.param1, c.param2))
            }
            _ => None,
        })
        .collect();
    assert_eq!(intervals.len(), 6, "{intervals:?}");
    assert!(intervals.contains(&(105.0, 5000.0)), "{intervals:?}");
    assert!(intervals.contains(&(24.0, 200_000.0)), "{intervals:?}");
    assert!(seen
        .iter()
        .any(|m| matches!(m, MavMessage::REQUEST_DATA_STREAM(_))));
    assert!(seen.iter().any(|m| matches!(m, MavMessage::HEARTBEAT(_))));

    // A vehicle that accepts: no fallback.
    let mut src = MavlinkSource::open(&cfg()).expect("open");
    let mut v = Vehicle::new(src.local_addr().expect("addr"), 1);
    let mut seen = Vec::new();
    let end = Instant::now() + Duration::from_millis(3500);
    while Instant::now() < end {
        v.heartbeat();
        pump(&mut src, Duration::from_millis(100));
        for m in v.received() {
            if let MavMessage::COMMAND_LONG(c) = &m {
                v.send(&MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                    command: c.command,
                    result: MavResult::MAV_RESULT_ACCEPTED,
                    ..COMMAND_ACK_DATA::DEFAULT
                }));
            }
            seen.push(m);
        }
    }
    assert_eq!(src.status.set_interval_accepted.load(Relaxed), 2);
    assert_eq!(src.status.set_interval_sent.load(Relaxed), 2);
    assert!(!seen
        .iter()
        .any(|m| matches!(m, MavMessage::REQUEST_DATA_STREAM(_))));
}

#[test]
fn a_flood_is_dropped_and_counted_and_big_datagrams_refused() {
    let mut c = cfg();
    c.max_frames_per_s = 200.0;
    let mut src = MavlinkSource::open(&c).expect("open");
    let to = src.local_addr().expect("addr");
    let mut v = Vehicle::new(to, 1);
    v.heartbeat();
    pump(&mut src, Duration::from_millis(50));
    // 2000 IMU frames, 20 per datagram, as fast as the socket takes them.
    let start = Instant::now();
    for k in 0..100 {
        let mut d = Vec::new();
        for j in 0..20 {
            let t = (k * 20 + j) as f64 * 0.005;
            let f = v.frame(&MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                time_usec: (t * 1e6) as u64,
                ..HIGHRES_IMU_DATA::DEFAULT
            }));
            d.extend_from_slice(&f);
        }
        v.sock.send_to(&d, to).expect("send");
        if k % 10 == 0 {
            pump(&mut src, Duration::from_millis(1));
        }
    }
    // One datagram over the size limit.
    v.sock.send_to(&[0xfd; 4000], to).expect("send");
    let got = pump(&mut src, Duration::from_millis(300));
    let elapsed = start.elapsed().as_secs_f64();
    let counters = src.counters().get();
    println!(
        "flood: {counters:?}, {} samples in {elapsed:.2} s",
        got.len()
    );
    // The bucket holds one second (200 frames) plus 200 per second since.
    let allowed = 200.0 + 200.0 * elapsed + 2.0;
    assert!(
        (counters.samples as f64) <= allowed,
        "{} samples, {allowed} allowed",
        counters.samples
    );
    assert!(
        counters.rate_dropped >= 2000 - allowed as u64 - 1,
        "{counters:?}"
    );
    assert_eq!(counters.size_dropped, 1);
}

#[test]
fn signing_verifies_signed_frames_and_rejects_unsigned_and_wrong_keys() {
    let mut c = cfg();
    c.signing = Some(SigningConfig {
        secret_key_hex: KEY.iter().map(|b| format!("{b:02x}")).collect(),
        require: true,
        link_id: 0,
    });
    let mut src = MavlinkSource::open(&c).expect("open");
    let to = src.local_addr().expect("addr");
    let mut good = Vehicle::new(to, 1);
    good.signing = Some(SigningData::from_config(MavSigning::new(
        KEY, 1, true, false,
    )));
    let mut wrong = Vehicle::new(to, 1);
    wrong.signing = Some(SigningData::from_config(MavSigning::new(
        [9; 32], 2, true, false,
    )));
    let mut plain = Vehicle::new(to, 1);
    good.heartbeat();
    pump(&mut src, Duration::from_millis(100));
    for k in 0..5 {
        good.imu(k as f64 * 0.01);
        wrong.imu(k as f64 * 0.01 + 0.001);
        plain.imu(k as f64 * 0.01 + 0.002);
    }
    let got = pump(&mut src, Duration::from_millis(300));
    let counters = src.counters().get();
    assert_eq!(imu_count(&got), 5, "{counters:?}");
    assert_eq!(counters.bad_signatures, 5);
    assert_eq!(counters.unsigned_rejected, 5);
    // Our own frames are signed too (replies go to the latest sender).
    pump(&mut src, Duration::from_millis(1100));
    let mut buf = [0u8; 512];
    let (n, _) = plain.sock.recv_from(&mut buf).expect("a heartbeat");
    assert!(
        n > 13 && buf[0] == 0xfd && buf[2] & 0x01 != 0,
        "{:x?}",
        &buf[..n]
    );
    let _ = &good;

    // Without `require`, unsigned frames pass but a wrong signature still does not.
    if let Some(s) = c.signing.as_mut() {
        s.require = false;
    }
    let mut src = MavlinkSource::open(&c).expect("open");
    let to = src.local_addr().expect("addr");
    let mut plain = Vehicle::new(to, 1);
    let mut wrong = Vehicle::new(to, 1);
    wrong.signing = Some(SigningData::from_config(MavSigning::new(
        [9; 32], 2, true, false,
    )));
    plain.heartbeat();
    pump(&mut src, Duration::from_millis(100));
    for k in 0..5 {
        plain.imu(k as f64 * 0.01);
        wrong.imu(k as f64 * 0.01 + 0.001);
    }
    let got = pump(&mut src, Duration::from_millis(300));
    assert_eq!(imu_count(&got), 5);
    assert_eq!(src.counters().get().bad_signatures, 5);
}

#[test]
fn gps_raw_int_becomes_a_gnss_epoch_in_si() {
    let mut src = MavlinkSource::open(&cfg()).expect("open");
    let mut v = Vehicle::new(src.local_addr().expect("addr"), 1);
    v.heartbeat();
    pump(&mut src, Duration::from_millis(100));
    v.send(&MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: 12_500_000,
        lat: 473_769_243,
        lon: 85_416_495,
        alt: 408_322,
        eph: 90,
        vel: 250,
        cog: 9000,
        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
        satellites_visible: 14,
        h_acc: 1500,
        v_acc: 3000,
        vel_acc: 100,
        ..GPS_RAW_INT_DATA::DEFAULT
    }));
    let got = pump(&mut src, Duration::from_millis(200));
    let Some(Sample::Gnss(g)) = got.first() else {
        panic!("no GNSS sample: {got:?}");
    };
    assert_eq!(g.t_s, 12.5);
    assert!((g.lat_rad.to_degrees() - 47.3769243).abs() < 1e-9);
    assert!((g.height_m - 408.322).abs() < 1e-9);
    let v_n = g.vel_n_mps.expect("velocity");
    assert!(v_n.x.abs() < 1e-12 && (v_n.y - 2.5).abs() < 1e-12);
    assert_eq!(g.pos_std_m, Some(Vector3::new(1.5, 1.5, 3.0)));
    assert_eq!(g.fix.fix_type, Some(3));
    assert_eq!(g.fix.num_sats, Some(14));
}

#[test]
fn sink_sends_global_position_int_and_odometry_at_the_configured_rate() {
    let (gpi, odo, heartbeats) = sink_messages(HeightDatum::Msl);
    // 2 s at 5 Hz of solution time.
    assert_eq!(gpi.len(), 10, "{gpi:?}");
    assert_eq!(odo.len(), 10);
    assert!(heartbeats >= 1);
    let p = &gpi[5];
    assert_eq!(p.time_boot_ms, 1000);
    let lat_e7 = (47.0 + (3.0f64 / 6.37e6).to_degrees()) * 1e7;
    assert!((f64::from(p.lat) - lat_e7).abs() <= 1.0, "{}", p.lat);
    assert_eq!((p.vx, p.vy, p.vz), (300, 0, 0));
    assert_eq!(p.hdg, 9000);
    assert_eq!(p.alt, 400_000);
    let o = &odo[5];
    assert!((o.x - 3.0).abs() < 0.01, "{}", o.x);
    assert_eq!((o.rollspeed, o.pitchspeed, o.yawspeed), (0.0, 0.0, 0.1));
    assert_eq!(
        o.estimator_type,
        mavlink::dialects::ardupilotmega::MavEstimatorType::MAV_ESTIMATOR_TYPE_GPS_INS
    );
    // Body FRD velocity: heading east while moving north = moving to the left.
    assert!(
        (o.vy + 3.0).abs() < 1e-4 && o.vx.abs() < 1e-4,
        "{} {}",
        o.vx,
        o.vy
    );
    assert!((o.pose_covariance[0] - 0.25).abs() < 1e-6);
}

#[test]
fn sink_sends_msl_altitude_for_ellipsoidal_heights() {
    let (gpi, _, _) = sink_messages(HeightDatum::Ellipsoid);
    assert_eq!(gpi.len(), 10);
    // EGM96 puts the geoid 48.2 m above the ellipsoid at 47 N 8.5 E.
    for p in &gpi {
        assert!((p.alt - 351_780).abs() < 100, "{}", p.alt);
        assert_eq!(p.relative_alt, 0);
    }
}

/// What a ground station receives from the sink fed 2 s of rows at 100 Hz, moving north at
/// 3 m/s, heading 90 deg, height 400 m above `datum`.
fn sink_messages(
    datum: HeightDatum,
) -> (
    Vec<GLOBAL_POSITION_INT_DATA>,
    Vec<mavlink::dialects::ardupilotmega::ODOMETRY_DATA>,
    usize,
) {
    let gcs = UdpSocket::bind("127.0.0.1:0").expect("bind");
    gcs.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let mut sink = MavlinkSink::open(
        &MavlinkSinkConfig {
            connection: format!("udpout:{}", gcs.local_addr().expect("addr")),
            rate_hz: 5.0,
            system_id: 1,
            component_id: 191,
        },
        datum,
    )
    .expect("sink");
    let (lat, lon) = (47.0f64.to_radians(), 8.5f64.to_radians());
    for k in 0..200 {
        let t = k as f64 * 0.01;
        let row = navfuse_filter::SolutionRow {
            t_s: t,
            nav: navfuse_core::NavState {
                lat_rad: lat + 3.0 * t / 6.37e6,
                lon_rad: lon,
                height_m: 400.0,
                v_n: Vector3::new(3.0, 0.0, 0.0),
                q_nb: UnitQuaternion::from_euler_angles(0.0, 0.0, 90f64.to_radians()),
            },
            accel_bias: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            gyro_scale: Vector3::zeros(),
            accel_scale: Vector3::zeros(),
            pos_std_m: Vector3::new(0.5, 0.5, 1.0),
            vel_std_mps: Vector3::new(0.1, 0.1, 0.1),
            att_std_rad: Vector3::new(0.01, 0.01, 0.02),
            accel_bias_std: Vector3::zeros(),
            gyro_bias_std: Vector3::zeros(),
            rate_b_radps: Vector3::new(0.0, 0.0, 0.1),
            cal: Default::default(),
            cal_std: Default::default(),
            gnss_pos_test_ratio: 0.0,
            gnss_vel_test_ratio: 0.0,
            status: navfuse_filter::Status::Nominal,
        };
        sink.row(&navfuse_session::out_row(&row), &row.rate_b_radps);
    }
    let mut gpi = Vec::new();
    let mut odo = Vec::new();
    let mut heartbeats = 0;
    let mut buf = [0u8; 2048];
    while let Ok((n, _)) = gcs.recv_from(&mut buf) {
        for m in decode_all(&buf[..n]) {
            match m {
                MavMessage::GLOBAL_POSITION_INT(p) => gpi.push(p),
                MavMessage::ODOMETRY(o) => odo.push(o),
                MavMessage::HEARTBEAT(_) => heartbeats += 1,
                _ => {}
            }
        }
    }
    (gpi, odo, heartbeats)
}

/// Frames of a heartbeat and `n` IMU samples from system 1.
fn vehicle_bytes(n: usize) -> Vec<u8> {
    let mut v = Vehicle::new("127.0.0.1:9".parse().expect("addr"), 1);
    let mut b = v.frame(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    }));
    for k in 0..n {
        b.extend(v.frame(&MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
            time_usec: k as u64 * 5000,
            ..HIGHRES_IMU_DATA::DEFAULT
        })));
    }
    b
}

#[test]
fn tcp_in_and_out_and_serial_links_carry_the_stream() {
    use navfuse_live::serialport::SerialPort;
    use std::io::{Read, Write};
    // tcpin: we listen, the vehicle connects.
    let mut c = cfg();
    c.connection = "tcpin:127.0.0.1:0".into();
    let mut src = MavlinkSource::open(&c).expect("open");
    let mut s = std::net::TcpStream::connect(src.local_addr().expect("addr")).expect("connect");
    s.write_all(&vehicle_bytes(20)).expect("write");
    let got = pump(&mut src, Duration::from_millis(1200));
    assert_eq!(imu_count(&got), 20);
    s.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let mut buf = [0u8; 512];
    let n = s.read(&mut buf).expect("our heartbeat");
    assert!(decode_all(&buf[..n])
        .iter()
        .any(|m| matches!(m, MavMessage::HEARTBEAT(_))));

    // tcpout: the vehicle listens, we connect.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    c.connection = format!("tcpout:{}", listener.local_addr().expect("addr"));
    let mut src = MavlinkSource::open(&c).expect("open");
    pump(&mut src, Duration::from_millis(200));
    listener.set_nonblocking(true).expect("nonblocking");
    let (mut s, _) = listener.accept().expect("we connected");
    s.write_all(&vehicle_bytes(20)).expect("write");
    assert_eq!(imu_count(&pump(&mut src, Duration::from_millis(500))), 20);

    // serial: a pty pair, with junk before the frames.
    let (mut master, slave) = navfuse_live::serialport::TTYPort::pair().expect("pty");
    c.connection = format!("serial:{}:115200", slave.name().expect("name"));
    let mut src = MavlinkSource::open(&c).expect("open");
    pump(&mut src, Duration::from_millis(200));
    let mut bytes = vec![0xfd, 0x00, 0x55, 0xfe, 0xaa];
    bytes.extend(vehicle_bytes(20));
    master.write_all(&bytes).expect("write");
    assert_eq!(imu_count(&pump(&mut src, Duration::from_millis(500))), 20);
    assert_eq!(src.counters().get().corrupt_bytes, 5);
}
