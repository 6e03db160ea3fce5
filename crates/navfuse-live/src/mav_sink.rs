//! MAVLink out: the solution to a ground station (`udpout:HOST:PORT`) so the fused position
//! shows in QGroundControl or Mission Planner.
//!
//! At `rate_hz` of solution time: GLOBAL_POSITION_INT (lat/lon 1e-7 deg, heights in mm,
//! NED velocity in cm/s, heading in cdeg) and ODOMETRY (position NED from the first row, body
//! FRD velocity and angular rate, attitude quaternion, position/attitude/velocity/rate
//! variances). A HEARTBEAT every second
//! of wall time announces the system.
//!
//! Heights: GLOBAL_POSITION_INT's `alt` is above mean sea level. The solution's height is
//! whatever its GNSS source gave: ellipsoidal from NMEA (GGA altitude plus geoid separation)
//! and UBX, MSL from an autopilot's GPS_RAW_INT. Ellipsoidal heights are turned into MSL with
//! the EGM96 geoid (crate `egm96`, spherical harmonics to degree 360, about 1.5 ms per
//! evaluation here, so it is evaluated again only after the position has moved
//! [`GEOID_REFRESH_M`]; the geoid's slope keeps that within a few centimetres).
//! `relative_alt` is from the first row.

use crate::config::MavlinkSinkConfig;
use crate::mav_link::{Address, Every};
use crate::LiveError;
use mavlink::dialects::ardupilotmega::{
    MavEstimatorType, MavFrame, MavMessage, GLOBAL_POSITION_INT_DATA, ODOMETRY_DATA,
};
use mavlink::{MavHeader, MavlinkVersion};
use nalgebra::Vector3;
use navfuse_core::units::DEG;
use navfuse_core::wgs84;
use navfuse_io::schema::{self, Column, RowView};
use navfuse_io::solution::OutRow;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

const HEARTBEAT_EVERY: Duration = Duration::from_secs(1);
/// Distance (m) after which the geoid height is evaluated again.
pub const GEOID_REFRESH_M: f64 = 1000.0;

/// What the solution's heights are measured from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeightDatum {
    /// WGS-84 ellipsoid (NMEA, UBX): converted to MSL for GLOBAL_POSITION_INT.
    Ellipsoid,
    /// Mean sea level already (MAVLink GPS_RAW_INT): sent as it is.
    Msl,
}

/// Geoid height (m above the ellipsoid) at a position, kept until the position has moved.
#[derive(Debug, Default)]
struct GeoidCache {
    at: Option<(f64, f64, f64)>,
}

impl GeoidCache {
    fn undulation_m(&mut self, lat_rad: f64, lon_rad: f64) -> f64 {
        if let Some((lat0, lon0, n)) = self.at {
            let d = wgs84::ned_offset(lat0, lon0, 0.0, lat_rad, lon_rad, 0.0);
            if d.x.hypot(d.y) < GEOID_REFRESH_M {
                return n;
            }
        }
        let n = egm96::egm96_compute_altitude_offset(lat_rad / DEG, lon_rad / DEG);
        self.at = Some((lat_rad, lon_rad, n));
        n
    }
}
/// ODOMETRY covariance arrays: NaN in the first element means "unknown"; we give the diagonal.
const UPPER_TRIANGLE_DIAG: [usize; 6] = [0, 6, 11, 15, 18, 20];

/// The sink.
pub struct MavlinkSink {
    sock: UdpSocket,
    to: SocketAddr,
    period_s: f64,
    next_t: f64,
    header: MavHeader,
    origin: Option<(f64, f64, f64)>,
    heartbeat: Every,
    datum: HeightDatum,
    geoid: GeoidCache,
    buf: Vec<u8>,
    /// Messages sent.
    pub sent: u64,
}

impl MavlinkSink {
    /// The sink for `cfg`, the solution's heights measured from `datum`.
    pub fn open(cfg: &MavlinkSinkConfig, datum: HeightDatum) -> Result<Self, LiveError> {
        let to = match Address::parse(&cfg.connection) {
            Ok(Address::UdpOut(a)) => a,
            Ok(_) | Err(_) => {
                return Err(navfuse_config::ConfigError::rule(
                    "sinks.mavlink.connection",
                    format!(
                        "sinks.mavlink.connection: {}: expected udpout:HOST:PORT",
                        cfg.connection
                    ),
                )
                .into())
            }
        };
        let local: SocketAddr = if to.ip().is_loopback() {
            "127.0.0.1:0"
        } else {
            "0.0.0.0:0"
        }
        .parse()
        .expect("literal address");
        let sock = UdpSocket::bind(local).map_err(|e| LiveError::Write {
            path: cfg.connection.clone(),
            source: e,
        })?;
        Ok(MavlinkSink {
            sock,
            to,
            period_s: 1.0 / cfg.rate_hz,
            next_t: f64::NEG_INFINITY,
            header: MavHeader {
                system_id: u32::from(cfg.system_id),
                component_id: cfg.component_id,
                sequence: 0,
            },
            origin: None,
            heartbeat: Every::new(HEARTBEAT_EVERY),
            datum,
            geoid: GeoidCache::default(),
            buf: Vec::with_capacity(300),
            sent: 0,
        })
    }

    fn send(&mut self, msg: &MavMessage) {
        self.buf.clear();
        if mavlink::write_versioned_msg(&mut self.buf, MavlinkVersion::V2, self.header, msg).is_ok()
        {
            // A ground station that is not listening is not an error of the run.
            let _ = self.sock.send_to(&self.buf, self.to);
            self.sent += 1;
        }
        self.header.sequence = self.header.sequence.wrapping_add(1);
    }

    /// Offer one solution row (and the body angular rate it was made with, rad/s); sent when
    /// the rate allows. The fields that are a solution column in other units (position,
    /// velocity, heading, position and velocity std) are read through the schema's accessors;
    /// the attitude quaternion, the body velocity and the rates come from the row itself.
    pub fn row(&mut self, r: &OutRow, rate_b_radps: &Vector3<f64>) {
        let now = Instant::now();
        if self.heartbeat.due(now) {
            self.send(&crate::mav_link::heartbeat());
        }
        if !(r.t_s >= self.next_t && r.lat_rad.is_finite()) {
            return;
        }
        // On the rate grid, so rows at a higher rate do not drift the send times.
        self.next_t = if self.next_t.is_finite() {
            (self.next_t + self.period_s).max(r.t_s)
        } else {
            r.t_s + self.period_s
        };
        let (lat0, lon0, h0) = *self
            .origin
            .get_or_insert((r.lat_rad, r.lon_rad, r.height_m));
        let v = RowView::new(r);
        // A column's value, NaN when the row has none (an empty CSV cell): the integer fields
        // below then read 0, a covariance NaN (MAVLink's "unknown").
        let col = |c: &Column| c.num(&v).unwrap_or(f64::NAN);
        let time_boot_ms = (col(&schema::TIME_S) * 1e3).max(0.0) as u32;
        let cm = |v: f64| (v * 100.0).round().clamp(-32768.0, 32767.0) as i16;
        let height_m = col(&schema::HEIGHT_M);
        let msl_m = match self.datum {
            HeightDatum::Ellipsoid => height_m - self.geoid.undulation_m(r.lat_rad, r.lon_rad),
            HeightDatum::Msl => height_m,
        };
        let yaw_deg = col(&schema::YAW_DEG);
        self.send(&MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms,
            lat: (col(&schema::LAT_DEG) * 1e7).round() as i32,
            lon: (col(&schema::LON_DEG) * 1e7).round() as i32,
            alt: (msl_m * 1e3).round() as i32,
            relative_alt: ((height_m - h0) * 1e3).round() as i32,
            vx: cm(col(&schema::VEL_N_MPS)),
            vy: cm(col(&schema::VEL_E_MPS)),
            vz: cm(col(&schema::VEL_D_MPS)),
            hdg: (yaw_deg.rem_euclid(360.0) * 100.0).round() as u16 % 36000,
        }));
        let p_n = wgs84::ned_offset(lat0, lon0, h0, r.lat_rad, r.lon_rad, r.height_m);
        let (x, y, z) = (p_n.x, p_n.y, p_n.z);
        let v_b = r.q_nb.inverse() * r.v_n;
        let q = r.q_nb.quaternion();
        let mut pose = [0f32; 21];
        let mut vel = [0f32; 21];
        let var = |s: f64| (s * s) as f32;
        let pos_std = [
            schema::POS_STD_N_M,
            schema::POS_STD_E_M,
            schema::POS_STD_D_M,
        ];
        let vel_std = [
            schema::VEL_STD_N_MPS,
            schema::VEL_STD_E_MPS,
            schema::VEL_STD_D_MPS,
        ];
        for (k, &i) in UPPER_TRIANGLE_DIAG.iter().enumerate() {
            if k < 3 {
                pose[i] = var(col(&pos_std[k]));
                vel[i] = var(col(&vel_std[k]));
            } else {
                // Radians, not the columns' degrees.
                pose[i] = var(r.att_std_rad[k - 3]);
                // The rate is the corrected gyro: uncertain by the gyro-bias estimate (rad/s,
                // not the columns' deg/h).
                vel[i] = var(r.gyro_bias_std[k - 3]);
            }
        }
        self.send(&MavMessage::ODOMETRY(ODOMETRY_DATA {
            time_usec: (r.t_s * 1e6).max(0.0) as u64,
            x: x as f32,
            y: y as f32,
            z: z as f32,
            q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
            vx: v_b.x as f32,
            vy: v_b.y as f32,
            vz: v_b.z as f32,
            rollspeed: rate_b_radps.x as f32,
            pitchspeed: rate_b_radps.y as f32,
            yawspeed: rate_b_radps.z as f32,
            pose_covariance: pose,
            velocity_covariance: vel,
            frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
            child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
            reset_counter: 0,
            estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_GPS_INS,
            quality: 0,
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geoid_height_known_answer_and_refresh() {
        let mut g = GeoidCache::default();
        // EGM96 at Mount Everest: -28.744 m (published geoid height).
        let (lat, lon) = (27.988056 * DEG, 86.925278 * DEG);
        let n = g.undulation_m(lat, lon);
        assert!((n + 28.744).abs() < 0.05, "{n}");
        // Within the refresh distance the cached value is returned, beyond it a new one.
        let near = lat + 500.0 / wgs84::A;
        assert_eq!(g.undulation_m(near, lon), n);
        let far = lat + 5000.0 / wgs84::A;
        assert_ne!(g.undulation_m(far, lon), n);
    }
}
