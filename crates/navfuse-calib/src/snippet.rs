//! The `[imu.calibration]` TOML snippet and the text report (strings only, no I/O): what
//! `navfuse imu-cal` prints and writes, and what `navfuse simulate` writes as the truth of
//! a simulated unit's errors, in the keys navfuse-config reads (units at the edge: m/s^2,
//! deg/h, ppm, deg).

use crate::{Estimate, TriadStd};
use nalgebra::Matrix3;
use navfuse_core::units::{DEG, DEG_PER_H, PPM};
use navfuse_core::TriadErrors;
use std::fmt::Write as _;

/// A TOML float with `sig` significant digits, never `-0.0`.
fn num(x: f64, sig: usize) -> String {
    let r: f64 = format!("{x:.*e}", sig.saturating_sub(1))
        .parse()
        .unwrap_or(x);
    format!("{:?}", r + 0.0)
}

fn arr(v: impl IntoIterator<Item = f64>, sig: usize) -> String {
    let items: Vec<String> = v.into_iter().map(|x| num(x, sig)).collect();
    format!("[{}]", items.join(", "))
}

fn mat(m: &Matrix3<f64>, unit: f64, sig: usize) -> String {
    let rows: Vec<String> = (0..3)
        .map(|r| arr((0..3).map(|c| m[(r, c)] / unit), sig))
        .collect();
    format!("[{}]", rows.join(", "))
}

/// The `[imu.calibration]` section for `accel` and `gyro`, each key preceded by its std when
/// `std` is given; `header` lines go first as comments.
pub fn calibration_toml(
    accel: &TriadErrors,
    gyro: &TriadErrors,
    std: Option<(&TriadStd, &TriadStd)>,
    header: &[String],
) -> String {
    let mut t = String::new();
    for h in header {
        let _ = writeln!(t, "# {h}");
    }
    let _ = writeln!(t, "[imu.calibration]");
    let _ = writeln!(
        t,
        "# raw = M true + bias, M = I + diag(scale) + misalignment (row: sensor axis)."
    );
    let diag = |m: &Matrix3<f64>| [m[(0, 0)], m[(1, 1)], m[(2, 2)]];
    let sd = |line: String| {
        if std.is_some() {
            format!("# std {line}\n")
        } else {
            String::new()
        }
    };
    let (sa, sg) = match std {
        Some((a, g)) => (*a, *g),
        None => {
            let z = TriadStd {
                bias: Default::default(),
                matrix: Matrix3::zeros(),
            };
            (z, z)
        }
    };
    let mis = |m: &TriadErrors| m.misalignment();
    let mut sa_off = sa.matrix;
    sa_off.fill_diagonal(0.0);
    let mut sg_off = sg.matrix;
    sg_off.fill_diagonal(0.0);
    t += &sd(arr(sa.bias.iter().copied(), 2));
    let _ = writeln!(
        t,
        "accel_bias_mps2 = {}",
        arr(accel.bias.iter().copied(), 7)
    );
    t += &sd(arr(diag(&sa.matrix).map(|v| v / PPM), 2));
    let _ = writeln!(
        t,
        "accel_scale_ppm = {}",
        arr(accel.scale_factor().iter().map(|v| v / PPM), 7)
    );
    t += &sd(mat(&sa_off, DEG, 2));
    let _ = writeln!(t, "accel_misalignment_deg = {}", mat(&mis(accel), DEG, 7));
    t += &sd(arr(sg.bias.iter().map(|v| v / DEG_PER_H), 2));
    let _ = writeln!(
        t,
        "gyro_bias_dph = {}",
        arr(gyro.bias.iter().map(|v| v / DEG_PER_H), 7)
    );
    t += &sd(arr(diag(&sg.matrix).map(|v| v / PPM), 2));
    let _ = writeln!(
        t,
        "gyro_scale_ppm = {}",
        arr(gyro.scale_factor().iter().map(|v| v / PPM), 7)
    );
    t += &sd(mat(&sg_off, DEG, 2));
    let _ = writeln!(t, "gyro_misalignment_deg = {}", mat(&mis(gyro), DEG, 7));
    t
}

impl Estimate {
    /// The snippet of this estimate (see [`calibration_toml`]).
    pub fn toml_snippet(&self, source: &str) -> String {
        let mut header = vec![format!(
            "From `navfuse imu-cal {source}`: {} poses, {} rotations between them, gravity {} m/s^2.",
            self.poses.len(),
            self.links.len(),
            num(self.gravity_mps2, 8)
        )];
        if !self.gyro_matrix_estimated {
            header.push(
                "Too little rotation between poses: gyro scale and misalignment not estimated (0)."
                    .into(),
            );
        }
        calibration_toml(
            &self.accel,
            &self.gyro,
            Some((&self.accel_std, &self.gyro_std)),
            &header,
        )
    }

    /// Residuals per pose and per rotation, and the noise seen, as a text table.
    pub fn report(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(
            t,
            "pose  t_start_s  t_end_s  samples  roll_deg  pitch_deg  yaw_deg  accel_res_mps2  accel_res/std  gyro_res_dph  gyro_res/std"
        );
        for (k, p) in self.poses.iter().enumerate() {
            let _ = writeln!(
                t,
                "{:>4}  {:>9.2}  {:>7.2}  {:>7}  {:>8.2}  {:>9.2}  {:>7.2}  {:>14.2e}  {:>13.2}  {:>12.3}  {:>12.2}",
                k + 1,
                p.t_start_s,
                p.t_end_s,
                p.samples,
                p.roll_rad / DEG,
                p.pitch_rad / DEG,
                p.yaw_rad / DEG,
                p.accel_residual_mps2.norm(),
                p.accel_normalised,
                p.gyro_residual_radps.norm() / DEG_PER_H,
                p.gyro_normalised
            );
        }
        if !self.links.is_empty() {
            let _ = writeln!(
                t,
                "rotation  poses  duration_s  angle_deg  residual_deg  residual/std"
            );
            for (i, l) in self.links.iter().enumerate() {
                let _ = writeln!(
                    t,
                    "{:>8}  {:>2}-{:<2}  {:>10.2}  {:>9.1}  {:>12.4}  {:>12.2}",
                    i + 1,
                    l.from + 1,
                    l.from + 2,
                    l.duration_s,
                    l.angle_rad / DEG,
                    l.residual_rad.norm() / DEG,
                    l.normalised
                );
            }
        }
        let _ = writeln!(
            t,
            "white noise per sample: accel {} m/s^2, gyro {} deg/s; variance factors (accel rests, gyro rests, rotations): {} {} {}; {} iterations",
            arr(self.accel_noise_std.iter().copied(), 3),
            arr(self.gyro_noise_std.iter().map(|v| v / DEG), 3),
            num(self.variance_factors[0], 3),
            num(self.variance_factors[1], 3),
            num(self.variance_factors[2], 3),
            self.iterations
        );
        t
    }
}
