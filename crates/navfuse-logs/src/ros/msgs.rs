//! The ROS messages navfuse reads, decoded field by field in their ROS frames (FLU body,
//! ENU), units as ROS gives them (SI). Conversion to navfuse's frames is done in `super`.

use super::wire::{Short, Wire};

/// The message types read, by their normalised name (`pkg/Type`: ROS 2's `pkg/msg/Type` has
/// its `/msg` dropped).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    Imu,
    NavSatFix,
    TwistWithCovarianceStamped,
    TwistStamped,
    Odometry,
    MagneticField,
    TfMessage,
}

impl Kind {
    pub fn of(type_name: &str) -> Option<Kind> {
        let t = type_name.replace("/msg/", "/");
        Some(match t.as_str() {
            "sensor_msgs/Imu" => Kind::Imu,
            "sensor_msgs/NavSatFix" => Kind::NavSatFix,
            "geometry_msgs/TwistWithCovarianceStamped" => Kind::TwistWithCovarianceStamped,
            "geometry_msgs/TwistStamped" => Kind::TwistStamped,
            "nav_msgs/Odometry" => Kind::Odometry,
            "sensor_msgs/MagneticField" => Kind::MagneticField,
            "tf2_msgs/TFMessage" | "tf/tfMessage" => Kind::TfMessage,
            _ => return None,
        })
    }
}

/// `sensor_msgs/Imu` (the orientation estimate is not used).
#[derive(Clone, Debug, PartialEq)]
pub struct Imu {
    pub t_s: f64,
    pub frame_id: String,
    pub angular_velocity: [f64; 3],
    pub angular_velocity_covariance: [f64; 9],
    pub linear_acceleration: [f64; 3],
    pub linear_acceleration_covariance: [f64; 9],
}

pub fn imu(w: &mut Wire<'_>) -> Result<Imu, Short> {
    let (t_s, frame_id) = w.header()?;
    let _orientation = w.quat()?;
    let _orientation_covariance = w.f64s::<9>()?;
    Ok(Imu {
        t_s,
        frame_id,
        angular_velocity: w.vec3()?,
        angular_velocity_covariance: w.f64s()?,
        linear_acceleration: w.vec3()?,
        linear_acceleration_covariance: w.f64s()?,
    })
}

/// `sensor_msgs/NavSatFix`.
#[derive(Clone, Debug, PartialEq)]
pub struct NavSatFix {
    pub t_s: f64,
    pub frame_id: String,
    /// -1 no fix, 0 fix, 1 SBAS, 2 GBAS.
    pub status: i8,
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// Above the WGS-84 ellipsoid (m).
    pub altitude_m: f64,
    /// ENU, row-major (m^2).
    pub position_covariance: [f64; 9],
    /// 0 unknown, 1 approximated, 2 diagonal known, 3 known.
    pub position_covariance_type: u8,
}

pub fn nav_sat_fix(w: &mut Wire<'_>) -> Result<NavSatFix, Short> {
    let (t_s, frame_id) = w.header()?;
    let status = w.i8()?;
    let _service = w.u16()?;
    Ok(NavSatFix {
        t_s,
        frame_id,
        status,
        latitude_deg: w.f64()?,
        longitude_deg: w.f64()?,
        altitude_m: w.f64()?,
        position_covariance: w.f64s()?,
        position_covariance_type: w.u8()?,
    })
}

/// A velocity: `geometry_msgs/TwistWithCovarianceStamped` or `TwistStamped` (linear part).
#[derive(Clone, Debug, PartialEq)]
pub struct Twist {
    pub t_s: f64,
    pub frame_id: String,
    pub linear: [f64; 3],
    /// Variances of the linear x, y, z (m^2/s^2), when the message has a covariance.
    pub linear_var: Option<[f64; 3]>,
}

/// `geometry_msgs/TwistWithCovariance` after the header: twist, then the 6x6 covariance.
fn twist_with_covariance(w: &mut Wire<'_>) -> Result<([f64; 3], [f64; 3]), Short> {
    let linear = w.vec3()?;
    let _angular = w.vec3()?;
    let c = w.f64s::<36>()?;
    Ok((linear, [c[0], c[7], c[14]]))
}

pub fn twist(w: &mut Wire<'_>, with_covariance: bool) -> Result<Twist, Short> {
    let (t_s, frame_id) = w.header()?;
    let (linear, linear_var) = if with_covariance {
        let (l, v) = twist_with_covariance(w)?;
        (l, Some(v))
    } else {
        (w.vec3()?, None)
    };
    Ok(Twist {
        t_s,
        frame_id,
        linear,
        linear_var,
    })
}

/// `nav_msgs/Odometry`: the twist, in `child_frame_id` (the robot's base).
#[derive(Clone, Debug, PartialEq)]
pub struct Odometry {
    pub t_s: f64,
    pub child_frame_id: String,
    pub linear: [f64; 3],
    pub linear_var: [f64; 3],
}

pub fn odometry(w: &mut Wire<'_>) -> Result<Odometry, Short> {
    let (t_s, _frame_id) = w.header()?;
    let child_frame_id = w.string()?;
    let _position = w.vec3()?;
    let _orientation = w.quat()?;
    let _pose_covariance = w.f64s::<36>()?;
    let (linear, linear_var) = twist_with_covariance(w)?;
    Ok(Odometry {
        t_s,
        child_frame_id,
        linear,
        linear_var,
    })
}

/// `sensor_msgs/MagneticField` (tesla).
#[derive(Clone, Debug, PartialEq)]
pub struct MagneticField {
    pub t_s: f64,
    pub frame_id: String,
    pub field_t: [f64; 3],
}

pub fn magnetic_field(w: &mut Wire<'_>) -> Result<MagneticField, Short> {
    let (t_s, frame_id) = w.header()?;
    Ok(MagneticField {
        t_s,
        frame_id,
        field_t: w.vec3()?,
    })
}

/// One `geometry_msgs/TransformStamped`: the pose of `child` in `parent` (ROS: the transform
/// that maps child coordinates into the parent frame).
#[derive(Clone, Debug, PartialEq)]
pub struct Transform {
    pub parent: String,
    pub child: String,
    pub translation_m: [f64; 3],
    /// `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

/// `tf2_msgs/TFMessage`.
pub fn tf_message(w: &mut Wire<'_>) -> Result<Vec<Transform>, Short> {
    let n = w.seq_len()?;
    let mut v = Vec::with_capacity(n.min(64));
    for _ in 0..n {
        let (_t, parent) = w.header()?;
        let child = w.string()?;
        v.push(Transform {
            parent: parent.trim_start_matches('/').to_string(),
            child: child.trim_start_matches('/').to_string(),
            translation_m: w.vec3()?,
            rotation: w.quat()?,
        });
    }
    Ok(v)
}

/// Encoders of the same messages (for the writers and for tests that make their own bags).
pub mod encode {
    use super::super::wire::{Encoding, WireOut};

    pub fn imu(enc: Encoding, t_s: f64, frame: &str, gyro: [f64; 3], accel: [f64; 3]) -> Vec<u8> {
        let mut o = WireOut::new(enc);
        o.header(t_s, frame);
        o.f64s(&[0.0, 0.0, 0.0, 1.0]);
        let mut cov = [0.0; 9];
        cov[0] = -1.0; // orientation not provided
        o.f64s(&cov);
        o.f64s(&gyro);
        o.f64s(&[0.0; 9]);
        o.f64s(&accel);
        o.f64s(&[0.0; 9]);
        o.buf
    }

    /// `sensor_msgs/NavSatFix` with a diagonal ENU covariance from `std_enu_m`.
    pub fn nav_sat_fix(
        enc: Encoding,
        t_s: f64,
        frame: &str,
        status: i8,
        lat_lon_deg_alt_m: [f64; 3],
        std_enu_m: [f64; 3],
    ) -> Vec<u8> {
        let mut o = WireOut::new(enc);
        o.header(t_s, frame);
        o.u8(status as u8);
        o.u16(1);
        o.f64s(&lat_lon_deg_alt_m);
        let mut cov = [0.0; 9];
        for k in 0..3 {
            cov[4 * k] = std_enu_m[k] * std_enu_m[k];
        }
        o.f64s(&cov);
        o.u8(2);
        o.buf
    }

    /// `geometry_msgs/TwistWithCovarianceStamped` with a diagonal linear covariance.
    pub fn twist_with_covariance(
        enc: Encoding,
        t_s: f64,
        frame: &str,
        linear: [f64; 3],
        std: [f64; 3],
    ) -> Vec<u8> {
        let mut o = WireOut::new(enc);
        o.header(t_s, frame);
        o.f64s(&linear);
        o.f64s(&[0.0; 3]);
        let mut cov = [0.0; 36];
        for k in 0..3 {
            cov[7 * k] = std[k] * std[k];
        }
        o.f64s(&cov);
        o.buf
    }

    /// `nav_msgs/Odometry` with only the twist filled (pose zero); `pose` when given.
    #[allow(clippy::too_many_arguments)]
    pub fn odometry(
        enc: Encoding,
        t_s: f64,
        frame: &str,
        child: &str,
        position: [f64; 3],
        orientation_xyzw: [f64; 4],
        linear: [f64; 3],
        angular: [f64; 3],
    ) -> Vec<u8> {
        let mut o = WireOut::new(enc);
        o.header(t_s, frame);
        o.string(child);
        o.f64s(&position);
        o.f64s(&orientation_xyzw);
        o.f64s(&[0.0; 36]);
        o.f64s(&linear);
        o.f64s(&angular);
        o.f64s(&[0.0; 36]);
        o.buf
    }

    pub fn magnetic_field(enc: Encoding, t_s: f64, frame: &str, field_t: [f64; 3]) -> Vec<u8> {
        let mut o = WireOut::new(enc);
        o.header(t_s, frame);
        o.f64s(&field_t);
        o.f64s(&[0.0; 9]);
        o.buf
    }

    /// `tf2_msgs/TFMessage` with one transform.
    pub fn tf_message(
        enc: Encoding,
        t_s: f64,
        parent: &str,
        child: &str,
        translation_m: [f64; 3],
        rotation_xyzw: [f64; 4],
    ) -> Vec<u8> {
        let mut o = WireOut::new(enc);
        o.u32(1);
        o.header(t_s, parent);
        o.string(child);
        o.f64s(&translation_m);
        o.f64s(&rotation_xyzw);
        o.buf
    }
}
