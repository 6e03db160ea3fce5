//! Wheel-speed (odometer) simulation: the forward body-frame speed of the truth, scaled by
//! `1 + scale` and with white noise, at the truth rows' times.

use crate::sim::TruthRow;
use navfuse_core::OdoSample;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use std::io::{self, Write};

/// Header of `odo.csv`.
pub const ODO_HEADER: &str = "t_s,speed_mps";

/// Odometer error model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdoConfig {
    /// Scale error `k`: measured = (1 + k) true.
    pub scale: f64,
    /// White noise std (m/s).
    pub std_mps: f64,
}

/// One wheel speed per truth row. The IMU is taken to sit on the vehicle axis with x forward
/// (the simulator's trajectories keep body x along the velocity on the ground).
pub fn wheel_speeds(truth: &[TruthRow], cfg: &OdoConfig, seed: u64) -> Vec<OdoSample> {
    // A stream of its own, so adding wheel speeds leaves the IMU and GNSS draws unchanged.
    let mut rng = StdRng::seed_from_u64(seed ^ 0x6f64_6f6d_6574_6572);
    truth
        .iter()
        .map(|r| {
            let v_b = r.q_nb().inverse() * r.v_n;
            let n: f64 = rng.sample(StandardNormal);
            OdoSample {
                t_s: r.t_s,
                speed_mps: (1.0 + cfg.scale) * v_b.x + cfg.std_mps * n,
            }
        })
        .collect()
}

/// Write `odo.csv`.
pub fn write_odo_csv(w: &mut impl Write, odo: &[OdoSample]) -> io::Result<()> {
    writeln!(w, "{ODO_HEADER}")?;
    for o in odo {
        writeln!(w, "{:.9},{:.9}", o.t_s, o.speed_mps)?;
    }
    Ok(())
}
