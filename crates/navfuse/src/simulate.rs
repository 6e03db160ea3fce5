//! `navfuse simulate`: a seeded navfuse-sim run written as a data set that `navfuse replay`
//! and `navfuse evaluate` read directly.
//!
//! The output directory receives
//!
//! * `imu.csv` (or `imu.csv.gz` with `--gzip`), `gnss.csv` (unless `--no-gnss`) and
//!   `truth.csv` in the generic CSV layout of navfuse-sim's writers;
//! * `config.toml`: the sensor setup that matches the simulation. Its `[imu]` noise model is
//!   the simulated grade's (white noise and Gauss-Markov drift), its `[initial]` section is the
//!   truth at the first IMU row with the simulated grade's known constant bias as the bias
//!   estimate (what a factory calibration would give), and its `[gnss]` fallbacks are the
//!   simulated receiver's std.

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use nalgebra::Vector3;
use navfuse_core::units::{DEG, DEG_PER_H, DEG_PER_SQRT_H, MPS_PER_SQRT_H};
use navfuse_io::output::AtomicFile;
use navfuse_sim::{
    simulate as run_simulation, write_gnss_csv, write_imu_csv, write_truth_csv, BiasDrift,
    GnssConfig, ImuErrors, Scenario, SensorErrors, SimConfig, SimRun, TruthRow,
};
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Which trajectory to simulate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ScenarioKind {
    /// 60 s static, then repeating blocks of turns, a hill, an S-bend and a stop.
    Car,
    /// 30 s on the ground, a vertical climb, then banked turns, a climb and an orbit.
    Drone,
    /// At rest, level, heading north.
    Static,
    /// A stop-and-go car drawn from --seed: stops of 5-60 s, creeping at 1-5 cm/s, braking,
    /// turns, hills (navfuse-sim `Scenario::stop_and_go`).
    StopAndGo,
    /// A multirotor flight drawn from --seed: take-off after 5-40 s, turns, climbs, yaw
    /// excursions, hovers (navfuse-sim `Scenario::drone_seeded`).
    DroneSeeded,
    /// A calibration recording for `navfuse imu-cal`: 12 still poses of --pose-s (faces and
    /// half-way poses) with 3 s rotations between them, no GNSS; --duration-s is not used.
    /// Default grade: uncalibrated-mems.
    MultiPosition,
}

impl ScenarioKind {
    fn name(self) -> &'static str {
        match self {
            ScenarioKind::Car => "car",
            ScenarioKind::Drone => "drone",
            ScenarioKind::Static => "static",
            ScenarioKind::StopAndGo => "stop-and-go",
            ScenarioKind::DroneSeeded => "drone-seeded",
            ScenarioKind::MultiPosition => "multi-position",
        }
    }
}

/// Which IMU error preset to apply.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ImuGrade {
    /// Exact increments.
    ErrorFree,
    /// Consumer MEMS (navfuse-sim `ImuErrors::mems`).
    Mems,
    /// Tactical grade (navfuse-sim `ImuErrors::tactical`).
    Tactical,
    /// A MEMS unit never calibrated (navfuse-sim `ImuErrors::uncalibrated_mems`): the
    /// gnss-ins-sim low-accuracy MEMS noise with scale errors of 1%, misalignments of 0.5 deg
    /// and biases of 0.05 m/s^2 and 0.5 deg/s, signs from --unit-seed. The truth of those
    /// errors is written as imu_errors.toml (an [imu.calibration] section).
    UncalibratedMems,
    /// The same unit's noise with no deterministic error: what it reads once calibrated.
    CalibratedMems,
}

impl ImuGrade {
    fn name(self) -> &'static str {
        match self {
            ImuGrade::ErrorFree => "error-free",
            ImuGrade::Mems => "mems",
            ImuGrade::Tactical => "tactical",
            ImuGrade::UncalibratedMems => "uncalibrated-mems",
            ImuGrade::CalibratedMems => "calibrated-mems",
        }
    }
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Trajectory.
    #[arg(long, value_enum, default_value_t = ScenarioKind::Car)]
    pub scenario: ScenarioKind,
    /// Length of the simulation (s).
    #[arg(long, default_value_t = 240.0)]
    pub duration_s: f64,
    /// IMU sample rate (Hz).
    #[arg(long, default_value_t = 100.0)]
    pub imu_rate_hz: f64,
    /// GNSS epoch rate (Hz); must divide the IMU rate.
    #[arg(long, default_value_t = 1.0)]
    pub gnss_rate_hz: f64,
    /// Truth output rate (Hz); must divide the IMU rate.
    #[arg(long, default_value_t = 10.0)]
    pub truth_rate_hz: f64,
    /// IMU error preset (default: mems; uncalibrated-mems for the multi-position scenario).
    #[arg(long, value_enum)]
    pub imu_grade: Option<ImuGrade>,
    /// Which physical unit uncalibrated-mems simulates (the signs of its errors); the same
    /// unit seed in a calibration recording and a drive gives the same errors in both.
    #[arg(long, default_value_t = 1)]
    pub unit_seed: u64,
    /// Length of each still pose of the multi-position scenario (s).
    #[arg(long, default_value_t = 20.0)]
    pub pose_s: f64,
    /// Seed of every random draw (sensor noise, and the path of the seeded scenarios): the
    /// same arguments and seed give identical files.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// GNSS position noise std north, east, down (m).
    #[arg(long, value_delimiter = ',', value_name = "N,E,D", default_values_t = [1.5, 1.5, 3.0])]
    pub gnss_pos_std_m: Vec<f64>,
    /// GNSS velocity noise std north, east, down (m/s).
    #[arg(long, value_delimiter = ',', value_name = "N,E,D", default_values_t = [0.1, 0.1, 0.15])]
    pub gnss_vel_std_mps: Vec<f64>,
    /// Simulate GNSS position only.
    #[arg(long)]
    pub no_gnss_velocity: bool,
    /// Simulate no GNSS at all (no gnss.csv).
    #[arg(long, conflicts_with = "no_gnss_velocity")]
    pub no_gnss: bool,
    /// Also write odo.csv (wheel speed at the truth rate) with this scale error k
    /// (measured = (1 + k) true).
    #[arg(long, allow_negative_numbers = true)]
    pub odo_scale: Option<f64>,
    /// Wheel-speed noise std (m/s), with --odo-scale.
    #[arg(long, default_value_t = 0.02)]
    pub odo_std_mps: f64,
    /// Write the IMU as imu.csv.gz instead of imu.csv.
    #[arg(long)]
    pub gzip: bool,
    /// Output directory (created if missing; existing files of the same names are replaced).
    #[arg(long, alias = "out", value_name = "DIR")]
    pub out_dir: PathBuf,
    /// No `wrote FILE` lines (the global `-q/--quiet`).
    #[arg(skip)]
    pub quiet: bool,
}

impl SimulateArgs {
    /// The grade asked for, or the scenario's default.
    pub fn grade(&self) -> ImuGrade {
        self.imu_grade.unwrap_or(match self.scenario {
            ScenarioKind::MultiPosition => ImuGrade::UncalibratedMems,
            _ => ImuGrade::Mems,
        })
    }
}

fn vec3(v: &[f64], what: &str) -> Result<Vector3<f64>> {
    match v {
        [n, e, d] => Ok(Vector3::new(*n, *e, *d)),
        _ => bail!("{what} needs three values N,E,D, got {}", v.len()),
    }
}

/// Validated arguments as a simulator configuration.
fn sim_config(args: &SimulateArgs) -> Result<SimConfig> {
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        bail!(
            "--duration-s must be a positive number of seconds, got {}",
            args.duration_s
        );
    }
    let scenario = match args.scenario {
        ScenarioKind::Car => Scenario::car(args.duration_s),
        ScenarioKind::Drone => Scenario::drone(args.duration_s),
        ScenarioKind::Static => Scenario::static_(args.duration_s),
        ScenarioKind::StopAndGo => Scenario::stop_and_go(args.duration_s, args.seed),
        ScenarioKind::DroneSeeded => Scenario::drone_seeded(args.duration_s, args.seed),
        ScenarioKind::MultiPosition => {
            if !(args.pose_s.is_finite() && args.pose_s >= 5.0 && args.pose_s <= 3600.0) {
                bail!("--pose-s must be between 5 and 3600 s, got {}", args.pose_s);
            }
            Scenario::multi_position(args.pose_s, 3.0)
        }
    };
    let mut cfg = SimConfig::new(scenario);
    cfg.imu_rate_hz = args.imu_rate_hz;
    cfg.truth_rate_hz = args.truth_rate_hz;
    cfg.seed = args.seed;
    cfg.imu_errors = match args.grade() {
        ImuGrade::ErrorFree => ImuErrors::error_free(),
        ImuGrade::Mems => ImuErrors::mems(),
        ImuGrade::Tactical => ImuErrors::tactical(),
        ImuGrade::UncalibratedMems => ImuErrors::uncalibrated_mems(args.unit_seed),
        ImuGrade::CalibratedMems => ImuErrors::calibrated_mems(),
    };
    if !args.no_gnss && args.scenario != ScenarioKind::MultiPosition {
        let mut g = GnssConfig::new(
            args.gnss_rate_hz,
            vec3(&args.gnss_pos_std_m, "--gnss-pos-std-m")?,
        );
        if !args.no_gnss_velocity {
            g = g.with_velocity(vec3(&args.gnss_vel_std_mps, "--gnss-vel-std-mps")?);
        }
        cfg.gnss = Some(g);
    }
    Ok(cfg)
}

/// Write one output file atomically through `write`.
fn write_file(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = AtomicFile::create(path)?;
    let mut w = BufWriter::with_capacity(1 << 20, tmp.file()?);
    write(&mut w)
        .and_then(|()| w.flush())
        .with_context(|| format!("writing {}", path.display()))?;
    let file = w
        .into_inner()
        .map_err(|e| e.into_error())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(tmp.commit(file)?)
}

/// Run the simulation and write the data set into `args.out_dir`.
pub fn simulate(args: &SimulateArgs) -> Result<()> {
    let cfg = sim_config(args)?;
    let run = run_simulation(&cfg).context("invalid simulation settings")?;
    let dir = &args.out_dir;
    navfuse_io::output::create_out_dir(dir)?;

    let mut written = Vec::new();
    let imu_name = if args.gzip { "imu.csv.gz" } else { "imu.csv" };
    let imu_path = dir.join(imu_name);
    write_file(&imu_path, |w| {
        if args.gzip {
            let mut gz = flate2::write::GzEncoder::new(w, flate2::Compression::best());
            write_imu_csv(&mut gz, &run.imu)?;
            gz.finish().map(|_| ())
        } else {
            write_imu_csv(w, &run.imu)
        }
    })?;
    written.push(imu_path);
    if !run.gnss.is_empty() {
        let path = dir.join("gnss.csv");
        write_file(&path, |w| write_gnss_csv(w, &run.gnss))?;
        written.push(path);
    }
    if let Some(scale) = args.odo_scale {
        if !(scale.is_finite() && scale.abs() < 0.5) {
            bail!("--odo-scale must be a ratio between -0.5 and 0.5, got {scale}");
        }
        if !(args.odo_std_mps.is_finite() && args.odo_std_mps >= 0.0) {
            bail!(
                "--odo-std-mps must be a non-negative std, got {}",
                args.odo_std_mps
            );
        }
        let odo_cfg = navfuse_sim::OdoConfig {
            scale,
            std_mps: args.odo_std_mps,
        };
        let odo = navfuse_sim::wheel_speeds(&run.truth, &odo_cfg, args.seed);
        let path = dir.join("odo.csv");
        write_file(&path, |w| navfuse_sim::write_odo_csv(w, &odo))?;
        written.push(path);
    }
    let truth_path = dir.join("truth.csv");
    write_file(&truth_path, |w| write_truth_csv(w, &run.truth))?;
    written.push(truth_path);
    let config_path = dir.join("config.toml");
    let text = config_toml(args, &cfg, &run)?;
    write_file(&config_path, |w| w.write_all(text.as_bytes()))?;
    written.push(config_path);
    if args.grade() == ImuGrade::UncalibratedMems {
        let path = dir.join("imu_errors.toml");
        let e = &cfg.imu_errors;
        let text = navfuse_calib::snippet::calibration_toml(
            &e.accel.deterministic(),
            &e.gyro.deterministic(),
            None,
            &[
                format!(
                    "Truth of the simulated unit's errors (`navfuse simulate --imu-grade \
                     uncalibrated-mems --unit-seed {}`): the constant parts; the biases also",
                    args.unit_seed
                ),
                "drift (Gauss-Markov, 10 deg/h and 2e-4 m/s^2, 100 s: truth.csv has the total)."
                    .into(),
            ],
        );
        write_file(&path, |w| w.write_all(text.as_bytes()))?;
        written.push(path);
    }

    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "simulated {} for {} s, {} IMU, seed {}: {} IMU samples at {} Hz, {} GNSS epochs, {} truth rows",
        args.scenario.name(),
        num(cfg.scenario.duration_s),
        args.grade().name(),
        args.seed,
        run.imu.len(),
        cfg.imu_rate_hz,
        run.gnss.len(),
        run.truth.len()
    )?;
    for p in written.iter().filter(|_| !args.quiet) {
        let size = std::fs::metadata(p).map_or(0, |m| m.len());
        writeln!(out, "wrote {} ({size} bytes)", p.display())?;
    }
    Ok(())
}

/// A config number: 12 significant digits (so unit round trips print as `-7.0`, not
/// `-6.999999999999999`), always with a decimal point or exponent (a TOML float), never `-0.0`.
fn num(x: f64) -> String {
    let rounded: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    format!("{:?}", rounded + 0.0)
}

/// `[a, b, c]` of [`num`]s.
fn num3(v: &Vector3<f64>) -> String {
    format!("[{}, {}, {}]", num(v.x), num(v.y), num(v.z))
}

/// The one value of a per-axis parameter; the config format has one value per sensor triad.
fn isotropic(v: &Vector3<f64>, what: &str) -> Result<f64> {
    if v.x == v.y && v.y == v.z {
        Ok(v.x)
    } else {
        bail!("{what} differs between axes ({v}); the config has one value per triad")
    }
}

/// Floors for an error-free IMU, so that the filter's covariance stays well conditioned.
const GYRO_ARW_FLOOR_DEG_PER_SQRT_H: f64 = 1e-3;
const ACCEL_VRW_FLOOR_MPS_PER_SQRT_H: f64 = 1e-3;
const GYRO_BIAS_FLOOR_DPH: f64 = 1e-3;
const ACCEL_BIAS_FLOOR_MPS2: f64 = 1e-6;
/// Correlation time written when the simulated bias does not drift (s).
const NO_DRIFT_CORR_TIME_S: f64 = 3600.0;
/// Initial std written into `[initial]`: position (without GNSS; with GNSS its std), velocity
/// and attitude (roll, pitch, yaw). The initial state itself is the truth.
const INITIAL_POS_STD_M: Vector3<f64> = Vector3::new(1.0, 1.0, 1.0);
const INITIAL_VEL_STD_MPS: Vector3<f64> = Vector3::new(0.1, 0.1, 0.1);
const INITIAL_ATT_STD_DEG: Vector3<f64> = Vector3::new(0.5, 0.5, 2.0);

/// Bias drift of one triad as (std, correlation time) or (random-walk density) in SI.
enum DriftKeys {
    GaussMarkov { std: f64, tau_s: f64 },
    RandomWalk { density: f64 },
    None,
}

fn drift_keys(s: &SensorErrors, what: &str) -> Result<DriftKeys> {
    Ok(match &s.bias_drift {
        BiasDrift::GaussMarkov { std, tau_s } => DriftKeys::GaussMarkov {
            std: isotropic(std, what)?,
            tau_s: isotropic(tau_s, what)?,
        },
        BiasDrift::RandomWalk { density } => DriftKeys::RandomWalk {
            density: isotropic(density, what)?,
        },
        BiasDrift::None => DriftKeys::None,
    })
}

/// The navfuse-config TOML matching a simulation (keys as `navfuse_config::ConfigFile`).
fn config_toml(args: &SimulateArgs, cfg: &SimConfig, run: &SimRun) -> Result<String> {
    let e = &cfg.imu_errors;
    // A unit with deterministic errors (or its calibrated twin) gets a config that knows only
    // its noise: zero biases in [initial] and a turn-on uncertainty that covers them.
    let uncalibrated = matches!(
        args.grade(),
        ImuGrade::UncalibratedMems | ImuGrade::CalibratedMems
    );
    for (s, what) in [(&e.gyro, "gyro"), (&e.accel, "accel")] {
        if !uncalibrated
            && (s.bias_turn_on_std != Vector3::zeros()
                || s.scale_factor != Vector3::zeros()
                || s.scale_factor_std != Vector3::zeros())
        {
            bail!(
                "{what}: random turn-on bias and scale-factor errors have no config mapping here"
            );
        }
    }
    let Some(t0) = run.truth.first() else {
        bail!("the simulation produced no truth rows");
    };
    let first_imu_t = run.imu.first().map_or(t0.t_s, |s| s.t_s - s.dt_s);
    if (first_imu_t - t0.t_s).abs() > 1e-9 {
        bail!(
            "the first truth row ({} s) is not at the first IMU row ({first_imu_t} s)",
            t0.t_s
        );
    }
    let error_free = e.is_error_free();

    let mut t = String::new();
    let w = &mut t;
    header_comment(w, args, cfg, uncalibrated, error_free)?;
    imu_section(w, cfg, uncalibrated, error_free)?;
    initial_section(w, cfg, t0, first_imu_t, uncalibrated)?;
    if let Some(g) = &cfg.gnss {
        gnss_section(w, g)?;
    }
    Ok(t)
}

/// The comment that opens the config: the run it matches, and what it leaves out.
fn header_comment(
    w: &mut String,
    args: &SimulateArgs,
    cfg: &SimConfig,
    uncalibrated: bool,
    error_free: bool,
) -> Result<()> {
    writeln!(
        w,
        "# Sensor setup matching a navfuse-sim run (`navfuse simulate`): {} trajectory of {} s,",
        args.scenario.name(),
        num(cfg.scenario.duration_s)
    )?;
    writeln!(
        w,
        "# {} Hz {} IMU, seed {}.",
        num(cfg.imu_rate_hz),
        args.grade().name(),
        cfg.seed
    )?;
    if uncalibrated {
        writeln!(
            w,
            "# Noise only: the unit's biases, scale factors and misalignments are not in this file"
        )?;
        writeln!(
            w,
            "# (add the [imu.calibration] of `navfuse imu-cal`, or imu_errors.toml for the truth)."
        )?;
    }
    if error_free {
        writeln!(
            w,
            "# The IMU has no errors: the noise values are floors that keep the filter well conditioned."
        )?;
    }
    Ok(())
}

/// `[imu]`: the noise densities and the bias drift of the simulated unit, floored if it has
/// no errors; with the rate.
fn imu_section(
    w: &mut String,
    cfg: &SimConfig,
    uncalibrated: bool,
    error_free: bool,
) -> Result<()> {
    let e = &cfg.imu_errors;
    let floor = |v: f64, f: f64| if error_free { v.max(f) } else { v };
    writeln!(w)?;
    writeln!(w, "[imu]")?;
    let arw = isotropic(&e.gyro.random_walk, "gyro random walk")? / DEG_PER_SQRT_H;
    let vrw = isotropic(&e.accel.random_walk, "accel random walk")? / MPS_PER_SQRT_H;
    let arw = floor(arw, GYRO_ARW_FLOOR_DEG_PER_SQRT_H);
    let vrw = floor(vrw, ACCEL_VRW_FLOOR_MPS_PER_SQRT_H);
    writeln!(w, "gyro_arw_deg_per_sqrt_h = {}", num(arw))?;
    writeln!(w, "accel_vrw_mps_per_sqrt_h = {}", num(vrw))?;
    writeln!(
        w,
        "# In-run bias drift; the constant part is known (the biases in [initial])."
    )?;
    match drift_keys(&e.gyro, "gyro bias drift")? {
        DriftKeys::GaussMarkov { std, tau_s } => {
            let std = floor(std / DEG_PER_H, GYRO_BIAS_FLOOR_DPH);
            writeln!(w, "gyro_bias_std_dph = {}", num(std))?;
            writeln!(w, "gyro_bias_corr_time_s = {}", num(tau_s))?;
        }
        DriftKeys::RandomWalk { density } => {
            writeln!(w, "gyro_bias_std_dph = {}", num(GYRO_BIAS_FLOOR_DPH))?;
            let rw = density / (DEG_PER_H / 60.0);
            writeln!(w, "gyro_bias_rw_dph_per_sqrt_h = {}", num(rw))?;
        }
        DriftKeys::None => {
            writeln!(w, "gyro_bias_std_dph = {}", num(GYRO_BIAS_FLOOR_DPH))?;
            writeln!(w, "gyro_bias_corr_time_s = {}", num(NO_DRIFT_CORR_TIME_S))?;
        }
    }
    match drift_keys(&e.accel, "accel bias drift")? {
        DriftKeys::GaussMarkov { std, tau_s } => {
            let std = floor(std, ACCEL_BIAS_FLOOR_MPS2);
            writeln!(w, "accel_bias_std_mps2 = {}", num(std))?;
            writeln!(w, "accel_bias_corr_time_s = {}", num(tau_s))?;
        }
        DriftKeys::RandomWalk { density } => {
            writeln!(w, "accel_bias_std_mps2 = {}", num(ACCEL_BIAS_FLOOR_MPS2))?;
            writeln!(w, "accel_bias_rw_mps2_per_sqrt_h = {}", num(density * 60.0))?;
        }
        DriftKeys::None => {
            writeln!(w, "accel_bias_std_mps2 = {}", num(ACCEL_BIAS_FLOOR_MPS2))?;
            writeln!(w, "accel_bias_corr_time_s = {}", num(NO_DRIFT_CORR_TIME_S))?;
        }
    }
    if uncalibrated {
        writeln!(w, "gyro_bias_initial_std_dph = 2000.0")?;
        writeln!(w, "accel_bias_initial_std_mps2 = 0.1")?;
    }
    writeln!(w, "rate_hz = {}", num(cfg.imu_rate_hz))?;
    writeln!(w)?;
    Ok(())
}

/// `[initial]`: the truth at the first IMU row `t0` (at `first_imu_t`) and its uncertainty.
fn initial_section(
    w: &mut String,
    cfg: &SimConfig,
    t0: &TruthRow,
    first_imu_t: f64,
    uncalibrated: bool,
) -> Result<()> {
    let e = &cfg.imu_errors;
    writeln!(
        w,
        "# Truth at the first IMU row; biases at the simulated known constant part."
    )?;
    writeln!(w, "[initial]")?;
    writeln!(w, "time_s = {}", num(first_imu_t))?;
    writeln!(w, "lat_deg = {}", num(t0.lat_rad / DEG))?;
    writeln!(w, "lon_deg = {}", num(t0.lon_rad / DEG))?;
    writeln!(w, "height_m = {}", num(t0.height_m))?;
    writeln!(w, "vel_ned_mps = {}", num3(&t0.v_n))?;
    writeln!(w, "roll_deg = {}", num(t0.roll_rad / DEG))?;
    writeln!(w, "pitch_deg = {}", num(t0.pitch_rad / DEG))?;
    writeln!(w, "yaw_deg = {}", num(t0.yaw_rad / DEG))?;
    let pos_std = cfg.gnss.as_ref().map_or(INITIAL_POS_STD_M, |g| g.pos_std_m);
    writeln!(w, "pos_std_m = {}", num3(&pos_std))?;
    writeln!(w, "vel_std_mps = {}", num3(&INITIAL_VEL_STD_MPS))?;
    writeln!(w, "att_std_deg = {}", num3(&INITIAL_ATT_STD_DEG))?;
    if !uncalibrated {
        writeln!(w, "gyro_bias_dph = {}", num3(&(e.gyro.bias / DEG_PER_H)))?;
        writeln!(w, "accel_bias_mps2 = {}", num3(&e.accel.bias))?;
    }
    Ok(())
}

/// `[gnss]`: the lever arm and the fallback stds of the simulated receiver.
fn gnss_section(w: &mut String, g: &GnssConfig) -> Result<()> {
    writeln!(w)?;
    writeln!(
        w,
        "# Epochs carry their std in gnss.csv; these are the fallbacks."
    )?;
    writeln!(w, "[gnss]")?;
    writeln!(w, "lever_arm_m = {}", num3(&g.lever_arm_b))?;
    writeln!(w, "pos_std_m = {}", num3(&g.pos_std_m))?;
    match &g.vel_std_mps {
        Some(v) => {
            writeln!(w, "vel_std_mps = {}", num3(v))?;
            writeln!(w, "use_velocity = true")?;
        }
        None => writeln!(w, "use_velocity = false")?,
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_io::csvfmt::{self, RateHold};

    fn args(out: &Path) -> SimulateArgs {
        SimulateArgs {
            scenario: ScenarioKind::Car,
            duration_s: 20.0,
            imu_rate_hz: 100.0,
            gnss_rate_hz: 1.0,
            truth_rate_hz: 10.0,
            imu_grade: Some(ImuGrade::Mems),
            unit_seed: 1,
            pose_s: 20.0,
            seed: 3,
            gnss_pos_std_m: vec![1.5, 1.5, 3.0],
            gnss_vel_std_mps: vec![0.1, 0.1, 0.15],
            no_gnss_velocity: false,
            no_gnss: false,
            gzip: true,
            odo_scale: None,
            odo_std_mps: 0.02,
            out_dir: out.to_path_buf(),
            quiet: true,
        }
    }

    #[test]
    fn writes_a_data_set_the_readers_and_the_config_loader_accept() {
        let dir = tempfile::tempdir().expect("temp dir");
        let a = args(dir.path());
        simulate(&a).expect("simulate");

        let imu: Vec<_> =
            csvfmt::ImuCsvReader::open(&dir.path().join("imu.csv.gz"), RateHold::Forward)
                .expect("open imu")
                .collect::<std::result::Result<_, _>>()
                .expect("read imu");
        // The reader's first sample only fixes the start time.
        assert_eq!(imu.len(), 2000);
        assert_eq!(imu[0].t_s, 0.0);
        let (gnss, skipped) = csvfmt::read_gnss(&dir.path().join("gnss.csv")).expect("gnss");
        assert_eq!((gnss.len(), skipped.count), (21, 0));
        assert!(gnss.iter().all(|g| g.vel_n_mps.is_some()));
        let (truth, _) = csvfmt::read_truth(&dir.path().join("truth.csv")).expect("truth");
        assert_eq!(truth.len(), 201);

        let plan = navfuse_config::load(&dir.path().join("config.toml")).expect("config");
        let (t0, init) = plan.initial.expect("[initial]");
        assert_eq!(t0, Some(0.0));
        assert!((init.nav.lat_rad - truth[0].lat_rad).abs() < 1e-12);
        assert!((init.accel_bias - ImuErrors::mems().accel.bias).norm() < 1e-12);
    }

    #[test]
    fn same_seed_same_files() {
        let (d1, d2) = (
            tempfile::tempdir().expect("dir"),
            tempfile::tempdir().expect("dir"),
        );
        for d in [&d1, &d2] {
            let mut a = args(d.path());
            a.gzip = false;
            simulate(&a).expect("simulate");
        }
        for name in ["imu.csv", "gnss.csv", "truth.csv", "config.toml"] {
            let a = std::fs::read(d1.path().join(name)).expect("read");
            let b = std::fs::read(d2.path().join(name)).expect("read");
            assert!(a == b, "{name} differs between identical runs");
        }
    }

    /// The seeded scenarios take their path from --seed: the same seed gives the same truth,
    /// another seed another path.
    #[test]
    fn seeded_scenarios_follow_the_seed() {
        for scenario in [ScenarioKind::StopAndGo, ScenarioKind::DroneSeeded] {
            let dirs: Vec<_> = (0..3).map(|_| tempfile::tempdir().expect("dir")).collect();
            for (d, seed) in dirs.iter().zip([5, 5, 6]) {
                let mut a = args(d.path());
                a.scenario = scenario;
                a.duration_s = 60.0;
                a.seed = seed;
                a.gzip = false;
                simulate(&a).expect("simulate");
            }
            let truth = |i: usize| std::fs::read(dirs[i].path().join("truth.csv")).expect("read");
            assert!(truth(0) == truth(1), "{scenario:?}: same seed, other truth");
            assert!(truth(0) != truth(2), "{scenario:?}: other seed, same truth");
        }
    }

    #[test]
    fn error_free_static_config_loads() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut a = args(dir.path());
        a.scenario = ScenarioKind::Static;
        a.imu_grade = Some(ImuGrade::ErrorFree);
        a.no_gnss_velocity = true;
        a.gzip = false;
        simulate(&a).expect("simulate");
        navfuse_config::load(&dir.path().join("config.toml")).expect("config");
        let (gnss, _) = csvfmt::read_gnss(&dir.path().join("gnss.csv")).expect("gnss");
        assert!(gnss.iter().all(|g| g.vel_n_mps.is_none()));
    }

    #[test]
    fn rejects_a_gnss_rate_that_does_not_divide_the_imu_rate() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut a = args(dir.path());
        a.gnss_rate_hz = 3.0;
        let e = simulate(&a).expect_err("3 Hz does not divide 100 Hz");
        assert!(format!("{e:#}").contains("divide"), "{e:#}");
    }
}
