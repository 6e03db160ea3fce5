//! Issue 18 items 3 and 4: a zero-velocity update that cannot hurt, and every aiding update
//! gated and logged. Reference data from ../shared/data; without it the data tests print
//! the skip line and pass, except under CI=true, where missing data is a failure.

mod common;
use common::*;
use std::path::{Path, PathBuf};

/// The shared data, or `None` (skipped; under CI a missing copy fails in `shared_data`).
fn data() -> Option<PathBuf> {
    shared_data()
}

/// A copy of a config with zero-velocity updates off (the configs used here have no [zupt]).
fn zupt_off(cfg: &Path, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(cfg).unwrap();
    assert!(
        !text.contains("[zupt]"),
        "{} has a [zupt] section",
        cfg.display()
    );
    let out = dir.join("zupt-off.toml");
    std::fs::write(&out, format!("{text}\n[zupt]\nenabled = false\n")).unwrap();
    out
}

/// Maximum horizontal error inside each window of a run.
fn gap_maxima(sol: &Path, truth: &Path, kf_gins: bool, gaps: &[&str]) -> Vec<f64> {
    let mut extra: Vec<&str> = Vec::new();
    if kf_gins {
        extra.extend(["--truth-format", "kf-gins"]);
    }
    for g in gaps {
        extra.extend(["--gaps", g]);
    }
    let s = evaluate(sol, truth, &extra);
    (0..gaps.len())
        .map(|i| num(&s, &["gaps", &i.to_string(), "max_horizontal_m"]))
        .collect()
}

/// One set and outage variant, run with zero-velocity updates on and off: the gap maxima
/// of each.
struct Variant<'a> {
    name: &'a str,
    cfg: PathBuf,
    imu: PathBuf,
    gnss: PathBuf,
    truth: PathBuf,
    kf_gins: bool,
    outages: &'a [&'a str],
    gaps: &'a [&'a str],
}

impl Variant<'_> {
    fn run(&self) -> (Vec<f64>, Vec<f64>) {
        let dir = scratch(self.name);
        let off = zupt_off(&self.cfg, &dir);
        let mut extra: Vec<&str> = Vec::new();
        if self.kf_gins {
            extra.extend(["--format", "kf-gins"]);
        }
        for o in self.outages {
            extra.extend(["--gnss-outage", o]);
        }
        let mut maxima = Vec::new();
        for (cfg, tag) in [(&self.cfg, "on"), (&off, "off")] {
            let sol = dir.join(format!("{tag}.csv"));
            run_files("replay", cfg, &self.imu, &self.gnss, &sol, &extra);
            maxima.push(gap_maxima(&sol, &self.truth, self.kf_gins, self.gaps));
        }
        let off = maxima.pop().unwrap();
        let on = maxima.pop().unwrap();
        println!(
            "{}: gap maxima with ZUPT {on:.3?}, without {off:.3?}",
            self.name
        );
        (on, off)
    }
}

fn kfgins(data: &Path, set: &str, cfg: &str, gnss: &str) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let d = data.join(set);
    (
        config(cfg),
        d.join("IMU-synth.txt.gz"),
        d.join(gnss),
        d.join("truth-synth-10hz.nav"),
    )
}

/// The MEMS track given its initial state: the update used to fire while the car crept or
/// braked (9.0 m RMS, 363 GNSS rejections, 21 resets); KF-GINS measures 0.688 m.
#[test]
fn issue18_mems_track_given_the_initial_state() {
    let Some(data) = data() else { return };
    let (cfg, imu, gnss, truth) = kfgins(
        &data,
        "kfgins-track-mems",
        "kfgins-track-mems.toml",
        "GNSS-synth.txt",
    );
    let dir = scratch("mems-full");
    let sol = dir.join("sol.csv");
    let out = run_files("replay", &cfg, &imu, &gnss, &sol, &["--format", "kf-gins"]);
    let pos = numbers(summary_line(&out, "gnss position"));
    let resets = numbers(summary_line(&out, "gnss resets"))[0];
    let zupt = numbers(summary_line(&out, "zero-velocity updates"));
    let s = evaluate(
        &sol,
        &truth,
        &["--truth-format", "kf-gins", "--start", "456300"],
    );
    let h = num(&s, &["horizontal_m", "rms"]);
    println!(
        "kfgins-track-mems: horizontal rms {h:.3} m, gnss {pos:?}, resets {resets}, zupt {zupt:?}"
    );
    assert!(h <= 0.70, "horizontal rms {h}");
    assert!(pos[1] <= 2.0, "gnss rejected {}", pos[1]);
    assert_eq!(resets, 0.0, "{out}");
    assert!(
        zupt[0] > 1000.0,
        "the stops still get their updates: {zupt:?}"
    );
}

/// The tactical track with two 120 s outages, the second ending in a stop (2.17 m with the
/// old update, 0.62 m without; KF-GINS 0.64 and 0.65 m).
#[test]
fn issue18_tactical_outages_ending_in_a_stop() {
    let Some(data) = data() else { return };
    let (cfg, imu, gnss, truth) = kfgins(
        &data,
        "kfgins-track",
        "kfgins-leador-a15.toml",
        "GNSS-synth.txt",
    );
    let windows = ["457200:120", "458800:120"];
    let (on, off) = Variant {
        name: "tactical-2x120",
        cfg,
        imu,
        gnss,
        truth,
        kf_gins: true,
        outages: &windows,
        gaps: &windows,
    }
    .run();
    for (a, b) in on.iter().zip(&off) {
        assert!(*a <= 1.0, "gap maxima {on:?}");
        assert!(*a <= 1.05 * b, "with ZUPT {on:?}, without {off:?}");
    }
}

/// On the other sets and outage variants the update never makes a gap worse than 5 % over
/// the same run without it.
#[test]
fn issue18_zero_velocity_updates_never_hurt() {
    let Some(data) = data() else { return };
    let mut variants = Vec::new();
    let (cfg, imu, gnss, truth) = kfgins(
        &data,
        "kfgins-track",
        "kfgins-leador-a15.toml",
        "GNSS-synth-outage3x60.txt",
    );
    variants.push(Variant {
        name: "tactical-3x60",
        cfg,
        imu,
        gnss,
        truth,
        kf_gins: true,
        outages: &[],
        gaps: &["457500:60", "458000:60", "458500:60"],
    });
    let (cfg, imu, gnss, truth) = kfgins(
        &data,
        "kfgins-track-mems",
        "kfgins-track-mems.toml",
        "GNSS-synth.txt",
    );
    variants.push(Variant {
        name: "mems-2x120",
        cfg,
        imu,
        gnss,
        truth,
        kf_gins: true,
        outages: &["457200:120", "458800:120"],
        gaps: &["457200:120", "458800:120"],
    });
    // The car stops at about 190-215 s and 480-510 s: outages across both stops.
    let car = data.join("gnss-ins-sim/car_mems");
    variants.push(Variant {
        name: "car-2x60",
        cfg: config("gnss-ins-sim-car-mems.toml"),
        imu: car.join("imu.csv"),
        gnss: car.join("gnss.csv"),
        truth: car.join("truth.csv"),
        kf_gins: false,
        outages: &["170:60", "460:60"],
        gaps: &["170:60", "460:60"],
    });
    let mut worse = Vec::new();
    for v in &variants {
        let (on, off) = v.run();
        for (a, b) in on.iter().zip(&off) {
            if *a > 1.05 * b {
                worse.push(format!("{}: with ZUPT {on:.3?}, without {off:.3?}", v.name));
            }
        }
    }
    assert!(worse.is_empty(), "{worse:#?}");
}

/// The innovation log has a well-formed row for every update of every enabled source: GNSS
/// position and velocity, zero velocity and zero rate, non-holonomic constraint and wheel
/// speed on a simulated car (the project's own simulator), magnetometer and barometer on a
/// PX4 log; and the rows agree with the summary's counters.
#[test]
fn issue18_innovation_log_has_every_enabled_source() {
    let dir = scratch("innovations");
    let sim = dir.join("sim");
    navfuse_ok(&[
        "simulate",
        "--scenario",
        "car",
        "--duration-s",
        "120",
        "--odo-scale",
        "0.01",
        "--seed",
        "1818",
        "--out",
        sim.to_str().unwrap(),
    ]);
    let cfg = sim.join("config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&cfg, format!("{text}\n[nhc]\nenabled = true\n")).unwrap();
    let log = dir.join("inn.csv");
    let out = run_files(
        "replay",
        &cfg,
        &sim.join("imu.csv"),
        &sim.join("gnss.csv"),
        &dir.join("sol.csv"),
        &[
            "--odo",
            sim.join("odo.csv").to_str().unwrap(),
            "--innovations",
            log.to_str().unwrap(),
        ],
    );
    let counts = check_log(&log);
    // The consistency verdict judges every source of the log.
    let verdict = navfuse_ok(&[
        "evaluate",
        "--solution",
        dir.join("sol.csv").to_str().unwrap(),
        "--truth",
        sim.join("truth.csv").to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--innovations",
        log.to_str().unwrap(),
    ]);
    for subject in [
        "GNSS position innovations",
        "GNSS velocity innovations",
        "zero-velocity innovations",
        "zero-rate innovations",
        "non-holonomic innovations",
        "wheel-speed innovations",
    ] {
        assert!(verdict.contains(subject), "no {subject:?} in:\n{verdict}");
    }
    assert!(!verdict.contains("not judged"), "{verdict}");
    for (source, line) in [
        ("gnss_pos", "gnss position"),
        ("gnss_vel", "gnss velocity"),
        ("zupt", "zero-velocity updates"),
        ("zaru", "zero-rate updates"),
        ("nhc", "non-holonomic constraint"),
        ("odo", "wheel speed"),
    ] {
        let n = numbers(summary_line(&out, line));
        let (used, rejected) = counts.get(source).copied().unwrap_or_default();
        assert!(used > 0, "no accepted {source} rows: {counts:?}");
        assert_eq!(
            (used as f64, rejected as f64),
            (n[0], n[1]),
            "{source} rows against the summary:\n{out}"
        );
    }

    let Some(data) = data() else { return };
    let px4 = dir.join("px4-baro.toml");
    let text = std::fs::read_to_string(config("px4-default.toml")).unwrap();
    assert!(!text.contains("[baro]"));
    std::fs::write(&px4, format!("{text}\n[baro]\nenabled = true\n")).unwrap();
    let log = dir.join("inn-log.csv");
    let ulg = data.join("logs/px4_sitl_mission/px4_sitl_mission.ulg");
    navfuse_ok(&[
        "replay",
        "-q",
        ulg.to_str().unwrap(),
        "--config",
        px4.to_str().unwrap(),
        "--out",
        dir.join("sol-log.csv").to_str().unwrap(),
        "--innovations",
        log.to_str().unwrap(),
    ]);
    let counts = check_log(&log);
    for source in ["gnss_pos", "mag", "baro"] {
        assert!(
            counts.get(source).is_some_and(|c| c.0 > 0),
            "no accepted {source} rows: {counts:?}"
        );
    }
}

/// Check every row of an innovation log; rows used and rejected per source.
fn check_log(path: &Path) -> std::collections::BTreeMap<String, (u64, u64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("time_s,source,dof,nis,test_ratio,accepted")
    );
    let mut counts = std::collections::BTreeMap::<String, (u64, u64)>::new();
    let mut last_t = f64::NEG_INFINITY;
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        assert_eq!(c.len(), 6, "{l}");
        let t: f64 = c[0].parse().unwrap();
        assert!(t >= last_t - 1.0, "time runs back: {l}");
        last_t = last_t.max(t);
        let dof: usize = c[2].parse().unwrap();
        let want = match c[1] {
            "gnss_pos" | "gnss_vel" | "zupt" | "zaru" => 3,
            "nhc" => 2,
            "odo" | "mag" | "baro" => 1,
            other => panic!("unknown source {other}: {l}"),
        };
        assert_eq!(dof, want, "{l}");
        let accepted = c[5] == "1";
        if accepted {
            let (nis, ratio): (f64, f64) = (c[3].parse().unwrap(), c[4].parse().unwrap());
            assert!(nis >= 0.0 && (0.0..=1.0).contains(&ratio), "{l}");
        }
        let e = counts.entry(c[1].to_string()).or_default();
        if accepted {
            e.0 += 1;
        } else {
            e.1 += 1;
        }
    }
    counts
}

/// Found by issue 24's outage study: a stop deep in a GNSS outage went unseen when the
/// filter's velocity error (0.3 m/s after 30 s of MEMS dead reckoning) stood at four times
/// its own std, because the speed test allowed two sigma of a 3-D error norm (passed by only
/// 74 % of a consistent filter's stops). car_mems, 30 s outages ending 4 to 20 s into each of
/// its two stops: every stop inside an outage gets its zero-velocity updates (at least two
/// per second of the stop inside the window; about nine when found), and the window's
/// maximum horizontal error is no worse than without them (470:30 was 15.4 m, 2.3 m now).
#[test]
fn issue24_zero_velocity_found_deep_in_an_outage() {
    let Some(data) = data() else { return };
    let car = data.join("gnss-ins-sim/car_mems");
    let (cfg, truth) = (config("gnss-ins-sim-car-mems.toml"), car.join("truth.csv"));
    let dir = scratch("zupt-deep-outage");
    let off = zupt_off(&cfg, &dir);
    let (t, vn, ve) = (
        values(&truth, "t_s"),
        values(&truth, "vel_n"),
        values(&truth, "vel_e"),
    );
    let truth_dt = t[1] - t[0];
    let mut missed = Vec::new();
    for start in [170.0, 175.0, 180.0, 460.0, 465.0, 470.0] {
        let end = start + 30.0;
        let stopped_s = (0..t.len())
            .filter(|&k| t[k] >= start && t[k] < end && vn[k].hypot(ve[k]) < 0.05)
            .count() as f64
            * truth_dt;
        assert!(
            stopped_s >= 4.0,
            "{start}: {stopped_s} s stopped in the window"
        );
        let window = format!("{start}:30");
        let log = dir.join("inn.csv");
        let mut maxima = Vec::new();
        for (c, tag) in [(&cfg, "on"), (&off, "off")] {
            let sol = dir.join(format!("{tag}.csv"));
            let mut extra = vec!["--gnss-outage", window.as_str()];
            if tag == "on" {
                extra.extend(["--innovations", log.to_str().unwrap()]);
            }
            run_files(
                "replay",
                c,
                &car.join("imu.csv"),
                &car.join("gnss.csv"),
                &sol,
                &extra,
            );
            maxima.push(gap_maxima(&sol, &truth, false, &[window.as_str()])[0]);
        }
        let used = log_rows(&log)
            .into_iter()
            .filter(|(time, source, accepted)| {
                source == "zupt" && *accepted && *time >= start && *time < end
            })
            .count() as f64;
        println!(
            "outage {window}: {stopped_s:.1} s stopped, {used} zero-velocity updates used; gap maximum {:.3} m with them, {:.3} m without",
            maxima[0], maxima[1]
        );
        if used < 2.0 * stopped_s || maxima[0] > 1.05 * maxima[1] {
            missed.push(format!(
                "{window}: {used} updates over {stopped_s:.1} s stopped, gap {:.3} m (without {:.3} m)",
                maxima[0], maxima[1]
            ));
        }
    }
    assert!(missed.is_empty(), "{missed:#?}");
}

/// The rows of an innovation log as (time, source, accepted).
fn log_rows(path: &Path) -> Vec<(f64, String, bool)> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (c[0].parse().unwrap(), c[1].to_string(), c[5] == "1")
        })
        .collect()
}
