//! The founding study's 1-D Kalman filters on one input (`navfuse baseline`, see the
//! `navfuse-baseline` crate), and with `compare` both seed filters and the full filter's
//! replay side by side against a reference trajectory, the replay's rows scored in memory.

use crate::error::{fail, ReplayError, Result};
use crate::{ReplayOptions, Summary};
use navfuse_baseline::{
    compare_table, gnss_speed_series, read_speed_csv, run_accel_baseline, run_speed_baseline,
    trajectory_track, AccelBaselineResult, BaselineError, SeedKfConfig, SpeedBaselineResult,
};
use navfuse_core::{GnssSample, ImuSample, Window};
use navfuse_io::csvfmt::{self, RateHold};
use navfuse_io::{kfgins, ReadError, SkipLog, TextFormat, TrajectoryRow};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Output rate of the full-filter replay behind `compare` (Hz).
pub const COMPARE_OUT_RATE_HZ: f64 = 10.0;

/// What `navfuse baseline` is asked (the seed filter settings: the file, then the values
/// given one by one over it).
#[derive(Debug, Clone, Default)]
pub struct BaselineOptions {
    pub seed_config: Option<PathBuf>,
    pub process_noise_var: Option<f64>,
    pub measurement_noise_var: Option<f64>,
    pub initial_state_var: Option<f64>,
    /// Speed CSV (`t_s,speed_mps`): the speed filter.
    pub speed: Option<PathBuf>,
    /// IMU file: the accelerometer filter per body axis.
    pub imu: Option<PathBuf>,
    /// GNSS file with velocity: the speed filter on its horizontal speed.
    pub gnss: Option<PathBuf>,
    pub format: Option<TextFormat>,
    /// GNSS epochs dropped (the speed filter predicts through; the full filter coasts).
    pub gnss_outage: Vec<Window>,
    /// Both seed filters and the full filter (`config`) against `reference`.
    pub compare: bool,
    pub config: Option<PathBuf>,
    pub reference: Option<PathBuf>,
}

/// Unreadable lines of each input read.
type Skipped = Vec<(PathBuf, SkipLog)>;

/// A seed filter's error on the input `path`.
fn baseline_error(path: &Path) -> impl FnOnce(BaselineError) -> ReplayError + '_ {
    move |source| ReplayError::Baseline {
        what: path.display().to_string(),
        source,
    }
}

/// The full filter's replay (the same as `navfuse replay --imu --gnss`).
fn run_full(o: &ReplayOptions) -> Result<Summary> {
    crate::replay(o)
}

/// What one baseline run produced.
#[derive(Debug)]
pub enum BaselineOutcome {
    Speed {
        source: PathBuf,
        result: SpeedBaselineResult,
    },
    Accel {
        source: PathBuf,
        result: AccelBaselineResult,
    },
    Compare(Box<Comparison>),
}

/// What `--compare` ran and its table.
#[derive(Debug)]
pub struct Comparison {
    pub imu: PathBuf,
    pub gnss: PathBuf,
    pub truth: PathBuf,
    pub config: PathBuf,
    pub gnss_outage: Vec<Window>,
    /// GNSS epochs with a velocity, and how many of them the outages removed.
    pub gnss_speed_epochs: usize,
    pub gnss_speed_removed: usize,
    pub accel: AccelBaselineResult,
    pub speed: SpeedBaselineResult,
    /// The full filter's replay (its summary), error states and solution rows.
    pub full: Summary,
    pub full_states: usize,
    pub full_rows: usize,
    pub truth_rows: usize,
    /// The [`compare_table`] text.
    pub table: String,
}

/// Resolve the settings: the config file (if any), then the flags.
pub fn resolve_config(args: &BaselineOptions) -> Result<SeedKfConfig> {
    let mut cfg = match &args.seed_config {
        Some(path) => SeedKfConfig::load(path)?,
        None => SeedKfConfig::default(),
    };
    if let Some(v) = args.process_noise_var {
        cfg.process_noise_var = v;
    }
    if let Some(v) = args.measurement_noise_var {
        cfg.measurement_noise_var = v;
    }
    if let Some(v) = args.initial_state_var {
        cfg.initial_state_var = v;
    }
    cfg.validate("command line")?;
    Ok(cfg)
}

/// What a baseline run produced, and the lines of its inputs that could not be read.
pub struct Baseline {
    pub outcome: BaselineOutcome,
    pub skipped: Vec<(PathBuf, SkipLog)>,
}

/// Run the seed filter on the input chosen (or, with `compare`, the comparison).
pub fn run(args: &BaselineOptions) -> Result<Baseline> {
    let mut skipped = Vec::new();
    let outcome = run_seed_kf(args, &mut skipped)?;
    skipped.retain(|(_, log)| log.count > 0);
    Ok(Baseline { outcome, skipped })
}

fn run_seed_kf(args: &BaselineOptions, skipped: &mut Skipped) -> Result<BaselineOutcome> {
    if !args.compare && args.imu.is_some() && args.gnss.is_some() {
        fail!(
            Options,
            "give one of --speed, --imu or --gnss (--imu and --gnss together need --compare)"
        );
    }
    let cfg = resolve_config(args)?;
    if args.compare {
        return run_compare(args, &cfg, skipped).map(|c| BaselineOutcome::Compare(Box::new(c)));
    }
    if let Some(path) = &args.speed {
        let speeds = read_speed_csv(path)?;
        let result = run_speed_baseline(&speeds, &cfg).map_err(baseline_error(path))?;
        return Ok(BaselineOutcome::Speed {
            source: path.clone(),
            result,
        });
    }
    if let Some(path) = &args.gnss {
        let (result, _, _) = run_gnss_speed(path, args.format, &args.gnss_outage, &cfg, skipped)?;
        return Ok(BaselineOutcome::Speed {
            source: path.clone(),
            result,
        });
    }
    if let Some(path) = &args.imu {
        let result = run_imu(path, args.format, &cfg, skipped)?;
        return Ok(BaselineOutcome::Accel {
            source: path.clone(),
            result,
        });
    }
    fail!(Options, "give one of --speed, --imu or --gnss")
}

/// The speed filter on a GNSS file's horizontal speed, epochs inside `outages` removed (the
/// filter predicts through them). Returns the run, the epochs with a velocity, and how many of
/// those the outages removed.
fn run_gnss_speed(
    path: &Path,
    format: Option<TextFormat>,
    outages: &[Window],
    cfg: &SeedKfConfig,
    skipped: &mut Skipped,
) -> Result<(SpeedBaselineResult, usize, usize)> {
    let gnss = read_gnss(path, format, skipped)?;
    let all = gnss_speed_series(&gnss);
    if all.is_empty() {
        fail!(
            Input,
            "{}: no GNSS epoch carries a velocity ({} epochs read); the speed baseline \
             needs vel_n, vel_e columns (CSV) or the 13-column KF-GINS layout",
            path.display(),
            gnss.len()
        );
    }
    let speeds: Vec<(f64, f64)> = all
        .iter()
        .copied()
        .filter(|&(t, _)| !outages.iter().any(|w| w.contains(t)))
        .collect();
    if speeds.is_empty() {
        fail!(
            Options,
            "{}: --gnss-outage removes all {} GNSS epochs with a velocity",
            path.display(),
            all.len()
        );
    }
    let result = run_speed_baseline(&speeds, cfg).map_err(baseline_error(path))?;
    Ok((result, all.len(), all.len() - speeds.len()))
}

fn run_compare(
    args: &BaselineOptions,
    cfg: &SeedKfConfig,
    skipped: &mut Skipped,
) -> Result<Comparison> {
    // clap enforces these with --compare; checked again for callers building the args in code.
    let (Some(imu), Some(gnss), Some(truth), Some(config)) =
        (&args.imu, &args.gnss, &args.reference, &args.config)
    else {
        fail!(
            Options,
            "--compare needs --config, --imu, --gnss and --reference"
        );
    };
    let accel = run_imu(imu, args.format, cfg, skipped)?;
    let (speed, gnss_speed_epochs, gnss_speed_removed) =
        run_gnss_speed(gnss, args.format, &args.gnss_outage, cfg, skipped)?;

    let replay_args = ReplayOptions {
        config: Some(config.clone()),
        imu: Some(imu.clone()),
        gnss: Some(gnss.clone()),
        format: args.format,
        out_rate: Some(COMPARE_OUT_RATE_HZ),
        gnss_outage: args.gnss_outage.clone(),
        keep_rows: true,
        ..ReplayOptions::default()
    };
    let mut full = run_full(&replay_args).map_err(|e| ReplayError::FullFilter {
        config: config.clone(),
        source: Box::new(e),
    })?;
    let solution: Vec<TrajectoryRow> = std::mem::take(&mut full.kept)
        .iter()
        .map(TrajectoryRow::from_solution)
        .collect();
    let reference = navfuse_report::score::read_reference(truth, None)?;

    let full_track = trajectory_track(&solution);
    let truth_track = trajectory_track(&reference);
    let accel_track = accel.track();
    let speed_track = speed.track();
    let table = compare_table(
        &[
            ("seed-accel", &accel_track),
            ("seed-speed", &speed_track),
            ("full", &full_track),
        ],
        &truth_track,
    )
    .map_err(|source| ReplayError::Baseline {
        what: "compare".into(),
        source,
    })?;
    Ok(Comparison {
        imu: imu.clone(),
        gnss: gnss.clone(),
        truth: truth.clone(),
        config: config.clone(),
        gnss_outage: args.gnss_outage.clone(),
        gnss_speed_epochs,
        gnss_speed_removed,
        accel,
        speed,
        full_states: full.states,
        full_rows: solution.len(),
        truth_rows: reference.len(),
        table,
        full,
    })
}

/// Print the summary; `distance_m:` is the line scripts look for.
pub fn print(o: &BaselineOutcome, out: &mut impl Write) -> std::io::Result<()> {
    match o {
        BaselineOutcome::Speed { source, result } => {
            let first = &result.series[0];
            let last = result.last();
            writeln!(out, "method: seed-kf speed (2-state [distance, speed])")?;
            writeln!(out, "input: {}", source.display())?;
            writeln!(out, "epochs: {}", result.series.len())?;
            writeln!(
                out,
                "time_span_s: {:.3} .. {:.3} ({:.3})",
                first.t_s,
                last.t_s,
                last.t_s - first.t_s
            )?;
            writeln!(out, "distance_m: {:.3}", result.distance_m())?;
            writeln!(out, "final_speed_mps: {:.3}", result.final_speed_mps())?;
            writeln!(out, "distance_std_m: {:.3}", last.distance_std_m)
        }
        BaselineOutcome::Accel { source, result } => {
            let last = result.last();
            let c = result.calibration_f_b_mps2;
            let d = last.dist_b_m;
            let v = last.vel_b_mps;
            writeln!(
                out,
                "method: seed-kf accel (3-state [distance, velocity, acceleration] per body axis)"
            )?;
            writeln!(out, "input: {}", source.display())?;
            writeln!(
                out,
                "imu_samples: {} used, {} skipped (zero-length interval or non-finite)",
                result.samples_used, result.samples_skipped
            )?;
            writeln!(
                out,
                "time_span_s: {:.3} .. {:.3} ({:.3})",
                result.t0_s,
                last.t_s,
                last.t_s - result.t0_s
            )?;
            writeln!(
                out,
                "calibration_mean_f_b_mps2: {:.6} {:.6} {:.6}",
                c.x, c.y, c.z
            )?;
            writeln!(out, "distance_x_m: {:.3}", d.x)?;
            writeln!(out, "distance_y_m: {:.3}", d.y)?;
            writeln!(out, "distance_z_m: {:.3}", d.z)?;
            writeln!(out, "along_track_distance_m: {:.3}", result.along_track_m())?;
            writeln!(
                out,
                "final_velocity_b_mps: {:.3} {:.3} {:.3}",
                v.x, v.y, v.z
            )
        }
        BaselineOutcome::Compare(c) => print_comparison(c, out),
    }
}

fn print_comparison(c: &Comparison, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(
        out,
        "method: seed-kf compare (seed accel and seed speed filters vs the full filter vs truth)"
    )?;
    writeln!(
        out,
        "seed-accel: {} ({} samples; along-track = body-x distance of the 3-state filter on \
         mean-removed specific force)",
        c.imu.display(),
        c.accel.samples_used
    )?;
    writeln!(
        out,
        "seed-speed: {} ({} of {} epochs with velocity; distance state of the 2-state filter on \
         horizontal GNSS speed)",
        c.gnss.display(),
        c.gnss_speed_epochs - c.gnss_speed_removed,
        c.gnss_speed_epochs
    )?;
    writeln!(
        out,
        "full: {} ({} error states, {} rows at {} Hz; along-track = cumulative horizontal \
         distance between consecutive positions)",
        c.config.display(),
        c.full_states,
        c.full_rows,
        COMPARE_OUT_RATE_HZ
    )?;
    writeln!(
        out,
        "truth: {} ({} rows; along-track as for full)",
        c.truth.display(),
        c.truth_rows
    )?;
    if c.gnss_outage.is_empty() {
        writeln!(out, "gnss_outages: none")?;
    } else {
        let w: Vec<String> = c
            .gnss_outage
            .iter()
            .map(|w| format!("{}:{}", w.start, w.duration))
            .collect();
        writeln!(
            out,
            "gnss_outages: {} ({} speed epochs removed; the seed speed filter predicts through, \
             the full filter coasts)",
            w.join(" "),
            c.gnss_speed_removed
        )?;
    }
    write!(out, "{}", c.table)
}

fn read_gnss(
    path: &Path,
    format: Option<TextFormat>,
    skipped: &mut Skipped,
) -> Result<Vec<GnssSample>> {
    let format = match format {
        Some(f) => f,
        None => TextFormat::detect(path)?,
    };
    let (gnss, skips) = match format {
        TextFormat::KfGins => kfgins::read_gnss(path)?,
        TextFormat::Csv => csvfmt::read_gnss(path)?,
    };
    skipped.push((path.to_path_buf(), skips));
    Ok(gnss)
}

fn run_imu(
    path: &Path,
    format: Option<TextFormat>,
    cfg: &SeedKfConfig,
    skipped: &mut Skipped,
) -> Result<AccelBaselineResult> {
    let format = match format {
        Some(f) => f,
        None => TextFormat::detect(path)?,
    };
    // The readers yield `Result`s; stop at the first error and report it after the run.
    let mut err: Option<ReadError> = None;
    let result = match format {
        TextFormat::KfGins => {
            let mut r = kfgins::ImuReader::open(path)?;
            let res = run_accel_baseline(ok_until_error(&mut r, &mut err), cfg);
            skipped.push((path.to_path_buf(), r.skipped.clone()));
            res
        }
        TextFormat::Csv => {
            let mut r = csvfmt::ImuCsvReader::open(path, RateHold::Forward)?;
            let res = run_accel_baseline(ok_until_error(&mut r, &mut err), cfg);
            skipped.push((path.to_path_buf(), r.skipped.clone()));
            res
        }
    };
    if let Some(e) = err {
        return Err(e.into());
    }
    result.map_err(baseline_error(path))
}

fn ok_until_error<'a>(
    it: impl Iterator<Item = Result<ImuSample, ReadError>> + 'a,
    err: &'a mut Option<ReadError>,
) -> impl Iterator<Item = ImuSample> + 'a {
    it.map_while(move |s| match s {
        Ok(s) => Some(s),
        Err(e) => {
            *err = Some(e);
            None
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seed_csv() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/gps_speed_1hz.csv")
    }

    fn speed(seed_config: Option<PathBuf>) -> BaselineOptions {
        BaselineOptions {
            speed: Some(seed_csv()),
            seed_config,
            ..BaselineOptions::default()
        }
    }

    #[test]
    fn speed_file_prints_distance_line() {
        let o = run(&speed(None)).expect("runs").outcome;
        let mut out = Vec::new();
        print(&o, &mut out).expect("print");
        let text = String::from_utf8(out).expect("utf8");
        let line = text
            .lines()
            .find(|l| l.starts_with("distance_m: "))
            .expect("distance line");
        let d: f64 = line["distance_m: ".len()..].parse().expect("number");
        assert!((d / 1364.1 - 1.0).abs() < 0.01, "{text}");
        assert!(
            text.lines().any(|l| l.starts_with("final_speed_mps: ")),
            "{text}"
        );
    }

    #[test]
    fn seed_config_file_is_read() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("seed.toml");
        std::fs::write(&path, "process_noise_var = 0.25\n").expect("write");
        let o = speed(Some(path.clone()));
        assert_eq!(resolve_config(&o).expect("valid").process_noise_var, 0.25);
        // A full-filter config is not a seed config: its tables are rejected by name.
        std::fs::write(&path, "[imu]\nrate_hz = 100\n").expect("write");
        let e = resolve_config(&o).err().expect("full config").to_string();
        assert!(e.contains("imu"), "{e}");
    }

    #[test]
    fn outages_remove_gnss_speed_epochs() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("gnss.csv");
        let mut text = String::from("t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d\n");
        for k in 0..=20 {
            text.push_str(&format!("{k}.0,45.0,7.0,100.0,3.0,4.0,0.0\n"));
        }
        std::fs::write(&path, text).expect("write");
        let outage = [Window {
            start: 5.0,
            duration: 10.0,
        }];
        let (r, all, removed) = run_gnss_speed(
            &path,
            None,
            &outage,
            &SeedKfConfig::default(),
            &mut Vec::new(),
        )
        .expect("runs");
        assert_eq!((all, removed), (21, 10));
        assert_eq!(r.series.len(), 11);
        // Constant 5 m/s: predicting through the gap keeps distance = speed * time.
        assert!((r.distance_m() - 100.0).abs() < 1e-9, "{}", r.distance_m());
        let everything = [Window {
            start: -1.0,
            duration: 100.0,
        }];
        assert!(run_gnss_speed(
            &path,
            None,
            &everything,
            &SeedKfConfig::default(),
            &mut Vec::new()
        )
        .is_err());
    }

    #[test]
    fn flags_override_and_are_validated() {
        let o = BaselineOptions {
            process_noise_var: Some(0.5),
            ..speed(None)
        };
        let c = resolve_config(&o).expect("valid");
        assert_eq!(c.process_noise_var, 0.5);
        assert_eq!(c.measurement_noise_var, 1.0);
        let o = BaselineOptions {
            measurement_noise_var: Some(0.0),
            ..speed(None)
        };
        let e = resolve_config(&o).err().expect("R = 0").to_string();
        assert!(e.contains("measurement_noise_var"), "{e}");
    }
}
