//! Shared by the integration tests: where the reference logs are, their CSV exports, and the
//! logs read once per test binary.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use navfuse_logs::LogData;

/// The real logs, outside the repository (see shared/data/README.md).
pub const LOGS_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/logs");

/// The logs folder, or `None` after printing the skip line the project uses everywhere.
pub fn logs_dir() -> Option<&'static Path> {
    let p = Path::new(LOGS_DIR);
    if p.is_dir() {
        Some(p)
    } else if std::env::var_os("NAVFUSE_REQUIRE_DATA").is_some() || std::env::var_os("CI").is_some()
    {
        // `.ci/run` sets NAVFUSE_REQUIRE_DATA: CI fails rather than skips without the data.
        panic!("../shared/data not found, and CI must not skip the tests that need it");
    } else {
        println!("skipped: ../shared/data not found");
        None
    }
}

/// A CSV export with a header row; empty cells are `None`.
pub struct Csv {
    cols: HashMap<String, usize>,
    pub rows: Vec<Vec<Option<f64>>>,
}

impl Csv {
    pub fn read(path: &Path) -> Option<Csv> {
        let text = std::fs::read_to_string(path).ok()?;
        let mut lines = text.lines();
        let cols = lines
            .next()?
            .split(',')
            .enumerate()
            .map(|(i, c)| (c.trim().to_string(), i))
            .collect();
        let rows = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.split(',').map(|c| c.trim().parse::<f64>().ok()).collect())
            .collect();
        Some(Csv { cols, rows })
    }

    pub fn has(&self, col: &str) -> bool {
        self.cols.contains_key(col)
    }

    pub fn get(&self, row: usize, col: &str) -> Option<f64> {
        let c = *self
            .cols
            .get(col)
            .unwrap_or_else(|| panic!("no column {col}"));
        self.rows[row].get(c).copied().flatten()
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// The row whose `t_s` is nearest to `t`: (row, its t_s - t).
    pub fn nearest(&self, t: f64) -> (usize, f64) {
        self.nearest_with(t, "t_s")
    }

    /// The row nearest to `t` among those with a value in column `col`.
    pub fn nearest_with(&self, t: f64, col: &str) -> (usize, f64) {
        let mut best = (0, f64::INFINITY);
        for r in 0..self.len() {
            if let (Some(rt), Some(_)) = (self.get(r, "t_s"), self.get(r, col)) {
                if (rt - t).abs() < best.1.abs() {
                    best = (r, rt - t);
                }
            }
        }
        best
    }
}

impl Csv {
    /// `col` linearly interpolated at `t` between the two rows around it that have a value,
    /// or `None` outside them.
    pub fn interpolate(&self, t: f64, col: &str) -> Option<f64> {
        let pts: Vec<(f64, f64)> = (0..self.len())
            .filter_map(|r| Some((self.get(r, "t_s")?, self.get(r, col)?)))
            .collect();
        let k = pts.iter().position(|p| p.0 >= t)?;
        if pts[k].0 == t {
            return Some(pts[k].1);
        }
        let (a, b) = (pts.get(k.checked_sub(1)?)?, pts[k]);
        Some(a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0))
    }
}

/// One reference log, read once.
pub struct Case {
    pub name: String,
    pub file: PathBuf,
    pub data: LogData,
    pub imu: Option<Csv>,
    pub gps: Option<Csv>,
    pub est: Option<Csv>,
    pub summary: serde_json::Value,
}

impl Case {
    pub fn ext(&self) -> &str {
        self.file.extension().and_then(|e| e.to_str()).unwrap_or("")
    }
}

fn log_file(dir: &Path) -> Option<PathBuf> {
    std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| {
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            !matches!(ext, "csv" | "json" | "txt")
        })
}

/// Every log under [`LOGS_DIR`], each read once per test binary.
pub fn cases() -> Option<&'static [Case]> {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    let dir = logs_dir()?;
    Some(CASES.get_or_init(|| {
        let mut dirs: Vec<PathBuf> = std::fs::read_dir(dir)
            .expect("logs dir")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        dirs.sort();
        dirs.into_iter()
            .filter_map(|d| {
                let file = log_file(&d)?;
                let data = navfuse_logs::read_log(&file)
                    .unwrap_or_else(|e| panic!("reading {}: {e}", file.display()));
                let summary = std::fs::read_to_string(d.join("summary.json"))
                    .ok()
                    .and_then(|s| serde_json::from_str(&s).ok())
                    .unwrap_or(serde_json::Value::Null);
                Some(Case {
                    name: d.file_name()?.to_string_lossy().into_owned(),
                    imu: Csv::read(&d.join("imu.csv")),
                    gps: Csv::read(&d.join("gps.csv")),
                    est: Csv::read(&d.join("estimate.csv")),
                    file,
                    data,
                    summary,
                })
            })
            .collect()
    }))
}

/// One unit in the 9th significant digit of `x`: the precision of the exports, which print
/// numbers with 9 significant digits.
pub fn sig9(x: f64) -> f64 {
    if x == 0.0 {
        return 1e-12;
    }
    10f64.powf(x.abs().log10().floor() - 8.0)
}

/// `|a - b| <= tol`, with a message naming what was compared.
#[track_caller]
pub fn assert_close(what: &str, a: f64, b: f64, tol: f64) {
    assert!(
        (a - b).abs() <= tol,
        "{what}: got {a}, expected {b} (diff {:e}, tolerance {tol:e})",
        a - b
    );
}

/// Small deterministic generator for the damage tests (splitmix64).
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
}
