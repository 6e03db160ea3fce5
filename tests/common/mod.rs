//! Helpers shared by the end-to-end tests of the `navfuse` binary.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The reference data beside the checkout, or `None` after a visible skip line. In CI
/// (`CI` set) the data must be there: a missing copy fails rather than skips.
pub fn shared_data() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if p.is_dir() {
        Some(p)
    } else if data_required() {
        panic!("../shared/data not found, and CI must not skip the tests that need it");
    } else {
        println!("skipped: ../shared/data not found");
        None
    }
}

/// Whether the reference data must be there: `.ci/run` sets `NAVFUSE_REQUIRE_DATA`, and a
/// CI service's own `CI` counts too.
pub fn data_required() -> bool {
    std::env::var_os("NAVFUSE_REQUIRE_DATA").is_some() || std::env::var_os("CI").is_some()
}

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn config(name: &str) -> PathBuf {
    repo().join("configs").join(name)
}

/// A fresh scratch directory for one test (unique even for tests running in parallel),
/// removed when the test passes. A failing test keeps it, and names it, to be looked at:
/// each run of the suite writes about a gigabyte of logs and solutions.
pub fn scratch(name: &str) -> Scratch {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("navfuse-test-{}-{k}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch dir");
    Scratch(d)
}

/// The directory `scratch` made; a `Path` to its users.
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("scratch directory kept: {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

pub struct Output {
    pub ok: bool,
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

/// Run the binary with `args`.
pub fn navfuse(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_navfuse"))
        .args(args)
        .output()
        .expect("run navfuse");
    Output {
        ok: out.status.success(),
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Run and insist on success, printing both streams on failure.
pub fn navfuse_ok(args: &[&str]) -> String {
    let o = navfuse(args);
    assert!(
        o.ok,
        "navfuse {args:?} failed ({:?}):\nstdout:\n{}\nstderr:\n{}",
        o.code, o.stdout, o.stderr
    );
    o.stdout
}

/// `navfuse evaluate --json` on a solution.
pub fn evaluate(solution: &Path, truth: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "evaluate",
        "--json",
        "--solution",
        solution.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = navfuse_ok(&args);
    serde_json::from_str(&out).expect("evaluate prints JSON")
}

pub fn num(v: &serde_json::Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = if let Ok(i) = p.parse::<usize>() {
            &x[i]
        } else {
            &x[*p]
        };
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("no number at {path:?} in {v}"))
}

/// The value of a `key: value` summary line.
pub fn summary_line<'a>(out: &'a str, key: &str) -> &'a str {
    out.lines()
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix(": ")))
        .unwrap_or_else(|| panic!("no `{key}:` line in:\n{out}"))
}

/// Leading integer of a summary field, e.g. `gnss position: 12 used, 3 rejected` -> [12, 3].
pub fn numbers(s: &str) -> Vec<f64> {
    s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter_map(|w| w.parse::<f64>().ok())
        .collect()
}

/// Every cell of a solution CSV must be a finite number (or empty, or a status word).
pub fn assert_no_nan(solution: &Path) {
    let text = std::fs::read_to_string(solution).expect("read solution");
    for (i, line) in text.lines().enumerate().skip(1) {
        for cell in line.split(',') {
            if cell.is_empty()
                || cell
                    .chars()
                    .next()
                    .is_some_and(|c| c.is_ascii_alphabetic() && c != 'N' && c != 'i')
            {
                continue;
            }
            let v: f64 = cell
                .parse()
                .unwrap_or_else(|_| panic!("line {}: not a number: {cell:?}", i + 1));
            assert!(v.is_finite(), "line {}: non-finite value {cell:?}", i + 1);
        }
    }
}

/// Rewrite a CSV row by row: `f(index, fields)` edits the data rows.
pub fn copy_csv(src: &Path, dst: &Path, mut f: impl FnMut(usize, &mut Vec<String>) -> bool) {
    let text = std::fs::read_to_string(src).unwrap();
    let mut lines = text.lines();
    let mut out = vec![lines.next().unwrap().to_string()];
    for (i, l) in lines.enumerate() {
        let mut cells: Vec<String> = l.split(',').map(str::to_string).collect();
        if f(i, &mut cells) {
            out.push(cells.join(","));
        }
    }
    std::fs::write(dst, out.join("\n") + "\n").unwrap();
}

/// The value of `column` in the last row of a solution CSV.
pub fn last_value(solution: &Path, column: &str) -> f64 {
    *values(solution, column).last().expect("at least one row")
}

/// Every row's value of `column` in a solution CSV.
pub fn values(solution: &Path, column: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(solution).expect("read solution");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == column)
        .unwrap_or_else(|| panic!("no column {column} in {}", solution.display()));
    lines
        .map(|l| {
            l.split(',')
                .nth(i)
                .expect("cell")
                .parse()
                .expect("a number")
        })
        .collect()
}

/// `navfuse COMMAND -q --config CFG --imu IMU --gnss GNSS --out OUT --out-rate 10 EXTRA...`,
/// which must succeed; its stdout.
pub fn run_files(
    command: &str,
    cfg: &Path,
    imu: &Path,
    gnss: &Path,
    out: &Path,
    extra: &[&str],
) -> String {
    let mut args = vec![
        command,
        "-q",
        "--config",
        cfg.to_str().unwrap(),
        "--imu",
        imu.to_str().unwrap(),
        "--gnss",
        gnss.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--out-rate",
        "10",
    ];
    args.extend_from_slice(extra);
    navfuse_ok(&args)
}

/// A venv under the cargo target dir named `name` (made once) in which Python can `import`
/// every module of `imports`, `packages` installed from PyPI with pip (at most 300 s); or why
/// not, for the caller to print as a visible skip.
#[allow(dead_code)]
pub fn python_venv(name: &str, imports: &str, packages: &[&str]) -> Result<PathBuf, String> {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let python = venv.join("bin/python");
    let has = |p: &Path| {
        Command::new(p)
            .args(["-c", &format!("import {imports}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if has(&python) {
        return Ok(python);
    }
    let status = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .map_err(|e| format!("python3 not found ({e})"))?;
    if !status.success() {
        return Err("python3 -m venv failed (python3-venv missing?)".into());
    }
    let mut pip = Command::new(venv.join("bin/pip"))
        .args(["install", "--disable-pip-version-check", "--quiet"])
        .args(packages)
        .spawn()
        .map_err(|e| format!("pip: {e}"))?;
    let end = Instant::now() + Duration::from_secs(300);
    loop {
        match pip.try_wait() {
            Ok(Some(s)) if s.success() && has(&python) => return Ok(python),
            Ok(None) if Instant::now() < end => std::thread::sleep(Duration::from_millis(100)),
            _ => {
                let _ = pip.kill();
                let _ = pip.wait();
                return Err(format!(
                    "pip could not install {} from PyPI",
                    packages.join(", ")
                ));
            }
        }
    }
}
