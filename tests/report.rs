//! `navfuse report` / `navfuse track` end to end on data/sample-car: every SVG is XML with
//! drawn shapes, the HTML page inlines every figure (and, where Chromium is installed, a
//! headless browser lays every one of them out), and the map tracks parse back with the
//! geojson, kml and gpx crates.

mod common;
use common::*;
use navfuse_report::{track, verify};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Figures of a report with a reference that carries velocity, attitude and biases.
const FIGURES: [&str; 7] = [
    "track",
    "position",
    "velocity",
    "attitude",
    "accel_bias",
    "gyro_bias",
    "test_ratios",
];

fn sample_car(file: &str) -> String {
    repo()
        .join("data/sample-car")
        .join(file)
        .to_str()
        .expect("utf-8 path")
        .to_string()
}

/// Run the binary on owned arguments, insisting on success.
fn run_ok(args: &[String]) -> String {
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    navfuse_ok(&a)
}

/// The replay of the sample drive as the README gives it, plus any extra arguments.
fn replay(out: &Path, extra: &[&str]) {
    let mut args: Vec<String> = vec![
        "replay".into(),
        "-q".into(),
        "--config".into(),
        sample_car("config.toml"),
        "--imu".into(),
        sample_car("imu.csv.gz"),
        "--gnss".into(),
        sample_car("gnss.csv"),
        "--out".into(),
        out.display().to_string(),
        "--out-rate".into(),
        "10".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    run_ok(&args);
}

fn svgs(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("read report dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    v.sort();
    v
}

/// Every SVG parses as XML and has plot elements; the page inlines each one.
fn check_report(dir: &Path, want: &[&str]) -> String {
    let files = svgs(dir);
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_stem().expect("stem").to_string_lossy().into_owned())
        .collect();
    for w in want {
        assert!(names.iter().any(|n| n == w), "no {w}.svg in {names:?}");
    }
    for p in &files {
        let text = std::fs::read_to_string(p).expect("read svg");
        let st = verify::svg_stats(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(st.strokes >= 3, "{}: {st:?}", p.display());
        assert!(st.texts >= 5, "{}: no axis labels? {st:?}", p.display());
    }
    let html = std::fs::read_to_string(dir.join("report.html")).expect("report.html");
    let figs = verify::html_figures(&html);
    assert_eq!(figs.len(), files.len(), "one inline figure per SVG file");
    for n in &names {
        let (_, svg) = figs
            .iter()
            .find(|(f, _)| f == n)
            .unwrap_or_else(|| panic!("report.html lacks figure {n}"));
        let st = verify::svg_stats(svg).unwrap_or_else(|e| panic!("inline {n}: {e}"));
        assert!(st.strokes >= 3, "inline {n}: {st:?}");
    }
    assert!(
        !html.contains("<script src"),
        "the page must be self-contained"
    );
    assert!(!html.contains("<link"), "the page must be self-contained");
    html
}

/// Open the page in headless Chromium and check the browser laid out every figure.
fn check_in_browser(html: &Path, figures: usize) {
    let chromium = Path::new("/usr/bin/chromium");
    if !chromium.exists() {
        println!("skipped: chromium not installed");
        return;
    }
    let profile = scratch("chromium-profile");
    let url = format!(
        "file://{}",
        html.canonicalize().expect("absolute path").display()
    );
    let started = Instant::now();
    let mut child = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--virtual-time-budget=5000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(&url)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start chromium");
    let mut stdout = child.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stdout, &mut s);
        s
    });
    loop {
        if child.try_wait().expect("wait chromium").is_some() {
            break;
        }
        if started.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish in 120 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let dom = reader.join().expect("reader");
    let _ = std::fs::remove_dir_all(&profile);
    assert!(
        dom.contains(&format!("data-plots-rendered=\"{figures}\"")),
        "chromium laid out fewer than {figures} figures: {}",
        dom.lines()
            .find(|l| l.contains("data-plots-rendered"))
            .unwrap_or("(no data-plots-rendered attribute: the page script did not run)")
    );
    assert!(!dom.contains("data-rendered=\"no\""));
    println!(
        "chromium: {figures} figures rendered in {:.1} s",
        started.elapsed().as_secs_f64()
    );
}

fn first_last(sol: &Path) -> ([f64; 2], [f64; 2]) {
    let t = navfuse_report::SolutionTable::read(sol).expect("read solution");
    let lat = t.col("lat_deg").expect("lat");
    let lon = t.col("lon_deg").expect("lon");
    let n = lat.len() - 1;
    ([lon[0], lat[0]], [lon[n], lat[n]])
}

fn check_tracks(paths: &[PathBuf], sol: &Path, statuses: &[&str]) {
    let (first, last) = first_last(sol);
    for p in paths {
        let s = track::read_back(p).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.points >= 50, "{}: {s:?}", p.display());
        for (got, want) in [(s.first, first), (s.last, last)] {
            assert!(
                (got[0] - want[0]).abs() < 1e-9 && (got[1] - want[1]).abs() < 1e-9,
                "{}: {got:?} vs solution {want:?}",
                p.display()
            );
        }
        let is_gpx = p.extension().is_some_and(|x| x == "gpx");
        for st in statuses {
            // GPX tracks carry only the dead-reckoning stretches as a second track.
            if is_gpx && *st != "dead_reckoning" {
                continue;
            }
            assert!(
                s.statuses.iter().any(|x| x == st),
                "{}: no {st} in {:?}",
                p.display(),
                s.statuses
            );
        }
    }
}

#[test]
fn report_of_the_sample_car_against_its_truth() {
    let dir = scratch("report-car");
    let sol = dir.join("sol.csv");
    replay(&sol, &[]);
    let out = dir.join("report");
    let tracks: Vec<PathBuf> = ["geojson", "kml", "gpx"]
        .iter()
        .map(|e| dir.join(format!("car.{e}")))
        .collect();
    let mut args = vec![
        "report".to_string(),
        sol.display().to_string(),
        "--reference".into(),
        sample_car("truth.csv"),
        "--gnss".into(),
        sample_car("gnss.csv"),
        "--out".into(),
        out.display().to_string(),
    ];
    for t in &tracks {
        args.push("--track".into());
        args.push(t.display().to_string());
    }
    let stdout = run_ok(&args);
    assert!(stdout.contains("report.html"), "{stdout}");
    let html = check_report(&out, &FIGURES);
    // The summary carries the evaluate scores and the status shares.
    for s in [
        "error vs reference (as navfuse evaluate)",
        "horizontal position",
        "aligning",
        "nominal",
        "GNSS fixes (241)",
        // The consistency verdict (navfuse_report::consistency).
        "consistency (NIS / NEES vs chi-square)",
        "GNSS position NIS",
        "position NEES",
    ] {
        assert!(html.contains(s), "report.html lacks {s:?}");
    }
    check_tracks(&tracks, &sol, &["aligning", "nominal"]);
    check_in_browser(&out.join("report.html"), FIGURES.len());
}

#[test]
fn report_marks_a_gnss_outage_as_dead_reckoning() {
    let dir = scratch("report-outage");
    let sol = dir.join("sol.csv");
    replay(&sol, &["--gnss-outage", "150:30"]);
    let text = std::fs::read_to_string(&sol).expect("solution");
    assert!(
        text.contains(",dead_reckoning,"),
        "the outage made no dead-reckoning rows"
    );
    // Without a reference: values with bands; the track marks the outage.
    let out = dir.join("report");
    navfuse_ok(&[
        "report",
        sol.to_str().expect("utf-8"),
        "--gnss",
        &sample_car("gnss.csv"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let html = check_report(&out, &FIGURES);
    assert!(html.contains("dead-reckoning stretches"));
    let track_svg = std::fs::read_to_string(out.join("track.svg")).expect("track.svg");
    assert!(
        track_svg.contains("#FF7F0E") || track_svg.to_ascii_lowercase().contains("#ff7f0e"),
        "no dead-reckoning stroke in track.svg"
    );
    // `navfuse track` alone writes the same map files.
    let tracks: Vec<PathBuf> = ["geojson", "kml", "gpx"]
        .iter()
        .map(|e| dir.join(format!("outage.{e}")))
        .collect();
    let mut args = vec!["track".to_string(), sol.display().to_string()];
    for t in &tracks {
        args.push("--out".into());
        args.push(t.display().to_string());
    }
    run_ok(&args);
    check_tracks(&tracks, &sol, &["nominal", "dead_reckoning"]);
}

#[test]
fn report_rejects_an_unknown_track_extension_before_work() {
    let dir = scratch("report-bad-track");
    let sol = dir.join("sol.csv");
    std::fs::write(&sol, "time_s,lat_deg,lon_deg,height_m\n0,1,2,3\n1,1,2,3\n").expect("write");
    let o = navfuse(&[
        "report",
        sol.to_str().expect("utf-8"),
        "--out",
        dir.join("r").to_str().expect("utf-8"),
        "--track",
        dir.join("t.shp").to_str().expect("utf-8"),
    ]);
    assert!(!o.ok);
    assert!(o.stderr.contains("unknown track format"), "{}", o.stderr);
    assert!(!dir.join("r").exists(), "nothing written on a bad argument");
}

#[test]
fn allan_command_on_a_simulated_static_recording() {
    let dir = scratch("allan");
    let sim = dir.join("sim");
    run_ok(&[
        "simulate".into(),
        "--scenario".into(),
        "static".into(),
        "--duration-s".into(),
        "900".into(),
        "--imu-grade".into(),
        "mems".into(),
        "--no-gnss".into(),
        "--seed".into(),
        "5".into(),
        "--out".into(),
        sim.display().to_string(),
    ]);
    let out = dir.join("allan");
    let stdout = run_ok(&[
        "allan".into(),
        sim.join("imu.csv").display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ]);
    assert!(stdout.contains("gyro_arw_deg_per_sqrt_h = "), "{stdout}");
    let svg = std::fs::read_to_string(out.join("allan.svg")).expect("allan.svg");
    let st = verify::svg_stats(&svg).expect("allan.svg is XML");
    assert!(st.strokes >= 6, "{st:?}");
    let snippet = std::fs::read_to_string(out.join("imu-noise.toml")).expect("imu-noise.toml");
    navfuse_config::parse(&snippet, "imu-noise.toml").expect("the snippet is a valid config");
    assert!(
        !snippet.contains("WARNING"),
        "a static recording:\n{snippet}"
    );
    // The MEMS grade's white noise: ARW 0.3 deg/sqrt(h), VRW 0.1 m/s/sqrt(h).
    let key = |k: &str| -> f64 {
        snippet
            .lines()
            .find_map(|l| l.strip_prefix(k))
            .and_then(|r| r.trim_start().strip_prefix('='))
            .and_then(|r| r.split('#').next())
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| panic!("no {k} in:\n{snippet}"))
    };
    let arw = key("gyro_arw_deg_per_sqrt_h");
    let vrw = key("accel_vrw_mps_per_sqrt_h");
    assert!((arw / 0.3 - 1.0).abs() < 0.1, "ARW {arw}");
    assert!((vrw / 0.1 - 1.0).abs() < 0.1, "VRW {vrw}");
    let csv = std::fs::read_to_string(out.join("allan.csv")).expect("allan.csv");
    assert!(csv.starts_with("tau_s,gyro_x_dph"));
}

/// `navfuse evaluate` ends with the consistency verdict; the sample drive was simulated with
/// exactly the GNSS noise its config states, so its GNSS innovations must be consistent.
#[test]
fn evaluate_gives_the_consistency_verdict_of_the_sample_car() {
    let dir = scratch("evaluate-consistency");
    let sol = dir.join("sol.csv");
    replay(&sol, &[]);
    let base = vec![
        "evaluate".to_string(),
        "--solution".into(),
        sol.display().to_string(),
        "--truth".into(),
        sample_car("truth.csv"),
        "--config".into(),
        sample_car("config.toml"),
    ];
    let text = run_ok(&base);
    for s in [
        "consistency (NIS per aiding source, NEES against the truth):",
        "GNSS position innovations as large as predicted: consistent",
        "GNSS velocity innovations as large as predicted: consistent",
        "position errors",
        "attitude errors",
        "not judged: zero-velocity, magnetometer and non-holonomic updates",
    ] {
        assert!(text.contains(s), "evaluate output lacks {s:?}:\n{text}");
    }
    let mut json_args = base.clone();
    json_args.push("--json".into());
    let json: serde_json::Value =
        serde_json::from_str(&run_ok(&json_args)).expect("evaluate --json");
    let checks = json["consistency"].as_array().expect("consistency array");
    assert_eq!(checks.len(), 5, "{json}");
    let pos = &checks[0];
    assert_eq!(pos["quantity"], "GNSS position NIS");
    let m = pos["mean_per_dof"].as_f64().expect("mean");
    let b = &pos["bounds_per_dof"];
    assert!(
        m >= b[0].as_f64().expect("lo") && m <= b[1].as_f64().expect("hi"),
        "{pos}"
    );
}

/// The sample drive's GNSS file with its position std columns scaled by `k`.
fn gnss_with_std_scaled(k: f64, out: &Path) {
    let text = std::fs::read_to_string(sample_car("gnss.csv")).expect("gnss.csv");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    let cols: Vec<&str> = header.split(',').collect();
    let std_cols: Vec<usize> = ["std_n", "std_e", "std_d"]
        .iter()
        .map(|c| cols.iter().position(|h| h == c).expect("std column"))
        .collect();
    let mut s = format!("{header}\n");
    for l in lines {
        let cells: Vec<String> = l
            .split(',')
            .enumerate()
            .map(|(i, c)| {
                if std_cols.contains(&i) {
                    format!("{}", c.parse::<f64>().expect("std") * k)
                } else {
                    c.to_string()
                }
            })
            .collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    std::fs::write(out, s).expect("write gnss");
}

/// Claimed GNSS std halved: the innovations are twice what the filter predicts, and the
/// verdict says so; doubled: half, and the verdict says the std is too pessimistic.
#[test]
fn evaluate_names_an_optimistic_and_a_pessimistic_gnss_std() {
    let dir = scratch("evaluate-gnss-std");
    for (k, want, factor) in [
        (
            0.5,
            "larger than predicted: GNSS position std too optimistic",
            2.0,
        ),
        (
            2.0,
            "smaller than predicted: GNSS position std too pessimistic",
            0.5,
        ),
    ] {
        let gnss = dir.join(format!("gnss-{k}.csv"));
        gnss_with_std_scaled(k, &gnss);
        let sol = dir.join(format!("sol-{k}.csv"));
        run_ok(&[
            "replay".into(),
            "-q".into(),
            "--config".into(),
            sample_car("config.toml"),
            "--imu".into(),
            sample_car("imu.csv.gz"),
            "--gnss".into(),
            gnss.display().to_string(),
            "--out".into(),
            sol.display().to_string(),
            "--out-rate".into(),
            "10".into(),
        ]);
        let json: serde_json::Value = serde_json::from_str(&run_ok(&[
            "evaluate".into(),
            "--solution".into(),
            sol.display().to_string(),
            "--truth".into(),
            sample_car("truth.csv"),
            "--json".into(),
        ]))
        .expect("evaluate --json");
        let pos = &json["consistency"][0];
        assert_eq!(pos["quantity"], "GNSS position NIS", "{json}");
        let verdict = pos["verdict"].as_str().expect("verdict");
        assert!(verdict.contains(want), "std x{k}: {verdict}");
        let f = pos["mean_per_dof"].as_f64().expect("mean").sqrt();
        assert!((f / factor - 1.0).abs() < 0.2, "std x{k}: factor {f}");
    }
}
