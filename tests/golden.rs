//! Golden summaries: short replays whose counts and decimated solution rows are committed in
//! `tests/golden/`, so that a change that moves results says so in its diff. The bounds of the
//! accuracy tests catch a change that makes results worse; these catch any change at all.
//!
//! Counts (updates used and rejected, resets, rows) must match exactly; numbers within a
//! tolerance per unit that is far below anything a user could see (1 mm, 1e-4 m/s, 1e-4 deg)
//! but far above the last-bit differences between instruction sets.
//!
//! After an intended change: `NAVFUSE_BLESS=1 cargo test -p navfuse --test golden`, then
//! read the diff of `tests/golden/` and say in the commit why the results moved.

mod common;

use common::{navfuse, repo, scratch, shared_data};
use std::path::{Path, PathBuf};

/// One short replay: a name, the data set it needs (`None`: shipped in `data/`), and its
/// arguments (`{data}` is the shared data directory, `{repo}` the checkout).
struct Case {
    name: &'static str,
    shared: bool,
    args: &'static [&'static str],
}

const CASES: &[Case] = &[
    Case {
        name: "sample-car",
        shared: false,
        args: &[
            "--config",
            "{repo}/data/sample-car/config.toml",
            "--imu",
            "{repo}/data/sample-car/imu.csv.gz",
            "--gnss",
            "{repo}/data/sample-car/gnss.csv",
        ],
    },
    Case {
        name: "kfgins-track-600s",
        shared: true,
        args: &[
            "--config",
            "{repo}/configs/kfgins-leador-a15.toml",
            "--format",
            "kf-gins",
            "--imu",
            "{data}/kfgins-track/IMU-synth.txt.gz",
            "--gnss",
            "{data}/kfgins-track/GNSS-synth.txt",
            "--end",
            "456900",
        ],
    },
    Case {
        name: "kfgins-track-mems-600s",
        shared: true,
        args: &[
            "--config",
            "{repo}/configs/kfgins-track-mems.toml",
            "--format",
            "kf-gins",
            "--imu",
            "{data}/kfgins-track-mems/IMU-synth.txt.gz",
            "--gnss",
            "{data}/kfgins-track-mems/GNSS-synth.txt",
            "--end",
            "456900",
        ],
    },
    Case {
        name: "car-mems-300s",
        shared: true,
        args: &[
            "--config",
            "{repo}/configs/gnss-ins-sim-car-mems.toml",
            "--imu",
            "{data}/gnss-ins-sim/car_mems/imu.csv",
            "--gnss",
            "{data}/gnss-ins-sim/car_mems/gnss.csv",
            "--end",
            "300",
        ],
    },
    Case {
        name: "px4-x8-fixedwing-300s",
        shared: true,
        args: &[
            "--config",
            "{repo}/configs/px4-x8-fixedwing.toml",
            "--imu",
            "{data}/real/px4_x8_fixedwing/imu.csv.gz",
            "--gnss",
            "{data}/real/px4_x8_fixedwing/gnss.csv",
            "--end",
            "300",
        ],
    },
    Case {
        name: "px4-sitl-mission-ulog",
        shared: true,
        args: &["{data}/logs/px4_sitl_mission/px4_sitl_mission.ulg"],
    },
    Case {
        name: "ap-copter-cuavv5-bin",
        shared: true,
        args: &["{data}/logs/ap_copter_cuavv5_a/ap_copter_cuavv5_a.bin"],
    },
    Case {
        name: "ap-copter-bruno-tlog",
        shared: true,
        args: &["{data}/logs/ap_copter_tlog_bruno/ap_copter_tlog_bruno.tlog"],
    },
];

/// Output rate of the committed rows (Hz): one row every 10 s.
const GOLDEN_RATE_HZ: &str = "0.1";

fn golden_dir() -> PathBuf {
    repo().join("tests/golden")
}

/// The summary lines that describe results (counts and alignment), without times of the
/// wall clock, and with this machine's paths written as `{repo}` and `{data}`.
fn summary_of(stdout: &str, data: &Path) -> Vec<String> {
    let (repo, data) = (repo(), data.to_path_buf());
    let (repo, data) = (repo.to_string_lossy(), data.to_string_lossy());
    stdout
        .lines()
        .filter(|l| !(l.starts_with("wall time") || l.trim().is_empty()))
        .map(|l| {
            let l = if data.is_empty() {
                l.to_string()
            } else {
                l.replace(&*data, "{data}")
            };
            l.replace(&*repo, "{repo}")
        })
        .collect()
}

fn render(summary: &[String], rows: &str) -> String {
    let mut s = String::from(
        "# golden summary (tests/golden.rs); regenerate with NAVFUSE_BLESS=1 after an intended change\n[summary]\n",
    );
    for l in summary {
        s.push_str(l);
        s.push('\n');
    }
    s.push_str("[rows]\n");
    s.push_str(rows);
    s
}

/// Absolute tolerance of a column, from its unit.
fn tolerance(column: &str) -> f64 {
    match column {
        "lat_deg" | "lon_deg" => 1e-8, // about 1 mm
        c if c.ends_with("_test_ratio") => 1e-3,
        c if c.ends_with("_deg") => 1e-4,
        c if c.ends_with("_mps2") => 1e-6,
        c if c.ends_with("_dph") => 1e-3,
        c if c.ends_with("_mps") => 1e-4,
        c if c.ends_with("_m") => 1e-3,
        _ => 1e-6,
    }
}

/// Differences between two `[rows]` blocks, one line each (empty: equal within tolerance).
fn compare_rows(want: &str, got: &str) -> Vec<String> {
    let mut diffs = Vec::new();
    let (mut w, mut g) = (want.lines(), got.lines());
    let (wh, gh) = (w.next().unwrap_or(""), g.next().unwrap_or(""));
    if wh != gh {
        diffs.push(format!("columns changed:\n  was {wh}\n  now {gh}"));
        return diffs;
    }
    let cols: Vec<&str> = wh.split(',').collect();
    let (wr, gr): (Vec<&str>, Vec<&str>) = (w.collect(), g.collect());
    if wr.len() != gr.len() {
        diffs.push(format!("{} rows, now {}", wr.len(), gr.len()));
    }
    for (a, b) in wr.iter().zip(&gr) {
        let t = a.split(',').next().unwrap_or("?");
        for ((col, x), y) in cols.iter().zip(a.split(',')).zip(b.split(',')) {
            let same = match (x.parse::<f64>(), y.parse::<f64>()) {
                (Ok(x), Ok(y)) => (x - y).abs() <= tolerance(col) + 1e-12 * x.abs(),
                _ => x == y,
            };
            if !same {
                diffs.push(format!("t {t}: {col} was {x}, now {y}"));
            }
        }
    }
    diffs
}

fn run_case(case: &Case, data: &Path, dir: &Path) -> String {
    let repo = repo();
    let out = dir.join(format!("{}.csv", case.name));
    let mut args: Vec<String> = vec!["replay".into(), "-q".into()];
    for a in case.args {
        args.push(
            a.replace("{repo}", &repo.to_string_lossy())
                .replace("{data}", &data.to_string_lossy()),
        );
    }
    args.extend(
        [
            "--out",
            &out.to_string_lossy(),
            "--out-rate",
            GOLDEN_RATE_HZ,
        ]
        .map(str::to_string),
    );
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = navfuse(&argv);
    assert!(
        o.ok,
        "{}: navfuse {argv:?} failed:\n{}\n{}",
        case.name, o.stdout, o.stderr
    );
    let rows = std::fs::read_to_string(&out).expect("read solution");
    render(&summary_of(&o.stdout, data), &rows)
}

#[test]
fn replays_match_their_golden_summaries() {
    let bless = std::env::var_os("NAVFUSE_BLESS").is_some();
    let data = shared_data();
    let dir = scratch("golden");
    let mut failures = Vec::new();
    for case in CASES {
        let data = match (&data, case.shared) {
            (Some(d), _) => d.clone(),
            (None, false) => PathBuf::new(),
            (None, true) => {
                println!(
                    "skipped golden case {}: ../shared/data not found",
                    case.name
                );
                continue;
            }
        };
        let got = run_case(case, &data, &dir);
        let path = golden_dir().join(format!("{}.txt", case.name));
        if bless {
            std::fs::create_dir_all(golden_dir()).expect("create tests/golden");
            std::fs::write(&path, &got).expect("write golden");
            println!("blessed {}", path.display());
            continue;
        }
        let want = std::fs::read_to_string(&path).unwrap_or_else(|_| {
            panic!(
                "{} missing: run with NAVFUSE_BLESS=1 to write it",
                path.display()
            )
        });
        let split = |s: &str| -> (String, String) {
            let (a, b) = s.split_once("[rows]\n").unwrap_or((s, ""));
            (a.to_string(), b.to_string())
        };
        let ((ws, wr), (gs, gr)) = (split(&want), split(&got));
        // Summary lines that went and came (an inserted line does not shift the rest).
        let mut diffs = Vec::new();
        let (wl, gl): (Vec<&str>, Vec<&str>) = (ws.lines().collect(), gs.lines().collect());
        for a in wl.iter().filter(|a| !gl.contains(a)) {
            diffs.push(format!("summary: no longer `{a}`"));
        }
        for b in gl.iter().filter(|b| !wl.contains(b)) {
            diffs.push(format!("summary: now `{b}`"));
        }
        diffs.extend(compare_rows(&wr, &gr));
        if !diffs.is_empty() {
            let shown: Vec<_> = diffs.iter().take(12).cloned().collect();
            failures.push(format!(
                "{} ({} differences):\n  {}",
                case.name,
                diffs.len(),
                shown.join("\n  ")
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        failures.is_empty(),
        "results moved from the committed golden summaries (tests/golden/); if intended, \
         rerun with NAVFUSE_BLESS=1 and explain the change in the commit:\n{}",
        failures.join("\n")
    );
}

#[test]
fn the_comparison_sees_a_millimetre_and_ignores_the_last_bits() {
    let want = "time_s,lat_deg,height_m,status\n1.0,30.0,21.0,nav\n";
    assert!(compare_rows(
        want,
        "time_s,lat_deg,height_m,status\n1.0,30.0000000000001,21.0000001,nav\n"
    )
    .is_empty());
    assert_eq!(
        compare_rows(
            want,
            "time_s,lat_deg,height_m,status\n1.0,30.00000003,21.0,nav\n"
        )
        .len(),
        1
    );
    assert_eq!(
        compare_rows(
            want,
            "time_s,lat_deg,height_m,status\n1.0,30.0,21.002,nav\n"
        )
        .len(),
        1
    );
    assert_eq!(
        compare_rows(
            want,
            "time_s,lat_deg,height_m,status\n1.0,30.0,21.0,coasting\n"
        )
        .len(),
        1
    );
    assert_eq!(
        compare_rows(want, "time_s,lat_deg,height_m,status\n").len(),
        1
    );
}
