//! `navfuse calibrate`: a replay with the calibration states switched on, then the estimates
//! with their 1-sigma and a TOML snippet to paste into the sensor setup.
//!
//! The calibration states are random constants (no process noise), so the backward
//! smoothing pass would give every epoch the forward filter's final estimate: the forward
//! run's last value is the smoothed value, and `--smooth` only changes the trajectory.

use crate::cli::ReplayArgs;
use crate::replay::{self, CalibrationResult};
use anyhow::{bail, Result};
use navfuse_core::units::DEG;
use std::io::Write;

/// Initial std of the lever arm when the config does not enable it itself (m): a lever arm
/// measured with a tape is rarely off by more than this.
pub const LEVER_ARM_STD_M: f64 = 0.5;
/// Initial std of the GNSS time offset (s): receivers stamp within a few hundred ms.
pub const TIME_OFFSET_STD_S: f64 = 0.1;
/// Initial std of the odometer scale error: tyre wear and pressure stay within a few %.
pub const ODO_SCALE_STD: f64 = 0.05;

#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub replay: ReplayArgs,
    /// Replay once more with the estimates held fixed and write that solution to --out (the
    /// first pass's solution is replaced).
    #[arg(long)]
    pub apply: bool,
}

pub fn calibrate(args: CalibrateArgs, out: &mut impl Write) -> Result<()> {
    let mut first = args.replay.clone();
    first.calibrate = true;
    let summary = replay::replay(&first)?;
    summary.print(out)?;
    let Some(c) = summary.calibration else {
        bail!("no calibration state was estimated");
    };
    if args.apply {
        let second = ReplayArgs {
            apply_calibration: Some(c),
            ..args.replay
        };
        writeln!(out)?;
        writeln!(out, "second pass with the estimates held fixed:")?;
        replay::replay(&second)?.print(out)?;
    }
    writeln!(out)?;
    writeln!(out, "# TOML: paste into the sensor setup")?;
    write!(out, "{}", snippet(&c))?;
    Ok(())
}

/// The estimates, one line each, with 1-sigma.
pub fn print_estimates(c: &CalibrationResult, out: &mut impl Write) -> std::io::Result<()> {
    let (v, s, e) = (&c.value, &c.std, &c.estimated);
    if e.lever_arm_std_m.is_some() {
        writeln!(
            out,
            "calibration: gnss lever arm [{:.4}, {:.4}, {:.4}] m +- [{:.4}, {:.4}, {:.4}] (1 sigma, body FRD)",
            v.lever_arm_b.x, v.lever_arm_b.y, v.lever_arm_b.z, s.lever_arm_b.x, s.lever_arm_b.y, s.lever_arm_b.z
        )?;
    }
    if e.time_offset_std_s.is_some() {
        writeln!(
            out,
            "calibration: gnss latency {:.4} s +- {:.4} (configured delay {:.4} s + estimated offset {:.4} s)",
            c.delay_s + v.time_offset_s,
            s.time_offset_s,
            c.delay_s,
            v.time_offset_s
        )?;
    }
    if e.odo_scale_std.is_some() {
        writeln!(
            out,
            "calibration: odometer scale error {:.5} +- {:.5} (measured = (1 + k) true)",
            v.odo_scale, s.odo_scale
        )?;
    }
    if e.baro_offset_rw.is_some() {
        writeln!(
            out,
            "calibration: barometer offset {:.3} m +- {:.3} (baro altitude = height + offset, at the end)",
            v.baro_offset_m, s.baro_offset_m
        )?;
    }
    if e.mag_heading_std_rad.is_some() {
        writeln!(
            out,
            "calibration: magnetometer heading offset {:.2} deg +- {:.2} (beyond the declination in use)",
            v.mag_heading_rad / DEG,
            s.mag_heading_rad / DEG
        )?;
    }
    Ok(())
}

/// The `[gnss]` and `[odometer]` keys with the estimated values.
pub fn snippet(c: &CalibrationResult) -> String {
    let (v, e) = (&c.value, &c.estimated);
    let mut s = String::new();
    if e.lever_arm_std_m.is_some() || e.time_offset_std_s.is_some() {
        s.push_str("[gnss]\n");
        if e.lever_arm_std_m.is_some() {
            s.push_str(&format!(
                "lever_arm_m = [{:.4}, {:.4}, {:.4}]\n",
                v.lever_arm_b.x, v.lever_arm_b.y, v.lever_arm_b.z
            ));
        }
        if e.time_offset_std_s.is_some() {
            s.push_str(&format!("delay_s = {:.4}\n", c.delay_s + v.time_offset_s));
        }
    }
    if e.odo_scale_std.is_some() {
        s.push_str(&format!("[odometer]\nscale = {:.5}\n", v.odo_scale));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_filter::{Calibration, CalibrationParams};

    #[test]
    fn snippet_parses_back_with_the_values() {
        let c = CalibrationResult {
            value: Calibration {
                lever_arm_b: nalgebra::Vector3::new(0.136, -0.301, -0.184),
                time_offset_s: 0.05,
                odo_scale: 0.02,
                ..Calibration::default()
            },
            std: Calibration::default(),
            estimated: CalibrationParams {
                lever_arm_std_m: Some(0.5),
                time_offset_std_s: Some(0.1),
                odo_scale_std: Some(0.05),
                ..CalibrationParams::default()
            },
            delay_s: 0.15,
        };
        let text = snippet(&c);
        let v: toml::Value = toml::from_str(&text).expect("valid TOML");
        assert_eq!(v["gnss"]["delay_s"].as_float(), Some(0.2));
        assert_eq!(v["gnss"]["lever_arm_m"][1].as_float(), Some(-0.301));
        assert_eq!(v["odometer"]["scale"].as_float(), Some(0.02));
    }
}
