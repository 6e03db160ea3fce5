//! Calibration from a replay (`navfuse calibrate`): a replay with the calibration states switched on, then the estimates
//! with their 1-sigma and a TOML snippet to paste into the sensor setup.
//!
//! The calibration states are random constants (no process noise), so the backward
//! smoothing pass would give every epoch the forward filter's final estimate: the forward
//! run's last value is the smoothed value, and `--smooth` only changes the trajectory.
//!
//! Only `--apply` writes a solution (`--out`, from the second pass with the estimates held
//! fixed); the first pass writes no solution. An estimate within two sigma of
//! zero is not significant: it is marked as such and left out of the snippet, so that the
//! configured value stays (issue 25, item 10).

use crate::error::{fail, Result};
use crate::summary::CalibrationResult;
use crate::ReplayOptions;
use navfuse_core::units::DEG;
use navfuse_io::fmt_value;
use std::io::Write;

/// Initial std of the lever arm when the config does not enable it itself (m): a lever arm
/// measured with a tape is rarely off by more than this.
pub const LEVER_ARM_STD_M: f64 = 0.5;
/// Initial std of the GNSS time offset (s): receivers stamp within a few hundred ms.
pub const TIME_OFFSET_STD_S: f64 = 0.1;
/// Initial std of the odometer scale error: tyre wear and pressure stay within a few %.
pub const ODO_SCALE_STD: f64 = 0.05;
/// Significant digits of the values in the snippet.
const PASTE_SIG: usize = 6;
/// An estimate is significant when it is at least this many sigma from zero.
pub const SIGNIFICANT_SIGMA: f64 = 2.0;

/// Whether `value` is told apart from zero by its 1-sigma `std`.
pub fn significant(value: f64, std: f64) -> bool {
    value.is_finite() && std.is_finite() && value.abs() >= SIGNIFICANT_SIGMA * std
}

/// What [`calibrate`] found: the first pass's summary (calibration states on), the second
/// pass's (estimates held fixed, with `apply`), and the estimates.
pub struct Calibrated {
    pub first: crate::Summary,
    pub second: Option<crate::Summary>,
    pub result: CalibrationResult,
}

impl Calibrated {
    /// The summaries, then the TOML snippet to paste.
    pub fn print(&self, out: &mut impl Write) -> std::io::Result<()> {
        self.first.print(out)?;
        if let Some(s) = &self.second {
            writeln!(out)?;
            writeln!(out, "second pass with the estimates held fixed:")?;
            s.print(out)?;
        }
        writeln!(out)?;
        writeln!(out, "# TOML: paste into the sensor setup")?;
        write!(out, "{}", snippet(&self.result))
    }
}

/// Replay with the calibration states on; then, with `apply`, once more with the estimates
/// held fixed, writing that solution to `opts.out`. Without `apply` no solution is written.
pub fn calibrate(opts: ReplayOptions, apply: bool) -> Result<Calibrated> {
    match (&opts.out, apply) {
        (Some(p), false) => fail!(
            Options,
            "--out {} is the solution of the second pass, which only --apply makes: add \
             --apply, or drop --out (calibrate alone writes no solution)",
            p.display()
        ),
        (None, true) => fail!(
            Options,
            "--apply writes the second pass's solution: give --out FILE.csv"
        ),
        _ => {}
    }
    if let Some(d) = &opts.out_dir {
        fail!(
            Options,
            "--out-dir {} is for batch replays; calibrate writes one solution, with --apply \
             --out FILE.csv",
            d.display()
        );
    }
    // Refused before the first pass: a second-pass output that is an input.
    if let Some(p) = &opts.out {
        navfuse_io::output::refuse_overwrite(&opts.inputs(), &[("--out", p)])?;
    }
    // The first pass writes no solution; with apply the second pass writes the innovation
    // log, else the first.
    let first = ReplayOptions {
        out: None,
        innovations: opts.innovations.clone().filter(|_| !apply),
        calibrate: true,
        ..opts.clone()
    };
    let first = crate::replay(&first)?;
    let Some(result) = first.calibration else {
        fail!(NoSolution, "no calibration state was estimated");
    };
    let second = if apply {
        let opts = ReplayOptions {
            apply_calibration: Some(result),
            ..opts
        };
        Some(crate::replay(&opts)?)
    } else {
        None
    };
    Ok(Calibrated {
        first,
        second,
        result,
    })
}

/// ` (not significant: within 2 sigma of zero)` when the estimate is not significant.
fn mark(value: f64, std: f64) -> &'static str {
    if significant(value, std) {
        ""
    } else {
        " (not significant: within 2 sigma of zero)"
    }
}

/// The lever arm's axes that are not significant, as `x, z`.
fn weak_axes(c: &CalibrationResult) -> Vec<&'static str> {
    let (v, s) = (&c.value.lever_arm_b, &c.std.lever_arm_b);
    ["x", "y", "z"]
        .into_iter()
        .enumerate()
        .filter(|&(i, _)| !significant(v[i], s[i]))
        .map(|(_, a)| a)
        .collect()
}

/// The estimates, one line each, with 1-sigma, in significant digits; estimates within two
/// sigma of zero are marked.
pub fn print_estimates(c: &CalibrationResult, out: &mut impl Write) -> std::io::Result<()> {
    let (v, s, e) = (&c.value, &c.std, &c.estimated);
    let g = |x: f64| fmt_value(x, 4);
    if e.lever_arm_std_m.is_some() {
        let weak = weak_axes(c);
        let note = if weak.is_empty() {
            String::new()
        } else {
            format!(
                " (not significant on {}: within 2 sigma of zero)",
                weak.join(", ")
            )
        };
        writeln!(
            out,
            "calibration: gnss lever arm [{}, {}, {}] m +- [{}, {}, {}] (1 sigma, body FRD){note}",
            g(v.lever_arm_b.x),
            g(v.lever_arm_b.y),
            g(v.lever_arm_b.z),
            g(s.lever_arm_b.x),
            g(s.lever_arm_b.y),
            g(s.lever_arm_b.z)
        )?;
    }
    if e.time_offset_std_s.is_some() {
        writeln!(
            out,
            "calibration: gnss latency {} s +- {} (configured delay {} s + estimated offset {} s){}",
            g(c.delay_s + v.time_offset_s),
            g(s.time_offset_s),
            g(c.delay_s),
            g(v.time_offset_s),
            mark(v.time_offset_s, s.time_offset_s)
        )?;
    }
    if e.odo_scale_std.is_some() {
        writeln!(
            out,
            "calibration: odometer scale error {} +- {} (measured = (1 + k) true){}",
            g(v.odo_scale),
            g(s.odo_scale),
            mark(v.odo_scale, s.odo_scale)
        )?;
    }
    if e.baro_offset_rw.is_some() {
        writeln!(
            out,
            "calibration: barometer offset {} m +- {} (baro altitude = height + offset, at the end)",
            g(v.baro_offset_m),
            g(s.baro_offset_m)
        )?;
    }
    if e.mag_heading_std_rad.is_some() {
        writeln!(
            out,
            "calibration: magnetometer heading offset {} deg +- {} (beyond the declination in use){}",
            g(v.mag_heading_rad / DEG),
            g(s.mag_heading_rad / DEG),
            mark(v.mag_heading_rad, s.mag_heading_rad)
        )?;
    }
    Ok(())
}

/// The `[gnss]` and `[odometer]` keys with the estimated values (six significant digits). An
/// estimate that is not significant (within 2 sigma of zero; for the lever arm, on any axis)
/// is not offered: a comment says so and the configured value stays.
pub fn snippet(c: &CalibrationResult) -> String {
    let (v, sd, e) = (&c.value, &c.std, &c.estimated);
    let mut s = String::new();
    if e.lever_arm_std_m.is_some() || e.time_offset_std_s.is_some() {
        s.push_str("[gnss]\n");
        if e.lever_arm_std_m.is_some() {
            let weak = weak_axes(c);
            if weak.is_empty() {
                s.push_str(&format!(
                    "lever_arm_m = [{}, {}, {}]\n",
                    fmt_value(v.lever_arm_b.x, PASTE_SIG),
                    fmt_value(v.lever_arm_b.y, PASTE_SIG),
                    fmt_value(v.lever_arm_b.z, PASTE_SIG)
                ));
            } else {
                s.push_str(&format!(
                    "# lever_arm_m not offered: not significant on {} (within 2 sigma of zero); \
                     keep the configured value\n",
                    weak.join(", ")
                ));
            }
        }
        if e.time_offset_std_s.is_some() {
            if significant(v.time_offset_s, sd.time_offset_s) {
                s.push_str(&format!(
                    "delay_s = {}\n",
                    fmt_value(c.delay_s + v.time_offset_s, PASTE_SIG)
                ));
            } else {
                s.push_str(
                    "# delay_s not offered: the estimated offset is within 2 sigma of zero; \
                     keep the configured value\n",
                );
            }
        }
    }
    if e.odo_scale_std.is_some() {
        s.push_str("[odometer]\n");
        if significant(v.odo_scale, sd.odo_scale) {
            s.push_str(&format!("scale = {}\n", fmt_value(v.odo_scale, PASTE_SIG)));
        } else {
            s.push_str(
                "# scale not offered: the estimate is within 2 sigma of zero; keep the \
                 configured value\n",
            );
        }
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

    /// Issue 25, item 10: a lever arm smaller than its own sigma was offered for pasting.
    #[test]
    fn estimates_within_two_sigma_are_marked_and_not_offered() {
        let c = CalibrationResult {
            value: Calibration {
                lever_arm_b: nalgebra::Vector3::new(0.8, 0.004, -0.01),
                time_offset_s: 0.003,
                odo_scale: 0.021,
                ..Calibration::default()
            },
            std: Calibration {
                lever_arm_b: nalgebra::Vector3::new(0.02, 0.03, 0.02),
                time_offset_s: 0.005,
                odo_scale: 0.001,
                ..Calibration::default()
            },
            estimated: CalibrationParams {
                lever_arm_std_m: Some(0.5),
                time_offset_std_s: Some(0.1),
                odo_scale_std: Some(0.05),
                ..CalibrationParams::default()
            },
            delay_s: 0.1,
        };
        let text = snippet(&c);
        let v: toml::Value = toml::from_str(&text).expect("valid TOML");
        assert!(v["gnss"].get("lever_arm_m").is_none(), "{text}");
        assert!(v["gnss"].get("delay_s").is_none(), "{text}");
        assert_eq!(v["odometer"]["scale"].as_float(), Some(0.021));
        assert!(text.contains("not significant on y, z"), "{text}");
        let mut out = Vec::new();
        print_estimates(&c, &mut out).expect("print");
        let out = String::from_utf8(out).expect("utf8");
        assert!(
            out.contains("(1 sigma, body FRD) (not significant on y, z: within 2 sigma of zero)"),
            "{out}"
        );
        assert!(
            out.lines()
                .any(|l| l.contains("gnss latency") && l.contains("not significant")),
            "{out}"
        );
        assert!(
            out.lines()
                .any(|l| l.contains("odometer scale") && !l.contains("not significant")),
            "{out}"
        );
    }
}
