//! Drone logs: `navfuse replay LOG`, `navfuse info LOG`, `navfuse compare LOG`.
//!
//! A log is read whole (logs are tens of MB at most), its segments (autopilot boots) are
//! chained into one time-ordered sample stream, and the same pipeline as the file replay runs
//! over it: a clock going back starts a new segment there too.

use crate::cli::{CompareArgs, ReplayArgs};
use crate::evaluate::{self, Score};
use crate::replay::{self, Summary};
use anyhow::{bail, Context, Result};
use navfuse_config::Plan;
use navfuse_core::{GnssSample, Sample};
use navfuse_io::{ReadError, TrajectoryRow};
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
            std::fs::read_to_string(p).with_context(|| p.display().to_string())?,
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
    navfuse_logs::read_log_with(path, opts).with_context(|| format!("reading {}", path.display()))
}

/// The IMU instance to use: the requested one, else the fastest (the primary among equals).
fn pick_imu(data: &LogData, instance: Option<u32>, path: &Path) -> Result<usize> {
    if data.imu.iter().all(|i| i.samples.is_empty()) {
        bail!(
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
            .with_context(|| {
                let ids: Vec<String> = data
                    .imu
                    .iter()
                    .map(|i| format!("{} ({})", i.id, i.name))
                    .collect();
                format!(
                    "{}: no IMU instance {id}; the log has {}",
                    path.display(),
                    ids.join(", ")
                )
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

/// The samples of every segment, each segment time-ordered, chained. Aiding samples go just
/// before the IMU sample whose interval reaches them, so the navigator can split there.
fn samples<'a>(
    data: &'a LogData,
    imu_k: usize,
    keep: impl Fn(&GnssSample) -> bool + 'a,
) -> impl Iterator<Item = Result<Sample, ReadError>> + 'a {
    // Raw samples: the session applies the IMU edge.
    data.segments.iter().flat_map(move |seg| {
        let mut v: Vec<(f64, u8, Sample)> = Vec::new();
        v.extend(
            data.imu[imu_k].samples[seg.imu[imu_k].clone()]
                .iter()
                .map(|s| (s.t_s, 1, Sample::Imu(*s))),
        );
        v.extend(
            data.gnss[seg.gnss.clone()]
                .iter()
                .filter(|g| keep(g))
                .map(|g| (g.t_s, 0, Sample::Gnss(*g))),
        );
        v.extend(
            data.mag[seg.mag.clone()]
                .iter()
                .map(|m| (m.t_s, 0, Sample::Mag(*m))),
        );
        v.extend(
            data.baro[seg.baro.clone()]
                .iter()
                .map(|b| (b.t_s, 0, Sample::Baro(*b))),
        );
        v.extend(
            data.odo[seg.odo.clone()]
                .iter()
                .map(|o| (o.t_s, 0, Sample::Odo(*o))),
        );
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        v.into_iter().map(|(_, _, s)| Ok(s))
    })
}

/// `navfuse replay LOG`.
pub fn replay_log(path: &Path, args: &ReplayArgs, out: &Path) -> Result<Summary> {
    let wall = std::time::Instant::now();
    let data = read_with(path, &args.topics.read_options())?;
    let mut summary = replay_data(path, &data, args, out)?;
    summary.wall_s = wall.elapsed().as_secs_f64();
    Ok(summary)
}

/// Replay a log already read.
fn replay_data(path: &Path, data: &LogData, args: &ReplayArgs, out: &Path) -> Result<Summary> {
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
    replay::calibration_overrides(&mut plan, args);
    let rate = data.imu[imu_k].nominal_rate_hz;
    let (out_rate, rate_note) = replay::cap_out_rate(args.out_rate, rate, "the log's nominal rate");
    let args = &ReplayArgs {
        out_rate,
        ..args.clone()
    };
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
    let keep = |g: &GnssSample| {
        g.fix.fix_type.is_none_or(|f| f >= 3) && replay::keep_gnss(args, start, g.t_s)
    };
    summary.gnss_in_file = data.gnss.len();
    summary.gnss_excluded = data.gnss.iter().filter(|g| !keep(g)).count();
    let end = args.end;
    let stream = samples(data, imu_k, keep).filter(move |s| match s {
        Ok(Sample::Imu(i)) => start.is_none_or(|t| i.t_s >= t) && end.is_none_or(|t| i.t_s <= t),
        _ => true,
    });
    let extent = replay::Extent::Samples(data.imu[imu_k].samples.len() as u64);
    let pending = replay::run_pipeline(&plan, stream, args, out, &mut summary, extent)?;
    summary.wall_s = wall.elapsed().as_secs_f64();
    let input = replay::ImuInput {
        path,
        format: None,
        unreadable: Default::default(),
    };
    replay::check_solution(&mut summary, args, &plan, &input)?;
    pending.commit()?;
    replay::write_innovations_if_asked(args, &summary)?;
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
fn onboard_rows(data: &LogData) -> Vec<TrajectoryRow> {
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
fn write_onboard(rows: &[TrajectoryRow], vertical: navfuse_io::Vertical, out: &Path) -> Result<()> {
    let tmp = navfuse_io::output::AtomicFile::create(out)?;
    let mut f = std::io::BufWriter::new(tmp.file()?);
    navfuse_io::trajectory::write_csv(&mut f, rows, vertical)
        .with_context(|| format!("writing {}", out.display()))?;
    let f = f
        .into_inner()
        .map_err(|e| e.into_error())
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(tmp.commit(f)?)
}

/// `navfuse compare LOG`: replay, then score against the onboard estimate after alignment,
/// per segment, with the mean vertical offset removed (MSL heights on both sides, but the
/// autopilot's height reference differs from ours by an offset).
pub fn compare(args: &CompareArgs) -> Result<(Summary, Score, String)> {
    let mut inputs = vec![("LOG", args.log.as_path())];
    if let Some(c) = &args.config {
        inputs.push(("--config", c.as_path()));
    }
    let outputs: Vec<navfuse_io::output::Named> =
        [("--out", &args.out), ("--out-onboard", &args.out_onboard)]
            .into_iter()
            .filter_map(|(f, p)| p.as_deref().map(|p| (f, p)))
            .collect();
    navfuse_io::output::refuse_overwrite(&inputs, &outputs)?;
    let data = read(&args.log)?;
    // Nothing to compare with: say so before anything is replayed or written.
    if data.onboard.is_empty() {
        bail!(
            "{}: the log holds no onboard position estimate to compare with",
            args.log.display()
        );
    }
    let tmp = std::env::temp_dir().join(format!("navfuse-compare-{}.csv", std::process::id()));
    let out = args.out.clone().unwrap_or_else(|| tmp.clone());
    // 10 Hz rows, or a row per sample of a slower IMU (its rate is 0 when unknown).
    let imu_hz = data.imu[pick_imu(&data, args.imu_instance, &args.log)?].nominal_rate_hz;
    let out_hz = if imu_hz > 0.0 { imu_hz.min(10.0) } else { 10.0 };
    let rargs = ReplayArgs {
        logs: vec![args.log.clone()],
        config: args.config.clone(),
        imu_instance: args.imu_instance,
        out_rate: Some(out_hz),
        ..ReplayArgs::quiet_to(out.clone())
    };
    let summary = replay_data(&args.log, &data, &rargs, &out);
    let per_segment = summary
        .as_ref()
        .ok()
        .map(|_| agreement_by_segment(&data, &out));
    // After a reboot, each boot's agreement on its own line.
    let mut text = String::new();
    if let Some(Ok(Some(per))) = &per_segment {
        if per.len() > 1 {
            for (i, s) in per {
                text.push_str(&format!(
                    "segment {}: {} epochs, horizontal rms {} m, max {} m (against its own boot's estimate)\n",
                    i + 1,
                    s.epochs,
                    navfuse_io::Sig(s.horizontal_m.rms, 4),
                    navfuse_io::Sig(s.horizontal_m.max, 4)
                ));
            }
        }
    }
    let score = per_segment.map(|r| r.map(|o| o.map(combined)));
    if args.out.is_none() {
        let _ = std::fs::remove_file(&tmp);
    }
    let summary = summary?;
    if let Some(p) = &args.out_onboard {
        let vertical = match data.onboard_height_ref {
            navfuse_logs::HeightRef::Msl => navfuse_io::Vertical::OtherDatum,
            navfuse_logs::HeightRef::Ellipsoid => navfuse_io::Vertical::Ellipsoid,
        };
        write_onboard(&onboard_rows(&data), vertical, p)?;
    }
    let Some(score) = score.transpose()?.flatten() else {
        bail!(
            "{}: the log holds no onboard position estimate to compare with",
            args.log.display()
        );
    };
    Ok((summary, score, text))
}

/// Agreement of a replayed solution with the log's onboard estimate, segment by segment
/// (times overlap across reboots), over the rows after alignment (all rows when the heading
/// never became observable). `None` when the log has no onboard estimate.
pub fn agreement(data: &LogData, solution: &Path) -> Result<Option<Score>> {
    Ok(agreement_by_segment(data, solution)?.map(combined))
}

/// The scores of all segments as one.
fn combined(per: Vec<(usize, Score)>) -> Score {
    evaluate::combine(&per.into_iter().map(|(_, s)| s).collect::<Vec<_>>())
}

/// [`agreement`] per segment (boot): `(segment index, score)`. A segment's solution rows
/// are scored against that segment's estimate only, since clocks overlap across reboots.
pub fn agreement_by_segment(
    data: &LogData,
    solution: &Path,
) -> Result<Option<Vec<(usize, Score)>>> {
    let onboard = onboard_rows(data);
    if onboard.is_empty() {
        return Ok(None);
    }
    let (sol, _) = navfuse_io::solution::read(solution)?;
    let status = read_status(solution)?;
    // Solution rows of each segment: successive runs of increasing time.
    let mut runs = Vec::new();
    let mut k0 = 0;
    while k0 < sol.len() {
        let mut k1 = k0;
        while k1 + 1 < sol.len() && sol[k1 + 1].t_s > sol[k1].t_s {
            k1 += 1;
        }
        runs.push(k0..k1 + 1);
        k0 = k1 + 1;
    }
    // Runs and segments are both in log order, but a segment may have no rows (no
    // alignment there): pair each run with the next segment whose time span holds it.
    const SLACK_S: f64 = 1.0;
    let mut paired = Vec::new();
    let mut segs = data.segments.iter();
    for run in &runs {
        let (a, b) = (sol[run.start].t_s, sol[run.end - 1].t_s);
        if let Some(seg) = segs
            .by_ref()
            .find(|s| a >= s.t_start_s - SLACK_S && b <= s.t_end_s + SLACK_S)
        {
            paired.push((seg, run.clone()));
        }
    }
    let score_runs = |aligned_only: bool| {
        let mut scores = Vec::new();
        for (seg, run) in &paired {
            let on = &onboard[seg.onboard.clone()];
            let rows: Vec<TrajectoryRow> = run
                .clone()
                .filter(|&k| !aligned_only || status[k] != "aligning")
                .map(|k| sol[k])
                .collect();
            if rows.len() >= 2 && !on.is_empty() {
                scores.push((
                    seg.index,
                    evaluate::score_with(&rows, on, None, None, &[], true),
                ));
            }
        }
        scores
    };
    let scores = score_runs(true);
    Ok(Some(if scores.iter().any(|(_, s)| s.epochs > 0) {
        scores
    } else {
        score_runs(false)
    }))
}

/// One row of the batch table.
pub struct BatchRow {
    pub log: String,
    /// The solution file it was given (written when `result` is Ok).
    pub solution: std::path::PathBuf,
    pub result: Result<(Summary, Option<Score>)>,
}

/// `navfuse replay LOG... --out-dir DIR`: every log (or every log in a directory) in
/// parallel, each solution written to DIR/<name>.csv (DIR/<name>-2.csv ... for a name taken,
/// see [`crate::batch::solution_files`]).
pub fn batch(args: &ReplayArgs) -> Result<Vec<BatchRow>> {
    use rayon::prelude::*;
    let mut files = Vec::new();
    for p in &args.logs {
        if p.is_dir() {
            collect_logs(p, &mut files)?;
        } else {
            files.push(p.clone());
        }
    }
    if files.is_empty() {
        bail!("no logs found in {:?}", args.logs);
    }
    let dir = args.batch_dir()?;
    navfuse_io::output::create_out_dir(dir)?;
    // On a terminal: logs done out of all, and time left (each log's own bar is off).
    let bar = (!args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
        let pb = indicatif::ProgressBar::new(files.len() as u64);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} logs  {elapsed} elapsed, {eta} left",
            )
            .expect("static template"),
        );
        pb
    });
    let outs = crate::batch::solution_files(dir, &files);
    let rows = files
        .par_iter()
        .zip(outs)
        .map(|(f, out)| {
            let result = (|| {
                let mut inputs = vec![("LOG", f.as_path())];
                if let Some(c) = &args.config {
                    inputs.push(("--config", c.as_path()));
                }
                navfuse_io::output::refuse_overwrite(&inputs, &[("--out-dir", &out)])?;
                let data = read(f)?;
                let mut a = args.clone();
                a.quiet = true;
                let summary = replay_data(f, &data, &a, &out)?;
                let score = agreement(&data, &out)?;
                Ok((summary, score))
            })();
            if let Some(pb) = &bar {
                pb.inc(1);
            }
            BatchRow {
                log: f.display().to_string(),
                solution: out,
                result,
            }
        })
        .collect();
    if let Some(pb) = &bar {
        pb.finish_and_clear();
    }
    Ok(rows)
}

/// Log files (by content) below `dir`, sorted.
fn collect_logs(dir: &Path, out: &mut Vec<std::path::PathBuf>) -> Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect_logs(&p, out)?;
        } else if navfuse_logs::detect_file(&p).ok().flatten().is_some() {
            out.push(p);
        }
    }
    Ok(())
}

/// The batch summary table.
pub fn print_batch(rows: &[BatchRow], out: &mut impl std::io::Write) -> std::io::Result<()> {
    writeln!(
        out,
        "{:<48} {:>9} {:>9} {:>11} {:>12} {:>14}",
        "log", "duration_s", "imu", "gnss_used", "gnss_reject", "vs_onboard_m"
    )?;
    for r in rows {
        match &r.result {
            Ok((s, score)) => {
                let agree = score
                    .as_ref()
                    .map_or("-".to_string(), |c| format!("{:.3}", c.horizontal_m.rms));
                writeln!(
                    out,
                    "{:<48} {:>9.1} {:>9} {:>11} {:>12} {:>14}",
                    r.log,
                    s.t_last - s.t_first,
                    s.stats.imu_samples,
                    s.stats.gnss_pos_used,
                    s.stats.gnss_pos_rejected,
                    agree
                )?;
            }
            Err(e) => writeln!(out, "{:<48} error: {e:#}", r.log)?,
        }
    }
    // A cut log or skipped bytes: said below the table, per log.
    for r in rows {
        if let Ok((s, _)) = &r.result {
            for w in s.trouble() {
                let w = w.strip_prefix("warning: ").unwrap_or(&w);
                writeln!(out, "warning: {}: {w}", r.log)?;
            }
        }
    }
    Ok(())
}

/// The `status` column of a solution file.
fn read_status(path: &Path) -> Result<Vec<String>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let col = header
        .split(',')
        .position(|h| h == "status")
        .context("solution has no status column")?;
    Ok(lines
        .map(|l| l.split(',').nth(col).unwrap_or_default().to_string())
        .collect())
}
