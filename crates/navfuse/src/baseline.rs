//! `navfuse baseline`: the founding study's 1-D Kalman filters on one input, for comparison
//! with the full filter (see the `navfuse-baseline` crate); with `--compare`, both seed filters
//! and the full filter side by side against a truth trajectory.

use crate::cli::{InputFormat, Window};
use anyhow::{bail, Context, Result};
use clap::{ArgGroup, Args, ValueEnum};
use navfuse_baseline::{
    compare_table, gnss_speed_series, read_speed_csv, run_accel_baseline, run_speed_baseline,
    trajectory_track, AccelBaselineResult, SeedKfConfig, SpeedBaselineResult,
};
use navfuse_core::{GnssSample, ImuSample};
use navfuse_io::csvfmt::{self, RateHold};
use navfuse_io::TextFormat;
use navfuse_io::{kfgins, ReadError};
use navfuse_replay::ReplayOptions;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Output rate of the full-filter replay behind `--compare` (Hz).
pub const COMPARE_OUT_RATE_HZ: f64 = 10.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BaselineMethod {
    /// The study's filters: 3-state [distance, velocity, acceleration] per body axis on
    /// mean-removed accelerometer data, or 2-state [distance, speed] on GNSS speed.
    SeedKf,
}

#[derive(Debug, Args)]
#[command(group(ArgGroup::new("input").required(true).multiple(true).args(["speed", "imu", "gnss"])))]
pub struct BaselineArgs {
    #[arg(long, value_enum, default_value_t = BaselineMethod::SeedKf)]
    pub method: BaselineMethod,
    /// Seed filter settings (TOML with only the keys process_noise_var,
    /// measurement_noise_var, initial_state_var; each optional). Flags below override it.
    #[arg(long)]
    pub seed_config: Option<PathBuf>,
    /// q of Q = q * I, added once per prediction step (default 1e-3).
    #[arg(long)]
    pub process_noise_var: Option<f64>,
    /// R, the measurement variance (default 1, the study's R = I).
    #[arg(long)]
    pub measurement_noise_var: Option<f64>,
    /// p0 of P0 = p0 * I (default 1, the study's P0 = I).
    #[arg(long)]
    pub initial_state_var: Option<f64>,
    /// Speed CSV (header t_s,speed_mps): run the speed filter.
    #[arg(long, conflicts_with_all = ["imu", "gnss"])]
    pub speed: Option<PathBuf>,
    /// IMU file: run the accelerometer filter per body axis.
    #[arg(long)]
    pub imu: Option<PathBuf>,
    /// GNSS file with velocity: run the speed filter on its horizontal speed.
    #[arg(long)]
    pub gnss: Option<PathBuf>,
    /// Format of --imu / --gnss; guessed from the file contents when omitted.
    #[arg(long, value_enum, conflicts_with = "speed")]
    pub format: Option<InputFormat>,
    /// Drop GNSS epochs in [START, START+DURATION) (the speed filter predicts through them;
    /// with --compare the full filter coasts too); repeatable.
    #[arg(long = "gnss-outage", value_name = "START:DURATION", requires = "gnss")]
    pub gnss_outage: Vec<Window>,
    /// Run the seed accel filter on --imu, the seed speed filter on --gnss and the full filter
    /// (--config) on both, and print distance travelled and speed of each against --reference.
    #[arg(long, requires_all = ["config", "imu", "gnss", "reference"])]
    pub compare: bool,
    /// Full-filter sensor setup (TOML, as for `navfuse replay`); only with --compare. The seed
    /// filters' settings are --seed-config.
    #[arg(long, requires = "compare")]
    pub config: Option<PathBuf>,
    /// Reference (truth) trajectory (CSV with named columns or KF-GINS .nav, guessed); only
    /// with --compare.
    #[arg(long, alias = "truth", value_name = "FILE", requires = "compare")]
    pub reference: Option<PathBuf>,
    /// Print the resolved filter settings to stderr first (and, with --compare, the full
    /// filter's replay summary).
    #[arg(long, short)]
    pub verbose: bool,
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
    /// Error states of the full filter and its solution rows read back.
    pub full_states: usize,
    pub full_rows: usize,
    pub truth_rows: usize,
    /// The [`compare_table`] text.
    pub table: String,
}

/// Run the command and print its summary to stdout.
pub fn baseline(args: &BaselineArgs) -> Result<()> {
    let outcome = run(args)?;
    print(&outcome, &mut std::io::stdout().lock())?;
    Ok(())
}

/// Resolve the settings: the config file (if any), then the flags.
pub fn resolve_config(args: &BaselineArgs) -> Result<SeedKfConfig> {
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

/// Run the selected baseline without printing.
pub fn run(args: &BaselineArgs) -> Result<BaselineOutcome> {
    match args.method {
        BaselineMethod::SeedKf => run_seed_kf(args),
    }
}

fn run_seed_kf(args: &BaselineArgs) -> Result<BaselineOutcome> {
    if !args.compare && args.imu.is_some() && args.gnss.is_some() {
        bail!("give one of --speed, --imu or --gnss (--imu and --gnss together need --compare)");
    }
    let cfg = resolve_config(args)?;
    if args.verbose {
        eprintln!(
            "seed-kf: Q = {} * I per step, R = {}, P0 = {} * I",
            cfg.process_noise_var, cfg.measurement_noise_var, cfg.initial_state_var
        );
    }
    if args.compare {
        return run_compare(args, &cfg).map(|c| BaselineOutcome::Compare(Box::new(c)));
    }
    if let Some(path) = &args.speed {
        let speeds = read_speed_csv(path)?;
        let result =
            run_speed_baseline(&speeds, &cfg).with_context(|| format!("{}", path.display()))?;
        return Ok(BaselineOutcome::Speed {
            source: path.clone(),
            result,
        });
    }
    if let Some(path) = &args.gnss {
        let (result, _, _) =
            run_gnss_speed(path, args.format.map(Into::into), &args.gnss_outage, &cfg)?;
        return Ok(BaselineOutcome::Speed {
            source: path.clone(),
            result,
        });
    }
    if let Some(path) = &args.imu {
        let result = run_imu(path, args.format.map(Into::into), &cfg)?;
        return Ok(BaselineOutcome::Accel {
            source: path.clone(),
            result,
        });
    }
    bail!("give one of --speed, --imu or --gnss")
}

/// The speed filter on a GNSS file's horizontal speed, epochs inside `outages` removed (the
/// filter predicts through them). Returns the run, the epochs with a velocity, and how many of
/// those the outages removed.
fn run_gnss_speed(
    path: &Path,
    format: Option<TextFormat>,
    outages: &[Window],
    cfg: &SeedKfConfig,
) -> Result<(SpeedBaselineResult, usize, usize)> {
    let gnss = read_gnss(path, format)?;
    let all = gnss_speed_series(&gnss);
    if all.is_empty() {
        bail!(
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
        bail!(
            "{}: --gnss-outage removes all {} GNSS epochs with a velocity",
            path.display(),
            all.len()
        );
    }
    let result = run_speed_baseline(&speeds, cfg).with_context(|| format!("{}", path.display()))?;
    Ok((result, all.len(), all.len() - speeds.len()))
}

/// Removes the file when dropped (the full filter's temporary solution).
struct TempPath(PathBuf);

impl TempPath {
    /// A fresh name in the system temp directory: process id, time and a counter.
    fn new(stem: &str) -> Self {
        static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        TempPath(
            std::env::temp_dir().join(format!("{stem}-{}-{nanos}-{n}.csv", std::process::id())),
        )
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn run_compare(args: &BaselineArgs, cfg: &SeedKfConfig) -> Result<Comparison> {
    // clap enforces these with --compare; checked again for callers building the args in code.
    let (Some(imu), Some(gnss), Some(truth), Some(config)) =
        (&args.imu, &args.gnss, &args.reference, &args.config)
    else {
        bail!("--compare needs --config, --imu, --gnss and --reference");
    };
    let accel = run_imu(imu, args.format.map(Into::into), cfg)?;
    let (speed, gnss_speed_epochs, gnss_speed_removed) =
        run_gnss_speed(gnss, args.format.map(Into::into), &args.gnss_outage, cfg)?;

    let out = TempPath::new("navfuse-baseline-compare");
    let replay_args = ReplayOptions {
        config: Some(config.clone()),
        imu: Some(imu.clone()),
        gnss: Some(gnss.clone()),
        format: args.format.map(Into::into),
        out_rate: Some(COMPARE_OUT_RATE_HZ),
        gnss_outage: args.gnss_outage.clone(),
        ..ReplayOptions::quiet_to(out.0.clone())
    };
    let summary = navfuse_replay::replay(&replay_args)
        .with_context(|| format!("full filter ({})", config.display()))?;
    if args.verbose {
        eprintln!("full filter:");
        summary.print(&mut std::io::stderr().lock())?;
    } else {
        for e in &summary.events {
            eprintln!("full filter warning: {}", e.what);
        }
    }
    let (solution, _) = navfuse_io::solution::read(&out.0)
        .with_context(|| "reading back the full filter's solution")?;
    drop(out);
    let reference = crate::evaluate::read_reference(truth, None)?;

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
    )?;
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
        full_states: summary.states,
        full_rows: solution.len(),
        truth_rows: reference.len(),
        table,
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

fn read_gnss(path: &Path, format: Option<TextFormat>) -> Result<Vec<GnssSample>> {
    let format = match format {
        Some(f) => f,
        None => TextFormat::detect(path)?,
    };
    let (gnss, skipped) = match format {
        TextFormat::KfGins => kfgins::read_gnss(path)?,
        TextFormat::Csv => csvfmt::read_gnss(path)?,
    };
    report_skips(path, &skipped);
    Ok(gnss)
}

fn run_imu(
    path: &Path,
    format: Option<TextFormat>,
    cfg: &SeedKfConfig,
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
            report_skips(path, &r.skipped);
            res
        }
        TextFormat::Csv => {
            let mut r = csvfmt::ImuCsvReader::open(path, RateHold::Forward)?;
            let res = run_accel_baseline(ok_until_error(&mut r, &mut err), cfg);
            report_skips(path, &r.skipped);
            res
        }
    };
    if let Some(e) = err {
        return Err(e.into());
    }
    result.with_context(|| format!("{}", path.display()))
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

fn report_skips(path: &Path, log: &navfuse_io::SkipLog) {
    if log.count > 0 {
        eprintln!("skipped lines in {}: {}", path.display(), log.count);
        for l in &log.first {
            eprintln!("  {l}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Wrap {
        #[command(flatten)]
        args: BaselineArgs,
    }

    fn seed_csv() -> String {
        format!(
            "{}/../../data/gps_speed_1hz.csv",
            env!("CARGO_MANIFEST_DIR")
        )
    }

    #[test]
    fn speed_file_prints_distance_line() {
        let w = Wrap::try_parse_from(["x", "--method", "seed-kf", "--speed", &seed_csv()])
            .expect("args");
        let o = run(&w.args).expect("runs");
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
    fn inputs_are_exclusive_and_required() {
        assert!(Wrap::try_parse_from(["x"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--speed", "a.csv", "--imu", "b.txt"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--speed", "a.csv", "--gnss", "b.txt"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--speed", "a.csv", "--format", "csv"]).is_err());
        // --imu with --gnss parses (for --compare) but runs only with --compare.
        let w = Wrap::try_parse_from(["x", "--imu", "a.csv", "--gnss", "b.csv"]).expect("args");
        let e = run(&w.args).expect_err("both inputs").to_string();
        assert!(e.contains("--compare"), "{e}");
    }

    #[test]
    fn compare_needs_its_inputs_and_config_is_the_full_filters() {
        let full = [
            "x",
            "--compare",
            "--config",
            "f.toml",
            "--imu",
            "i.csv",
            "--gnss",
            "g.csv",
            "--truth",
            "t.csv",
            "--gnss-outage",
            "200:30",
        ];
        let w = Wrap::try_parse_from(full).expect("args");
        assert!(w.args.compare);
        assert_eq!(w.args.config.as_deref(), Some(Path::new("f.toml")));
        assert_eq!(w.args.seed_config, None);
        assert_eq!(
            w.args.gnss_outage,
            [Window {
                start: 200.0,
                duration: 30.0
            }]
        );
        // Each of --config, --imu, --gnss, --reference (here by its old name --truth) is required
        // with --compare.
        for drop in [2, 4, 6, 8] {
            let args: Vec<&str> = full
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != drop && i != drop + 1)
                .map(|(_, a)| *a)
                .collect();
            assert!(Wrap::try_parse_from(&args).is_err(), "{args:?}");
        }
        // --config and --reference belong to --compare; the seed settings are --seed-config.
        assert!(Wrap::try_parse_from(["x", "--speed", "a.csv", "--config", "s.toml"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--imu", "a.csv", "--truth", "t.csv"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--imu", "a.csv", "--gnss-outage", "1:2"]).is_err());
        let w = Wrap::try_parse_from(["x", "--speed", "a.csv", "--seed-config", "s.toml"])
            .expect("args");
        assert_eq!(w.args.seed_config.as_deref(), Some(Path::new("s.toml")));
    }

    #[test]
    fn seed_config_file_is_read() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("seed.toml");
        std::fs::write(&path, "process_noise_var = 0.25\n").expect("write");
        let p = path.to_str().expect("utf8 path");
        let w = Wrap::try_parse_from(["x", "--speed", "a.csv", "--seed-config", p]).expect("args");
        assert_eq!(
            resolve_config(&w.args).expect("valid").process_noise_var,
            0.25
        );
        // A full-filter config is not a seed config: its tables are rejected by name.
        std::fs::write(&path, "[imu]\nrate_hz = 100\n").expect("write");
        let e = resolve_config(&w.args)
            .expect_err("full config")
            .to_string();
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
        let (r, all, removed) =
            run_gnss_speed(&path, None, &outage, &SeedKfConfig::default()).expect("runs");
        assert_eq!((all, removed), (21, 10));
        assert_eq!(r.series.len(), 11);
        // Constant 5 m/s: predicting through the gap keeps distance = speed * time.
        assert!((r.distance_m() - 100.0).abs() < 1e-9, "{}", r.distance_m());
        let everything = [Window {
            start: -1.0,
            duration: 100.0,
        }];
        assert!(run_gnss_speed(&path, None, &everything, &SeedKfConfig::default()).is_err());
    }

    #[test]
    fn flags_override_and_are_validated() {
        let w = Wrap::try_parse_from(["x", "--speed", "a.csv", "--process-noise-var", "0.5"])
            .expect("args");
        let c = resolve_config(&w.args).expect("valid");
        assert_eq!(c.process_noise_var, 0.5);
        assert_eq!(c.measurement_noise_var, 1.0);
        let w = Wrap::try_parse_from(["x", "--speed", "a.csv", "--measurement-noise-var", "0"])
            .expect("args");
        let e = resolve_config(&w.args).expect_err("R = 0").to_string();
        assert!(e.contains("measurement_noise_var"), "{e}");
    }
}
