//! `navfuse baseline`: the founding study's 1-D Kalman filters on one input, for comparison
//! with the full filter (see the `navfuse-baseline` crate).

use crate::cli::InputFormat;
use anyhow::{bail, Context, Result};
use clap::{ArgGroup, Args, ValueEnum};
use navfuse_baseline::{
    gnss_speed_series, read_speed_csv, run_accel_baseline, run_speed_baseline, AccelBaselineResult,
    SeedKfConfig, SpeedBaselineResult,
};
use navfuse_core::{GnssSample, ImuSample};
use navfuse_io::csvfmt::{self, RateHold};
use navfuse_io::{kfgins, ReadError};
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BaselineMethod {
    /// The study's filters: 3-state [distance, velocity, acceleration] per body axis on
    /// mean-removed accelerometer data, or 2-state [distance, speed] on GNSS speed.
    SeedKf,
}

#[derive(Debug, Args)]
#[command(group(ArgGroup::new("input").required(true).args(["speed", "imu", "gnss"])))]
pub struct BaselineArgs {
    #[arg(long, value_enum, default_value_t = BaselineMethod::SeedKf)]
    pub method: BaselineMethod,
    /// Filter settings (TOML with only the keys process_noise_var, measurement_noise_var,
    /// initial_state_var; each optional). Flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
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
    #[arg(long)]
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
    /// Print the resolved filter settings to stderr first.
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
}

/// Run the command and print its summary to stdout.
pub fn baseline(args: &BaselineArgs) -> Result<()> {
    let outcome = run(args)?;
    print(&outcome, &mut std::io::stdout().lock())?;
    Ok(())
}

/// Resolve the settings: the config file (if any), then the flags.
pub fn resolve_config(args: &BaselineArgs) -> Result<SeedKfConfig> {
    let mut cfg = match &args.config {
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
    let cfg = resolve_config(args)?;
    if args.verbose {
        eprintln!(
            "seed-kf: Q = {} * I per step, R = {}, P0 = {} * I",
            cfg.process_noise_var, cfg.measurement_noise_var, cfg.initial_state_var
        );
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
        let gnss = read_gnss(path, args.format)?;
        let speeds = gnss_speed_series(&gnss);
        if speeds.is_empty() {
            bail!(
                "{}: no GNSS epoch carries a velocity ({} epochs read); the speed baseline \
                 needs vel_n, vel_e columns (CSV) or the 13-column KF-GINS layout",
                path.display(),
                gnss.len()
            );
        }
        let result =
            run_speed_baseline(&speeds, &cfg).with_context(|| format!("{}", path.display()))?;
        return Ok(BaselineOutcome::Speed {
            source: path.clone(),
            result,
        });
    }
    if let Some(path) = &args.imu {
        let result = run_imu(path, args.format, &cfg)?;
        return Ok(BaselineOutcome::Accel {
            source: path.clone(),
            result,
        });
    }
    bail!("give one of --speed, --imu or --gnss")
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
    }
}

/// CSV files start with a header row of names; KF-GINS text with a number.
fn detect_format(path: &Path) -> Result<InputFormat> {
    let mut lines = navfuse_io::text::Lines::open(path)?;
    while let Some((_, line)) = lines
        .next_line()
        .with_context(|| format!("reading {}", path.display()))?
    {
        let l = String::from_utf8_lossy(line);
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        return Ok(
            if l.chars().next().is_some_and(|c| c.is_ascii_alphabetic()) {
                InputFormat::Csv
            } else {
                InputFormat::KfGins
            },
        );
    }
    bail!("{}: the file is empty", path.display())
}

fn read_gnss(path: &Path, format: Option<InputFormat>) -> Result<Vec<GnssSample>> {
    let format = match format {
        Some(f) => f,
        None => detect_format(path)?,
    };
    let (gnss, skipped) = match format {
        InputFormat::KfGins => kfgins::read_gnss(path)?,
        InputFormat::Csv => csvfmt::read_gnss(path)?,
    };
    report_skips(path, &skipped);
    Ok(gnss)
}

fn run_imu(
    path: &Path,
    format: Option<InputFormat>,
    cfg: &SeedKfConfig,
) -> Result<AccelBaselineResult> {
    let format = match format {
        Some(f) => f,
        None => detect_format(path)?,
    };
    // The readers yield `Result`s; stop at the first error and report it after the run.
    let mut err: Option<ReadError> = None;
    let result = match format {
        InputFormat::KfGins => {
            let mut r = kfgins::ImuReader::open(path)?;
            let res = run_accel_baseline(ok_until_error(&mut r, &mut err), cfg);
            report_skips(path, &r.skipped);
            res
        }
        InputFormat::Csv => {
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
        assert!(Wrap::try_parse_from(["x", "--speed", "a.csv", "--format", "csv"]).is_err());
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
