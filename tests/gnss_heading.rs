//! Issue 24: the dual-antenna GNSS heading on gnss-ins-sim's car_mems. Each test writes a
//! copy of the set's `gnss.csv` with `heading_deg` / `heading_std_deg` columns made from the
//! truth yaw plus white noise (0.3 deg std at the GNSS rate, 1 Hz; fixed seeds), and judges
//! the result over several seeds. car_mems is one IMU draw: the outage question is asked
//! again over independent IMU draws of `navfuse simulate` (no shared data needed).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::*;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

const NOISE_DEG: f64 = 0.3;
const SEEDS: [u64; 6] = [1, 2, 3, 4, 5, 6];

fn car(data: &Path) -> PathBuf {
    data.join("gnss-ins-sim").join("car_mems")
}

/// Truth yaw (deg) and speed (m/s) by tenth of a second.
fn truth(d: &Path) -> HashMap<i64, (f64, f64)> {
    let text = std::fs::read_to_string(d.join("truth.csv")).expect("truth");
    let mut lines = text.lines();
    let h: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| h.iter().position(|x| *x == n).unwrap();
    let (t, yaw, vn, ve) = (col("t_s"), col("yaw_deg"), col("vel_n"), col("vel_e"));
    lines
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            ((c[t] * 10.0).round() as i64, (c[yaw], c[vn].hypot(c[ve])))
        })
        .collect()
}

/// `gnss.csv` with a heading column: truth yaw + `offset_deg` (the baseline's yaw in the
/// body) + white noise, then `fault(t, heading)` for injected errors.
fn with_heading(
    d: &Path,
    dst: &Path,
    seed: u64,
    offset_deg: f64,
    fault: impl Fn(f64, f64) -> f64,
) -> PathBuf {
    let yaw = truth(d);
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, NOISE_DEG).unwrap();
    let text = std::fs::read_to_string(d.join("gnss.csv")).expect("gnss");
    let mut lines = text.lines();
    let mut out = format!("{},heading_deg,heading_std_deg\n", lines.next().unwrap());
    for l in lines {
        let t: f64 = l.split(',').next().unwrap().parse().unwrap();
        let (y, _) = yaw[&((t * 10.0).round() as i64)];
        let h = fault(t, y + offset_deg + noise.sample(&mut rng));
        out.push_str(&format!("{l},{h:.4},{NOISE_DEG}\n"));
    }
    std::fs::write(dst, out).unwrap();
    dst.to_path_buf()
}

fn replay(cfg: &Path, d: &Path, gnss: &Path, sol: &Path, extra: &[&str]) -> String {
    run_files("replay", cfg, &d.join("imu.csv"), gnss, sol, extra)
}

fn car_config() -> PathBuf {
    config("gnss-ins-sim-car-mems.toml")
}

/// The car config with a `[gnss.heading]` section appended.
fn config_with(dir: &Path, section: &str) -> PathBuf {
    let mut text = std::fs::read_to_string(car_config()).unwrap();
    text.push_str("\n[gnss.heading]\n");
    text.push_str(section);
    let p = dir.join("car-heading.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn yaw_rms(sol: &Path, d: &Path, start: f64) -> (f64, f64) {
    let s = evaluate(sol, &d.join("truth.csv"), &["--start", &start.to_string()]);
    (num(&s, &["yaw_deg", "rms"]), num(&s, &["yaw_deg", "max"]))
}

/// `alignment done at T s` of a replay summary.
fn aligned_at(out: &str) -> f64 {
    let line = out
        .lines()
        .find_map(|l| l.strip_prefix("alignment done at "))
        .unwrap_or_else(|| panic!("no alignment in:\n{out}"));
    numbers(line)[0]
}

#[test]
fn issue_24_car_mems_yaw_rms_with_heading_over_seeds() {
    let Some(data) = shared_data() else { return };
    let d = car(&data);
    let dir = scratch("heading-rms");
    let sol = dir.join("sol.csv");
    replay(&car_config(), &d, &d.join("gnss.csv"), &sol, &[]);
    let (without, _) = yaw_rms(&sol, &d, 60.0);
    let mut all = Vec::new();
    let inn = dir.join("innovations.csv");
    for seed in SEEDS {
        let g = with_heading(&d, &dir.join("gnss.csv"), seed, 0.0, |_, h| h);
        let out = replay(
            &car_config(),
            &d,
            &g,
            &sol,
            &["--innovations", inn.to_str().unwrap()],
        );
        // The heading innovations are consistent: their mean NIS within the chi-square
        // 99.9% band of its count.
        let nis: Vec<f64> = std::fs::read_to_string(&inn)
            .unwrap()
            .lines()
            .skip(1)
            .filter(|l| l.split(',').nth(1) == Some("gnss_heading"))
            .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
            .collect();
        let n = nis.len();
        let mean = nis.iter().sum::<f64>() / n as f64;
        let (lo, hi) = (
            navfuse_filter::chi2::chi2_quantile(0.0005, n) / n as f64,
            navfuse_filter::chi2::chi2_quantile(0.9995, n) / n as f64,
        );
        println!("seed {seed}: heading NIS mean {mean:.3} over {n} (band {lo:.3}..{hi:.3})");
        assert!(
            n == 644 && mean >= lo && mean <= hi,
            "seed {seed}: {mean} over {n}"
        );
        assert!(
            summary_line(&out, "alignment").contains("dual-antenna GNSS heading"),
            "{out}"
        );
        assert!(
            summary_line(&out, "gnss heading").starts_with("644 used"),
            "{out}"
        );
        let (rms, max) = yaw_rms(&sol, &d, 60.0);
        println!("seed {seed}: yaw rms after 60 s {rms:.4} deg (max {max:.3}); without heading {without:.4}");
        assert!(
            rms < without,
            "seed {seed}: {rms} not better than {without}"
        );
        assert!(rms <= 0.13, "seed {seed}: {rms}");
        all.push(rms);
        assert_no_nan(&sol);
    }
    let pooled = (all.iter().map(|x| x * x).sum::<f64>() / all.len() as f64).sqrt();
    println!(
        "car_mems yaw rms after 60 s over {} seeds: {pooled:.4} deg (without heading {without:.4})",
        all.len()
    );
    assert!(pooled <= 0.10, "{pooled} over {all:?}");
}

/// `--start` at times in motion: yaw from the first valid heading, aligned within 3 s of it,
/// no bank; the yaw stays right from then on.
#[test]
fn issue_24_start_in_motion_aligns_within_3_s_of_the_first_heading() {
    let Some(data) = shared_data() else { return };
    let d = car(&data);
    let speed = truth(&d);
    let dir = scratch("heading-start");
    let sol = dir.join("sol.csv");
    let g = with_heading(&d, &dir.join("gnss.csv"), 7, 0.0, |_, h| h);
    for start in [70.0f64, 130.0, 250.0, 333.0, 421.0] {
        let v = speed[&((start * 10.0) as i64)].1;
        assert!(v > 2.0, "the car must be moving at {start} s ({v} m/s)");
        let out = replay(
            &car_config(),
            &d,
            &g,
            &sol,
            &["--start", &start.to_string()],
        );
        let method = summary_line(&out, "alignment");
        assert!(
            method.contains("in motion") && method.contains("dual-antenna GNSS heading"),
            "{out}"
        );
        // The first valid heading is the first epoch at or after the start (1 Hz, whole s).
        let first_heading = start.ceil();
        let t = aligned_at(&out);
        let (rms, max) = yaw_rms(&sol, &d, t);
        println!("start {start}: aligned at {t:.3} s ({:.3} s after the first heading), yaw rms {rms:.4} max {max:.3} deg", t - first_heading);
        assert!(t - first_heading <= 3.0, "start {start}: aligned at {t}");
        assert!(max <= 1.0 && rms <= 0.15, "start {start}: {rms} {max}");
        assert_no_nan(&sol);
    }
}

/// Mean and standard error of the paired differences `with[i] - without[i]`.
fn paired(with: &[f64], without: &[f64]) -> (f64, f64) {
    let d: Vec<f64> = with.iter().zip(without).map(|(a, b)| a - b).collect();
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Element-wise mean of equally long rows.
fn column_means(rows: &[Vec<f64>]) -> Vec<f64> {
    (0..rows[0].len())
        .map(|i| rows.iter().map(|r| r[i]).sum::<f64>() / rows.len() as f64)
        .collect()
}

/// Outage runs: each inner list is one replay with those 30 s outages (starts in s, far
/// enough apart for the filter to recover between them).
fn outage_runs(first: &[f64], offsets: &[f64]) -> Vec<Vec<f64>> {
    offsets
        .iter()
        .map(|o| first.iter().map(|s| s + o).collect())
        .collect()
}

/// The maximum horizontal error of each 30 s outage, and the yaw error (deg) at each
/// outage's start, in the order of `runs` flattened.
fn gap_maxima(
    cfg: &Path,
    d: &Path,
    gnss: &Path,
    sol: &Path,
    runs: &[Vec<f64>],
) -> (Vec<f64>, Vec<f64>) {
    let truth_yaw = truth(d);
    let (mut maxima, mut yaw0) = (Vec::new(), Vec::new());
    for starts in runs {
        let windows: Vec<String> = starts.iter().map(|s| format!("{s}:30")).collect();
        let mut extra = Vec::new();
        let mut gaps = Vec::new();
        for w in &windows {
            extra.extend(["--gnss-outage", w.as_str()]);
            gaps.extend(["--gaps", w.as_str()]);
        }
        replay(cfg, d, gnss, sol, &extra);
        let s = evaluate(sol, &d.join("truth.csv"), &gaps);
        maxima.extend(
            (0..starts.len()).map(|i| num(&s, &["gaps", &i.to_string(), "max_horizontal_m"])),
        );
        let (t, yaw) = (values(sol, "time_s"), values(sol, "yaw_deg"));
        for s in starts {
            let k = t
                .iter()
                .position(|x| (x - s).abs() < 1e-6)
                .expect("a row at the outage start");
            let truth = truth_yaw[&((s * 10.0).round() as i64)].0;
            yaw0.push((yaw[k] - truth + 180.0).rem_euclid(360.0) - 180.0);
        }
    }
    (maxima, yaw0)
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Outages of 30 s on car_mems: the heading goes with the GNSS epoch, as in a receiver (a
/// dual-antenna heading is a carrier-phase solution between the antennas: no satellites, no
/// heading), so inside an outage the filter dead-reckons with the yaw it had at the start.
///
/// What the heading can and cannot do for the drift (figures in the session report): it
/// takes the yaw error at the outage starts from 0.20 to 0.07 deg RMS (asserted below), but
/// a yaw error only turns the specific force sideways, worth at most a few metres in 30 s
/// when the car accelerates or turns; the maxima (0.7-17 m) are made by the velocity error
/// and the split between tilt and horizontal accelerometer bias at the start, which GNSS
/// position and velocity observe only as their sum until the car turns, and which the
/// heading does not observe at all. Those differ between the runs with and without a
/// heading by chance (within their std), and one run's window beats the other's either way.
/// So the comparison is statistical: the outage windows are the draws (20 of them, each
/// starting from its own error state), each window's maximum with the heading is the mean
/// over three heading-noise seeds, and the paired difference (with minus without) must not
/// be significantly positive: its mean at most two standard errors (one-sided, about 98%).
/// A nearly perfect heading (0.02 deg) is held to the same.
#[test]
fn issue_24_outage_gap_maxima_no_worse_with_heading() {
    let Some(data) = shared_data() else { return };
    let d = car(&data);
    let dir = scratch("heading-outage");
    let sol = dir.join("sol.csv");
    let runs = outage_runs(
        &[100.0, 200.0, 300.0, 400.0, 500.0],
        &[0.0, 25.0, 50.0, 75.0],
    );
    let (without, yaw_without) = gap_maxima(&car_config(), &d, &d.join("gnss.csv"), &sol, &runs);
    println!(
        "without heading: gap maxima {without:.2?}, mean {:.3} m; yaw error at the starts {:.3} deg rms",
        mean(&without),
        rms(&yaw_without)
    );
    let mut with = Vec::new();
    let mut yaw_with = Vec::new();
    for seed in [1, 2, 3] {
        let g = with_heading(&d, &dir.join("gnss.csv"), seed, 0.0, |_, h| h);
        let (m, y) = gap_maxima(&car_config(), &d, &g, &sol, &runs);
        println!(
            "seed {seed}: gap maxima {m:.2?}, mean {:.3} m; yaw error at the starts {:.3} deg rms",
            mean(&m),
            rms(&y)
        );
        with.push(m);
        yaw_with.extend(y);
    }
    let with = column_means(&with);
    let (diff, se) = paired(&with, &without);
    println!(
        "with heading (mean of 3 seeds): mean {:.3} m against {:.3}; paired difference {diff:+.3} m, standard error {se:.3} m over {} windows",
        mean(&with),
        mean(&without),
        with.len()
    );
    assert!(
        rms(&yaw_with) < 0.6 * rms(&yaw_without),
        "the heading must shrink the yaw error the outages start with: {} against {}",
        rms(&yaw_with),
        rms(&yaw_without)
    );
    assert!(
        diff <= 2.0 * se,
        "gap maxima with the heading significantly worse: {diff} m (se {se}) from {with:?} against {without:?}"
    );

    // The same yaw without its noise, claimed at 0.02 deg.
    let exact = dir.join("gnss-exact.csv");
    with_heading(&d, &exact, 0, 0.0, |_, h| h);
    let truth_yaw = truth(&d);
    let text = std::fs::read_to_string(&exact).unwrap();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        let t: f64 = c[0].parse().unwrap();
        let y = truth_yaw[&((t * 10.0).round() as i64)].0;
        let n = c.len();
        out.push_str(&format!("{},{y:.5},0.02\n", c[..n - 2].join(",")));
    }
    std::fs::write(&exact, out).unwrap();
    let (perfect, yaw_perfect) = gap_maxima(&car_config(), &d, &exact, &sol, &runs);
    let (diff, se) = paired(&perfect, &without);
    println!(
        "nearly perfect heading: gap maxima {perfect:.2?}, mean {:.3} m, yaw error at the starts {:.3} deg rms; paired difference {diff:+.3} m, se {se:.3}",
        mean(&perfect),
        rms(&yaw_perfect)
    );
    assert!(
        diff <= 2.0 * se,
        "gap maxima with a perfect heading significantly worse: {diff} (se {se})"
    );
}

/// The same question over independent IMU draws: `navfuse simulate`'s car (one path; the
/// IMU noise and bias drift drawn from each seed), GNSS at car_mems' accuracy (5 m, 0.05
/// m/s), the simulated sensor's noise model with the turn-on biases unknown (no
/// `[initial]`: the filter levels and finds its yaw itself, from the bank or the heading),
/// the heading from the truth yaw plus 0.3 deg white noise. Ten 30 s outages per draw; each
/// draw's mean paired difference is one sample, and their mean over twelve draws must be at
/// most two standard errors above zero. Needs no shared data.
#[test]
fn issue_24_outage_gap_maxima_over_simulated_imu_draws() {
    let dir = scratch("heading-outage-sim");
    let runs = outage_runs(&[100.0, 200.0, 300.0, 400.0, 500.0], &[0.0, 50.0]);
    let mut per_draw = Vec::new();
    let (mut all_with, mut all_without) = (Vec::new(), Vec::new());
    for seed in 1..=12u64 {
        let sim = dir.join(format!("sim{seed}"));
        navfuse_ok(&[
            "simulate",
            "-q",
            "--scenario",
            "car",
            "--duration-s",
            "640",
            "--seed",
            &seed.to_string(),
            "--gnss-pos-std-m",
            "5,5,7",
            "--gnss-vel-std-mps",
            "0.05,0.05,0.05",
            "--out-dir",
            sim.to_str().unwrap(),
        ]);
        // The simulated unit's [imu] section, its turn-on biases unknown.
        let written = std::fs::read_to_string(sim.join("config.toml")).unwrap();
        let imu: Vec<&str> = written
            .lines()
            .skip_while(|l| l.trim() != "[imu]")
            .skip(1)
            .take_while(|l| !l.starts_with('['))
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .collect();
        assert!(imu.iter().any(|l| l.starts_with("gyro_arw")), "{written}");
        let cfg = sim.join("nav.toml");
        std::fs::write(
            &cfg,
            format!(
                "[imu]\n{}\naccel_bias_initial_std_mps2 = 0.1\ngyro_bias_initial_std_dph = 10.0\n\n\
                 [gnss]\npos_std_m = [5.0, 5.0, 7.0]\nvel_std_mps = [0.05, 0.05, 0.05]\n",
                imu.join("\n")
            ),
        )
        .unwrap();
        let sol = sim.join("sol.csv");
        let (without, _) = gap_maxima(&cfg, &sim, &sim.join("gnss.csv"), &sol, &runs);
        let g = with_heading(
            &sim,
            &sim.join("gnss-heading.csv"),
            100 + seed,
            0.0,
            |_, h| h,
        );
        let (with, _) = gap_maxima(&cfg, &sim, &g, &sol, &runs);
        let (diff, _) = paired(&with, &without);
        println!(
            "draw {seed}: gap maxima mean {:.3} m with heading, {:.3} without; paired difference {diff:+.3} m",
            mean(&with),
            mean(&without)
        );
        per_draw.push(diff);
        all_with.extend(with);
        all_without.extend(without);
    }
    let zeros = vec![0.0; per_draw.len()];
    let (diff, se) = paired(&per_draw, &zeros);
    println!(
        "over {} draws: gap maxima mean {:.3} m with heading, {:.3} without; paired difference {diff:+.3} m, standard error {se:.3} m",
        per_draw.len(),
        mean(&all_with),
        mean(&all_without)
    );
    assert!(
        diff <= 2.0 * se,
        "gap maxima with the heading significantly worse over the draws: {per_draw:?}"
    );
}

/// A baseline turned 90 deg in the body (antennas across the car), the config saying so by
/// its yaw or by the two antenna positions.
#[test]
fn issue_24_baseline_turned_90_deg() {
    let Some(data) = shared_data() else { return };
    let d = car(&data);
    let dir = scratch("heading-90");
    let sol = dir.join("sol.csv");
    for (section, seeds) in [
        ("baseline_yaw_deg = 90\n", [1u64, 2, 3]),
        (
            "antenna1_m = [0.2, -0.6, -1.5]\nantenna2_m = [0.2, 0.6, -1.5]\n",
            [4, 5, 6],
        ),
    ] {
        let cfg = config_with(&dir, section);
        let mut all = Vec::new();
        for seed in seeds {
            let g = with_heading(&d, &dir.join("gnss.csv"), seed, 90.0, |_, h| h);
            let out = replay(&cfg, &d, &g, &sol, &[]);
            assert!(
                summary_line(&out, "gnss heading").starts_with("644 used"),
                "{out}"
            );
            let (rms, max) = yaw_rms(&sol, &d, 60.0);
            println!(
                "{}, seed {seed}: yaw rms {rms:.4} max {max:.3} deg",
                section.trim().replace('\n', ", ")
            );
            all.push(rms);
        }
        let pooled = (all.iter().map(|x| x * x).sum::<f64>() / all.len() as f64).sqrt();
        assert!(pooled <= 0.10, "{section}: {all:?}");
    }
}

/// Heading epochs flipped by 180 deg (antennas swapped, a wrong carrier fix) for 10 s,
/// biased by 20 deg for 10 s (multipath), and flipped every other epoch for 10 s: each one
/// rejected by the gate and counted, the yaw error within 1 deg throughout.
#[test]
fn issue_24_flipped_and_biased_headings_are_rejected() {
    let Some(data) = shared_data() else { return };
    let d = car(&data);
    let dir = scratch("heading-faults");
    let sol = dir.join("sol.csv");
    let inn = dir.join("innovations.csv");
    let faulty = |t: f64| -> f64 {
        if (150.0..160.0).contains(&t) {
            180.0
        } else if (300.0..310.0).contains(&t) {
            20.0
        } else if (450.0..460.0).contains(&t) && (t as i64) % 2 == 1 {
            180.0
        } else {
            0.0
        }
    };
    for seed in [1, 2, 3] {
        let g = with_heading(&d, &dir.join("gnss.csv"), seed, 0.0, |t, h| h + faulty(t));
        let out = replay(
            &car_config(),
            &d,
            &g,
            &sol,
            &["--innovations", inn.to_str().unwrap()],
        );
        let counts = numbers(summary_line(&out, "gnss heading"));
        let text = std::fs::read_to_string(&inn).unwrap();
        let mut wrong = (0, 0);
        for l in text.lines().skip(1) {
            let c: Vec<&str> = l.split(',').collect();
            if c[1] != "gnss_heading" {
                continue;
            }
            let t: f64 = c[0].parse().unwrap();
            if faulty(t) != 0.0 {
                wrong.0 += 1;
                assert_eq!(c[5], "0", "seed {seed}: faulty heading at {t} s accepted");
                wrong.1 += 1;
            }
        }
        let (_, max) = yaw_rms(&sol, &d, aligned_at(&out));
        println!("seed {seed}: {} used, {} rejected; {} faulty epochs, all rejected; yaw error max {max:.3} deg", counts[0], counts[1], wrong.0);
        assert_eq!(wrong.0, 25, "seed {seed}");
        // Every faulty epoch and at most a chance rejection or two of good ones.
        assert!(counts[1] >= 25.0 && counts[1] <= 27.0, "{out}");
        assert!(max <= 1.0, "seed {seed}: yaw error max {max}");
        assert_no_nan(&sol);
    }
}

/// The heading lost after 200 s (empty cells, as a receiver that lost its second antenna
/// writes): the filter carries on with GNSS position and velocity; the yaw error stays
/// within 1 deg and no worse than a run that never had a heading, 60 s after the loss on.
#[test]
fn issue_24_heading_lost_falls_back_to_the_other_aids() {
    let Some(data) = shared_data() else { return };
    let d = car(&data);
    let dir = scratch("heading-lost");
    let sol = dir.join("sol.csv");
    replay(&car_config(), &d, &d.join("gnss.csv"), &sol, &[]);
    let (without, _) = yaw_rms(&sol, &d, 260.0);
    for seed in [1, 2, 3] {
        let g = with_heading(&d, &dir.join("gnss.csv"), seed, 0.0, |_, h| h);
        // Empty heading cells from 200 s on.
        let text = std::fs::read_to_string(&g).unwrap();
        let mut lines = text.lines();
        let mut out = format!("{}\n", lines.next().unwrap());
        for l in lines {
            let c: Vec<&str> = l.split(',').collect();
            let t: f64 = c[0].parse().unwrap();
            if t >= 200.0 {
                let n = c.len();
                out.push_str(&format!("{},,\n", c[..n - 2].join(",")));
            } else {
                out.push_str(l);
                out.push('\n');
            }
        }
        std::fs::write(&g, out).unwrap();
        let summary = replay(&car_config(), &d, &g, &sol, &[]);
        assert!(
            summary_line(&summary, "gnss heading").starts_with("200 used, 0 rejected"),
            "{summary}"
        );
        assert!(
            summary_line(&summary, "gnss position").ends_with(" 0 rejected"),
            "{summary}"
        );
        let (_, max) = yaw_rms(&sol, &d, aligned_at(&summary));
        let (after, _) = yaw_rms(&sol, &d, 260.0);
        println!("seed {seed}: heading until 200 s: yaw error max {max:.3} deg, rms from 260 s {after:.4} (never a heading: {without:.4})");
        assert!(max <= 1.0, "seed {seed}: {max}");
        assert!(
            after <= 1.1 * without,
            "seed {seed}: {after} against {without}"
        );
    }
}
