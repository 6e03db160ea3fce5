//! The fault-injection table: every row corrupts a copy of the sample drive in data/ in one
//! way and states what must happen. Runs without ../shared/data.

mod common;
use common::*;
use std::io::Read;
use std::path::Path;

/// The sample drive as text rows (header first).
fn sample() -> (Vec<String>, Vec<String>) {
    let d = repo().join("data/sample-car");
    let mut imu = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(d.join("imu.csv.gz")).unwrap())
        .read_to_string(&mut imu)
        .unwrap();
    let gnss = std::fs::read_to_string(d.join("gnss.csv")).unwrap();
    (
        imu.lines().map(str::to_string).collect(),
        gnss.lines().map(str::to_string).collect(),
    )
}

fn set_cell(row: &mut String, col: usize, f: impl FnOnce(f64) -> String) {
    let mut c: Vec<String> = row.split(',').map(str::to_string).collect();
    let v: f64 = c[col].parse().unwrap();
    c[col] = f(v);
    *row = c.join(",");
}

/// What a row expects of the run.
enum Expect {
    /// Exit 0, and every listed text appears in the summary.
    Completes(&'static [&'static str]),
    /// Exit 1 with this text in the error.
    Fails(&'static str),
}

struct Fault {
    name: &'static str,
    corrupt: fn(&mut Vec<String>, &mut Vec<String>),
    expect: Expect,
    /// Extra config lines.
    config: &'static str,
}

const TABLE: &[Fault] = &[
    Fault {
        name: "gnss_jump_50m",
        corrupt: |_, g| {
            (150..160).for_each(|k| {
                set_cell(&mut g[k], 1, |lat| {
                    format!("{:.12}", lat + 50.0 / 111_000.0)
                })
            })
        },
        expect: Expect::Completes(&["gnss position: 230 used, 10 rejected"]),
        config: "",
    },
    Fault {
        name: "gnss_outage_60s",
        corrupt: |_, g| {
            g.retain(|r| {
                r.split(',')
                    .next()
                    .and_then(|t| t.parse::<f64>().ok())
                    .is_none_or(|t| !(100.0..160.0).contains(&t))
            })
        },
        expect: Expect::Completes(&["gnss position: 180 used"]),
        config: "",
    },
    Fault {
        name: "gnss_nan",
        corrupt: |_, g| (100..105).for_each(|k| set_cell(&mut g[k], 2, |_| "nan".into())),
        expect: Expect::Completes(&["5 bad"]),
        config: "",
    },
    Fault {
        name: "imu_nan_and_inf",
        corrupt: |i, _| {
            set_cell(&mut i[5000], 1, |_| "NaN".into());
            set_cell(&mut i[6000], 4, |_| "inf".into());
            set_cell(&mut i[7000], 6, |_| "-inf".into());
        },
        expect: Expect::Completes(&["imu faults: 3 non-finite"]),
        config: "",
    },
    Fault {
        name: "imu_time_rewind",
        corrupt: |i, _| set_cell(&mut i[9000], 0, |t| format!("{:.6}", t - 1.0)),
        expect: Expect::Completes(&["warning: IMU time went back from 89.98"]),
        config: "",
    },
    Fault {
        name: "imu_duplicated_block",
        corrupt: |i, _| {
            let block: Vec<String> = i[12_001..12_051].to_vec();
            let at = 12_051;
            for (k, r) in block.into_iter().enumerate() {
                i.insert(at + k, r);
            }
        },
        expect: Expect::Completes(&[
            "imu faults: 0 non-finite, 1 duplicate, 49 backwards",
            "warning: IMU time went back",
        ]),
        config: "",
    },
    Fault {
        name: "imu_dropped_2s",
        corrupt: |i, _| {
            i.drain(15_001..15_201);
        },
        expect: Expect::Completes(&["1 gaps coasted", "warning: IMU gap of 2.0"]),
        config: "",
    },
    Fault {
        name: "imu_saturation",
        corrupt: |i, _| (18_000..18_010).for_each(|k| set_cell(&mut i[k], 4, |_| "40.0".into())),
        expect: Expect::Completes(&["10 saturated", "saturation"]),
        config: "accel_range_mps2 = 39.2\n",
    },
    Fault {
        name: "imu_clock_restart",
        corrupt: |i, _| {
            for r in i.iter_mut().skip(20_001) {
                set_cell(r, 0, |t| format!("{:.6}", t - 150.0));
            }
        },
        expect: Expect::Completes(&["segments: 2"]),
        config: "",
    },
    Fault {
        name: "imu_truncated_mid_line",
        corrupt: |i, _| {
            i.truncate(21_000);
            let last = i.last_mut().unwrap();
            last.truncate(last.len() / 2);
        },
        expect: Expect::Completes(&["solution rows"]),
        config: "",
    },
    Fault {
        name: "imu_header_missing",
        corrupt: |i, _| {
            i.remove(0);
        },
        expect: Expect::Fails("has no header row"),
        config: "",
    },
];

fn run(f: &Fault, dir: &Path) -> Output {
    let (mut imu, mut gnss) = sample();
    (f.corrupt)(&mut imu, &mut gnss);
    let ip = dir.join("imu.csv");
    let gp = dir.join("gnss.csv");
    std::fs::write(&ip, imu.join("\n") + "\n").unwrap();
    std::fs::write(&gp, gnss.join("\n") + "\n").unwrap();
    let base = std::fs::read_to_string(repo().join("data/sample-car/config.toml")).unwrap();
    let cfg = dir.join("c.toml");
    std::fs::write(
        &cfg,
        base.replace("[imu]\n", &format!("[imu]\n{}", f.config)),
    )
    .unwrap();
    navfuse(&[
        "replay",
        "-q",
        "--config",
        cfg.to_str().unwrap(),
        "--imu",
        ip.to_str().unwrap(),
        "--gnss",
        gp.to_str().unwrap(),
        "--out",
        dir.join("sol.csv").to_str().unwrap(),
        "--out-rate",
        "10",
    ])
}

#[test]
fn fault_table() {
    let mut failures = Vec::new();
    for f in TABLE {
        let dir = scratch(f.name);
        let o = run(f, &dir);
        let verdict = match &f.expect {
            Expect::Completes(texts) => {
                if !o.ok {
                    Err(format!("exit {:?}: {}", o.code, o.stderr))
                } else if let Some(t) = texts.iter().find(|t| !o.stdout.contains(**t)) {
                    Err(format!("missing {t:?} in:\n{}", o.stdout))
                } else {
                    assert_no_nan(&dir.join("sol.csv"));
                    Ok(())
                }
            }
            Expect::Fails(text) => {
                if o.code == Some(1) && o.stderr.contains(text) && !dir.join("sol.csv").exists() {
                    Ok(())
                } else {
                    Err(format!(
                        "expected a clean failure with {text:?}, got exit {:?}: {}",
                        o.code, o.stderr
                    ))
                }
            }
        };
        assert!(
            !o.stderr.contains("panicked"),
            "{}: panic: {}",
            f.name,
            o.stderr
        );
        println!(
            "{:<24} {}",
            f.name,
            if verdict.is_ok() { "pass" } else { "FAIL" }
        );
        if let Err(e) = verdict {
            failures.push(format!("{}: {e}", f.name));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}
