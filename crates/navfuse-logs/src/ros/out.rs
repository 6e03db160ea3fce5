//! The solution as an MCAP file that Foxglove opens with a map and a 3D view at once, and that
//! `ros2 bag play` feeds to a ROS graph.
//!
//! Channels (one message per solution row):
//! * `/navfuse/fix`: `foxglove.LocationFix` (JSON): latitude, longitude, height above the
//!   ellipsoid, ENU position covariance from the solution's std: the Map panel.
//! * `/tf`: `foxglove.FrameTransform` (JSON) `map` -> `base_link`, and `/navfuse/pose`:
//!   `foxglove.PoseInFrame` (JSON) in `map`: the 3D panel. `map` is ENU with its origin at
//!   the first row, `base_link` FLU (REP-103/105), converted from NED/FRD here.
//! * `/navfuse/status`: `navfuse.Status` (JSON): status, GNSS test ratios, std, attitude in
//!   degrees: plottable in a Plot panel.
//! * `/navfuse/odom`: `nav_msgs/msg/Odometry` and `/navfuse/navsatfix`:
//!   `sensor_msgs/msg/NavSatFix` (CDR, with their `ros2msg` definitions), for ROS 2 tools.
//!
//! JSON schemas are the simplest encoding Foxglove decodes without generated code; the field
//! names are those of Foxglove's published schemas.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use navfuse_core::{UnitQuaternion, Vector3};
use navfuse_io::schema::{self, Column};
use serde_json::json;

use super::wire::{Encoding, WireOut};
use super::RawRecording;

/// One solution row, in navfuse's frames and SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct SolutionMsg {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Above the WGS-84 ellipsoid (m).
    pub height_m: f64,
    pub v_n_mps: Vector3<f64>,
    pub q_nb: UnitQuaternion<f64>,
    pub pos_std_m: Vector3<f64>,
    pub vel_std_mps: Vector3<f64>,
    pub att_std_rad: Vector3<f64>,
    pub gnss_pos_test_ratio: f64,
    pub gnss_vel_test_ratio: f64,
    pub status: String,
}

/// Why the MCAP could not be written.
#[derive(Debug, thiserror::Error)]
#[error("writing MCAP: {0}")]
pub struct McapOutError(#[from] mcap::McapError);

const TIME_SCHEMA: &str = r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#;

fn vec3_schema() -> serde_json::Value {
    json!({"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}})
}
fn quat_schema() -> serde_json::Value {
    json!({"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}})
}
fn time_schema() -> serde_json::Value {
    serde_json::from_str(TIME_SCHEMA).unwrap_or_default()
}

fn location_fix_schema() -> serde_json::Value {
    json!({
        "title": "foxglove.LocationFix",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "frame_id": {"type": "string"},
            "latitude": {"type": "number"},
            "longitude": {"type": "number"},
            "altitude": {"type": "number"},
            "position_covariance": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9},
            "position_covariance_type": {"type": "integer", "enum": [0, 1, 2, 3]}
        }
    })
}

fn frame_transform_schema() -> serde_json::Value {
    json!({
        "title": "foxglove.FrameTransform",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": vec3_schema(),
            "rotation": quat_schema()
        }
    })
}

fn pose_in_frame_schema() -> serde_json::Value {
    json!({
        "title": "foxglove.PoseInFrame",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "frame_id": {"type": "string"},
            "pose": {"type": "object", "properties": {"position": vec3_schema(), "orientation": quat_schema()}}
        }
    })
}

/// The numbers of `navfuse.Status` that are solution columns: the CSV's names (and units),
/// each with its value from a message row and the row's ZYX Euler angles (rad).
type StatusValue = fn(&SolutionMsg, &[f64; 3]) -> f64;
const STATUS_COLUMNS: [(Column, StatusValue); 14] = [
    (schema::GNSS_POS_TEST_RATIO, |r, _| r.gnss_pos_test_ratio),
    (schema::GNSS_VEL_TEST_RATIO, |r, _| r.gnss_vel_test_ratio),
    (schema::POS_STD_N_M, |r, _| r.pos_std_m.x),
    (schema::POS_STD_E_M, |r, _| r.pos_std_m.y),
    (schema::POS_STD_D_M, |r, _| r.pos_std_m.z),
    (schema::VEL_STD_N_MPS, |r, _| r.vel_std_mps.x),
    (schema::VEL_STD_E_MPS, |r, _| r.vel_std_mps.y),
    (schema::VEL_STD_D_MPS, |r, _| r.vel_std_mps.z),
    (schema::ROLL_DEG, |_, a| a[0].to_degrees()),
    (schema::PITCH_DEG, |_, a| a[1].to_degrees()),
    (schema::YAW_DEG, |_, a| a[2].to_degrees()),
    (schema::ROLL_STD_DEG, |r, _| r.att_std_rad.x.to_degrees()),
    (schema::PITCH_STD_DEG, |r, _| r.att_std_rad.y.to_degrees()),
    (schema::YAW_STD_DEG, |r, _| r.att_std_rad.z.to_degrees()),
];

fn status_schema() -> serde_json::Value {
    let mut properties = serde_json::Map::new();
    properties.insert("timestamp".into(), time_schema());
    properties.insert(
        schema::STATUS.name.into(),
        json!({"type": "string", "enum": schema::STATUS_VALUES}),
    );
    for (c, _) in &STATUS_COLUMNS {
        properties.insert(c.name.into(), json!({"type": "number"}));
    }
    properties.insert("speed_mps".into(), json!({"type": "number"}));
    json!({
        "title": "navfuse.Status",
        "type": "object",
        "properties": properties
    })
}

const HEADER_DEF: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const SEP: &str =
    "================================================================================\n";

/// The `ros2msg` definition of nav_msgs/msg/Odometry with its dependencies.
fn odometry_def() -> String {
    let mut s = String::from(
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    );
    for (name, body) in [
        ("std_msgs/Header", HEADER_DEF),
        ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
        (
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
        ),
        (
            "geometry_msgs/Pose",
            "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
        ),
        ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
        (
            "geometry_msgs/Quaternion",
            "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        ),
        (
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
        ),
        (
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
        ),
        ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    ] {
        s.push_str(SEP);
        s.push_str(&format!("MSG: {name}\n{body}"));
    }
    s
}

/// The `ros2msg` definition of sensor_msgs/msg/NavSatFix with its dependencies.
fn nav_sat_fix_def() -> String {
    let mut s = String::from(
        "uint8 COVARIANCE_TYPE_UNKNOWN=0\nuint8 COVARIANCE_TYPE_APPROXIMATED=1\nuint8 COVARIANCE_TYPE_DIAGONAL_KNOWN=2\nuint8 COVARIANCE_TYPE_KNOWN=3\nstd_msgs/Header header\nsensor_msgs/NavSatStatus status\nfloat64 latitude\nfloat64 longitude\nfloat64 altitude\nfloat64[9] position_covariance\nuint8 position_covariance_type\n",
    );
    for (name, body) in [
        ("std_msgs/Header", HEADER_DEF),
        ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
        (
            "sensor_msgs/NavSatStatus",
            "int8 STATUS_NO_FIX=-1\nint8 STATUS_FIX=0\nint8 STATUS_SBAS_FIX=1\nint8 STATUS_GBAS_FIX=2\nint8 status\nuint16 SERVICE_GPS=1\nuint16 SERVICE_GLONASS=2\nuint16 SERVICE_COMPASS=4\nuint16 SERVICE_GALILEO=8\nuint16 service\n",
        ),
    ] {
        s.push_str(SEP);
        s.push_str(&format!("MSG: {name}\n{body}"));
    }
    s
}

/// ENU from NED, and FLU body from FRD body: `q_enu_flu = C * q_nb * F`.
fn q_enu_flu(q_nb: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    // NED -> ENU swaps north and east and flips down: a rotation of pi about (1, 1, 0)/sqrt 2.
    let c_en = UnitQuaternion::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(1.0, 1.0, 0.0)),
        std::f64::consts::PI,
    );
    // FLU -> FRD: pi about x.
    let f = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    c_en * q_nb * f
}

/// A message's `timestamp` (sec, nsec): the log time's nanoseconds split, so the two agree
/// to the nanosecond.
fn stamp(t_s: f64) -> (u64, u32) {
    let ns = stamp_ns(t_s);
    (ns / 1_000_000_000, (ns % 1_000_000_000) as u32)
}

/// Finite, else 0 (JSON has no NaN; the status says when a value means nothing).
fn fin(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

/// Nanoseconds of a solution time (clamped at 0), the messages' log time.
pub fn stamp_ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

/// The ENU position covariance (row-major 3x3) of NED std, non-finite values as 0.
fn enu_covariance(s: &Vector3<f64>) -> [f64; 9] {
    [
        s.y * s.y,
        0.0,
        0.0,
        0.0,
        s.x * s.x,
        0.0,
        0.0,
        0.0,
        s.z * s.z,
    ]
    .map(fin)
}

/// One JSON channel of the solution for Foxglove: topic, schema name and JSON schema.
#[derive(Clone, Debug)]
pub struct JsonChannel {
    pub topic: &'static str,
    pub schema_name: &'static str,
    pub schema: serde_json::Value,
}

/// The solution's JSON channels (`/navfuse/fix`, `/tf`, `/navfuse/pose`, `/navfuse/status`),
/// in the order of [`JsonMessages::messages`]. The MCAP writer and the live Foxglove
/// WebSocket sink (navfuse-live) both use them, so a file and a live stream carry the same
/// messages.
pub fn json_channels() -> [JsonChannel; 4] {
    [
        JsonChannel {
            topic: "/navfuse/fix",
            schema_name: "foxglove.LocationFix",
            schema: location_fix_schema(),
        },
        JsonChannel {
            topic: "/tf",
            schema_name: "foxglove.FrameTransform",
            schema: frame_transform_schema(),
        },
        JsonChannel {
            topic: "/navfuse/pose",
            schema_name: "foxglove.PoseInFrame",
            schema: pose_in_frame_schema(),
        },
        JsonChannel {
            topic: "/navfuse/status",
            schema_name: "navfuse.Status",
            schema: status_schema(),
        },
    ]
}

/// The JSON messages of solution rows, one per [`json_channels`] entry. The local `map` frame
/// (ENU) has its origin at the first row given.
#[derive(Clone, Debug, Default)]
pub struct JsonMessages {
    origin: Option<(f64, f64, f64)>,
}

impl JsonMessages {
    /// The four messages of row `r` (LocationFix, FrameTransform, PoseInFrame, Status), with
    /// the row's position in `map` (ENU, m) and its attitude `q_enu_flu`.
    pub fn messages(
        &mut self,
        r: &SolutionMsg,
    ) -> ([String; 4], Vector3<f64>, UnitQuaternion<f64>) {
        let (lat0, lon0, h0) = *self
            .origin
            .get_or_insert((r.lat_rad, r.lon_rad, r.height_m));
        let (sec, nsec) = stamp(r.t_s);
        let ts = json!({"sec": sec, "nsec": nsec});
        let fix = json!({
            "timestamp": ts, "frame_id": "wgs84",
            "latitude": fin(r.lat_rad.to_degrees()), "longitude": fin(r.lon_rad.to_degrees()),
            "altitude": fin(r.height_m),
            "position_covariance": enu_covariance(&r.pos_std_m), "position_covariance_type": 2
        });
        // Local ENU position from the first row.
        let ned = navfuse_core::wgs84::ned_offset(lat0, lon0, h0, r.lat_rad, r.lon_rad, r.height_m);
        let p_enu = Vector3::new(ned.y, ned.x, -ned.z);
        let q = q_enu_flu(&r.q_nb);
        let pos = json!({"x": fin(p_enu.x), "y": fin(p_enu.y), "z": fin(p_enu.z)});
        let rot = json!({"x": fin(q.i), "y": fin(q.j), "z": fin(q.k), "w": fin(q.w)});
        let tf = json!({"timestamp": ts, "parent_frame_id": "map", "child_frame_id": "base_link", "translation": pos, "rotation": rot});
        let pose = json!({"timestamp": ts, "frame_id": "map", "pose": {"position": pos, "orientation": rot}});
        let (roll, pitch, yaw) = navfuse_core::rotation::euler_from_quat(&r.q_nb);
        let mut st = serde_json::Map::new();
        st.insert("timestamp".into(), ts);
        st.insert(schema::STATUS.name.into(), json!(r.status));
        for (c, value) in &STATUS_COLUMNS {
            st.insert(c.name.into(), json!(fin(value(r, &[roll, pitch, yaw]))));
        }
        st.insert("speed_mps".into(), json!(fin(r.v_n_mps.norm())));
        let st = serde_json::Value::Object(st);
        (
            [
                fix.to_string(),
                tf.to_string(),
                pose.to_string(),
                st.to_string(),
            ],
            p_enu,
            q,
        )
    }
}

/// Write `rows` (and, with `inputs`, every message of the input recording on its own
/// channel) as MCAP into `w`. Returns the number of messages written.
pub fn write_mcap<W: Write + Seek>(
    w: W,
    rows: &[SolutionMsg],
    inputs: Option<&RawRecording>,
) -> Result<u64, McapOutError> {
    let mut m = mcap::WriteOptions::new()
        .profile("ros2")
        .library("navfuse")
        .create(w)?;
    let no_meta = BTreeMap::new();
    let js = |m: &mut mcap::Writer<W>, title: &str, schema: serde_json::Value, topic: &str| {
        let id = m.add_schema(title, "jsonschema", schema.to_string().as_bytes())?;
        m.add_channel(id, topic, "json", &no_meta)
    };
    let mut json_ch = Vec::new();
    for c in json_channels() {
        json_ch.push(js(&mut m, c.schema_name, c.schema, c.topic)?);
    }
    let odo_schema = m.add_schema(
        "nav_msgs/msg/Odometry",
        "ros2msg",
        odometry_def().as_bytes(),
    )?;
    let ch_odom = m.add_channel(odo_schema, "/navfuse/odom", "cdr", &no_meta)?;
    let fix_schema = m.add_schema(
        "sensor_msgs/msg/NavSatFix",
        "ros2msg",
        nav_sat_fix_def().as_bytes(),
    )?;
    let ch_navsat = m.add_channel(fix_schema, "/navfuse/navsatfix", "cdr", &no_meta)?;

    // Input channels, copied with their schemas and encodings.
    let mut input_channels: Vec<u16> = Vec::new();
    if let Some(rec) = inputs {
        for t in &rec.topics {
            let (schema_enc, msg_enc) = match t.encoding {
                Encoding::Ros1 => ("ros1msg", "ros1"),
                Encoding::Cdr => ("ros2msg", "cdr"),
            };
            let sid = m.add_schema(&t.type_name, schema_enc, t.definition.as_bytes())?;
            input_channels.push(m.add_channel(sid, &t.topic, msg_enc, &no_meta)?);
        }
    }

    let mut foxglove = JsonMessages::default();
    let mut seq = 0u32;
    let mut count = 0u64;
    // Merge the solution rows and the input messages by time.
    let mut inputs_iter = inputs.map(|r| r.messages.iter().peekable());
    let mut put = |m: &mut mcap::Writer<W>, ch: u16, t_ns: u64, data: &[u8]| {
        seq = seq.wrapping_add(1);
        count += 1;
        m.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: seq,
                log_time: t_ns,
                publish_time: t_ns,
            },
            data,
        )
    };
    for r in rows {
        let t_ns = stamp_ns(r.t_s);
        if let Some(it) = inputs_iter.as_mut() {
            while let Some(msg) = it.next_if(|x| x.log_time_ns <= t_ns) {
                if let Some(&ch) = input_channels.get(msg.topic) {
                    put(&mut m, ch, msg.log_time_ns, &msg.data)?;
                }
            }
        }
        let (json, p_enu, q) = foxglove.messages(r);
        for (ch, text) in json_ch.iter().zip(&json) {
            put(&mut m, *ch, t_ns, text.as_bytes())?;
        }
        put(&mut m, ch_odom, t_ns, &odometry_cdr(r, p_enu, q))?;
        put(&mut m, ch_navsat, t_ns, &nav_sat_fix_cdr(r))?;
    }
    if let Some(it) = inputs_iter.as_mut() {
        for msg in it {
            if let Some(&ch) = input_channels.get(msg.topic) {
                put(&mut m, ch, msg.log_time_ns, &msg.data)?;
            }
        }
    }
    m.finish()?;
    Ok(count)
}

/// Row `r` as a CDR `nav_msgs/Odometry`: pose `p_enu`, `q` in map (ENU), twist in base_link
/// (FLU).
fn odometry_cdr(r: &SolutionMsg, p_enu: Vector3<f64>, q: UnitQuaternion<f64>) -> Vec<u8> {
    let s = r.pos_std_m;
    let v_b = r.q_nb.inverse() * r.v_n_mps;
    let v_flu = Vector3::new(v_b.x, -v_b.y, -v_b.z);
    let mut o = WireOut::new(Encoding::Cdr);
    o.header(r.t_s, "map");
    o.string("base_link");
    o.f64s(&[p_enu.x, p_enu.y, p_enu.z].map(fin));
    o.f64s(&[q.i, q.j, q.k, q.w].map(fin));
    let mut pc = [0.0; 36];
    pc[0] = fin(s.y * s.y);
    pc[7] = fin(s.x * s.x);
    pc[14] = fin(s.z * s.z);
    let a = r.att_std_rad;
    pc[21] = fin(a.x * a.x);
    pc[28] = fin(a.y * a.y);
    pc[35] = fin(a.z * a.z);
    o.f64s(&pc);
    o.f64s(&[v_flu.x, v_flu.y, v_flu.z].map(fin));
    o.f64s(&[0.0; 3]);
    let mut tc = [0.0; 36];
    for k in 0..3 {
        tc[7 * k] = fin(r.vel_std_mps[k] * r.vel_std_mps[k]);
    }
    o.f64s(&tc);
    o.buf
}

/// Row `r` as a CDR `sensor_msgs/NavSatFix` in base_link.
fn nav_sat_fix_cdr(r: &SolutionMsg) -> Vec<u8> {
    let cov = enu_covariance(&r.pos_std_m);
    let lat_deg = r.lat_rad.to_degrees();
    let lon_deg = r.lon_rad.to_degrees();
    let mut f = WireOut::new(Encoding::Cdr);
    f.header(r.t_s, "base_link");
    f.u8(0); // STATUS_FIX (the fused solution)
    f.u16(1);
    f.f64s(&[fin(lat_deg), fin(lon_deg), fin(r.height_m)]);
    f.f64s(&cov);
    f.u8(2);
    f.buf
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `navfuse.Status` carries the solution CSV's names: its schema's properties are the
    /// message's keys, and every number but the speed is a solution column of that name.
    #[test]
    fn status_message_keys_are_its_schema_s_and_the_csv_s_names() {
        let r = SolutionMsg {
            t_s: 10.0,
            lat_rad: 0.5,
            lon_rad: 2.0,
            height_m: 20.0,
            v_n_mps: Vector3::new(3.0, 4.0, 0.0),
            q_nb: UnitQuaternion::from_euler_angles(0.1, -0.2, 2.9),
            pos_std_m: Vector3::new(1.0, 2.0, 3.0),
            vel_std_mps: Vector3::new(0.1, 0.2, 0.3),
            att_std_rad: Vector3::new(0.01, 0.02, 0.03),
            gnss_pos_test_ratio: 0.25,
            gnss_vel_test_ratio: f64::NAN,
            status: "nominal".into(),
        };
        let (msgs, _, _) = JsonMessages::default().messages(&r);
        let st: serde_json::Value = serde_json::from_str(&msgs[3]).expect("status json");
        let keys: Vec<&String> = st.as_object().expect("object").keys().collect();
        let schema = status_schema();
        let props: Vec<&String> = schema["properties"]
            .as_object()
            .expect("properties")
            .keys()
            .collect();
        assert_eq!(keys, props);
        for k in keys {
            match k.as_str() {
                "timestamp" | "speed_mps" => {}
                "status" => assert_eq!(st[k], "nominal"),
                name => {
                    let c = navfuse_io::schema::by_name(name).expect(name);
                    assert!(st[k].is_number(), "{name}");
                    assert!(!c.unit.is_empty(), "{name}");
                }
            }
        }
        assert_eq!(st["speed_mps"], 5.0);
        assert_eq!(st["pos_std_d_m"], 3.0);
        assert_eq!(st["gnss_vel_test_ratio"], 0.0);
        assert!((st["yaw_deg"].as_f64().expect("yaw") - 2.9f64.to_degrees()).abs() < 1e-9);
    }
}
