//! `replay --out FILE.mcap`: the solution as MCAP for Foxglove and ROS 2 (see
//! `navfuse_logs::ros::out` for the channels), optionally with the input bag's messages
//! (`--with-inputs`). The replay writes its solution CSV as always (to a temporary file);
//! its rows are read back by column name and written as messages, so that the MCAP and the
//! CSV of a run hold the same numbers.

use crate::error::{fail, ReplayError, Result};
use navfuse_core::rotation::quat_from_euler;
use navfuse_core::units::DEG;
use navfuse_core::Vector3;
use navfuse_logs::ros::out::SolutionMsg;
use std::path::Path;

/// Is `path` an MCAP output (by its extension)?
pub fn is_mcap(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// The rows of a solution CSV, every column found by name.
pub fn solution_rows(csv: &Path) -> Result<Vec<SolutionMsg>> {
    let text = std::fs::read_to_string(csv).map_err(ReplayError::io("reading", csv))?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| -> Result<usize> {
        head.iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| ReplayError::Input(format!("{}: no column {name}", csv.display())))
    };
    let num = [
        "time_s",
        "lat_deg",
        "lon_deg",
        "height_m",
        "vel_n_mps",
        "vel_e_mps",
        "vel_d_mps",
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "pos_std_n_m",
        "pos_std_e_m",
        "pos_std_d_m",
        "vel_std_n_mps",
        "vel_std_e_mps",
        "vel_std_d_mps",
        "roll_std_deg",
        "pitch_std_deg",
        "yaw_std_deg",
        "gnss_pos_test_ratio",
        "gnss_vel_test_ratio",
    ]
    .map(col);
    let mut idx = [0usize; 21];
    for (k, c) in num.into_iter().enumerate() {
        idx[k] = c?;
    }
    let status = col("status")?;
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        // An empty cell (a value the row does not have) reads as NaN and is written as 0.
        let v = |k: usize| -> f64 {
            cells
                .get(idx[k])
                .and_then(|c| c.trim().parse().ok())
                .unwrap_or(f64::NAN)
        };
        let v3 = |k: usize| Vector3::new(v(k), v(k + 1), v(k + 2));
        if !v(0).is_finite() {
            fail!(Input, "{}: row {} has no time", csv.display(), n + 2);
        }
        let rpy = v3(7) * DEG;
        rows.push(SolutionMsg {
            t_s: v(0),
            lat_rad: v(1) * DEG,
            lon_rad: v(2) * DEG,
            height_m: v(3),
            v_n_mps: v3(4),
            q_nb: quat_from_euler(rpy.x, rpy.y, rpy.z),
            pos_std_m: v3(10),
            vel_std_mps: v3(13),
            att_std_rad: v3(16) * DEG,
            gnss_pos_test_ratio: v(19),
            gnss_vel_test_ratio: v(20),
            status: cells
                .get(status)
                .map_or_else(String::new, |s| s.trim().to_string()),
        });
    }
    Ok(rows)
}

/// Write the MCAP `out` from the solution CSV `csv`, with the input recording's messages
/// when `inputs` is given.
pub fn write(csv: &Path, out: &Path, inputs: Option<&Path>) -> Result<u64> {
    let rows = solution_rows(csv)?;
    let raw = match inputs {
        Some(p) => {
            let bytes = std::fs::read(p).map_err(ReplayError::io("reading", p))?;
            let read = navfuse_logs::ros::read_raw(&bytes).map_err(|source| ReplayError::Log {
                path: p.to_path_buf(),
                source,
            })?;
            match read {
                Some(r) => Some(r),
                None => fail!(
                    Input,
                    "--with-inputs copies the topics of a ROS bag; {} is not one",
                    p.display()
                ),
            }
        }
        None => None,
    };
    let tmp = navfuse_io::output::AtomicFile::create(out)?;
    let mut f = std::io::BufWriter::new(tmp.file()?);
    let n = navfuse_logs::ros::out::write_mcap(&mut f, &rows, raw.as_ref()).map_err(|source| {
        ReplayError::Mcap {
            path: out.to_path_buf(),
            source,
        }
    })?;
    let f = f
        .into_inner()
        .map_err(|e| e.into_error())
        .map_err(ReplayError::io("writing", out))?;
    tmp.commit(f)?;
    Ok(n)
}
