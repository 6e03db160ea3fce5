//! Overlapping Allan deviation of a static IMU recording, the noise coefficients read from
//! it (IEEE Std 952-1997, annex C), and the `[imu]` config keys they give.
//!
//! Per axis the increments `x_k` (rad or m/s, each over one sample interval `tau0`) are
//! summed into `theta_k = sum_{i<k} (x_i - mean)`; for a cluster of `m` samples
//! (`tau = m tau0`) the overlapping Allan variance of the rate is
//!
//! ```text
//! avar(tau) = sum_k (theta_{k+2m} - 2 theta_{k+m} + theta_k)^2 / (2 tau^2 (N - 2m + 1))
//! ```
//!
//! over `k = 0 .. N-2m` (the mean rate, Earth rate or gravity on a static unit, cancels in
//! the second difference; removing it first only keeps the sums small). Cluster sizes are
//! octaves, `m = 1, 2, 4, ...` up to a quarter of the recording.
//!
//! Reading the coefficients: the curve is fitted, by weighted least squares on the Allan
//! variance with each point weighted by its approximate degrees of freedom, with the
//! three-term model
//!
//! ```text
//! avar(tau) = N^2 / tau  +  (0.664 B)^2  +  K^2 tau / 3
//! ```
//!
//! (white noise: slope -1/2 in log-log; a flat floor; rate random walk: slope +1/2). Terms
//! that would come out negative are dropped. Then
//! * ARW / VRW `N` is the slope -1/2 line read at tau = 1 s;
//! * rate random walk `K` is the slope +1/2 line read at tau = 3 s;
//! * bias instability `B` is the minimum of the measured curve divided by 0.664 (the flicker
//!   floor's height), at `tau_min`.
//!
//! Fitting the terms together, rather than each line through the points where the curve has
//! its slope, keeps the white-noise tail from inflating `K` near the crossover and the
//! random-walk rise from inflating `N`.

use crate::plot::{colors, Figure, Layer, Panel, Scale, Swatch};
use nalgebra::{DMatrix, DVector};
use navfuse_core::units::{DEG_PER_H, DEG_PER_SQRT_H, MPS_PER_SQRT_H};
use navfuse_core::ImuSample;
use std::fmt::Write as _;

/// A flicker floor of height `0.664 B` (IEEE 952: `sqrt(2 ln 2 / pi)`).
pub const FLICKER_FLOOR: f64 = 0.664;
/// A first-order Gauss-Markov process of std `s` and correlation time `T` has an Allan
/// deviation that peaks at `GM_PEAK * s` at `tau = GM_PEAK_TAU * T`.
pub const GM_PEAK: f64 = 0.6174;
pub const GM_PEAK_TAU: f64 = 1.893;

/// Interval changes larger than this fraction of the median count as irregular sampling.
const IRREGULAR_FRACTION: f64 = 0.01;

/// Per-axis increments of a recording.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// Gyro increments (rad) per body axis.
    pub gyro_rad: [Vec<f64>; 3],
    /// Accelerometer increments (m/s) per body axis.
    pub accel_mps: [Vec<f64>; 3],
    dt_s: Vec<f64>,
    /// Samples that did not advance time (the first row of a file, time faults).
    pub skipped: usize,
}

impl Recording {
    pub fn new() -> Recording {
        Recording::default()
    }

    /// Add one sample; samples that do not advance time are counted and skipped.
    pub fn push(&mut self, s: &ImuSample) {
        let usable = s.dt_s > 0.0
            && s.dt_s.is_finite()
            && s.dtheta_b
                .iter()
                .chain(s.dvel_b.iter())
                .all(|x| x.is_finite());
        if !usable {
            self.skipped += 1;
            return;
        }
        for k in 0..3 {
            self.gyro_rad[k].push(s.dtheta_b[k]);
            self.accel_mps[k].push(s.dvel_b[k]);
        }
        self.dt_s.push(s.dt_s);
    }

    pub fn len(&self) -> usize {
        self.dt_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.dt_s.is_empty()
    }

    /// The sample interval: the mean of the intervals (s).
    pub fn tau0_s(&self) -> f64 {
        self.dt_s.iter().sum::<f64>() / self.dt_s.len().max(1) as f64
    }

    pub fn duration_s(&self) -> f64 {
        self.dt_s.iter().sum()
    }

    /// Intervals more than 1 % away from the median (a gap, jitter).
    pub fn irregular_intervals(&self) -> usize {
        if self.dt_s.is_empty() {
            return 0;
        }
        let mut d = self.dt_s.clone();
        let k = d.len() / 2;
        let med = *d.select_nth_unstable_by(k, f64::total_cmp).1;
        self.dt_s
            .iter()
            .filter(|x| (**x - med).abs() > IRREGULAR_FRACTION * med)
            .count()
    }
}

/// A static unit's 1 s mean rates change by less than this over a recording (the bias drift
/// of even a poor MEMS gyro stays well below it); more means the unit moved.
pub const STATIC_GYRO_SPAN_DPS: f64 = 0.5;
/// Likewise for the 1 s mean specific force (m/s^2): a tilt of about 2 deg.
pub const STATIC_ACCEL_SPAN_MPS2: f64 = 0.3;

impl Recording {
    /// `None` when the recording looks static; else what moved. Compares the spread (max -
    /// min) of 1 s mean rates per axis with [`STATIC_GYRO_SPAN_DPS`] and
    /// [`STATIC_ACCEL_SPAN_MPS2`]: Allan analysis of a moving unit measures the motion.
    pub fn motion(&self) -> Option<String> {
        let tau0 = self.tau0_s();
        let w = ((1.0 / tau0).round() as usize).max(1);
        if self.len() < 2 * w {
            return None;
        }
        let span = |x: &[f64]| -> f64 {
            let (mut lo, mut hi) = (f64::MAX, f64::MIN);
            for c in x.chunks_exact(w) {
                let m = c.iter().sum::<f64>() / (w as f64 * tau0);
                lo = lo.min(m);
                hi = hi.max(m);
            }
            hi - lo
        };
        let g = self
            .gyro_rad
            .iter()
            .map(|x| span(x).to_degrees())
            .fold(0.0, f64::max);
        let a = self.accel_mps.iter().map(|x| span(x)).fold(0.0, f64::max);
        (g > STATIC_GYRO_SPAN_DPS || a > STATIC_ACCEL_SPAN_MPS2).then(|| {
            format!(
                "the unit does not look static: its 1 s mean rates span {g:.2} deg/s (gyro) and \
                 {a:.2} m/s^2 (accelerometer), above {STATIC_GYRO_SPAN_DPS} and \
                 {STATIC_ACCEL_SPAN_MPS2}; the Allan deviation then measures the motion, not the \
                 sensor noise"
            )
        })
    }
}

/// Octave cluster sizes `1, 2, 4, ...` up to a quarter of `n` samples.
pub fn octave_clusters(n: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut m = 1usize;
    while 4 * m <= n {
        out.push(m);
        m *= 2;
    }
    out
}

/// An Allan deviation curve of a rate (units of the increments per second).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curve {
    pub tau_s: Vec<f64>,
    pub adev: Vec<f64>,
    /// Cluster size of each point (samples).
    pub m: Vec<usize>,
    /// Samples in the recording.
    pub n: usize,
}

impl Curve {
    /// Approximate equivalent degrees of freedom of each point (for weights only).
    fn edf(&self) -> Vec<f64> {
        self.m
            .iter()
            .map(|&m| ((self.n - 2 * m + 1) as f64 / m as f64).max(1.0))
            .collect()
    }
}

/// Overlapping Allan deviation of the rate whose increments over `tau0_s` are `x`.
pub fn overlapping_adev(x: &[f64], tau0_s: f64, clusters: &[usize]) -> Curve {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n.max(1) as f64;
    let mut theta = Vec::with_capacity(n + 1);
    let mut acc = 0.0;
    theta.push(0.0);
    for v in x {
        acc += v - mean;
        theta.push(acc);
    }
    let mut c = Curve {
        n,
        ..Curve::default()
    };
    for &m in clusters {
        if 2 * m > n {
            break;
        }
        let terms = n - 2 * m + 1;
        let mut sum = 0.0;
        // theta has n + 1 entries: k + 2m <= n.
        for k in 0..terms {
            let d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k];
            sum += d * d;
        }
        let tau = m as f64 * tau0_s;
        let avar = sum / (2.0 * tau * tau * terms as f64);
        c.tau_s.push(tau);
        c.adev.push(avar.sqrt());
        c.m.push(m);
    }
    c
}

/// Noise coefficients of one axis, SI: rate unit `u` is rad/s (gyro) or m/s^2 (accel).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseFit {
    /// White-noise density `N` (u * sqrt(s)): the slope -1/2 line at tau = 1 s.
    pub white: f64,
    /// Rate random walk `K` (u / sqrt(s)): the slope +1/2 line at tau = 3 s.
    pub random_walk: f64,
    /// The fitted flat term's height (u).
    pub floor: f64,
    /// Bias instability `B = min(adev) / 0.664` (u), and where the minimum is.
    pub bias_instability: f64,
    pub tau_min_s: f64,
    /// True when the minimum is the last point (the curve was still falling, so its floor
    /// may lie beyond the recording's longest cluster).
    pub min_at_end: bool,
}

impl NoiseFit {
    /// The fitted model's Allan deviation at `tau`.
    pub fn model_adev(&self, tau: f64) -> f64 {
        (self.white * self.white / tau
            + self.floor * self.floor
            + self.random_walk * self.random_walk * tau / 3.0)
            .sqrt()
    }

    /// A first-order Gauss-Markov bias matching the bias instability: its Allan peak
    /// (`0.618 s` at `1.89 T`) put on the floor (`0.664 B` at `tau_min`). Returns
    /// `(std, correlation time)`.
    pub fn gauss_markov(&self) -> (f64, f64) {
        (
            FLICKER_FLOOR * self.bias_instability / GM_PEAK,
            self.tau_min_s / GM_PEAK_TAU,
        )
    }
}

/// Weighted least squares of `avar = a / tau + b + c tau` with the terms in `mask`.
fn wls(tau: &[f64], avar: &[f64], w: &[f64], mask: [bool; 3]) -> Option<([f64; 3], f64)> {
    let cols: Vec<usize> = (0..3).filter(|&j| mask[j]).collect();
    if cols.is_empty() || tau.len() < cols.len() {
        return None;
    }
    let basis = |j: usize, t: f64| match j {
        0 => 1.0 / t,
        1 => 1.0,
        _ => t,
    };
    let n = tau.len();
    let mut a = DMatrix::<f64>::zeros(n, cols.len());
    let mut b = DVector::<f64>::zeros(n);
    for i in 0..n {
        let sw = w[i].sqrt();
        for (jj, &j) in cols.iter().enumerate() {
            a[(i, jj)] = sw * basis(j, tau[i]);
        }
        b[i] = sw * avar[i];
    }
    // Scale columns to unit norm: 1/tau and tau differ by many decades.
    let scale: Vec<f64> = (0..cols.len())
        .map(|jj| a.column(jj).norm().max(f64::MIN_POSITIVE))
        .collect();
    for (jj, s) in scale.iter().enumerate() {
        a.column_mut(jj).scale_mut(1.0 / s);
    }
    // A recording without noise (every value equal) gives zero variances and infinite
    // weights: there is nothing to fit, and the SVD must not see a NaN.
    if !a.iter().chain(b.iter()).all(|x| x.is_finite()) {
        return None;
    }
    let x = a.clone().svd(true, true).solve(&b, 1e-14).ok()?;
    let mut coef = [0.0; 3];
    for (jj, &j) in cols.iter().enumerate() {
        coef[j] = x[jj] / scale[jj];
    }
    let r = &a * &x - &b;
    Some((coef, r.norm_squared()))
}

/// Fit the three-term model to a curve and read the coefficients.
pub fn fit(c: &Curve) -> NoiseFit {
    let avar: Vec<f64> = c.adev.iter().map(|s| s * s).collect();
    let edf = c.edf();
    let (imin, &min) = c
        .adev
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .unwrap_or((0, &f64::NAN));
    let mut model = avar.clone();
    let mut coef = [0.0f64; 3];
    for _ in 0..6 {
        let w: Vec<f64> = edf
            .iter()
            .zip(&model)
            .map(|(e, m)| e / (m * m).max(f64::MIN_POSITIVE))
            .collect();
        let mut best: Option<([f64; 3], f64)> = None;
        for bits in 1u8..8 {
            let mask = [bits & 1 != 0, bits & 2 != 0, bits & 4 != 0];
            if let Some((k, sse)) = wls(&c.tau_s, &avar, &w, mask) {
                if k.iter().all(|v| *v >= 0.0) && best.is_none_or(|b| sse < b.1) {
                    best = Some((k, sse));
                }
            }
        }
        let Some((k, _)) = best else { break };
        coef = k;
        model = c
            .tau_s
            .iter()
            .map(|t| (coef[0] / t + coef[1] + coef[2] * t).max(f64::MIN_POSITIVE))
            .collect();
    }
    NoiseFit {
        white: coef[0].sqrt(),
        floor: coef[1].sqrt(),
        random_walk: (3.0 * coef[2]).sqrt(),
        bias_instability: min / FLICKER_FLOOR,
        tau_min_s: c.tau_s.get(imin).copied().unwrap_or(f64::NAN),
        min_at_end: imin + 1 == c.tau_s.len(),
    }
}

#[derive(Clone, Debug)]
pub struct Axis {
    pub curve: Curve,
    pub fit: NoiseFit,
}

/// Allan analysis of all six axes.
#[derive(Clone, Debug)]
pub struct Analysis {
    pub samples: usize,
    pub tau0_s: f64,
    pub duration_s: f64,
    pub irregular_intervals: usize,
    /// See [`Recording::motion`].
    pub motion: Option<String>,
    pub gyro: [Axis; 3],
    pub accel: [Axis; 3],
}

/// Analyse a recording (the six axes on up to six threads).
pub fn analyse(rec: &Recording) -> Analysis {
    let tau0 = rec.tau0_s();
    let clusters = octave_clusters(rec.len());
    let series: Vec<&[f64]> = rec
        .gyro_rad
        .iter()
        .chain(rec.accel_mps.iter())
        .map(|v| v.as_slice())
        .collect();
    let axes: Vec<Axis> = std::thread::scope(|s| {
        let handles: Vec<_> = series
            .iter()
            .map(|x| {
                let cl = &clusters;
                s.spawn(move || {
                    let curve = overlapping_adev(x, tau0, cl);
                    let fit = fit(&curve);
                    Axis { curve, fit }
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let mut it = axes.into_iter();
    let mut next = || {
        it.next().unwrap_or_else(|| Axis {
            curve: Curve::default(),
            fit: fit(&Curve::default()),
        })
    };
    let gyro = [next(), next(), next()];
    let accel = [next(), next(), next()];
    Analysis {
        samples: rec.len(),
        tau0_s: tau0,
        duration_s: rec.duration_s(),
        irregular_intervals: rec.irregular_intervals(),
        motion: rec.motion(),
        gyro,
        accel,
    }
}

/// Four significant digits, plain where readable.
fn num(x: f64) -> String {
    let a = x.abs();
    if !x.is_finite() {
        "nan".into()
    } else if a == 0.0 {
        "0".into()
    } else if (1e-3..1e5).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// Conversions from SI to the config's units.
const GYRO_RW_UNIT: f64 = DEG_PER_H / 60.0; // deg/h/sqrt(h) -> rad/s/sqrt(s)
const ACCEL_RW_UNIT: f64 = 1.0 / 60.0; // m/s^2/sqrt(h) -> m/s^2/sqrt(s)

const AXES: [&str; 3] = ["x", "y", "z"];

impl Analysis {
    fn worst<F: Fn(&NoiseFit) -> f64>(axes: &[Axis; 3], f: F) -> (f64, usize) {
        let mut best = (f64::NEG_INFINITY, 0);
        for (i, a) in axes.iter().enumerate() {
            let v = f(&a.fit);
            if v > best.0 {
                best = (v, i);
            }
        }
        best
    }

    /// A human-readable table of the coefficients.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "samples: {} at {:.3} Hz ({:.1} s), {} irregular intervals",
            self.samples,
            1.0 / self.tau0_s,
            self.duration_s,
            self.irregular_intervals
        );
        let _ = writeln!(
            s,
            "{:<6} {:>16} {:>18} {:>14} {:>22}",
            "axis", "ARW deg/sqrt(h)", "bias inst. deg/h", "at tau (s)", "RRW deg/h/sqrt(h)"
        );
        for (i, a) in self.gyro.iter().enumerate() {
            let f = &a.fit;
            let _ = writeln!(
                s,
                "gyro {} {:>16} {:>18} {:>14} {:>22}",
                AXES[i],
                num(f.white / DEG_PER_SQRT_H),
                num(f.bias_instability / DEG_PER_H),
                num(f.tau_min_s),
                num(f.random_walk / GYRO_RW_UNIT)
            );
        }
        let _ = writeln!(
            s,
            "{:<6} {:>16} {:>18} {:>14} {:>22}",
            "axis", "VRW m/s/sqrt(h)", "bias inst. m/s^2", "at tau (s)", "RW m/s^2/sqrt(h)"
        );
        for (i, a) in self.accel.iter().enumerate() {
            let f = &a.fit;
            let _ = writeln!(
                s,
                "accel {} {:>15} {:>18} {:>14} {:>22}",
                AXES[i],
                num(f.white / MPS_PER_SQRT_H),
                num(f.bias_instability),
                num(f.tau_min_s),
                num(f.random_walk / ACCEL_RW_UNIT)
            );
        }
        s
    }

    /// The `[imu]` noise keys (navfuse-config names and units), ready to paste. One value
    /// per sensor: the largest of the three axes.
    pub fn toml_snippet(&self, source: &str) -> String {
        let mut s = String::new();
        self.snippet_header(&mut s, source);
        let _ = writeln!(s, "[imu]");
        let (arw, _) = Self::worst(&self.gyro, |f| f.white);
        let _ = writeln!(
            s,
            "gyro_arw_deg_per_sqrt_h = {}    # slope -1/2 line at tau = 1 s; x, y, z: {}",
            num(arw / DEG_PER_SQRT_H),
            per_axis(&self.gyro, &|f| f.white / DEG_PER_SQRT_H)
        );
        let (vrw, _) = Self::worst(&self.accel, |f| f.white);
        let _ = writeln!(
            s,
            "accel_vrw_mps_per_sqrt_h = {}    # x, y, z: {}",
            num(vrw / MPS_PER_SQRT_H),
            per_axis(&self.accel, &|f| f.white / MPS_PER_SQRT_H)
        );
        self.snippet_bias_note(&mut s);
        snippet_bias_keys(&mut s, &self.gyro, "gyro", "deg/h", "dph", DEG_PER_H);
        snippet_bias_keys(&mut s, &self.accel, "accel", "m/s^2", "mps2", 1.0);
        let (grw, _) = Self::worst(&self.gyro, |f| f.random_walk);
        let (arw_b, _) = Self::worst(&self.accel, |f| f.random_walk);
        let _ = writeln!(
            s,
            "# Rate random walk K (slope +1/2 line at tau = 3 s). To model the bias drift as a random\n\
             # walk instead, replace the two *_corr_time_s keys with (keeping *_bias_std_* as the\n\
             # initial uncertainty):\n\
             # gyro_bias_rw_dph_per_sqrt_h = {}    # x, y, z: {}\n\
             # accel_bias_rw_mps2_per_sqrt_h = {}    # x, y, z: {}",
            num(grw / GYRO_RW_UNIT),
            per_axis(&self.gyro, &|f| f.random_walk / GYRO_RW_UNIT),
            num(arw_b / ACCEL_RW_UNIT),
            per_axis(&self.accel, &|f| f.random_walk / ACCEL_RW_UNIT)
        );
        s
    }

    /// The snippet's opening comments: the source, the recording, and any motion warning.
    fn snippet_header(&self, s: &mut String, source: &str) {
        let _ = writeln!(s, "# navfuse allan {source}");
        let _ = writeln!(
            s,
            "# {} samples at {:.3} Hz ({:.1} s); overlapping Allan deviation, octave clusters.",
            self.samples,
            1.0 / self.tau0_s,
            self.duration_s
        );
        let _ = writeln!(
            s,
            "# One value per sensor: the largest of the x, y, z axes (per axis in the comments)."
        );
        if let Some(m) = &self.motion {
            let _ = writeln!(s, "# WARNING: {m}.");
        }
    }

    /// How the bias keys follow from the curve, and a remark when the minimum is not a floor.
    fn snippet_bias_note(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "# Bias instability B = (minimum of the Allan deviation) / {FLICKER_FLOOR}, at tau_min, as a\n\
             # first-order Gauss-Markov bias: a GM bias of std s and correlation time T has an Allan\n\
             # deviation peaking at {GM_PEAK} s at tau = {GM_PEAK_TAU} T; putting that peak on the floor\n\
             # ({FLICKER_FLOOR} B at tau_min) gives s = {:.3} B and T = tau_min / {GM_PEAK_TAU}.",
            FLICKER_FLOOR / GM_PEAK
        );
        let no_floor = |axes: &[Axis; 3]| {
            axes.iter().all(|a| {
                a.fit.random_walk > 0.0
                    && a.fit.floor < 0.5 * a.fit.bias_instability * FLICKER_FLOOR
            })
        };
        if no_floor(&self.gyro) || no_floor(&self.accel) {
            let _ = writeln!(
                s,
                "# Here the minimum is where the white-noise and random-walk lines cross, not a flat\n\
                 # floor ({}): the drift is a random walk and the *_rw_* keys at the end model it better.",
                match (no_floor(&self.gyro), no_floor(&self.accel)) {
                    (true, true) => "gyro and accelerometer",
                    (true, false) => "gyro",
                    _ => "accelerometer",
                }
            );
        }
    }

    /// The curves as CSV: `tau_s` then the Allan deviation of each axis.
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "tau_s,gyro_x_dph,gyro_y_dph,gyro_z_dph,accel_x_mps2,accel_y_mps2,accel_z_mps2\n",
        );
        let n = self.gyro[0].curve.tau_s.len();
        for i in 0..n {
            let _ = write!(s, "{}", self.gyro[0].curve.tau_s[i]);
            for a in &self.gyro {
                let _ = write!(
                    s,
                    ",{}",
                    a.curve.adev.get(i).map_or(f64::NAN, |v| v / DEG_PER_H)
                );
            }
            for a in &self.accel {
                let _ = write!(s, ",{}", a.curve.adev.get(i).copied().unwrap_or(f64::NAN));
            }
            s.push('\n');
        }
        s
    }

    /// Log-log plot: gyro (deg/h) and accelerometer (m/s^2) panels, curves per axis with the
    /// fitted slope -1/2 and +1/2 lines dashed and the minimum marked.
    pub fn figure(&self, title: &str) -> Figure {
        let mut fig = Figure::new("allan", title, "cluster time tau (s)");
        fig.x_scale = Scale::Log;
        fig.panel_height = 400;
        for (i, c) in colors::AXES.iter().enumerate() {
            fig.legend
                .push((Swatch::Line(*c, false), format!("axis {}", AXES[i])));
        }
        fig.legend.push((
            Swatch::Line(RGBGrey::GREY, true),
            "fitted N/√τ and K√(τ/3)".into(),
        ));
        fig.legend
            .push((Swatch::Dot(RGBGrey::GREY), "minimum (0.664 B)".into()));
        for (axes, unit, scale) in [
            (&self.gyro, "gyro Allan deviation (deg/h)", 1.0 / DEG_PER_H),
            (&self.accel, "accel Allan deviation (m/s²)", 1.0),
        ] {
            let mut p = Panel::new(unit);
            p.y_scale = Scale::Log;
            for (i, a) in axes.iter().enumerate() {
                let color = colors::AXES[i];
                let pts: Vec<(f64, f64)> = a
                    .curve
                    .tau_s
                    .iter()
                    .zip(&a.curve.adev)
                    .map(|(t, s)| (*t, s * scale))
                    .filter(|q| q.1 > 0.0 && q.1.is_finite())
                    .collect();
                let (Some(t0), Some(t1)) = (pts.first().map(|q| q.0), pts.last().map(|q| q.0))
                else {
                    continue;
                };
                let lo = pts.iter().map(|q| q.1).fold(f64::MAX, f64::min);
                p.layers.push(Layer::Dots {
                    pts: pts.clone(),
                    color,
                    radius: 2,
                });
                p.layers.push(Layer::Line {
                    runs: vec![pts],
                    color,
                    width: 2,
                    dashed: false,
                });
                let f = &a.fit;
                // Draw a fitted line only where it is within a decade below the curve's minimum.
                let mut line = |g: &dyn Fn(f64) -> f64| {
                    let q: Vec<(f64, f64)> = (0..=40)
                        .map(|k| t0 * (t1 / t0).powf(k as f64 / 40.0))
                        .map(|t| (t, g(t) * scale))
                        .filter(|q| q.1 >= lo * 0.1)
                        .collect();
                    if q.len() >= 2 {
                        p.layers.push(Layer::Line {
                            runs: vec![q],
                            color,
                            width: 1,
                            dashed: true,
                        });
                    }
                };
                if f.white > 0.0 {
                    line(&|t| f.white / t.sqrt());
                }
                if f.random_walk > 0.0 {
                    line(&|t| f.random_walk * (t / 3.0).sqrt());
                }
                p.layers.push(Layer::Marker {
                    at: (f.tau_min_s, f.bias_instability * FLICKER_FLOOR * scale),
                    color,
                    text: String::new(),
                });
            }
            fig.panels.push(p);
        }
        fig
    }
}

/// A value per axis, `x, y, z`.
fn per_axis(axes: &[Axis; 3], f: &dyn Fn(&NoiseFit) -> f64) -> String {
    axes.iter()
        .map(|a| num(f(&a.fit)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One sensor's Gauss-Markov bias keys (`{sensor}_bias_std_{std_suffix}` and
/// `{sensor}_bias_corr_time_s`) from its worst axis, with every axis's B (in `unit`, SI
/// divided by `scale`) and tau_min in a comment.
fn snippet_bias_keys(
    s: &mut String,
    axes: &[Axis; 3],
    sensor: &str,
    unit: &str,
    std_suffix: &str,
    scale: f64,
) {
    let (_, i) = Analysis::worst(axes, |f| f.bias_instability);
    let fit = &axes[i].fit;
    let (std, tau) = fit.gauss_markov();
    let _ = writeln!(
        s,
        "# {sensor} B ({unit}) x, y, z: {}; tau_min (s): {}",
        per_axis(axes, &|f| f.bias_instability / scale),
        per_axis(axes, &|f| f.tau_min_s)
    );
    let _ = writeln!(
        s,
        "{sensor}_bias_std_{std_suffix} = {}    # {} axis",
        num(std / scale),
        AXES[i]
    );
    let _ = writeln!(
        s,
        "{sensor}_bias_corr_time_s = {}{}",
        num(tau),
        if fit.min_at_end {
            "    # the curve still falls at the longest tau: its floor may lie further out (record longer)"
        } else {
            ""
        }
    );
}

/// Grey for legend entries that stand for all three axes.
struct RGBGrey;
impl RGBGrey {
    const GREY: plotters::style::RGBColor = plotters::style::RGBColor(110, 110, 110);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    #[test]
    fn white_noise_known_answer() {
        // Rate white noise of density q: adev(tau) = q / sqrt(tau).
        let (tau0, q) = (0.01f64, 2e-3f64);
        let mut rng = StdRng::seed_from_u64(3);
        let x: Vec<f64> = (0..200_000)
            .map(|_| q * tau0.sqrt() * rng.sample::<f64, _>(StandardNormal))
            .collect();
        let c = overlapping_adev(&x, tau0, &octave_clusters(x.len()));
        assert_eq!(c.m[0], 1);
        assert_eq!(*c.m.last().expect("points"), 32_768);
        for (t, s) in c.tau_s.iter().zip(&c.adev).take(10) {
            let want = q / t.sqrt();
            assert!((s / want - 1.0).abs() < 0.1, "tau {t}: {s} vs {want}");
        }
        let f = fit(&c);
        assert!((f.white / q - 1.0).abs() < 0.02, "{f:?}");
    }

    #[test]
    fn a_constant_rate_has_no_allan_deviation() {
        let x = vec![0.5; 1000];
        let c = overlapping_adev(&x, 0.1, &octave_clusters(x.len()));
        assert!(c.adev.iter().all(|s| s.abs() < 1e-12), "{:?}", c.adev);
        // Nothing to fit, and no panic (the SVD used to see NaN weights).
        let f = fit(&c);
        assert!(!(f.white > 0.0), "noise invented for a constant: {f:?}");
    }

    #[test]
    fn motion_is_flagged() {
        let mut rec = Recording::new();
        for k in 0..2000 {
            let t = k as f64 * 0.01;
            let w = if t > 10.0 { 0.1 } else { 0.0 }; // a turn at 5.7 deg/s after 10 s
            rec.push(&ImuSample {
                t_s: t,
                dt_s: 0.01,
                dtheta_b: nalgebra::Vector3::new(0.0, 0.0, w * 0.01),
                dvel_b: nalgebra::Vector3::new(0.0, 0.0, -9.8 * 0.01),
            });
        }
        assert!(rec.motion().expect("moved").contains("5.73 deg/s"));
        let mut still = Recording::new();
        for k in 0..2000 {
            still.push(&ImuSample {
                t_s: k as f64 * 0.01,
                dt_s: 0.01,
                dtheta_b: nalgebra::Vector3::zeros(),
                dvel_b: nalgebra::Vector3::new(0.0, 0.0, -9.8 * 0.01),
            });
        }
        assert_eq!(still.motion(), None);
    }

    #[test]
    fn number_format() {
        assert_eq!(num(0.30012), "0.3001");
        assert_eq!(num(14400.0), "14400");
        assert_eq!(num(2.5e-5), "2.500e-5");
    }
}
