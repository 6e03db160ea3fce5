//! Drone logs: `navfuse replay LOG`, `navfuse info LOG`, `navfuse compare LOG`.
//!
//! A log is read whole (logs are tens of MB at most), its segments (autopilot boots) are
//! chained into one time-ordered sample stream, and the same pipeline as the file replay runs
//! over it: a clock going back starts a new segment there too.

use crate::error::{fail, ReplayError, Result};
use crate::no_solution::{check_solution, ImuInput};
use crate::pipeline::{run_pipeline, write_innovations_if_asked, Extent};
use crate::replay::calibration_overrides;
use crate::{ReplayOptions, Summary};
use navfuse_config::Plan;
use navfuse_core::{GnssSample, Sample};
use navfuse_io::{Merged, ReadError, TrajectoryRow};
use navfuse_logs::{LogData, LogFormat};
use std::path::Path;

/// From this rate a low-rate IMU is a snapshot stream, not telemetry (see [`degrade`]).
const SNAPSHOT_RATE_HZ: f64 = 10.0;
/// At telemetry rates, GNSS rejected this long resets the filter to it (s; 15 s by default):
/// as soon as the status would turn to dead reckoning.
const TELEMETRY_RESET_AFTER_S: f64 = 3.0;

const PX4_DEFAULT: &str = include_str!("../../../configs/px4-default.toml");
const ARDUPILOT_DEFAULT: &str = include_str!("../../../configs/ardupilot-default.toml");
const ROS_DEFAULT: &str = include_str!("../../../configs/ros-ground.toml");
const ROS_DEFAULT_NAME: &str = "configs/ros-ground.toml";

/// A ROS recording's setup from `/tf_static` as config layers (IMU mounting, GNSS and
/// odometer lever arms).
fn ros_layer(ros: &navfuse_logs::RosSetup) -> Vec<navfuse_config::Layer> {
    [
        ("imu", "mounting_rpy_deg", &ros.imu_mounting_rpy_deg),
        ("gnss", "lever_arm_m", &ros.gnss_lever_arm_m),
        ("odometer", "lever_arm_m", &ros.odo_lever_arm_m),
    ]
    .into_iter()
    .filter_map(|(section, key, v)| {
        v.as_ref().map(|v| navfuse_config::Layer {
            section: section.to_string(),
            key: key.to_string(),
            value: navfuse_config::LayerValue::Vec3(v.value),
            from: v.from.clone(),
        })
    })
    .collect()
}

/// The keys a log's parameters set (as config layers), what the mapping found, and the
/// autopilot family (from the parameter names, else from the format).
fn log_layer(
    data: &LogData,
) -> (
    Vec<navfuse_config::Layer>,
    navfuse_logs::setup::LogSetup,
    navfuse_logs::setup::Autopilot,
) {
    use navfuse_logs::setup::{self, Autopilot, SetupNumber};
    let found = setup::from_params(&data.params);
    let layer = found
        .values
        .iter()
        .map(|v| navfuse_config::Layer {
            section: v.section.to_string(),
            key: v.key.to_string(),
            value: match v.value {
                SetupNumber::Scalar(x) => navfuse_config::LayerValue::Scalar(x),
                SetupNumber::Vec3(x) => navfuse_config::LayerValue::Vec3(x),
            },
            from: v.from.clone(),
        })
        .collect();
    let family = Autopilot::of(&data.params).unwrap_or(match data.format {
        LogFormat::Ulog => Autopilot::Px4,
        _ => Autopilot::ArduPilot,
    });
    (layer, found, family)
}

/// The built-in config of an autopilot family, and its name.
fn default_config(family: navfuse_logs::setup::Autopilot) -> (&'static str, &'static str) {
    match family {
        navfuse_logs::setup::Autopilot::Px4 => (PX4_DEFAULT, "configs/px4-default.toml"),
        navfuse_logs::setup::Autopilot::ArduPilot => {
            (ARDUPILOT_DEFAULT, "configs/ardupilot-default.toml")
        }
    }
}

/// The config to use for a log, and one line per key the vehicle's own parameters touch.
/// Precedence: the user's TOML over the log's parameters over the autopilot family's default.
fn plan_for(data: &LogData, config: Option<&Path>) -> Result<(Plan, Vec<String>)> {
    let (mut layer, found, family) = log_layer(data);
    if let Some(ros) = &data.ros {
        layer = ros_layer(ros);
    }
    let (text, name, file_wins) = match config {
        Some(p) => (
            std::fs::read_to_string(p).map_err(ReplayError::io("reading", p))?,
            p.display().to_string(),
            true,
        ),
        None if data.ros.is_some() => {
            (ROS_DEFAULT.to_string(), ROS_DEFAULT_NAME.to_string(), false)
        }
        None => {
            let (text, name) = default_config(family);
            (text.to_string(), name.to_string(), false)
        }
    };
    let (plan, origins) = navfuse_config::parse_layered(&text, &name, &layer, file_wins)?;
    let source = if data.ros.is_some() {
        "the bag"
    } else {
        "the log's parameters"
    };
    let mut notes: Vec<String> = origins
        .iter()
        .map(|o| {
            if o.from == name {
                format!("setup {}: from {name}, over {source}", o.key)
            } else {
                format!("setup {}: from {source} ({})", o.key, o.from)
            }
        })
        .collect();
    notes.extend(
        found
            .notes
            .iter()
            // Parameters are 32-bit floats: print them as such (1e-6, not 9.99999997e-7).
            .map(|n| {
                format!(
                    "setup: {} = {} not used: {}",
                    n.param, n.value as f32, n.why
                )
            }),
    );
    Ok((plan, notes))
}

/// The setup a log's parameters give over its autopilot's default, as a TOML file
/// (`navfuse config from-log`).
pub fn setup_toml(path: &Path) -> Result<String> {
    let data = read(path)?;
    let (layer, found, family) = log_layer(&data);
    let (base, name) = default_config(family);
    let (text, _) = navfuse_config::layered_text(base, name, &layer, false)?;
    let file = path.file_name().map_or_else(
        || path.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    );
    let mut head = format!(
        "# Sensor setup of {file} from its {} parameters over {name}.\n",
        family.name()
    );
    for n in &found.notes {
        head.push_str(&format!(
            "# {} = {}: not used, {}\n",
            n.param, n.value, n.why
        ));
    }
    Ok(head + &text)
}

/// Read a log, or fail with one sentence.
pub fn read(path: &Path) -> Result<LogData> {
    read_with(path, &navfuse_logs::ReadOptions::default())
}

/// [`read`] with the reader's options (a ROS bag's topics).
pub fn read_with(path: &Path, opts: &navfuse_logs::ReadOptions) -> Result<LogData> {
    navfuse_logs::read_log_with(path, opts).map_err(|source| ReplayError::Log {
        path: path.to_path_buf(),
        source,
    })
}

/// The IMU instance to use: the requested one, else the fastest (the primary among equals).
pub fn pick_imu(data: &LogData, instance: Option<u32>, path: &Path) -> Result<usize> {
    if data.imu.iter().all(|i| i.samples.is_empty()) {
        fail!(
            Input,
            "{}: the log holds no usable IMU data ({})",
            path.display(),
            data.format
        );
    }
    match instance {
        Some(id) => data
            .imu
            .iter()
            .position(|i| i.id == id && !i.samples.is_empty())
            .ok_or_else(|| {
                let ids: Vec<String> = data
                    .imu
                    .iter()
                    .map(|i| format!("{} ({})", i.id, i.name))
                    .collect();
                ReplayError::Options(format!(
                    "{}: no IMU instance {id}; the log has {}",
                    path.display(),
                    ids.join(", ")
                ))
            }),
        None => {
            // Rates within 1 % are a tie, won by the lowest instance: the autopilot's
            // primary IMU, the one its logged estimate was made from.
            let fastest = data
                .imu
                .iter()
                .filter(|i| !i.samples.is_empty())
                .map(|i| i.nominal_rate_hz)
                .fold(0.0, f64::max);
            Ok(data
                .imu
                .iter()
                .enumerate()
                .filter(|(_, i)| !i.samples.is_empty() && i.nominal_rate_hz >= 0.99 * fastest)
                .min_by_key(|(_, i)| i.id)
                .map(|(k, _)| k)
                .expect("checked non-empty"))
        }
    }
}

/// For IMUs below strapdown rates: inflate the process noise so that GNSS dominates position
/// and velocity, skip the yaw bank (nothing at these rates can resolve it), and say so per
/// row. Two regimes:
/// - telemetry rates (below 10 Hz, tlogs): a snapshot every half second or so misses the
///   dynamics in between; the integrated specific force is good to metres per second, the
///   attitude to tens of degrees, and no window of samples can tell a stop;
/// - snapshot rates (10 to 50 Hz, DataFlash `IMU` messages at 25 Hz): the specific force
///   still carries propeller vibration that any such rate aliases, but the angular rate
///   changes little over one interval (10 deg/s over 40 ms is 0.2 deg), so the gyro floor
///   is lower and a one-second window holds enough samples for the still detector: the
///   zero-velocity and zero-rate updates level the attitude and find the gyro bias at rest.
fn degrade(plan: &mut Plan, rate_hz: f64) {
    use navfuse_core::units::DEG;
    let snapshot = rate_hz >= SNAPSHOT_RATE_HZ;
    let imu = &mut plan.nav.imu;
    imu.accel_vrw = imu.accel_vrw.max(3.0);
    imu.gyro_arw = imu
        .gyro_arw
        .max(if snapshot { 2.0 * DEG } else { 10.0 * DEG });
    plan.nav.faults.low_rate_imu = true;
    if !snapshot {
        // Nothing integrated at telemetry rates bridges seconds without GNSS (a dropped
        // telemetry second is coasted on one snapshot): when GNSS disagrees for a few
        // seconds, GNSS is right, so the reset to it comes sooner.
        plan.nav.faults.reset_after_s = plan.nav.faults.reset_after_s.min(TELEMETRY_RESET_AFTER_S);
        plan.align.realign_in_motion = false;
    }
    plan.nav.zupt.enabled &= snapshot;
    plan.align.hypotheses = 1;
    plan.align.max_bank_s = 1.0;
}

/// The samples of every segment, each segment time-ordered by the files' merge
/// ([`navfuse_io::Merged`]: aiding samples just before the IMU sample whose interval reaches
/// them, so the navigator can split there), chained.
fn samples<'a>(
    data: &'a LogData,
    imu_k: usize,
    keep: impl Fn(&GnssSample) -> bool + 'a,
) -> impl Iterator<Item = Result<Sample, ReadError>> + 'a {
    // Raw samples: the session applies the IMU edge.
    data.segments.iter().flat_map(move |seg| {
        let imu = data.imu[imu_k].samples[seg.imu[imu_k].clone()]
            .iter()
            .map(|s| Ok(*s));
        let mut aiding: Vec<Sample> = data.gnss[seg.gnss.clone()]
            .iter()
            .filter(|g| keep(g))
            .map(|g| Sample::Gnss(*g))
            .collect();
        aiding.extend(data.mag[seg.mag.clone()].iter().map(|m| Sample::Mag(*m)));
        aiding.extend(data.baro[seg.baro.clone()].iter().map(|b| Sample::Baro(*b)));
        aiding.extend(data.odo[seg.odo.clone()].iter().map(|o| Sample::Odo(*o)));
        Merged::with_aiding(imu, aiding)
    })
}

/// `navfuse replay LOG`.
pub fn replay_log(path: &Path, args: &ReplayOptions, out: Option<&Path>) -> Result<Summary> {
    let wall = std::time::Instant::now();
    let data = read_with(path, &args.read)?;
    let mut summary = replay_data(path, &data, args, out)?;
    summary.wall_s = wall.elapsed().as_secs_f64();
    Ok(summary)
}

/// Replay a log already read; the solution to `out` (none written when `None`).
pub fn replay_data(
    path: &Path,
    data: &LogData,
    args: &ReplayOptions,
    out: Option<&Path>,
) -> Result<Summary> {
    let wall = std::time::Instant::now();
    let imu_k = pick_imu(data, args.imu_instance, path)?;
    let (mut plan, setup_notes) = plan_for(data, args.config.as_deref())?;
    // Autopilot logs carry no wheel speeds; without a barometer its offset state is not
    // wanted.
    if data.odo.is_empty() {
        plan.nav.odo.enabled = false;
    }
    if data.baro.is_empty() && plan.nav.baro.enabled {
        plan.nav.baro.enabled = false;
        plan.nav.gnss.use_height = true;
        plan.nav.cal.baro_offset_rw = None;
    }
    calibration_overrides(&mut plan, args);
    let rate = data.imu[imu_k].nominal_rate_hz;
    let (args, rate_note) = args.capped_out_rate(Some(rate), "the log's nominal rate");
    let args = &args;
    let mut summary = Summary {
        notes: rate_note.into_iter().chain(setup_notes).collect(),
        ..Summary::default()
    };
    // Below this IMU rate strapdown integration of the dynamics is meaningless (telemetry
    // logs); ROS recordings of ground robots have a lower bound (see the constant).
    let min_rate = navfuse_logs::min_strapdown_rate_hz(data.format);
    if rate < min_rate {
        degrade(&mut plan, rate);
        summary.notes.push(format!(
            "IMU {} at {rate:.1} Hz is too slow for strapdown integration (below {min_rate} Hz): degraded, GNSS-dominated mode",
            data.imu[imu_k].name
        ));
    } else {
        summary
            .notes
            .push(format!("IMU {} at {rate:.1} Hz", data.imu[imu_k].name));
    }
    if plan.nav.mag.declination_rad.is_none() && !data.mag.is_empty() {
        let fix = data
            .gnss
            .iter()
            .find(|g| g.is_finite() && g.fix.fix_type.is_none_or(|f| f >= 3));
        if let Some((d, how)) = fix
            .and_then(|g| crate::geomag::declination(g.lat_rad, g.lon_rad, g.height_m, data.utc_s))
        {
            plan.nav.mag.declination_rad = Some(d);
            summary.notes.push(how);
        }
    }
    summary.notes.push(format!(
        "log: {} with {} segment(s)",
        data.format,
        data.segments.len()
    ));
    if let Some(ros) = &data.ros {
        summary.notes.extend(ros_notes(ros, &plan));
    }
    summary.trouble = log_trouble(data);
    let imu_t = data.imu[imu_k].samples.iter().map(|s| s.t_s);
    let (t0, t1) = imu_t.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
        (a.min(t), b.max(t))
    });
    summary.imu_input_span = (t0 <= t1).then_some((t0, t1));
    let start = args.start;
    let keep =
        |g: &GnssSample| g.fix.fix_type.is_none_or(|f| f >= 3) && args.keep_gnss(start, g.t_s);
    summary.gnss_in_file = data.gnss.len();
    summary.gnss_excluded = data.gnss.iter().filter(|g| !keep(g)).count();
    let end = args.end;
    let stream = samples(data, imu_k, keep).filter(move |s| match s {
        Ok(Sample::Imu(i)) => start.is_none_or(|t| i.t_s >= t) && end.is_none_or(|t| i.t_s <= t),
        _ => true,
    });
    let extent = Extent::Samples(data.imu[imu_k].samples.len() as u64);
    let pending = run_pipeline(&plan, stream, args, out, &mut summary, extent)?;
    summary.wall_s = wall.elapsed().as_secs_f64();
    let input = ImuInput {
        path,
        format: None,
        unreadable: Default::default(),
    };
    check_solution(&mut summary, args, &plan, &input)?;
    if let Some(p) = pending {
        p.commit()?;
    }
    write_innovations_if_asked(args, &summary)?;
    Ok(summary)
}

/// What a ROS bag gave: the topics used and where the mounting and lever arms came from.
fn ros_notes(ros: &navfuse_logs::RosSetup, plan: &Plan) -> Vec<String> {
    let mut v: Vec<String> = ros
        .topics
        .iter()
        .filter_map(|t| {
            t.used_as.map(|u| {
                format!(
                    "topic {} ({}, {} messages) as {u}",
                    t.topic, t.type_name, t.messages
                )
            })
        })
        .collect();
    v.extend(ros.notes.iter().cloned());
    if ros.imu_mounting_rpy_deg.is_none() {
        v.push(match plan.mounting {
            Some(_) => "IMU mounting: from the config ([imu] mounting_rpy_deg)".to_string(),
            None => format!(
                "IMU mounting: none (no tf, no [imu] mounting_rpy_deg): the IMU frame {} is taken as the base frame {}",
                ros.imu_frame.as_deref().unwrap_or("?"),
                ros.base_frame
            ),
        });
    }
    v
}

/// A log's partial trouble, as `info` reports it: a cut tail, bytes that could not be decoded.
fn log_trouble(data: &LogData) -> Vec<String> {
    let mut v = Vec::new();
    let st = &data.stats;
    if st.truncated {
        v.push(
            "warning: the log is cut: its last record is incomplete (replayed up to there)"
                .to_string(),
        );
    }
    let undecoded: u64 = st
        .skipped
        .iter()
        .filter(|(r, _)| **r != navfuse_logs::SkipReason::Truncated)
        .map(|(_, c)| c.bytes)
        .sum();
    if undecoded > 0 {
        v.push(format!(
            "warning: {undecoded} bytes of the log could not be decoded and were skipped"
        ));
    }
    v
}

/// `navfuse info LOG`.
pub fn info(path: &Path) -> Result<String> {
    let data = read(path)?;
    Ok(navfuse_logs::info(&data).to_string())
}

/// The onboard estimate as trajectory rows.
pub fn onboard_rows(data: &LogData) -> Vec<TrajectoryRow> {
    data.onboard
        .iter()
        .map(|o| TrajectoryRow {
            t_s: o.t_s,
            lat_rad: o.lat_rad,
            lon_rad: o.lon_rad,
            height_m: o.height_m,
            vel_n_mps: o.vel_n_mps,
            rpy_rad: match (o.roll_rad, o.pitch_rad, o.yaw_rad) {
                (Some(r), Some(p), Some(y)) => Some(navfuse_core::Vector3::new(r, p, y)),
                _ => None,
            },
            ..TrajectoryRow::default()
        })
        .collect()
}

/// Write the onboard estimate in the solution CSV columns (attitude and velocity where
/// known), its altitude as `alt_m` when the log gives it above MSL; atomically like every
/// output.
pub fn write_onboard(
    rows: &[TrajectoryRow],
    vertical: navfuse_io::Vertical,
    out: &Path,
) -> Result<()> {
    let tmp = navfuse_io::output::AtomicFile::create(out)?;
    let mut f = std::io::BufWriter::new(tmp.file()?);
    navfuse_io::trajectory::write_csv(&mut f, rows, vertical)
        .map_err(ReplayError::io("writing", out))?;
    let f = f
        .into_inner()
        .map_err(|e| e.into_error())
        .map_err(ReplayError::io("writing", out))?;
    Ok(tmp.commit(f)?)
}
