//! ROS recordings: ROS 1 bags (v2.0), ROS 2 bags in MCAP and SQLite (`.db3`) storage.
//!
//! The three containers are framed by `bag1`, `mcap2` and `db3` into connections (topic,
//! type, serialisation) and messages; the messages navfuse reads are decoded once (`msgs`,
//! over the `wire` cursor for both serialisations) and pushed into the same assembler as the
//! autopilot logs, so a bag gives a [`LogData`] like any other log.
//!
//! # Conventions, converted here and nowhere else
//!
//! * ROS body frames are x forward, y left, z up (REP-103); navfuse's are x forward, y right,
//!   z down (FRD). Vectors in a ROS body or sensor frame become `(x, -y, -z)`, and a rotation
//!   `R` between two such frames becomes `F R F` with `F = diag(1, -1, -1)`.
//! * Earth-fixed ROS vectors are ENU (REP-105); navfuse's are NED: `(e, n, u)` becomes
//!   `(n, e, -u)`. `NavSatFix` position covariance is ENU too.
//! * `NavSatFix.altitude` is above the WGS-84 ellipsoid ([`HeightRef::Ellipsoid`]).
//! * The time base is the messages' header stamps (seconds, as the recording's clock gave
//!   them, usually Unix time); a header stamp of zero falls back to the recorder's receive
//!   time, and is counted in the notes.
//! * An IMU message's rates hold over the interval since the previous message
//!   ([`ImuKind::Snapshot`], as for the autopilot logs); the first one has no interval
//!   before it and only starts the clock (as the first row of an IMU CSV does).
//! * The IMU sensor frame is the IMU message's `frame_id`, converted to FRD axes. Its
//!   rotation to the robot's base frame (the odometry's `child_frame_id`, else `base_link`),
//!   and the GNSS antenna's and the base's offsets from the IMU, come from `/tf_static` when
//!   it has them ([`RosSetup`]); the caller turns them into config keys the user's config can
//!   override.

pub(crate) mod bag1;
pub(crate) mod db3;
pub(crate) mod mcap2;
pub mod msgs;
pub mod out;
pub mod wire;

pub use bag1::write::{BagWriter, Chunks};

use std::collections::{BTreeMap, HashMap};

use navfuse_core::rotation::euler_from_quat;
use navfuse_core::units::DEG;
use navfuse_core::{GnssFix, GnssSample, MagSample, OdoSample, UnitQuaternion, Vector3, VelAxes};

use crate::assemble::{Collector, ImuRaw};
use crate::types::{HeightRef, ImuKind, LogData, LogFormat, ReadStats, SkipReason};
use crate::{LogError, LogErrorKind};
use msgs::Kind;
use wire::{Encoding, Wire};

/// One connection (ROS 1) or channel / topic (ROS 2).
#[derive(Clone, Debug)]
pub(crate) struct Conn {
    pub topic: String,
    pub type_name: String,
    pub encoding: Encoding,
    pub definition: String,
}

/// One message as the container holds it.
#[derive(Clone, Debug)]
pub(crate) struct Msg {
    /// The container's id of the connection (resolved through the id map).
    pub conn_id: u32,
    /// Receive time (ns), as the recorder stamped it.
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

pub(crate) struct Container {
    pub format: LogFormat,
    pub conns: Vec<Conn>,
    pub msgs: Vec<Msg>,
    pub stats: ReadStats,
}

/// A topic of a recording, as the container holds it (for copying it elsewhere).
#[derive(Clone, Debug, PartialEq)]
pub struct RawTopic {
    pub topic: String,
    pub type_name: String,
    pub encoding: Encoding,
    /// The message definition (`ros1msg` / `ros2msg` text), when the container carries it
    /// (ROS 1 bags and MCAP do, db3 does not).
    pub definition: String,
}

/// One message, undecoded.
#[derive(Clone, Debug, PartialEq)]
pub struct RawMessage {
    /// Index into [`RawRecording::topics`].
    pub topic: usize,
    /// Receive time (ns).
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

/// Every message of a ROS recording, undecoded, in receive-time order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawRecording {
    pub topics: Vec<RawTopic>,
    pub messages: Vec<RawMessage>,
}

/// The undecoded messages of a ROS recording held in memory (`None` for other formats).
pub fn read_raw(bytes: &[u8]) -> Result<Option<RawRecording>, LogError> {
    let (c, ids) = match crate::detect(bytes) {
        Some(LogFormat::RosBag1) => bag1::read(bytes),
        Some(LogFormat::RosMcap) => mcap2::read(bytes),
        Some(LogFormat::RosDb3) => db3::read(bytes)?,
        _ => return Ok(None),
    };
    let topics = c
        .conns
        .iter()
        .map(|cn| RawTopic {
            topic: cn.topic.clone(),
            type_name: cn.type_name.clone(),
            encoding: cn.encoding,
            definition: cn.definition.clone(),
        })
        .collect();
    let mut messages: Vec<RawMessage> = c
        .msgs
        .into_iter()
        .filter_map(|m| {
            ids.get(&m.conn_id).map(|&k| RawMessage {
                topic: k,
                log_time_ns: m.log_time_ns,
                data: m.data,
            })
        })
        .collect();
    messages.sort_by_key(|m| m.log_time_ns);
    Ok(Some(RawRecording { topics, messages }))
}

/// Topics to read; `None` chooses by message type (the topic of that type with the most
/// messages; for a GNSS velocity, not one whose name says it is a command, `cmd_vel`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RosTopics {
    pub imu: Option<String>,
    pub gnss: Option<String>,
    pub gnss_vel: Option<String>,
    pub odom: Option<String>,
    pub mag: Option<String>,
}

/// A topic as the recording has it.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicInfo {
    pub topic: String,
    pub type_name: String,
    pub messages: u64,
    /// What navfuse used it for (`imu`, `gnss`, `gnss velocity`, `odometry`, `magnetometer`,
    /// `tf_static`), or `None`.
    pub used_as: Option<&'static str>,
}

/// A value of the sensor setup found in `/tf_static`, with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct TfValue {
    pub value: [f64; 3],
    /// E.g. `/tf_static base_link -> imu_link`.
    pub from: String,
}

/// What a ROS recording says about its topics, frames and sensor setup.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosSetup {
    pub topics: Vec<TopicInfo>,
    /// The robot's base frame (odometry `child_frame_id`, else `base_link`).
    pub base_frame: String,
    pub imu_frame: Option<String>,
    pub gnss_frame: Option<String>,
    /// `[imu] mounting_rpy_deg` (IMU sensor FRD to base FRD, ZYX Euler deg) from tf.
    pub imu_mounting_rpy_deg: Option<TfValue>,
    /// `[gnss] lever_arm_m` (IMU to antenna, base FRD, m) from tf.
    pub gnss_lever_arm_m: Option<TfValue>,
    /// `[odometer] lever_arm_m` (IMU to the base frame's origin, base FRD, m) from tf.
    pub odo_lever_arm_m: Option<TfValue>,
    /// Why a value is missing, and other remarks for the summary.
    pub notes: Vec<String>,
}

/// A GNSS velocity is attached to the fix nearest in time within this (s).
const VEL_MATCH_S: f64 = 0.1;

/// FLU -> FRD for a vector in a ROS body or sensor frame.
fn flu_to_frd(v: [f64; 3]) -> Vector3<f64> {
    Vector3::new(v[0], -v[1], -v[2])
}

/// ENU -> NED.
fn enu_to_ned(v: [f64; 3]) -> Vector3<f64> {
    Vector3::new(v[1], v[0], -v[2])
}

/// Choose the topic for one role.
fn choose(
    role: &'static str,
    flag: &'static str,
    want: &Option<String>,
    topics: &[TopicInfo],
    kinds: &[Kind],
    auto_ok: impl Fn(&str) -> bool,
) -> Result<Option<String>, LogError> {
    let of_kind = |t: &TopicInfo| Kind::of(&t.type_name).is_some_and(|k| kinds.contains(&k));
    if let Some(w) = want {
        let norm = |s: &str| s.trim_start_matches('/').to_string();
        return match topics.iter().find(|t| norm(&t.topic) == norm(w)) {
            Some(t) if of_kind(t) => Ok(Some(t.topic.clone())),
            Some(t) => Err(LogError::new(LogErrorKind::Topic(format!(
                "{flag} {w}: the topic is {}, not a {role} message type",
                t.type_name
            )))),
            None => {
                let have: Vec<String> = topics
                    .iter()
                    .filter(|t| of_kind(t))
                    .map(|t| format!("{} ({})", t.topic, t.type_name))
                    .collect();
                Err(LogError::new(LogErrorKind::Topic(format!(
                    "{flag} {w}: no such topic; {role} topics in the recording: {}",
                    if have.is_empty() {
                        "none".to_string()
                    } else {
                        have.join(", ")
                    }
                ))))
            }
        };
    }
    Ok(topics
        .iter()
        .filter(|t| of_kind(t) && auto_ok(&t.topic))
        .max_by_key(|t| t.messages)
        .map(|t| t.topic.clone()))
}

/// A rigid transform: `p_parent = rot * p_child + trans` (ROS's tf sense, FLU frames).
#[derive(Clone, Copy, Debug)]
struct Rigid {
    rot: UnitQuaternion<f64>,
    trans: Vector3<f64>,
}

impl Rigid {
    fn then(&self, inner: &Rigid) -> Rigid {
        Rigid {
            rot: self.rot * inner.rot,
            trans: self.rot * inner.trans + self.trans,
        }
    }
}

/// The pose of `frame` in `base` from the static transforms (child -> (parent, transform)),
/// by walking up from `frame` until `base`.
fn pose_in(tree: &HashMap<String, (String, Rigid)>, base: &str, frame: &str) -> Option<Rigid> {
    let mut acc = Rigid {
        rot: UnitQuaternion::identity(),
        trans: Vector3::zeros(),
    };
    let mut cur = frame.to_string();
    for _ in 0..64 {
        if cur == base {
            return Some(acc);
        }
        let (parent, t) = tree.get(&cur)?;
        acc = t.then(&acc);
        cur = parent.clone();
    }
    None
}

fn strip(f: &str) -> String {
    f.trim_start_matches('/').to_string()
}

/// Decode a container's messages into a [`LogData`].
pub(crate) fn assemble(
    c: Container,
    ids: &HashMap<u32, usize>,
    want: &RosTopics,
) -> Result<LogData, LogError> {
    let Container {
        format,
        conns,
        mut msgs,
        stats,
    } = c;
    let (mut topics, orphans) = topic_table(&conns, &msgs, ids);
    let roles = Roles::choose(want, &topics)?;
    for t in &mut topics {
        t.used_as = roles.of(&t.topic);
    }

    let mut col = Collector::new(format, stats.bytes_total as usize);
    col.stats = stats;
    col.gnss_height_ref = HeightRef::Ellipsoid;
    col.first_imu_starts_clock = true;
    if orphans > 0 {
        col.stats.skip(SkipReason::Malformed, orphans, 0, None);
    }
    msgs.sort_by_key(|m| m.log_time_ns);
    let imu_name = roles.imu.clone().unwrap_or_default();
    let imu_stream = col.imu_stream(0, &imu_name, ImuKind::Snapshot);
    // GNSS velocities first, so that each fix takes the nearest one as it is pushed in order.
    let vels = gnss_velocities(&msgs, &conns, ids, &roles, &mut col);
    let mut d = Decoder {
        col,
        imu_stream,
        vels,
        tree: HashMap::new(),
        imu_frame: None,
        gnss_frame: None,
        odo_child: None,
        zero_stamps: 0,
        attached: 0,
        approximated: 0,
    };
    for m in &msgs {
        let Some(&k) = ids.get(&m.conn_id) else {
            continue;
        };
        d.message(m, &conns[k], &roles);
    }
    let setup = d.setup(topics, &roles);
    let mut col = d.col;
    col.ros = Some(setup);
    Ok(col.finish())
}

/// The recording's topics with their message counts (several connections can share one
/// topic in ROS 1), and the number of messages whose connection is unknown.
fn topic_table(conns: &[Conn], msgs: &[Msg], ids: &HashMap<u32, usize>) -> (Vec<TopicInfo>, u64) {
    // Messages per connection.
    let mut count: HashMap<usize, u64> = HashMap::new();
    let mut orphans = 0u64;
    for m in msgs {
        match ids.get(&m.conn_id) {
            Some(&k) => *count.entry(k).or_default() += 1,
            None => orphans += 1,
        }
    }
    let mut by_topic: BTreeMap<String, TopicInfo> = BTreeMap::new();
    for (k, cn) in conns.iter().enumerate() {
        let e = by_topic.entry(cn.topic.clone()).or_insert(TopicInfo {
            topic: cn.topic.clone(),
            type_name: cn.type_name.clone(),
            messages: 0,
            used_as: None,
        });
        e.messages += count.get(&k).copied().unwrap_or(0);
    }
    (by_topic.into_values().collect(), orphans)
}

/// The topic chosen for each role (`None`: the recording has none).
struct Roles {
    imu: Option<String>,
    gnss: Option<String>,
    vel: Option<String>,
    odo: Option<String>,
    mag: Option<String>,
}

impl Roles {
    /// The user's topics, checked against the recording, or the automatic choice.
    fn choose(want: &RosTopics, topics: &[TopicInfo]) -> Result<Roles, LogError> {
        let not_cmd = |t: &str| !t.contains("cmd");
        let any = |_: &str| true;
        Ok(Roles {
            imu: choose("IMU", "--imu-topic", &want.imu, topics, &[Kind::Imu], any)?,
            gnss: choose(
                "GNSS fix",
                "--gnss-topic",
                &want.gnss,
                topics,
                &[Kind::NavSatFix],
                any,
            )?,
            vel: choose(
                "GNSS velocity",
                "--gnss-vel-topic",
                &want.gnss_vel,
                topics,
                &[Kind::TwistWithCovarianceStamped, Kind::TwistStamped],
                not_cmd,
            )?,
            odo: choose(
                "odometry",
                "--odom-topic",
                &want.odom,
                topics,
                &[Kind::Odometry],
                any,
            )?,
            mag: choose(
                "magnetometer",
                "--mag-topic",
                &want.mag,
                topics,
                &[Kind::MagneticField],
                any,
            )?,
        })
    }

    /// What a topic is used for (the names of [`TopicInfo::used_as`]).
    fn of(&self, topic: &str) -> Option<&'static str> {
        let is = |t: &Option<String>| t.as_deref() == Some(topic);
        if is(&self.imu) {
            Some("imu")
        } else if is(&self.gnss) {
            Some("gnss")
        } else if is(&self.vel) {
            Some("gnss velocity")
        } else if is(&self.odo) {
            Some("odometry")
        } else if is(&self.mag) {
            Some("magnetometer")
        } else if strip(topic) == "tf_static" {
            Some("tf_static")
        } else {
            None
        }
    }
}

/// A GNSS velocity: time (s), NED velocity (m/s), its std when the message has one.
type Vel = (f64, Vector3<f64>, Option<Vector3<f64>>);

/// The GNSS velocity topic's messages, in time order (malformed ones counted as skipped).
fn gnss_velocities(
    msgs: &[Msg],
    conns: &[Conn],
    ids: &HashMap<u32, usize>,
    roles: &Roles,
    col: &mut Collector,
) -> Vec<Vel> {
    let mut vels: Vec<Vel> = Vec::new();
    for m in msgs {
        let Some(cn) = ids.get(&m.conn_id).map(|&k| &conns[k]) else {
            continue;
        };
        let kind = Kind::of(&cn.type_name);
        if roles.of(&cn.topic) != Some("gnss velocity") {
            continue;
        }
        let v = Wire::new(&m.data, cn.encoding)
            .and_then(|mut w| msgs::twist(&mut w, kind == Some(Kind::TwistWithCovarianceStamped)));
        match v {
            Ok(v) => {
                let std = v
                    .linear_var
                    .filter(|s| s.iter().all(|x| x.is_finite() && *x > 0.0))
                    .map(|s| Vector3::new(s[1].sqrt(), s[0].sqrt(), s[2].sqrt()));
                let t = if v.t_s > 0.0 {
                    v.t_s
                } else {
                    wire::ns_seconds(m.log_time_ns)
                };
                vels.push((t, enu_to_ned(v.linear), std));
            }
            Err(_) => col.stats.skip(SkipReason::Malformed, 1, 0, None),
        }
    }
    vels.sort_by(|a, b| a.0.total_cmp(&b.0));
    vels
}

/// The state of the pass that decodes the messages into the collector.
struct Decoder {
    col: Collector,
    imu_stream: usize,
    /// The GNSS velocities in time order, attached to the fixes.
    vels: Vec<Vel>,
    /// The static transforms: child -> (parent, transform).
    tree: HashMap<String, (String, Rigid)>,
    imu_frame: Option<String>,
    gnss_frame: Option<String>,
    odo_child: Option<String>,
    zero_stamps: u64,
    /// Fixes that got a velocity.
    attached: usize,
    /// Fixes with a type-1 (approximated) covariance.
    approximated: u64,
}

impl Decoder {
    /// Decode one message of a used topic into the collector (others are only counted).
    fn message(&mut self, m: &Msg, cn: &Conn, roles: &Roles) {
        let Some(r) = roles.of(&cn.topic) else {
            *self.col.stats.decoded.entry(cn.topic.clone()).or_default() += 1;
            return;
        };
        let Some(kind) = Kind::of(&cn.type_name) else {
            return;
        };
        let recv_s = wire::ns_seconds(m.log_time_ns);
        let Ok(mut w) = Wire::new(&m.data, cn.encoding) else {
            self.col.stats.skip(SkipReason::Malformed, 1, 0, None);
            return;
        };
        self.col.begin_record();
        let w = &mut w;
        let ok = match (r, kind) {
            ("imu", Kind::Imu) => msgs::imu(w).map(|i| self.imu(i, recv_s)),
            ("gnss", Kind::NavSatFix) => msgs::nav_sat_fix(w).map(|f| self.fix(f, recv_s)),
            ("odometry", Kind::Odometry) => msgs::odometry(w).map(|o| {
                self.odo_child
                    .get_or_insert_with(|| strip(&o.child_frame_id));
                let t_s = self.stamp(o.t_s, recv_s);
                self.col.push_odo(OdoSample {
                    t_s,
                    speed_mps: o.linear[0],
                });
            }),
            ("magnetometer", Kind::MagneticField) => msgs::magnetic_field(w).map(|f| {
                let t_s = self.stamp(f.t_s, recv_s);
                self.col.push_mag(
                    0,
                    MagSample {
                        t_s,
                        field_b_t: flu_to_frd(f.field_t),
                    },
                );
            }),
            ("tf_static", Kind::TfMessage) => msgs::tf_message(w).map(|v| self.tf(v)),
            _ => Ok(()),
        };
        match ok {
            Ok(()) => *self.col.stats.decoded.entry(cn.topic.clone()).or_default() += 1,
            Err(_) => self.col.stats.skip(SkipReason::Malformed, 1, 0, None),
        }
    }

    /// The header stamp, or the receive time when the stamp is zero (counted).
    fn stamp(&mut self, t: f64, recv_s: f64) -> f64 {
        if t > 0.0 {
            t
        } else {
            self.zero_stamps += 1;
            recv_s
        }
    }

    /// A `sensor_msgs/Imu`: FLU rates and specific force to FRD.
    fn imu(&mut self, i: msgs::Imu, recv_s: f64) {
        self.imu_frame.get_or_insert_with(|| strip(&i.frame_id));
        let t = self.stamp(i.t_s, recv_s);
        self.col.note_utc(t);
        self.col.push_imu(
            self.imu_stream,
            t,
            ImuRaw {
                omega_ib_b: flu_to_frd(i.angular_velocity),
                f_b: flu_to_frd(i.linear_acceleration),
                dt_log_s: None,
            },
        );
    }

    /// A `sensor_msgs/NavSatFix`, with the GNSS velocity nearest in time attached.
    fn fix(&mut self, f: msgs::NavSatFix, recv_s: f64) {
        self.gnss_frame.get_or_insert_with(|| strip(&f.frame_id));
        let c = &f.position_covariance;
        // Type 1 is "approximated" (from a DOP and a guessed range error): not a
        // measured std, so the config's fallback applies; 2 and 3 are known.
        self.approximated += u64::from(f.position_covariance_type == 1);
        let pos_std_m = (f.position_covariance_type >= 2
            && [c[0], c[4], c[8]].iter().all(|v| v.is_finite() && *v > 0.0))
        .then(|| Vector3::new(c[4].sqrt(), c[0].sqrt(), c[8].sqrt()));
        let fix_type = match f.status {
            s if s < 0 => 0,
            0 => 3,
            // SBAS / GBAS augmented: the DGPS grade.
            _ => 6,
        };
        let t_s = self.stamp(f.t_s, recv_s);
        let vels = &self.vels;
        let i = vels.partition_point(|v| v.0 < t_s);
        let vel = [i.wrapping_sub(1), i]
            .into_iter()
            .filter_map(|j| vels.get(j))
            .min_by(|a, b| (a.0 - t_s).abs().total_cmp(&(b.0 - t_s).abs()))
            .filter(|v| (v.0 - t_s).abs() <= VEL_MATCH_S);
        self.attached += usize::from(vel.is_some());
        self.col.push_gnss(
            0,
            GnssSample {
                t_s,
                lat_rad: f.latitude_deg * DEG,
                lon_rad: f.longitude_deg * DEG,
                height_m: f.altitude_m,
                pos_std_m,
                vel_n_mps: vel.map(|v| v.1),
                vel_std_mps: vel.and_then(|v| v.2),
                vel_axes: VelAxes::Ned,
                fix: GnssFix {
                    fix_type: Some(fix_type),
                    num_sats: None,
                    hdop: None,
                },
                heading: None,
            },
            false,
        );
    }

    /// A `tf2_msgs/TFMessage` of `/tf_static`: its valid transforms into the tree.
    fn tf(&mut self, v: Vec<msgs::Transform>) {
        for t in v {
            let [x, y, z, qw] = [t.rotation[0], t.rotation[1], t.rotation[2], t.rotation[3]];
            let q = nalgebra::Quaternion::new(qw, x, y, z);
            if q.norm() > 0.5 && t.translation_m.iter().all(|v| v.is_finite()) {
                self.tree.insert(
                    t.child,
                    (
                        t.parent,
                        Rigid {
                            rot: UnitQuaternion::from_quaternion(q),
                            trans: Vector3::from(t.translation_m),
                        },
                    ),
                );
            }
        }
    }

    /// The sensor setup from tf, with the notes on what the pass found.
    fn setup(&self, topics: Vec<TopicInfo>, roles: &Roles) -> RosSetup {
        let base = self
            .odo_child
            .clone()
            .unwrap_or_else(|| "base_link".to_string());
        let mut setup = RosSetup {
            topics,
            base_frame: base.clone(),
            imu_frame: self.imu_frame.clone(),
            gnss_frame: self.gnss_frame.clone(),
            ..RosSetup::default()
        };
        let (zero_stamps, approximated, attached) =
            (self.zero_stamps, self.approximated, self.attached);
        if zero_stamps > 0 {
            setup.notes.push(format!(
                "{zero_stamps} messages with a zero header stamp: their receive time used"
            ));
        }
        if approximated > 0 {
            setup.notes.push(format!(
                "{approximated} fixes with an approximated position covariance (type 1, from a DOP): the config's [gnss] pos_std_m used for them"
            ));
        }
        if !self.vels.is_empty() {
            setup.notes.push(format!(
                "GNSS velocity on {attached} of the fixes (nearest within {VEL_MATCH_S} s)"
            ));
        }
        self.tf_setup(&mut setup, &base, roles);
        if roles.imu.is_none() {
            setup
                .notes
                .push("no sensor_msgs/Imu topic in the recording".to_string());
        }
        setup
    }

    /// The IMU mounting and the lever arms from the static transforms, or a note on why not.
    fn tf_setup(&self, setup: &mut RosSetup, base: &str, roles: &Roles) {
        let tree = &self.tree;
        let flip = |r: &UnitQuaternion<f64>| -> UnitQuaternion<f64> {
            // F R F with F = diag(1, -1, -1), a rotation of pi about x.
            let f = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
            f * r * f.inverse()
        };
        let imu_pose = self
            .imu_frame
            .as_deref()
            .and_then(|f| pose_in(tree, base, f));
        let have_tf = !tree.is_empty();
        match (&self.imu_frame, imu_pose) {
            (Some(f), Some(p)) => {
                let (r, pch, y) = euler_from_quat(&flip(&p.rot));
                let from = format!("/tf_static {base} -> {f}");
                setup.imu_mounting_rpy_deg = Some(TfValue {
                    value: [r / DEG, pch / DEG, y / DEG],
                    from: from.clone(),
                });
                if roles.odo.is_some() {
                    setup.odo_lever_arm_m = Some(TfValue {
                        value: (-flu_to_frd(p.trans.into())).into(),
                        from,
                    });
                }
                if let Some(g) = &self.gnss_frame {
                    if let Some(pg) = pose_in(tree, base, g) {
                        setup.gnss_lever_arm_m = Some(TfValue {
                            value: flu_to_frd((pg.trans - p.trans).into()).into(),
                            from: format!("/tf_static {base} -> {g} and -> {f}"),
                        });
                    } else {
                        setup.notes.push(format!(
                            "no {} transform {base} -> {g}: GNSS lever arm not from tf",
                            if have_tf {
                                "/tf_static"
                            } else {
                                "/tf_static (none recorded)"
                            }
                        ));
                    }
                }
            }
            (Some(f), None) => setup.notes.push(format!(
                "no {} transform {base} -> {f}: IMU mounting and lever arms not from tf",
                if have_tf {
                    "/tf_static"
                } else {
                    "/tf_static (none recorded)"
                }
            )),
            _ => {}
        }
    }
}
