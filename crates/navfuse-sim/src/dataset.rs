//! A seeded simulation written as a data set that `navfuse replay` and `navfuse evaluate`
//! read directly (the work of `navfuse simulate`).
//!
//! The output directory receives
//!
//! * `imu.csv` (or `imu.csv.gz`), `gnss.csv` (when the run has GNSS), `odo.csv` (with a
//!   wheel-speed setup) and `truth.csv` in the generic CSV layout of [`crate::csv`];
//! * `config.toml`: the sensor setup that matches the simulation ([`crate::config_toml`]);
//! * `imu_errors.toml` for the uncalibrated grade: the truth of the unit's deterministic
//!   errors as an `[imu.calibration]` section.

use crate::{
    simulate, write_gnss_csv, write_imu_csv, write_truth_csv, GnssConfig, ImuErrors, OdoConfig,
    Scenario, SimConfig, SimError,
};
use nalgebra::Vector3;
use navfuse_io::output::{AtomicFile, OutputError};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Which trajectory to simulate (see the binary's `--scenario` help for each).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScenarioKind {
    Car,
    Drone,
    Static,
    StopAndGo,
    DroneSeeded,
    MultiPosition,
}

impl ScenarioKind {
    pub const ALL: [ScenarioKind; 6] = [
        ScenarioKind::Car,
        ScenarioKind::Drone,
        ScenarioKind::Static,
        ScenarioKind::StopAndGo,
        ScenarioKind::DroneSeeded,
        ScenarioKind::MultiPosition,
    ];

    /// The name the command line uses for it.
    pub fn name(self) -> &'static str {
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

/// Which IMU error preset to apply ([`ImuErrors`]' presets).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImuGrade {
    ErrorFree,
    Mems,
    Tactical,
    UncalibratedMems,
    CalibratedMems,
}

impl ImuGrade {
    pub const ALL: [ImuGrade; 5] = [
        ImuGrade::ErrorFree,
        ImuGrade::Mems,
        ImuGrade::Tactical,
        ImuGrade::UncalibratedMems,
        ImuGrade::CalibratedMems,
    ];

    /// The name the command line uses for it.
    pub fn name(self) -> &'static str {
        match self {
            ImuGrade::ErrorFree => "error-free",
            ImuGrade::Mems => "mems",
            ImuGrade::Tactical => "tactical",
            ImuGrade::UncalibratedMems => "uncalibrated-mems",
            ImuGrade::CalibratedMems => "calibrated-mems",
        }
    }

    /// A unit with deterministic errors, or its calibrated twin: its config knows only its
    /// noise.
    pub fn is_uncalibrated(self) -> bool {
        matches!(self, ImuGrade::UncalibratedMems | ImuGrade::CalibratedMems)
    }
}

/// Everything a data set is made from, validated by the caller for ranges it names by flag.
#[derive(Clone, Debug)]
pub struct DataSetOptions {
    pub scenario: ScenarioKind,
    /// Length of the run (s); not used by the multi-position scenario.
    pub duration_s: f64,
    pub imu_rate_hz: f64,
    pub gnss_rate_hz: f64,
    pub truth_rate_hz: f64,
    pub grade: ImuGrade,
    /// Which physical unit the uncalibrated grade simulates.
    pub unit_seed: u64,
    /// Length of each still pose of the multi-position scenario (s).
    pub pose_s: f64,
    /// Seed of every random draw.
    pub seed: u64,
    /// GNSS position noise std (NED, m); `None`: no GNSS.
    pub gnss_pos_std_m: Option<Vector3<f64>>,
    /// GNSS velocity noise std (NED, m/s); `None`: position only.
    pub gnss_vel_std_mps: Option<Vector3<f64>>,
    /// Wheel speeds to write as odo.csv.
    pub odo: Option<OdoConfig>,
    /// Write imu.csv.gz instead of imu.csv.
    pub gzip: bool,
}

/// Why a data set could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum DataSetError {
    #[error("invalid simulation settings: {0}")]
    Sim(#[source] SimError),
    /// The simulation has no config mapping (see [`crate::config_toml`]).
    #[error("{0}")]
    Config(String),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("writing {}: {source}", .path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The simulator configuration of a data set.
pub fn sim_config(o: &DataSetOptions) -> SimConfig {
    let scenario = match o.scenario {
        ScenarioKind::Car => Scenario::car(o.duration_s),
        ScenarioKind::Drone => Scenario::drone(o.duration_s),
        ScenarioKind::Static => Scenario::static_(o.duration_s),
        ScenarioKind::StopAndGo => Scenario::stop_and_go(o.duration_s, o.seed),
        ScenarioKind::DroneSeeded => Scenario::drone_seeded(o.duration_s, o.seed),
        ScenarioKind::MultiPosition => Scenario::multi_position(o.pose_s, 3.0),
    };
    let mut cfg = SimConfig::new(scenario);
    cfg.imu_rate_hz = o.imu_rate_hz;
    cfg.truth_rate_hz = o.truth_rate_hz;
    cfg.seed = o.seed;
    cfg.imu_errors = match o.grade {
        ImuGrade::ErrorFree => ImuErrors::error_free(),
        ImuGrade::Mems => ImuErrors::mems(),
        ImuGrade::Tactical => ImuErrors::tactical(),
        ImuGrade::UncalibratedMems => ImuErrors::uncalibrated_mems(o.unit_seed),
        ImuGrade::CalibratedMems => ImuErrors::calibrated_mems(),
    };
    if let (Some(pos_std), false) = (o.gnss_pos_std_m, o.scenario == ScenarioKind::MultiPosition) {
        let mut g = GnssConfig::new(o.gnss_rate_hz, pos_std);
        if let Some(v) = o.gnss_vel_std_mps {
            g = g.with_velocity(v);
        }
        cfg.gnss = Some(g);
    }
    cfg
}

/// A data set written: the run's counts and the files with their sizes (bytes).
#[derive(Debug)]
pub struct DataSet {
    pub duration_s: f64,
    pub imu_samples: usize,
    pub gnss_epochs: usize,
    pub truth_rows: usize,
    pub files: Vec<(PathBuf, u64)>,
}

/// Write one output file atomically through `write`.
fn write_file(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), DataSetError> {
    let tmp = AtomicFile::create(path)?;
    let werr = |source| DataSetError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut w = BufWriter::with_capacity(1 << 20, tmp.file()?);
    write(&mut w).and_then(|()| w.flush()).map_err(werr)?;
    let file = w.into_inner().map_err(|e| werr(e.into_error()))?;
    Ok(tmp.commit(file)?)
}

/// The truth of an uncalibrated unit's errors, as an `[imu.calibration]` section.
fn imu_errors_toml(e: &ImuErrors, unit_seed: u64) -> String {
    navfuse_calib::snippet::calibration_toml(
        &e.accel.deterministic(),
        &e.gyro.deterministic(),
        None,
        &[
            format!(
                "Truth of the simulated unit's errors (`navfuse simulate --imu-grade \
                 uncalibrated-mems --unit-seed {unit_seed}`): the constant parts; the biases also"
            ),
            "drift (Gauss-Markov, 10 deg/h and 2e-4 m/s^2, 100 s: truth.csv has the total).".into(),
        ],
    )
}

/// Run the simulation and write the data set into `dir` (created if missing; existing files
/// of the same names are replaced).
pub fn write_data_set(o: &DataSetOptions, dir: &Path) -> Result<DataSet, DataSetError> {
    let cfg = sim_config(o);
    let run = simulate(&cfg).map_err(DataSetError::Sim)?;
    // The config first, in memory: a run it cannot describe writes nothing.
    let config = crate::config_toml::config_toml(o, &cfg, &run)?;
    navfuse_io::output::create_out_dir(dir)?;
    let mut files = Vec::new();
    let imu_path = dir.join(if o.gzip { "imu.csv.gz" } else { "imu.csv" });
    write_file(&imu_path, |w| {
        if o.gzip {
            let mut gz = flate2::write::GzEncoder::new(w, flate2::Compression::best());
            write_imu_csv(&mut gz, &run.imu)?;
            gz.finish().map(|_| ())
        } else {
            write_imu_csv(w, &run.imu)
        }
    })?;
    files.push(imu_path);
    if !run.gnss.is_empty() {
        let path = dir.join("gnss.csv");
        write_file(&path, |w| write_gnss_csv(w, &run.gnss))?;
        files.push(path);
    }
    if let Some(odo_cfg) = &o.odo {
        let odo = crate::wheel_speeds(&run.truth, odo_cfg, o.seed);
        let path = dir.join("odo.csv");
        write_file(&path, |w| crate::write_odo_csv(w, &odo))?;
        files.push(path);
    }
    let mut text_files = vec![("truth.csv", None), ("config.toml", Some(config))];
    if o.grade == ImuGrade::UncalibratedMems {
        let text = imu_errors_toml(&cfg.imu_errors, o.unit_seed);
        text_files.push(("imu_errors.toml", Some(text)));
    }
    for (name, text) in text_files {
        let path = dir.join(name);
        match text {
            None => write_file(&path, |w| write_truth_csv(w, &run.truth))?,
            Some(t) => write_file(&path, |w| w.write_all(t.as_bytes()))?,
        }
        files.push(path);
    }
    let files = files
        .into_iter()
        .map(|p| {
            let size = std::fs::metadata(&p).map_or(0, |m| m.len());
            (p, size)
        })
        .collect();
    Ok(DataSet {
        duration_s: cfg.scenario.duration_s,
        imu_samples: run.imu.len(),
        gnss_epochs: run.gnss.len(),
        truth_rows: run.truth.len(),
        files,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::units::{DEG, DEG_PER_H, DEG_PER_SQRT_H, MPS_PER_SQRT_H};
    use navfuse_filter::Drift;

    fn options() -> DataSetOptions {
        DataSetOptions {
            scenario: ScenarioKind::Car,
            duration_s: 20.0,
            imu_rate_hz: 100.0,
            gnss_rate_hz: 1.0,
            truth_rate_hz: 10.0,
            grade: ImuGrade::Mems,
            unit_seed: 1,
            pose_s: 20.0,
            seed: 3,
            gnss_pos_std_m: Some(Vector3::new(1.5, 1.5, 3.0)),
            gnss_vel_std_mps: Some(Vector3::new(0.1, 0.1, 0.15)),
            odo: None,
            gzip: true,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * b.abs().max(1e-12)
    }

    #[test]
    fn writes_a_data_set_the_readers_and_the_config_loader_accept() {
        use navfuse_io::csvfmt::{self, RateHold};
        let dir = tempfile::tempdir().expect("temp dir");
        write_data_set(&options(), dir.path()).expect("simulate");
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
        let o = DataSetOptions {
            gzip: false,
            ..options()
        };
        for d in [&d1, &d2] {
            write_data_set(&o, d.path()).expect("simulate");
        }
        for name in ["imu.csv", "gnss.csv", "truth.csv", "config.toml"] {
            let a = std::fs::read(d1.path().join(name)).expect("read");
            let b = std::fs::read(d2.path().join(name)).expect("read");
            assert!(a == b, "{name} differs between identical runs");
        }
    }

    /// The seeded scenarios take their path from the seed: the same seed gives the same
    /// truth, another seed another path.
    #[test]
    fn seeded_scenarios_follow_the_seed() {
        for scenario in [ScenarioKind::StopAndGo, ScenarioKind::DroneSeeded] {
            let truth = |seed| {
                let o = DataSetOptions {
                    scenario,
                    duration_s: 60.0,
                    seed,
                    ..options()
                };
                let run = simulate(&sim_config(&o)).expect("simulate");
                let mut text = Vec::new();
                write_truth_csv(&mut text, &run.truth).expect("csv");
                text
            };
            assert!(truth(5) == truth(5), "{scenario:?}: same seed, other truth");
            assert!(truth(5) != truth(6), "{scenario:?}: other seed, same truth");
        }
    }

    #[test]
    fn rejects_a_gnss_rate_that_does_not_divide_the_imu_rate() {
        let dir = tempfile::tempdir().expect("temp dir");
        let o = DataSetOptions {
            gnss_rate_hz: 3.0,
            ..options()
        };
        let e = write_data_set(&o, dir.path()).expect_err("3 Hz does not divide 100 Hz");
        assert!(e.to_string().contains("divide"), "{e}");
        assert!(!dir.path().join("imu.csv.gz").exists());
    }

    /// Every scenario and grade: the generated config loads with navfuse-config and its plan
    /// is the simulation's (noise, drift, rate, the truth as the initial state, the GNSS
    /// fallbacks); a unit with deterministic errors gets zero biases and a wide turn-on std.
    #[test]
    fn every_scenario_and_grade_gives_the_simulations_plan() {
        for scenario in ScenarioKind::ALL {
            for grade in ImuGrade::ALL {
                let o = DataSetOptions {
                    scenario,
                    grade,
                    duration_s: 10.0,
                    pose_s: 5.0,
                    // Position-only GNSS in some runs.
                    gnss_vel_std_mps: match grade {
                        ImuGrade::Tactical => None,
                        _ => options().gnss_vel_std_mps,
                    },
                    ..options()
                };
                let what = format!("{} {}", scenario.name(), grade.name());
                let cfg = sim_config(&o);
                let run = simulate(&cfg).expect("simulate");
                let text = crate::config_toml::config_toml(&o, &cfg, &run).expect("config");
                let plan = navfuse_config::parse(&text, "config.toml")
                    .unwrap_or_else(|e| panic!("{what}: {e}\n{text}"));
                check_plan(&what, &o, &cfg, &run, &plan);
            }
        }
    }

    fn check_plan(
        what: &str,
        o: &DataSetOptions,
        cfg: &SimConfig,
        run: &crate::SimRun,
        plan: &navfuse_config::Plan,
    ) {
        let e = &cfg.imu_errors;
        let free = e.is_error_free();
        let i = &plan.nav.imu;
        assert_eq!(plan.imu_rate_hz, Some(o.imu_rate_hz), "{what}");
        let arw = (e.gyro.random_walk.x / DEG_PER_SQRT_H).max(if free { 1e-3 } else { 0.0 });
        assert!(close(i.gyro_arw / DEG_PER_SQRT_H, arw), "{what}: ARW");
        let vrw = (e.accel.random_walk.x / MPS_PER_SQRT_H).max(if free { 1e-3 } else { 0.0 });
        assert!(close(i.accel_vrw / MPS_PER_SQRT_H, vrw), "{what}: VRW");
        match (&e.gyro.bias_drift, i.gyro_bias) {
            (
                crate::BiasDrift::GaussMarkov { std, tau_s },
                Drift::GaussMarkov { std: s, tau_s: t },
            ) => {
                assert!(
                    close(s, std.x.max(if free { 1e-3 * DEG_PER_H } else { 0.0 })),
                    "{what}"
                );
                assert!(close(t, tau_s.x), "{what}");
            }
            (crate::BiasDrift::None, Drift::GaussMarkov { tau_s, .. }) => {
                assert!(close(tau_s, 3600.0), "{what}")
            }
            (d, p) => panic!("{what}: simulated {d:?}, planned {p:?}"),
        }
        let uncal = o.grade.is_uncalibrated();
        assert_eq!(i.gyro_bias_initial_std.is_some(), uncal, "{what}");
        let (t0, init) = plan.initial.as_ref().expect("[initial]");
        let truth = &run.truth[0];
        assert!(close(t0.expect("time_s"), truth.t_s), "{what}");
        assert!((init.nav.lat_rad - truth.lat_rad).abs() < 1e-12, "{what}");
        assert!((init.nav.lon_rad - truth.lon_rad).abs() < 1e-12, "{what}");
        assert!((init.nav.height_m - truth.height_m).abs() < 1e-9, "{what}");
        assert!((init.nav.v_n - truth.v_n).norm() < 1e-9, "{what}");
        let bias = if uncal {
            Vector3::zeros()
        } else {
            e.accel.bias
        };
        assert!((init.accel_bias - bias).norm() < 1e-12, "{what}");
        let gbias = if uncal { Vector3::zeros() } else { e.gyro.bias };
        assert!((init.gyro_bias - gbias).norm() < 1e-9 * DEG_PER_H, "{what}");
        let (_, _, yaw) = init.nav.q_nb.euler_angles();
        let yaw_error = navfuse_core::wgs84::wrap_pi(yaw - truth.yaw_rad);
        assert!(
            yaw_error.abs() < 1e-9,
            "{what}: yaw off by {} deg",
            yaw_error / DEG
        );
        match &cfg.gnss {
            Some(g) => {
                assert_eq!(plan.nav.gnss.pos_std_m, g.pos_std_m, "{what}");
                assert_eq!(
                    plan.nav.gnss.use_velocity,
                    g.vel_std_mps.is_some(),
                    "{what}"
                );
            }
            None => assert_eq!(init.pos_std_m, Vector3::new(1.0, 1.0, 1.0), "{what}"),
        }
    }
}
