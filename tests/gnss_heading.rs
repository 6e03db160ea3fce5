//! Issue 24: the dual-antenna GNSS heading on gnss-ins-sim's car_mems. Each test writes a
//! copy of the set's `gnss.csv` with `heading_deg` / `heading_std_deg` columns made from the
//! truth yaw plus white noise (0.3 deg std at the GNSS rate, 1 Hz; fixed seeds), and judges
//! the result over several seeds.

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

/// Outages of 30 s (the heading goes with the GNSS epoch, as it does in a receiver): the gap
/// maxima with the heading no worse than without. One outage's maximum depends on the sign
/// of the yaw error it starts with: these drifts are dominated by the velocity and lateral
/// accelerometer-bias errors at the outage's start, which the heading does not observe, and a
/// yaw error of the right sign partly cancels them (the run without a heading has 0.2 deg of
/// yaw error to do that with). So ten windows (two runs of five) per seed are judged by their
/// mean, within 5% of the run without a heading; a nearly perfect heading (0.02 deg) is
/// printed beside them to show what the yaw alone is worth here.
#[test]
fn issue_24_outage_gap_maxima_no_worse_with_heading() {
    let Some(data) = shared_data() else { return };
    let d = car(&data);
    let dir = scratch("heading-outage");
    let sol = dir.join("sol.csv");
    let windows = [
        ["100:30", "200:30", "300:30", "400:30", "500:30"],
        ["150:30", "250:30", "350:30", "450:30", "550:30"],
    ];
    let maxima = |gnss: &Path| -> Vec<f64> {
        let mut all = Vec::new();
        for w in &windows {
            let mut extra = Vec::new();
            let mut gaps = Vec::new();
            for o in w {
                extra.extend(["--gnss-outage", o]);
                gaps.extend(["--gaps", o]);
            }
            replay(&car_config(), &d, gnss, &sol, &extra);
            let s = evaluate(&sol, &d.join("truth.csv"), &gaps);
            all.extend(
                (0..w.len()).map(|i| num(&s, &["gaps", &i.to_string(), "max_horizontal_m"])),
            );
        }
        all
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let without = maxima(&d.join("gnss.csv"));
    println!(
        "without heading: gap maxima {without:.2?}, mean {:.3} m",
        mean(&without)
    );
    let exact = dir.join("gnss-exact.csv");
    with_heading(&d, &exact, 0, 0.0, |_, h| h);
    // The same yaw without its noise, claimed at 0.02 deg.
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
    let perfect = maxima(&exact);
    println!(
        "nearly perfect heading: gap maxima {perfect:.2?}, mean {:.3} m",
        mean(&perfect)
    );
    assert!(
        mean(&perfect) <= 1.05 * mean(&without),
        "{perfect:?} against {without:?}"
    );
    for seed in [1, 2, 3] {
        let g = with_heading(&d, &dir.join("gnss.csv"), seed, 0.0, |_, h| h);
        let with = maxima(&g);
        println!(
            "seed {seed}: gap maxima {with:.2?}, mean {:.3} m",
            mean(&with)
        );
        assert!(
            mean(&with) <= 1.05 * mean(&without),
            "seed {seed}: {with:?} against {without:?}"
        );
    }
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
