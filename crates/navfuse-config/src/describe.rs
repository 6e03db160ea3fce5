//! The resolved sensor setup described with its units (what `navfuse config check` prints). Every value
//! in significant digits (`5e-5 m/s^2`, `1.5e-4 m/s^2` for 15 mGal), never rounded to zero
//! (issue 25, item 9).

use crate::Plan;
use navfuse_core::units::{DEG, DEG_PER_H, DEG_PER_SQRT_H, MPS_PER_SQRT_H, PPM};
use navfuse_filter::Drift;
use navfuse_io::{fmt_value, fmt_values};
use std::fmt::Write;

/// Significant digits of the printed values.
const SIG: usize = 4;

fn sig(x: f64) -> String {
    fmt_value(x, SIG)
}

fn drift(d: &Drift, unit: f64, name: &str) -> String {
    match *d {
        Drift::GaussMarkov { std, tau_s } => format!(
            "Gauss-Markov, std {} {name}, correlation time {} s",
            sig(std / unit),
            sig(tau_s)
        ),
        Drift::RandomWalk { density, std } => format!(
            "random walk {} {name}/sqrt(s), initial std {} {name}",
            sig(density / unit),
            sig(std / unit)
        ),
    }
}

/// The setup, one line per part, as `config check` prints it.
pub fn describe(p: &Plan) -> String {
    let i = &p.nav.imu;
    let mut s = String::new();
    let _ = writeln!(s, "error states: {}", p.nav.state_count());
    let _ = writeln!(
        s,
        "gyro ARW {} deg/sqrt(h), accel VRW {} m/s/sqrt(h)",
        sig(i.gyro_arw / DEG_PER_SQRT_H),
        sig(i.accel_vrw / MPS_PER_SQRT_H)
    );
    let _ = writeln!(
        s,
        "gyro bias: {}, initial std {} deg/h",
        drift(&i.gyro_bias, DEG_PER_H, "deg/h"),
        sig(i.gyro_bias_p0() / DEG_PER_H)
    );
    let _ = writeln!(
        s,
        "accel bias: {}, initial std {} m/s^2",
        drift(&i.accel_bias, 1.0, "m/s^2"),
        sig(i.accel_bias_p0())
    );
    if let (Some(g), Some(a)) = (i.gyro_scale, i.accel_scale) {
        let _ = writeln!(s, "gyro scale: {}", drift(&g, PPM, "ppm"));
        let _ = writeln!(s, "accel scale: {}", drift(&a, PPM, "ppm"));
    }
    if let Some(c) = &p.imu_calibration {
        let off = |m: &navfuse_core::Matrix3<f64>| {
            let mut v = Vec::new();
            for r in 0..3 {
                for col in 0..3 {
                    if r != col {
                        v.push(m[(r, col)] / navfuse_core::units::DEG);
                    }
                }
            }
            v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
        };
        let _ = writeln!(
            s,
            "imu calibration (raw samples, before the mounting): accel bias {} m/s^2, scale {} ppm, largest misalignment {} deg; gyro bias {} deg/h, scale {} ppm, largest misalignment {} deg",
            fmt_values(c.accel.bias.as_slice(), SIG),
            fmt_values((c.accel.scale_factor() / PPM).as_slice(), SIG),
            sig(off(&c.accel.matrix)),
            fmt_values((c.gyro.bias / DEG_PER_H).as_slice(), SIG),
            fmt_values((c.gyro.scale_factor() / PPM).as_slice(), SIG),
            sig(off(&c.gyro.matrix))
        );
    }
    describe_aiding(p, &mut s);
    s
}

/// The aiding sources, the initial state and the calibration states, as [`describe`] ends.
fn describe_aiding(p: &Plan, s: &mut String) {
    let g = &p.nav.gnss;
    let _ = writeln!(
        s,
        "gnss lever arm {} m (body FRD), fallback std {} m, delay {} s, gate probability {}",
        fmt_values(g.lever_arm_b.as_slice(), SIG),
        fmt_values(g.pos_std_m.as_slice(), SIG),
        sig(g.delay_s),
        g.gate_probability
    );
    let h = &p.nav.heading;
    let _ = writeln!(
        s,
        "gnss dual-antenna heading: {}, baseline yaw {} deg and elevation {} deg in the body, fallback std {} deg, gate probability {}",
        if h.enabled {
            "used where an epoch carries one"
        } else {
            "off"
        },
        sig(h.baseline_b.y.atan2(h.baseline_b.x) / DEG),
        sig((-h.baseline_b.z).atan2(h.baseline_b.x.hypot(h.baseline_b.y)) / DEG),
        sig(h.std_rad / DEG),
        h.gate_probability
    );
    let _ = writeln!(
        s,
        "initial state: {}",
        if p.initial.is_some() {
            "given"
        } else {
            "none (the filter aligns itself)"
        }
    );
    let n = &p.nav;
    let _ = writeln!(
        s,
        "zero-velocity updates: {}",
        if n.zupt.enabled { "on" } else { "off" }
    );
    let _ = writeln!(
        s,
        "gate probabilities: zero-velocity and zero-rate {}, non-holonomic {}, wheel speed {}, magnetometer {}, barometer {}",
        n.zupt.gate_probability,
        n.nhc.gate_probability,
        n.odo.gate_probability,
        n.mag.gate_probability,
        n.baro.gate_probability
    );
    let c = &p.nav.cal;
    let est = |x: Option<f64>, unit: &str| {
        x.map_or("fixed".to_string(), |s| {
            format!("estimated, initial std {} {unit}", sig(s))
        })
    };
    let _ = writeln!(
        s,
        "calibration: lever arm {}, gnss time offset {}, odometer scale {}",
        est(c.lever_arm_std_m, "m"),
        est(c.time_offset_std_s, "s"),
        est(c.odo_scale_std, "")
    );
}
