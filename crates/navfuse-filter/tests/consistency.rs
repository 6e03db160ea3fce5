//! Filter consistency on a seeded Monte-Carlo of simulated MEMS car drives (Bar-Shalom, Li and
//! Kirubarajan 2001, sec. 5.4).
//!
//! Each run simulates the same car trajectory (`Scenario::car`, 240 s: 60 s static, then
//! manoeuvres; 100 Hz IMU; 1 Hz GNSS position and velocity with a lever arm) with its own IMU,
//! GNSS and initial-error draws, and drives `Navigator::<15>` with the samples in time order.
//! The simulated errors are ones the 15-state model represents: white noise on the increments,
//! a known constant bias plus a first-order Gauss-Markov drift per axis, and GNSS white noise of
//! the reported std. The filter is given the simulator's true noise parameters and lever arm.
//!
//! Initial state: truth plus one draw of the initial std for position, velocity and attitude.
//! The bias nominals are the simulator's known constant part. The simulated drift starts from
//! its stationary distribution, so that nominal is the truth minus a draw of the drift std:
//! exactly the filter's prior `N(nominal, std^2)`.
//!
//! Zero-velocity and zero-rate updates are switched off: they are pseudo-measurements whose
//! noise the simulator does not produce (the true velocity at rest is exactly zero, and the
//! zero-rate residual reuses gyro noise that already drives the attitude), so they are not part
//! of the model under test here.
//!
//! At every truth epoch (10 Hz, on IMU sample ends) the test forms the error state in the
//! filter's convention (`layout.rs`): position and velocity estimate minus truth in NED (m,
//! m/s), attitude `phi` with `c_nb_est = (I - [phi x]) c_nb_true`, biases truth minus estimate.
//! It scores the NEES `e^T P^-1 e` with the filter's covariance block on three sub-vectors:
//!
//! * navigation: position + velocity + attitude, 9 dof;
//! * accelerometer bias, 3 dof;
//! * gyro bias, 3 dof.
//!
//! For a consistent filter, `runs * (mean NEES over runs)` at one epoch is chi-square with
//! `runs * dof` degrees of freedom. The test averages the per-epoch run means over the epochs
//! after a short convergence period and requires the result inside the two-sided 95% band
//! `[chi2(0.025, runs dof), chi2(0.975, runs dof)] / runs`. Averaging correlated epochs narrows
//! the spread less than `runs * dof * epochs` degrees of freedom would claim, so the per-epoch
//! band is the conservative one.
//!
//! Accelerometer-bias convergence, at the last epoch: at least 90% of the `runs x 3` errors
//! (truth minus estimate) lie within 2 sigma of the filter's own std, and per axis the mean
//! error across runs lies within `2 sigma / sqrt(runs)`, with sigma the rms over runs of the
//! filter's std.
//!
//! Run with `--nocapture` to see the figures, the NEES per 20 s and `e^2 / P` per state; set
//! `NAVFUSE_MC_RUNS` to run more (or fewer) than the default number of runs.

use nalgebra::{Cholesky, SMatrix, SVector, Vector3};
use navfuse_core::rotation::{quat_exp, quat_log};
use navfuse_core::units::{DEG, DEG_PER_H};
use navfuse_core::wgs84;
use navfuse_core::{ImuSample, NavState};
use navfuse_filter::chi2::chi2_quantile;
use navfuse_filter::layout::{ATT, BA, BG, POS, VEL};
use navfuse_filter::{
    Drift, Eskf, FaultParams, GnssParams, ImuNoise, Initial, Navigator, NavigatorParams,
    OutputRate, QualityParams, SolutionRow, ZuptParams,
};
use navfuse_sim::{
    simulate, BiasDrift, GnssConfig, ImuErrors, Scenario, SensorErrors, SimConfig, SimRun, TruthRow,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

/// Monte-Carlo runs per case (override with `NAVFUSE_MC_RUNS`).
const RUNS: usize = 64;
/// Car drive: 60 s static, then about three minutes of manoeuvres.
const DURATION_S: f64 = 240.0;
/// Epochs before this are not scored (position and velocity settle on the first fixes).
const SETTLE_S: f64 = 10.0;
/// Offset of the initial-error stream from the simulator's seed.
const INIT_SEED_OFFSET: u64 = 0x5EED_0F14_17AB;
/// IMU -> antenna lever arm, body FRD (m).
const LEVER_ARM_B: [f64; 3] = [0.4, -0.2, -0.9];
/// Navigation block: position, velocity, attitude.
const NAV: std::ops::Range<usize> = POS.start..ATT.end;
/// Names of the error states, for the per-state report.
const STATE_NAMES: [&str; 15] = [
    "dr_n", "dr_e", "dr_d", "dv_n", "dv_e", "dv_d", "phi_n", "phi_e", "phi_d", "dbg_x", "dbg_y",
    "dbg_z", "dba_x", "dba_y", "dba_z",
];

fn runs() -> usize {
    std::env::var("NAVFUSE_MC_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n >= 2)
        .unwrap_or(RUNS)
}

/// Initial std of position (m), velocity (m/s) and attitude (rad) the errors are drawn from.
struct InitialStd {
    pos_m: Vector3<f64>,
    vel_mps: Vector3<f64>,
    att_rad: Vector3<f64>,
}

fn initial_std() -> InitialStd {
    InitialStd {
        pos_m: Vector3::new(2.0, 2.0, 3.0),
        vel_mps: Vector3::new(0.1, 0.1, 0.1),
        att_rad: Vector3::new(0.5 * DEG, 0.5 * DEG, 2.0 * DEG),
    }
}

fn normal3(rng: &mut StdRng) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

/// The one value of a per-axis parameter that the filter models as isotropic.
fn isotropic(v: &Vector3<f64>, what: &str) -> f64 {
    assert!(v.x == v.y && v.y == v.z, "{what} differs between axes: {v}");
    v.x
}

/// The filter's drift model of a simulated sensor (Gauss-Markov: the filter's exact case).
fn drift_of(s: &SensorErrors, what: &str) -> Drift {
    match s.bias_drift {
        BiasDrift::GaussMarkov { std, tau_s } => Drift::GaussMarkov {
            std: isotropic(&std, what),
            tau_s: isotropic(&tau_s, what),
        },
        other => panic!("{what}: the test needs a Gauss-Markov drift, got {other:?}"),
    }
}

/// The filter's IMU model: the simulator's true parameters.
fn filter_noise(e: &ImuErrors) -> ImuNoise {
    for (s, what) in [(&e.gyro, "gyro"), (&e.accel, "accel")] {
        assert_eq!(
            s.bias_turn_on_std,
            Vector3::zeros(),
            "{what}: random constant bias"
        );
        assert_eq!(s.scale_factor, Vector3::zeros(), "{what}: scale factor");
        assert_eq!(s.scale_factor_std, Vector3::zeros(), "{what}: scale factor");
    }
    ImuNoise {
        gyro_arw: isotropic(&e.gyro.random_walk, "gyro random walk"),
        accel_vrw: isotropic(&e.accel.random_walk, "accel random walk"),
        gyro_bias: drift_of(&e.gyro, "gyro"),
        accel_bias: drift_of(&e.accel, "accel"),
        gyro_bias_initial_std: None,
        accel_bias_initial_std: None,
        gyro_scale: None,
        accel_scale: None,
    }
}

/// Truth plus one draw of the initial std; bias nominals at the simulator's constant part.
fn initial(run: &SimRun, errors: &ImuErrors, std: &InitialStd, rng: &mut StdRng) -> Initial {
    let truth = run.initial_state().expect("truth at t = 0");
    let dr_n = std.pos_m.component_mul(&normal3(rng));
    let dv_n = std.vel_mps.component_mul(&normal3(rng));
    let phi = std.att_rad.component_mul(&normal3(rng));
    let (rm, rn) = wgs84::radii(truth.lat_rad);
    let h = truth.height_m;
    Initial {
        nav: NavState {
            lat_rad: truth.lat_rad + dr_n.x / (rm + h),
            lon_rad: truth.lon_rad + dr_n.y / ((rn + h) * truth.lat_rad.cos()),
            height_m: h - dr_n.z,
            v_n: truth.v_n + dv_n,
            // c_nb_est = exp(-[phi x]) c_nb_true, to first order (I - [phi x]) c_nb_true.
            q_nb: quat_exp(&-phi) * truth.q_nb,
        },
        gyro_bias: errors.gyro.bias,
        accel_bias: errors.accel.bias,
        gyro_scale: Vector3::zeros(),
        accel_scale: Vector3::zeros(),
        pos_std_m: std.pos_m,
        vel_std_mps: std.vel_mps,
        att_std_rad: std.att_rad,
        gyro_bias_std: None,
        accel_bias_std: None,
        gyro_scale_std: None,
        accel_scale_std: None,
    }
}

/// The 15-element error state in the filter's convention (see `layout.rs`).
fn error_state(f: &Eskf<15>, t: &TruthRow) -> SVector<f64, 15> {
    let n = &f.nav;
    let dr_n = wgs84::ned_offset(
        t.lat_rad, t.lon_rad, t.height_m, n.lat_rad, n.lon_rad, n.height_m,
    );
    let dv_n = n.v_n - t.v_n;
    // c_est c_true^T = I - [phi x] = exp(-[phi x]) to first order, so phi = -log(q_est q_true^-1).
    let phi = -quat_log(&(n.q_nb * t.q_nb().inverse()));
    let dbg = t.gyro_bias_b - f.gyro_bias;
    let dba = t.accel_bias_b - f.accel_bias;
    let mut e = SVector::<f64, 15>::zeros();
    for (r, v) in [(POS, dr_n), (VEL, dv_n), (ATT, phi), (BG, dbg), (BA, dba)] {
        e.fixed_rows_mut::<3>(r.start).copy_from(&v);
    }
    e
}

/// NEES of the `D` states of `e` from `start`, with the matching block of `p`.
fn nees<const D: usize>(e: &SVector<f64, 15>, p: &SMatrix<f64, 15, 15>, start: usize) -> f64 {
    let x: SVector<f64, D> = e.fixed_rows::<D>(start).into_owned();
    let s: SMatrix<f64, D, D> = p.fixed_view::<D, D>(start, start).into_owned();
    let chol = Cholesky::new(s).expect("covariance block is positive definite");
    x.dot(&chol.solve(&x))
}

/// What one run contributes.
struct RunResult {
    /// NEES per scored epoch.
    nees_nav: Vec<f64>,
    nees_ba: Vec<f64>,
    nees_bg: Vec<f64>,
    /// Per state, the sum over scored epochs of `e_i^2 / P_ii`.
    norm_sq_sum: [f64; 15],
    /// Accelerometer-bias error (truth minus estimate) and filter std at the last epoch.
    final_ba_err: Vector3<f64>,
    final_ba_std: Vector3<f64>,
    gnss_rejected: u64,
}

fn run_one(seed: u64, errors: &ImuErrors, std: &InitialStd) -> RunResult {
    let lever_arm_b = Vector3::from(LEVER_ARM_B);
    let mut cfg = SimConfig::new(Scenario::car(DURATION_S));
    cfg.imu_rate_hz = 100.0;
    cfg.truth_rate_hz = 10.0;
    cfg.imu_errors = *errors;
    cfg.gnss = Some(GnssConfig::standalone().with_lever_arm(lever_arm_b));
    cfg.seed = seed;
    let run = simulate(&cfg).expect("valid simulation config");

    let mut rng = StdRng::seed_from_u64(seed.wrapping_add(INIT_SEED_OFFSET));
    let init = initial(&run, errors, std, &mut rng);
    let params = NavigatorParams {
        imu: filter_noise(errors),
        gnss: GnssParams {
            lever_arm_b,
            ..GnssParams::default()
        },
        zupt: ZuptParams {
            enabled: false,
            ..ZuptParams::default()
        },
        quality: QualityParams::default(),
        faults: FaultParams::default(),
        mag: Default::default(),
        heading: Default::default(),
        nhc: Default::default(),
        odo: Default::default(),
        baro: Default::default(),
        cal: Default::default(),
        record_innovations: false,
    };
    let mut nav = Navigator::<15>::new(&init, &params, OutputRate::Imu).expect("15-state model");

    let mut out = RunResult {
        nees_nav: Vec::new(),
        nees_ba: Vec::new(),
        nees_bg: Vec::new(),
        norm_sq_sum: [0.0; 15],
        final_ba_err: Vector3::zeros(),
        final_ba_std: Vector3::zeros(),
        gnss_rejected: 0,
    };
    let mut score = |f: &Eskf<15>, t: &TruthRow| {
        let e = error_state(f, t);
        if t.t_s >= SETTLE_S - 1e-9 {
            out.nees_nav.push(nees::<9>(&e, &f.p, NAV.start));
            out.nees_ba.push(nees::<3>(&e, &f.p, BA.start));
            out.nees_bg.push(nees::<3>(&e, &f.p, BG.start));
            for (i, s) in out.norm_sq_sum.iter_mut().enumerate() {
                *s += e[i] * e[i] / f.p[(i, i)];
            }
        }
        out.final_ba_err = e.fixed_rows::<3>(BA.start).into_owned();
        out.final_ba_std = f.std3(BA);
    };

    // The time-ordered stream as navfuse-io's merge builds it: a zero-length sample at t = 0
    // fixes the start time (as the CSV reader emits one), and every GNSS epoch is pushed just
    // before the first IMU sample whose time reaches it.
    let start = ImuSample {
        t_s: 0.0,
        dt_s: 0.0,
        dtheta_b: Vector3::zeros(),
        dvel_b: Vector3::zeros(),
    };
    let mut gnss = run.gnss.iter().peekable();
    let mut truth = run.truth.iter().peekable();
    let mut ignore = |_: &SolutionRow| {};
    for s in std::iter::once(&start).chain(&run.imu) {
        while let Some(g) = gnss.next_if(|g| g.t_s <= s.t_s) {
            nav.push_gnss(*g);
        }
        nav.push_imu(*s, &mut ignore);
        if let Some(t) = truth.next_if(|t| (t.t_s - s.t_s).abs() < 1e-9) {
            // No receiver delay is configured, so the filter is at the sample's time.
            assert!((nav.eskf.t_s - t.t_s).abs() < 1e-9);
            score(&nav.eskf, t);
        }
    }
    assert!(truth.next().is_none(), "every truth epoch was scored");
    assert!(nav.eskf.is_healthy());
    out.gnss_rejected = nav.stats.gnss_pos_rejected + nav.stats.gnss_vel_rejected;
    out
}

/// All runs of one case (seeds `seed0..seed0 + runs`), spread over the available cores.
fn monte_carlo(errors: &ImuErrors, seed0: u64, runs: usize) -> Vec<RunResult> {
    let std = initial_std();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per_thread = runs.div_ceil(threads);
    let mut results: Vec<Option<RunResult>> = (0..runs).map(|_| None).collect();
    std::thread::scope(|scope| {
        for (c, chunk) in results.chunks_mut(per_thread).enumerate() {
            let std = &std;
            scope.spawn(move || {
                for (j, slot) in chunk.iter_mut().enumerate() {
                    let seed = seed0 + (c * per_thread + j) as u64;
                    *slot = Some(run_one(seed, errors, std));
                }
            });
        }
    });
    results
        .into_iter()
        .map(|r| r.expect("every run finished"))
        .collect()
}

/// Per-epoch run means of one NEES series, and their time average.
fn mean_nees(results: &[RunResult], series: impl Fn(&RunResult) -> &[f64]) -> (f64, Vec<f64>) {
    let epochs = series(&results[0]).len();
    let per_epoch: Vec<f64> = (0..epochs)
        .map(|k| results.iter().map(|r| series(r)[k]).sum::<f64>() / results.len() as f64)
        .collect();
    (per_epoch.iter().sum::<f64>() / epochs as f64, per_epoch)
}

/// Two-sided 95% band of the run-mean NEES of `dof` states over `runs` runs.
fn band(dof: usize, runs: usize) -> (f64, f64) {
    let n = runs * dof;
    (
        chi2_quantile(0.025, n) / runs as f64,
        chi2_quantile(0.975, n) / runs as f64,
    )
}

/// Share of epochs whose run mean lies inside the band.
fn inside(per_epoch: &[f64], (lo, hi): (f64, f64)) -> f64 {
    per_epoch.iter().filter(|&&x| x >= lo && x <= hi).count() as f64 / per_epoch.len() as f64
}

/// Run the Monte-Carlo of one IMU error model, report and assert.
fn check_case(name: &str, errors: ImuErrors, seed0: u64) {
    let runs = runs();
    let results = monte_carlo(&errors, seed0, runs);
    let epochs = results[0].nees_nav.len();
    let rejected: u64 = results.iter().map(|r| r.gnss_rejected).sum();
    eprintln!(
        "[{name}] {runs} runs x {epochs} epochs (t >= {SETTLE_S} s); {rejected} GNSS updates gated"
    );

    let blocks = [
        (
            "position+velocity+attitude",
            9,
            mean_nees(&results, |r| &r.nees_nav),
        ),
        ("accel bias", 3, mean_nees(&results, |r| &r.nees_ba)),
        ("gyro bias", 3, mean_nees(&results, |r| &r.nees_bg)),
    ];
    for (block, dof, (mean, per_epoch)) in &blocks {
        let b = band(*dof, runs);
        let profile: Vec<String> = per_epoch
            .chunks(200)
            .map(|c| format!("{:.2}", c.iter().sum::<f64>() / (c.len() * dof) as f64))
            .collect();
        eprintln!(
            "[{name}] mean NEES {block} ({dof} dof): {mean:.3}, band [{:.3}, {:.3}], \
             epochs inside {:.0}%; NEES/dof per 20 s: {}",
            b.0,
            b.1,
            100.0 * inside(per_epoch, b),
            profile.join(" ")
        );
    }
    let total = (runs * epochs) as f64;
    let per_state: Vec<String> = STATE_NAMES
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let sum: f64 = results.iter().map(|r| r.norm_sq_sum[i]).sum();
            format!("{s} {:.2}", sum / total)
        })
        .collect();
    eprintln!("[{name}] mean e^2/P per state: {}", per_state.join(", "));

    let within = results
        .iter()
        .flat_map(|r| (0..3).map(move |i| r.final_ba_err[i].abs() <= 2.0 * r.final_ba_std[i]))
        .filter(|&ok| ok)
        .count();
    let within_frac = within as f64 / (3 * runs) as f64;
    let n = runs as f64;
    let mean_err = results.iter().map(|r| r.final_ba_err).sum::<Vector3<f64>>() / n;
    let rms_std = (results
        .iter()
        .map(|r| r.final_ba_std.component_mul(&r.final_ba_std))
        .sum::<Vector3<f64>>()
        / n)
        .map(f64::sqrt);
    let limit = rms_std * (2.0 / n.sqrt());
    let prior = filter_noise(&errors).accel_bias.std();
    eprintln!(
        "[{name}] final accel bias: {within}/{} run-axes within 2 sigma ({:.0}%); mean error \
         [{:.2e}, {:.2e}, {:.2e}] m/s^2, limit 2 sigma/sqrt(runs) [{:.2e}, {:.2e}, {:.2e}]; \
         filter std [{:.2e}, {:.2e}, {:.2e}] (prior {prior:.2e})",
        3 * runs,
        100.0 * within_frac,
        mean_err.x,
        mean_err.y,
        mean_err.z,
        limit.x,
        limit.y,
        limit.z,
        rms_std.x,
        rms_std.y,
        rms_std.z,
    );

    for (block, dof, (mean, _)) in &blocks {
        let (lo, hi) = band(*dof, runs);
        assert!(
            *mean >= lo && *mean <= hi,
            "[{name}] mean NEES {block} {mean:.3} outside the 95% band [{lo:.3}, {hi:.3}]"
        );
    }
    assert!(
        within_frac >= 0.9,
        "[{name}] only {within}/{} final accel-bias errors within 2 sigma",
        3 * runs
    );
    for i in 0..3 {
        assert!(
            mean_err[i].abs() <= limit[i],
            "[{name}] axis {i}: mean final accel-bias error {:.2e} beyond 2 sigma/sqrt(runs) = {:.2e}",
            mean_err[i],
            limit[i]
        );
    }
}

/// The consumer-MEMS preset as it is. Its unknown bias part is only the drift (2 deg/h,
/// 2e-4 m/s^2), which a few minutes of GNSS barely improves on, so this case checks mostly the
/// navigation block and that the bias std does not collapse.
#[test]
fn mems_preset_car_monte_carlo_is_consistent() {
    check_case("mems preset", ImuErrors::mems(), 1_000);
}

/// The MEMS preset with a large unknown bias part: Gauss-Markov drift of 1 mg (0.01 m/s^2) and
/// 20 deg/h with a 1 h correlation time, so that the filter has to learn the accelerometer
/// bias (its std shrinks several times from the prior over the drive).
#[test]
fn mems_car_with_1_mg_unknown_bias_is_consistent_and_recovers_accel_bias() {
    let mut errors = ImuErrors::mems();
    errors.gyro.bias_drift = BiasDrift::GaussMarkov {
        std: Vector3::repeat(20.0 * DEG_PER_H),
        tau_s: Vector3::repeat(3600.0),
    };
    errors.accel.bias_drift = BiasDrift::GaussMarkov {
        std: Vector3::repeat(0.01),
        tau_s: Vector3::repeat(3600.0),
    };
    check_case("mems 1 mg unknown bias", errors, 2_000);
}
