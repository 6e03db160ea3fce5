//! Issue 10 acceptance: calibration states estimated from the data (GNSS lever arm, GNSS time
//! offset, odometer scale) and wheel-speed aiding.

mod common;
use common::*;
use std::path::Path;

/// A copy of `base` with `replace` applied and `extra` appended.
fn derived_config(base: &Path, dst: &Path, replace: (&str, &str), extra: &str) {
    let text = std::fs::read_to_string(base).unwrap();
    let text = if replace.0.is_empty() {
        text
    } else {
        assert!(
            text.contains(replace.0),
            "{} has no {:?}",
            base.display(),
            replace.0
        );
        text.replace(replace.0, replace.1)
    };
    std::fs::write(dst, format!("{text}\n{extra}\n")).unwrap();
}

#[test]
fn kfgins_lever_arm_estimated_from_zero() {
    let Some(data) = shared_data() else { return };
    let d = data.join("kfgins-track");
    let dir = scratch("cal-lever");
    let truth = d.join("truth-synth-10hz.nav");
    let (imu, gnss) = (d.join("IMU-synth.txt.gz"), d.join("GNSS-synth.txt"));
    let base = config("kfgins-leador-a15.toml");
    let cfg = dir.join("zero-lever.toml");
    derived_config(
        &base,
        &cfg,
        (
            "lever_arm_m = [0.136, -0.301, -0.184]",
            "lever_arm_m = [0.0, 0.0, 0.0]",
        ),
        "[calibration]\nlever_arm = true",
    );
    let run = |cfg: &Path, name: &str, smooth: bool| {
        let sol = dir.join(name);
        let extra: &[&str] = if smooth {
            &["--format", "kf-gins", "--smooth"]
        } else {
            &["--format", "kf-gins"]
        };
        run_files("replay", cfg, &imu, &gnss, &sol, extra);
        (evaluate(&sol, &truth, &["--start", "456300"]), sol)
    };
    let (known, _) = run(&base, "known.csv", false);
    let (est, sol) = run(&cfg, "estimated.csv", false);
    // The smoother runs over the calibration block too (states left off have zero variance).
    let (smoothed, _) = run(&cfg, "smoothed.csv", true);
    let lever: Vec<f64> = ["lever_arm_x_m", "lever_arm_y_m", "lever_arm_z_m"]
        .iter()
        .map(|c| last_value(&sol, c))
        .collect();
    let rms = |s: &serde_json::Value| {
        let (h, v) = (
            num(s, &["horizontal_m", "rms"]),
            num(s, &["vertical_m", "rms"]),
        );
        (h, v, h.hypot(v))
    };
    let (kh, kv, k3) = rms(&known);
    let (eh, ev, e3) = rms(&est);
    println!(
        "kfgins lever arm from zero: {lever:.4?} m (truth [0.136, -0.301, -0.184]); rms h/v/3d {eh:.4}/{ev:.4}/{e3:.4} m vs known lever arm {kh:.4}/{kv:.4}/{k3:.4} m"
    );
    for (e, t) in lever.iter().zip([0.136, -0.301, -0.184]) {
        assert!((e - t).abs() <= 0.02, "lever arm {lever:?}");
    }
    // `calibrate --apply`: estimate (lever arm and latency), then replay with them fixed.
    let applied = dir.join("applied.csv");
    let out = run_files(
        "calibrate",
        &cfg,
        &imu,
        &gnss,
        &applied,
        &["--format", "kf-gins", "--apply"],
    );
    assert!(
        out.contains("second pass with the estimates held fixed"),
        "{out}"
    );
    let (ah, av, _) = rms(&evaluate(&applied, &truth, &["--start", "456300"]));
    println!("  calibrate --apply, second pass: rms h/v {ah:.4}/{av:.4} m");
    assert!(
        ah <= 1.10 * kh && av <= 1.10 * kv,
        "second pass h {ah} v {av}"
    );
    // "Back within 10%": once the estimate has converged (horizontal 1-sigma below 3 mm, 1%
    // of the lever arm), over the same stretch for both runs. The whole run includes the
    // minutes when the estimate is still a centimetre off; it is bounded more loosely below.
    let (t, sx, sy) = (
        values(&sol, "time_s"),
        values(&sol, "lever_arm_std_x_m"),
        values(&sol, "lever_arm_std_y_m"),
    );
    let converged = (0..t.len())
        .find(|&i| sx[i].max(sy[i]) < 0.003)
        .map(|i| t[i])
        .expect("the lever arm converges");
    let from = converged.to_string();
    let after = |sol: &Path| rms(&evaluate(sol, &truth, &["--start", &from]));
    let ((kh2, kv2, _), (eh2, ev2, _)) = (after(&dir.join("known.csv")), after(&sol));
    println!(
        "  after convergence (t >= {converged:.0}): rms h/v {eh2:.4}/{ev2:.4} m vs known {kh2:.4}/{kv2:.4} m"
    );
    assert!(converged < 456_300.0 + 1200.0, "converged at {converged}");
    assert!(
        eh2 <= 1.10 * kh2 && ev2 <= 1.10 * kv2,
        "after convergence h {eh2} vs {kh2}, v {ev2} vs {kv2}"
    );
    let sh = num(&smoothed, &["horizontal_m", "rms"]);
    println!("  smoothed with the lever arm estimated: horizontal rms {sh:.4} m");
    assert!(sh <= 0.6 * eh, "smoothed {sh} vs forward {eh}");
    assert!(e3 <= 1.10 * k3, "3-D rms {e3} vs {k3}");
    assert!(
        eh <= 1.15 * kh && ev <= 1.10 * kv,
        "h {eh} vs {kh}, v {ev} vs {kv}"
    );
    assert_no_nan(&sol);
}

#[test]
fn drone_gnss_latency_estimated() {
    let Some(data) = shared_data() else { return };
    let d = data.join("gnss-ins-sim").join("drone_mems");
    let dir = scratch("cal-latency");
    // The receiver stamps each fix 0.2 s after its time of validity.
    let late = dir.join("gnss.csv");
    copy_csv(&d.join("gnss.csv"), &late, |_, c| {
        let t: f64 = c[0].parse().unwrap();
        c[0] = format!("{:.6}", t + 0.2);
        true
    });
    let cfg = dir.join("offset.toml");
    derived_config(
        &config("gnss-ins-sim-drone-mems.toml"),
        &cfg,
        ("", ""),
        "[calibration]\ntime_offset = true",
    );
    let sol = dir.join("sol.csv");
    let out = run_files("replay", &cfg, &d.join("imu.csv"), &late, &sol, &[]);
    let td = last_value(&sol, "gnss_time_offset_s");
    let sd = last_value(&sol, "gnss_time_offset_std_s");
    println!("drone_mems with fixes 0.2 s late: latency {td:.4} +- {sd:.4} s");
    assert!((td - 0.2).abs() <= 0.01, "latency {td}\n{out}");
    assert!(sd > 0.0 && sd < 0.01, "std {sd}");
    assert!(summary_line(&out, "calibration").contains("gnss latency"));
    let h = num(
        &evaluate(&sol, &d.join("truth.csv"), &["--start", "60"]),
        &["horizontal_m", "rms"],
    );
    assert!(h <= 0.5, "horizontal rms {h}");
}

/// `navfuse calibrate` prints the estimates and a TOML snippet that parses and, pasted into
/// the config, gives a config the checker accepts. Without `--apply` it writes no solution
/// (and refuses `--out`); estimates within 2 sigma of zero are not offered (issue 25).
#[test]
fn calibrate_prints_a_snippet_that_pastes() {
    let Some(data) = shared_data() else { return };
    let d = data.join("gnss-ins-sim").join("drone_mems");
    let dir = scratch("cal-command");
    let base = config("gnss-ins-sim-drone-mems.toml");
    let (imu, gnss) = (d.join("imu.csv"), d.join("gnss.csv"));
    let out = navfuse_ok(&[
        "calibrate",
        "-q",
        "--config",
        base.to_str().unwrap(),
        "--imu",
        imu.to_str().unwrap(),
        "--gnss",
        gnss.to_str().unwrap(),
        "--out-rate",
        "10",
    ]);
    let snippet = out
        .split("# TOML: paste into the sensor setup\n")
        .nth(1)
        .unwrap_or_else(|| panic!("no snippet in:\n{out}"));
    let v: toml::Value = toml::from_str(snippet).expect("snippet is TOML");
    let offered = v["gnss"].as_table().unwrap();
    let delay = offered.get("delay_s").map(|x| x.as_float().unwrap());
    let lever = offered
        .get("lever_arm_m")
        .map(|x| x.as_array().unwrap().clone());
    println!(
        "calibrate on drone_mems (no lever arm, no latency): delay {delay:?} s, lever arm {lever:?}"
    );
    // Near zero on clean data: offered only when significant, and then small.
    match delay {
        Some(delay) => assert!(delay.abs() <= 0.02, "latency of clean data {delay}"),
        None => assert!(snippet.contains("# delay_s not offered"), "{snippet}"),
    }
    match &lever {
        Some(l) => assert!(l.iter().all(|x| x.as_float().unwrap().abs() <= 0.2)),
        None => assert!(snippet.contains("# lever_arm_m not offered"), "{snippet}"),
    }
    // Pasting it: the base config's [gnss] keys replaced by the snippet's.
    let text = std::fs::read_to_string(&base).unwrap();
    let mut merged: toml::Table = toml::from_str(&text).unwrap();
    let gnss_table = merged
        .entry("gnss")
        .or_insert(toml::Value::Table(Default::default()));
    for (k, val) in offered {
        gnss_table
            .as_table_mut()
            .unwrap()
            .insert(k.clone(), val.clone());
    }
    let pasted = dir.join("pasted.toml");
    std::fs::write(&pasted, toml::to_string(&merged).unwrap()).unwrap();
    navfuse_ok(&["config", "check", pasted.to_str().unwrap()]);
}

/// A simulated car drive with a wheel speed 2% high, through a 120 s GNSS outage: the scale
/// factor is recovered and the drift stays small (no shared data needed).
#[test]
fn odometer_scale_recovered_through_an_outage() {
    let dir = scratch("cal-odo");
    let sim = dir.join("sim");
    navfuse_ok(&[
        "simulate",
        "--scenario",
        "car",
        "--duration-s",
        "600",
        "--odo-scale",
        "0.02",
        "--seed",
        "3",
        "--out",
        sim.to_str().unwrap(),
    ]);
    let base = sim.join("config.toml");
    let with_odo = dir.join("odo.toml");
    derived_config(
        &base,
        &with_odo,
        ("", ""),
        "[nhc]\nenabled = true\n[calibration]\nodo_scale = true",
    );
    let nhc_only = dir.join("nhc.toml");
    derived_config(&base, &nhc_only, ("", ""), "[nhc]\nenabled = true");
    let (imu, gnss, truth) = (
        sim.join("imu.csv"),
        sim.join("gnss.csv"),
        sim.join("truth.csv"),
    );
    let odo = sim.join("odo.csv");
    let run = |cfg: &Path, odo: Option<&Path>, name: &str| {
        let sol = dir.join(name);
        let mut extra = vec!["--gnss-outage", "300:120"];
        if let Some(o) = odo {
            extra.extend(["--odo", o.to_str().unwrap()]);
        }
        let out = run_files("replay", cfg, &imu, &gnss, &sol, &extra);
        let gap = num(
            &evaluate(&sol, &truth, &["--gaps", "300:120"]),
            &["gaps", "0", "max_horizontal_m"],
        );
        (gap, sol, out)
    };
    let (gap_odo, sol, out) = run(&with_odo, Some(&odo), "odo.csv");
    let (gap_nhc, _, _) = run(&nhc_only, None, "nhc.csv");
    let k = last_value(&sol, "odo_scale");
    println!(
        "car with wheel speed 2% high, 120 s outage: scale {k:.5}, max horizontal error in the gap {gap_odo:.2} m with wheel speed, {gap_nhc:.2} m with the constraint only"
    );
    assert!((k - 0.02).abs() <= 0.002, "scale {k}");
    assert!(gap_odo <= 3.0, "gap with wheel speed {gap_odo}");
    assert!(gap_odo < 0.5 * gap_nhc, "{gap_odo} vs {gap_nhc}");
    let used = numbers(summary_line(&out, "wheel speed"));
    assert!(used[0] > 5000.0, "{out}");
    assert_no_nan(&sol);
}
