//! `replay --out FILE.mcap`: the solution as MCAP for Foxglove and ROS 2 (see
//! `navfuse_logs::ros::out` for the channels), optionally with the input bag's messages
//! (`--with-inputs`). The replay's rows, the ones its CSV would hold, are the messages.

use crate::error::{fail, ReplayError, Result};
use navfuse_io::solution::OutRow;
use navfuse_logs::ros::out::SolutionMsg;
use std::path::Path;

/// Is `path` an MCAP output (by its extension)?
pub fn is_mcap(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// A solution row as the message builder takes it.
fn message(r: &OutRow) -> SolutionMsg {
    SolutionMsg {
        t_s: r.t_s,
        lat_rad: r.lat_rad,
        lon_rad: r.lon_rad,
        height_m: r.height_m,
        v_n_mps: r.v_n,
        q_nb: r.q_nb,
        pos_std_m: r.pos_std_m,
        vel_std_mps: r.vel_std_mps,
        att_std_rad: r.att_std_rad,
        gnss_pos_test_ratio: r.gnss_pos_test_ratio,
        gnss_vel_test_ratio: r.gnss_vel_test_ratio,
        status: r.status.to_string(),
    }
}

/// Write the MCAP `out` from a replay's solution rows, with the input recording's messages
/// when `inputs` is given.
pub fn write(rows: &[OutRow], out: &Path, inputs: Option<&Path>) -> Result<u64> {
    let rows: Vec<SolutionMsg> = rows.iter().map(message).collect();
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
