//! `navfuse simulate`: a seeded navfuse-sim run written as a data set that `navfuse replay`
//! and `navfuse evaluate` read directly. The arguments are checked and turned into
//! [`navfuse_sim::dataset::DataSetOptions`]; the simulation, the files and the matching
//! `config.toml` are navfuse-sim's ([`navfuse_sim::dataset`], [`navfuse_sim::config_toml`]).

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use nalgebra::Vector3;
use navfuse_sim::config_toml::config_float;
use navfuse_sim::dataset::{self, DataSetOptions};
use std::io::Write;
use std::path::PathBuf;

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

impl From<ScenarioKind> for dataset::ScenarioKind {
    fn from(k: ScenarioKind) -> Self {
        match k {
            ScenarioKind::Car => dataset::ScenarioKind::Car,
            ScenarioKind::Drone => dataset::ScenarioKind::Drone,
            ScenarioKind::Static => dataset::ScenarioKind::Static,
            ScenarioKind::StopAndGo => dataset::ScenarioKind::StopAndGo,
            ScenarioKind::DroneSeeded => dataset::ScenarioKind::DroneSeeded,
            ScenarioKind::MultiPosition => dataset::ScenarioKind::MultiPosition,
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

impl From<ImuGrade> for dataset::ImuGrade {
    fn from(g: ImuGrade) -> Self {
        match g {
            ImuGrade::ErrorFree => dataset::ImuGrade::ErrorFree,
            ImuGrade::Mems => dataset::ImuGrade::Mems,
            ImuGrade::Tactical => dataset::ImuGrade::Tactical,
            ImuGrade::UncalibratedMems => dataset::ImuGrade::UncalibratedMems,
            ImuGrade::CalibratedMems => dataset::ImuGrade::CalibratedMems,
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

/// Validated arguments as the data set's options.
pub fn options(args: &SimulateArgs) -> Result<DataSetOptions> {
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        bail!(
            "--duration-s must be a positive number of seconds, got {}",
            args.duration_s
        );
    }
    let multi_position = args.scenario == ScenarioKind::MultiPosition;
    if multi_position && !(args.pose_s.is_finite() && args.pose_s >= 5.0 && args.pose_s <= 3600.0) {
        bail!("--pose-s must be between 5 and 3600 s, got {}", args.pose_s);
    }
    let gnss = !args.no_gnss && !multi_position;
    let gnss_pos_std_m = match gnss {
        true => Some(vec3(&args.gnss_pos_std_m, "--gnss-pos-std-m")?),
        false => None,
    };
    let gnss_vel_std_mps = match gnss && !args.no_gnss_velocity {
        true => Some(vec3(&args.gnss_vel_std_mps, "--gnss-vel-std-mps")?),
        false => None,
    };
    let odo = match args.odo_scale {
        Some(scale) if !(scale.is_finite() && scale.abs() < 0.5) => {
            bail!("--odo-scale must be a ratio between -0.5 and 0.5, got {scale}")
        }
        Some(_) if !(args.odo_std_mps.is_finite() && args.odo_std_mps >= 0.0) => bail!(
            "--odo-std-mps must be a non-negative std, got {}",
            args.odo_std_mps
        ),
        Some(scale) => Some(navfuse_sim::OdoConfig {
            scale,
            std_mps: args.odo_std_mps,
        }),
        None => None,
    };
    Ok(DataSetOptions {
        scenario: args.scenario.into(),
        duration_s: args.duration_s,
        imu_rate_hz: args.imu_rate_hz,
        gnss_rate_hz: args.gnss_rate_hz,
        truth_rate_hz: args.truth_rate_hz,
        grade: args.grade().into(),
        unit_seed: args.unit_seed,
        pose_s: args.pose_s,
        seed: args.seed,
        gnss_pos_std_m,
        gnss_vel_std_mps,
        odo,
        gzip: args.gzip,
    })
}

/// Run the simulation, write the data set into `args.out_dir`, and say what was written.
pub fn simulate(args: &SimulateArgs) -> Result<()> {
    let o = options(args)?;
    let d = dataset::write_data_set(&o, &args.out_dir)?;
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "simulated {} for {:?} s, {} IMU, seed {}: {} IMU samples at {} Hz, {} GNSS epochs, {} truth rows",
        o.scenario.name(),
        config_float(d.duration_s),
        o.grade.name(),
        o.seed,
        d.imu_samples,
        o.imu_rate_hz,
        d.gnss_epochs,
        d.truth_rows
    )?;
    for (p, size) in d.files.iter().filter(|_| !args.quiet) {
        writeln!(out, "wrote {} ({size} bytes)", p.display())?;
    }
    Ok(())
}
