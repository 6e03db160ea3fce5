//! Issue 18 item 7: the robustness matrix. The project's simulator draws stop-and-go cars
//! (stops of 5-60 s, creeping at 1-5 cm/s, braking with a nose-dive) and multirotor flights
//! (hovers, yawing on the spot) from fixed seeds, MEMS IMU and standalone GNSS; each draw is
//! replayed self-aligned (no `[initial]`) from rest at t = 0 and from a time in motion drawn
//! from its seed, each with zero-velocity updates on and off. For every draw and start:
//!
//! * alignment completes, early enough that at least [`MIN_SCORED_S`] remain to score;
//! * no divergence: from alignment + [`SETTLE_S`] to the end, the maximum horizontal error is
//!   within [`DIVERGED_FACTOR`] x the GNSS horizontal std ([`GNSS_POS_STD_M`] per axis, the
//!   larger of north and east);
//! * no GNSS position/velocity reset (the data are clean);
//! * the zero-velocity update never makes it worse: over the same span, the maximum horizontal
//!   error with it on is at most [`ZUPT_RATIO`] x the maximum with it off, plus
//!   [`ZUPT_EPS_STD_FRACTION`] x the off run's median horizontal position std. The ratio allows
//!   for two runs on the same data differing by noise in their maxima; the epsilon keeps a
//!   difference that is a small fraction of what the filter itself claims to know (about 5 cm
//!   for this grade, against maxima of about a metre) from counting as harm.
//!
//! Every outcome is printed as one table row, with the distribution over draws; the assertion
//! lists the failing rows. Scoring is `navfuse_report::score::score`, the code of `navfuse
//! evaluate`; replays are `navfuse_replay::replay`, the code of `navfuse replay`, run
//! in-process on as many threads as the machine has cores.
//!
//! `scripts/robustness.sh` runs more draws through this same code: with
//! `NAVFUSE_ROBUSTNESS_DRAWS=N` (and optionally `NAVFUSE_ROBUSTNESS_FIRST_SEED=S`) the fixed
//! seeds below are replaced by N draws of each vehicle with seeds S, S+1, ...

#![allow(clippy::unwrap_used, clippy::expect_used)]

use navfuse_io::TrajectoryRow;
use navfuse_replay::ReplayOptions;
use navfuse_report::score::{read_reference, score};
use navfuse_sim::{
    simulate, write_gnss_csv, write_imu_csv, write_truth_csv, GnssConfig, ImuErrors, Scenario,
    SimConfig,
};
use rand::{Rng, SeedableRng};
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Fresh seeds of this version of the test (drawn from /dev/urandom when it was written).
const CAR_SEEDS: [u64; 12] = [
    256857456, 3737307818, 3950825523, 2630859993, 1436571422, 3554310591, 1517892689, 3711805982,
    2114834883, 3913876912, 3742074071, 3195479961,
];
const DRONE_SEEDS: [u64; 12] = [
    1972759227, 3567721551, 2176232639, 3908839895, 2144555213, 1656517505, 1921652886, 2609945319,
    1785872675, 2182901852, 2317558509, 3825641460,
];

const CAR_DURATION_S: f64 = 480.0;
const DRONE_DURATION_S: f64 = 300.0;
/// A start in motion is drawn among the truth epochs (10 Hz) up to this long before the end,
/// where the speed exceeds [`MOVING_MPS`]: time to align (the issue asks for 60 s), settle
/// and still score.
const MOVING_START_MARGIN_S: f64 = 200.0;
const MOVING_MPS: f64 = 2.0;
/// Errors are scored from this long after the alignment.
const SETTLE_S: f64 = 60.0;
/// At least this much of the run must be left to score (else the alignment came too late).
const MIN_SCORED_S: f64 = 60.0;
/// An alignment this close to the end of the data was forced by the end of the data.
const END_OF_DATA_S: f64 = 1.0;
/// GNSS position noise of the simulation, north, east, down (m).
const GNSS_POS_STD_M: [f64; 3] = [1.5, 1.5, 3.0];
const GNSS_VEL_STD_MPS: [f64; 3] = [0.1, 0.1, 0.15];
const DIVERGED_FACTOR: f64 = 5.0;
const ZUPT_RATIO: f64 = 1.05;
const ZUPT_EPS_STD_FRACTION: f64 = 0.1;

/// The MEMS grade of `ImuErrors::mems` (as data/sample-car/config.toml): noise model and
/// turn-on bias uncertainty only, so the filter aligns itself.
const CONFIG: &str = r#"
[imu]
gyro_arw_deg_per_sqrt_h = 0.3
accel_vrw_mps_per_sqrt_h = 0.1
gyro_bias_std_dph = 2.0
gyro_bias_corr_time_s = 300.0
accel_bias_std_mps2 = 0.0002
accel_bias_corr_time_s = 300.0
gyro_bias_initial_std_dph = 20.0
accel_bias_initial_std_mps2 = 0.1
rate_hz = 100.0

[gnss]
pos_std_m = [1.5, 1.5, 3.0]
vel_std_mps = [0.1, 0.1, 0.15]
"#;
const ZUPT_OFF: &str = "\n[zupt]\nenabled = false\n";

#[derive(Clone, Copy, Debug, PartialEq)]
enum Vehicle {
    Car,
    Drone,
}

#[derive(Clone, Copy, Debug)]
struct Draw {
    vehicle: Vehicle,
    seed: u64,
}

impl Draw {
    fn name(&self) -> String {
        match self.vehicle {
            Vehicle::Car => format!("stop-and-go {}", self.seed),
            Vehicle::Drone => format!("drone {}", self.seed),
        }
    }

    /// The same trajectory and noise as `navfuse simulate --scenario stop-and-go|drone-seeded
    /// --imu-grade mems --seed SEED` with its default GNSS.
    fn scenario(&self) -> Scenario {
        match self.vehicle {
            Vehicle::Car => Scenario::stop_and_go(CAR_DURATION_S, self.seed),
            Vehicle::Drone => Scenario::drone_seeded(DRONE_DURATION_S, self.seed),
        }
    }
}

/// One replay's outcome.
struct Run {
    /// When the alignment was decided, if it was.
    aligned_s: Option<f64>,
    resets: u64,
    solution: Vec<TrajectoryRow>,
}

/// One row of the matrix: a draw from one start, ZUPT on and off.
struct Outcome {
    draw: Draw,
    /// `None`: from rest at t = 0.
    start_s: Option<f64>,
    on: Run,
    off: Run,
    /// Maximum horizontal error from alignment + SETTLE_S to the end (m), on and off.
    max_on_m: f64,
    max_off_m: f64,
    /// ZUPT on, over the span shared with the off run (m).
    zupt_on_common_m: f64,
    zupt_eps_m: f64,
    /// Criteria not met.
    failures: Vec<String>,
    /// What could not be judged, and why (not a failure).
    notes: Vec<String>,
}

/// Removed when dropped: a draw writes tens of megabytes.
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("navfuse-robustness-{name}-"))
        .tempdir()
        .expect("create scratch dir")
}

fn write(path: &Path, f: impl FnOnce(&mut BufWriter<std::fs::File>) -> std::io::Result<()>) {
    let mut w = BufWriter::new(std::fs::File::create(path).expect("create"));
    f(&mut w).and_then(|()| w.flush()).expect("write");
}

fn replay(dir: &Path, config: &Path, start_s: Option<f64>, name: &str) -> Run {
    let out = dir.join(format!("{name}.csv"));
    let args = ReplayOptions {
        config: Some(config.to_path_buf()),
        imu: Some(dir.join("imu.csv")),
        gnss: Some(dir.join("gnss.csv")),
        out_rate: Some(10.0),
        start: start_s,
        ..ReplayOptions::quiet_to(out.clone())
    };
    let summary = navfuse_replay::replay(&args).expect("replay");
    let (solution, _) = navfuse_io::solution::read(&out).expect("read solution");
    Run {
        aligned_s: summary.alignment.map(|a| a.t_s).filter(|t| t.is_finite()),
        resets: summary.stats.gnss_resets,
        solution,
    }
}

/// Median of the horizontal position std (m) of solution rows from `from_s` on.
fn median_horizontal_std(sol: &[TrajectoryRow], from_s: f64) -> f64 {
    let mut v: Vec<f64> = sol
        .iter()
        .filter(|r| r.t_s >= from_s)
        .map(|r| {
            let s = r.pos_std_m.expect("solution has position std columns");
            s.x.hypot(s.y)
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// A time in motion drawn from the seed: a truth epoch with speed above MOVING_MPS.
fn moving_start(draw: &Draw, sc: &Scenario) -> f64 {
    let last = sc.duration_s - MOVING_START_MARGIN_S;
    let candidates: Vec<f64> = (0..(last * 10.0) as usize)
        .map(|i| i as f64 / 10.0)
        .filter(|t| sc.trajectory.velocity(*t).norm() > MOVING_MPS)
        .collect();
    assert!(!candidates.is_empty(), "{}: never moving", draw.name());
    let mut rng = rand::rngs::StdRng::seed_from_u64(draw.seed ^ 0x5EED_57A7);
    candidates[rng.gen_range(0..candidates.len())]
}

/// Simulate one draw and replay it from both starts, ZUPT on and off.
fn run_draw(draw: Draw) -> Vec<Outcome> {
    let sc = draw.scenario();
    let moving = moving_start(&draw, &sc);
    let mut cfg = SimConfig::new(sc);
    cfg.imu_errors = ImuErrors::mems();
    cfg.gnss =
        Some(GnssConfig::new(1.0, GNSS_POS_STD_M.into()).with_velocity(GNSS_VEL_STD_MPS.into()));
    cfg.seed = draw.seed;
    let sim = simulate(&cfg).expect("simulate");
    let scratch_dir = scratch(&draw.name().replace(' ', "-"));
    let dir = scratch_dir.path();
    write(&dir.join("imu.csv"), |w| write_imu_csv(w, &sim.imu));
    write(&dir.join("gnss.csv"), |w| write_gnss_csv(w, &sim.gnss));
    write(&dir.join("truth.csv"), |w| write_truth_csv(w, &sim.truth));
    let (on_cfg, off_cfg) = (dir.join("zupt-on.toml"), dir.join("zupt-off.toml"));
    std::fs::write(&on_cfg, CONFIG).expect("config");
    std::fs::write(&off_cfg, format!("{CONFIG}{ZUPT_OFF}")).expect("config");
    let truth = read_reference(&dir.join("truth.csv"), None).expect("truth");
    let end_s = cfg.scenario.duration_s;
    let diverged_m = DIVERGED_FACTOR * GNSS_POS_STD_M[0].max(GNSS_POS_STD_M[1]);

    let outcomes = [None, Some(moving)]
        .into_iter()
        .map(|start_s| {
            let tag = start_s.map_or("rest".to_string(), |t| format!("{t:.1}"));
            let on = replay(&dir, &on_cfg, start_s, &format!("on-{tag}"));
            let off = replay(&dir, &off_cfg, start_s, &format!("off-{tag}"));
            let (mut failures, mut notes) = (Vec::new(), Vec::new());
            let (mut max_on_m, mut max_off_m, mut zupt_eps_m) = (f64::NAN, f64::NAN, f64::NAN);
            let mut zupt_on_common_m = f64::NAN;
            // A yaw bank still undecided at the end of the data is collapsed onto its best
            // member there: that is no completed alignment.
            let done = |a: Option<f64>| a.filter(|t| *t < end_s - END_OF_DATA_S);
            let scored_from = |a: f64| a + SETTLE_S;
            let enough = |from: f64| end_s - from >= MIN_SCORED_S;
            match done(on.aligned_s) {
                None if on.aligned_s.is_some() => failures.push(
                    "alignment never completed (undecided at the end of the data)".to_string(),
                ),
                None => failures.push("alignment never completed".to_string()),
                Some(a) if !enough(scored_from(a)) => {
                    failures.push(format!("aligned at {a:.1} s, too late to score"))
                }
                Some(a) => {
                    max_on_m = score(&on.solution, &truth, Some(scored_from(a)), None, &[])
                        .horizontal_m
                        .max;
                    if !(max_on_m <= diverged_m) {
                        failures.push(format!("diverged: {max_on_m:.2} m > {diverged_m:.2} m"));
                    }
                }
            }
            // The comparison is over the span both runs score.
            match (done(on.aligned_s), done(off.aligned_s)) {
                (Some(a_on), Some(a_off)) if enough(scored_from(a_on.max(a_off))) => {
                    let from = scored_from(a_on.max(a_off));
                    zupt_on_common_m = score(&on.solution, &truth, Some(from), None, &[])
                        .horizontal_m
                        .max;
                    max_off_m = score(&off.solution, &truth, Some(from), None, &[])
                        .horizontal_m
                        .max;
                    zupt_eps_m = ZUPT_EPS_STD_FRACTION * median_horizontal_std(&off.solution, from);
                    let limit = ZUPT_RATIO * max_off_m + zupt_eps_m;
                    if !(zupt_on_common_m <= limit) {
                        failures.push(format!(
                            "ZUPT made it worse: {zupt_on_common_m:.2} m on > {limit:.2} m \
                             (off {max_off_m:.2} m)"
                        ));
                    }
                }
                (Some(_), off_aligned) => notes.push(format!(
                    "no ZUPT comparison: with ZUPT off {}",
                    match (off_aligned, off.aligned_s) {
                        (Some(a), _) => format!("aligned at {a:.1} s"),
                        (None, Some(_)) => "undecided at the end of the data".to_string(),
                        (None, None) => "never aligned".to_string(),
                    }
                )),
                (None, _) => {}
            }
            if on.resets > 0 {
                failures.push(format!("{} GNSS resets", on.resets));
            }
            Outcome {
                draw,
                start_s,
                on,
                off,
                max_on_m,
                max_off_m,
                zupt_on_common_m,
                zupt_eps_m,
                failures,
                notes,
            }
        })
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    outcomes
}

fn draws() -> Vec<Draw> {
    let env = |k: &str| std::env::var(k).ok().map(|v| v.parse::<u64>().expect(k));
    let (cars, drones): (Vec<u64>, Vec<u64>) = match env("NAVFUSE_ROBUSTNESS_DRAWS") {
        Some(n) => {
            let first = env("NAVFUSE_ROBUSTNESS_FIRST_SEED").unwrap_or(1);
            ((first..first + n).collect(), (first..first + n).collect())
        }
        None => (CAR_SEEDS.to_vec(), DRONE_SEEDS.to_vec()),
    };
    let car = cars.into_iter().map(|seed| Draw {
        vehicle: Vehicle::Car,
        seed,
    });
    let drone = drones.into_iter().map(|seed| Draw {
        vehicle: Vehicle::Drone,
        seed,
    });
    car.chain(drone).collect()
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |t| format!("{t:.1}"))
}

/// Metres with 3 decimals, or `-` for a figure that was not scored.
fn fmt_m(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3}")
    } else {
        "-".to_string()
    }
}

fn table(outcomes: &[Outcome]) -> String {
    let mut t = String::new();
    writeln!(
        t,
        "start: rest (t = 0) or --start (s); aligned: alignment time (s), ZUPT on and (off); \
         max on: max horizontal error from alignment + {SETTLE_S} s, ZUPT on; max off: the \
         same with ZUPT off over the span both runs share; eps: the ZUPT comparison's epsilon; \
         resets: GNSS resets, ZUPT on"
    )
    .unwrap();
    writeln!(
        t,
        "{:<24} {:>7} {:>8} {:>8} {:>9} {:>9} {:>7} {:>6}  verdict",
        "draw", "start", "aligned", "(off)", "max on m", "max off", "eps m", "resets"
    )
    .unwrap();
    for o in outcomes {
        writeln!(
            t,
            "{:<24} {:>7} {:>8} {:>8} {:>9} {:>9} {:>7} {:>6}  {}",
            o.draw.name(),
            o.start_s.map_or("rest".to_string(), |s| format!("{s:.1}")),
            fmt_opt(o.on.aligned_s),
            fmt_opt(o.off.aligned_s),
            fmt_m(o.max_on_m),
            fmt_m(o.max_off_m),
            fmt_m(o.zupt_eps_m),
            o.on.resets,
            if o.failures.is_empty() {
                "ok".to_string()
            } else {
                o.failures.join("; ")
            } + &o
                .notes
                .iter()
                .map(|n| format!(" ({n})"))
                .collect::<String>()
        )
        .unwrap();
    }
    t
}

/// Median, 90th percentile and maximum of the finite values (NaN when none).
fn quantiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.9), v[v.len() - 1])
}

fn distribution(outcomes: &[Outcome]) -> String {
    let mut t = String::new();
    for vehicle in [Vehicle::Car, Vehicle::Drone] {
        for moving in [false, true] {
            let rows: Vec<&Outcome> = outcomes
                .iter()
                .filter(|o| o.draw.vehicle == vehicle && o.start_s.is_some() == moving)
                .collect();
            if rows.is_empty() {
                continue;
            }
            let q = |v: Vec<f64>, unit: &str| {
                let (m, p90, max) = quantiles(v);
                format!("median {m:.3}{unit}, 90% {p90:.3}{unit}, max {max:.3}{unit}")
            };
            let count = |f: &dyn Fn(&Outcome) -> bool| rows.iter().filter(|o| f(o)).count();
            let has = |o: &Outcome, what: &str| o.failures.iter().any(|f| f.contains(what));
            writeln!(
                t,
                "{:?} from {}: {} draws\n  max horizontal error after alignment + {SETTLE_S} s: \
                 {}\n  alignment after the start (an undecided bank counts at the end of the data): {}\n  ZUPT on / off max error: {}\n  \
                 failures: {} in all ({} not aligned in time, {} diverged, {} with resets, \
                 {} made worse by ZUPT)",
                vehicle,
                if moving { "motion" } else { "rest" },
                rows.len(),
                q(rows.iter().map(|o| o.max_on_m).collect(), " m"),
                q(
                    rows.iter()
                        .filter_map(|o| o.on.aligned_s.map(|a| a - o.start_s.unwrap_or(0.0)))
                        .collect(),
                    " s"
                ),
                q(
                    rows.iter()
                        .filter(|o| o.max_off_m.is_finite())
                        .map(|o| o.zupt_on_common_m / o.max_off_m)
                        .collect(),
                    ""
                ),
                count(&|o| !o.failures.is_empty()),
                count(&|o| has(o, "alignment never") || has(o, "too late")),
                count(&|o| has(o, "diverged")),
                count(&|o| o.on.resets > 0),
                count(&|o| has(o, "ZUPT made it worse")),
            )
            .unwrap();
        }
    }
    t
}

#[test]
fn robustness_matrix_stop_and_go_car_and_drone_from_rest_and_in_motion() {
    let draws = draws();
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get().min(8));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Vec<Outcome>)>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&d) = draws.get(i) else { break };
                let o = run_draw(d);
                results.lock().unwrap().push((i, o));
            });
        }
    });
    let mut results = results.into_inner().unwrap();
    results.sort_by_key(|(i, _)| *i);
    let outcomes: Vec<Outcome> = results.into_iter().flat_map(|(_, o)| o).collect();
    let table = table(&outcomes);
    let dist = distribution(&outcomes);
    println!("{table}\n{dist}");
    let failed: Vec<String> = outcomes
        .iter()
        .filter(|o| !o.failures.is_empty())
        .map(|o| {
            format!(
                "{} from {}: {}",
                o.draw.name(),
                o.start_s
                    .map_or("rest".to_string(), |s| format!("{s:.1} s")),
                o.failures.join("; ")
            )
        })
        .collect();
    assert!(
        failed.is_empty(),
        "{} of {} runs fail the robustness matrix:\n{}\n\n{table}\n{dist}",
        failed.len(),
        outcomes.len(),
        failed.join("\n")
    );
}
