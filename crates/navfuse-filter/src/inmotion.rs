//! Alignment in motion: the attitude at the start of a window from the IMU's specific force
//! and the change of velocity GNSS observed over the same window.
//!
//! Integrated over the window, the velocity equation says that the specific force resolved in
//! the body frame frozen at the start (`b0`, carried forward by the gyro) and the velocity
//! change resolved in the navigation frame frozen at the start (`n0`, carried by Earth and
//! transport rate) differ by one constant rotation, the attitude `c_n0_b0` sought:
//!
//! `c_n0_n v_n(t) - v_n(t0) + int c_n0_n (omega_ie_n x v_n - g_n) dt = c_n0_b0 alpha(t)`,
//! `alpha(t) = int c_b0_b f_b dt`.
//!
//! Every GNSS epoch gives one such vector pair, and the best rotation between the two sets is
//! Wahba's problem, solved exactly by a singular value decomposition. Gravity alone fixes the
//! tilt; yaw needs the vehicle to change its horizontal velocity (accelerate, brake, turn), and
//! the attitude's uncertainty, taken from the fit's residuals, says how well it did. This is
//! the optimisation-based alignment of the in-motion literature (Wu and Pan, 2013). Without a
//! GNSS velocity the pairs are formed from the mean velocity between successive fixes (the
//! position difference over the interval) against the mean of `alpha` over the same interval,
//! each taken about the centroid of all intervals so that the unknown start velocity drops
//! out; it is then recovered from the fit.
//!
//! A horizontal-only GNSS velocity (speed and course over ground) enters the velocity form with
//! a down velocity of 0: over the window the vertical of each pair is dominated by gravity's
//! integral (`g t`), which a road's climb of a metre or two per second moves by well under a
//! degree of tilt, far less than the position form's noise would. The filter's updates that
//! follow use north and east only, and the start velocity's down std is widened to match.
//!
//! The gyro bias is not known yet: the window is kept short enough that it turns `b0` by a
//! small angle (the caller bounds the window by the gyro's turn-on bias).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use navfuse_core::rotation::{quat_exp, skew};
use navfuse_core::{wgs84, GnssSample, ImuSample};

/// One GNSS epoch with the integrals at its time.
#[derive(Clone, Copy, Debug)]
struct Epoch {
    t_s: f64,
    /// `int c_b0_b f_b dt` (m/s) and its integral over time (m).
    alpha: Vector3<f64>,
    alpha_int: Vector3<f64>,
    /// `int c_n0_n (omega_ie_n x v_n - g_n) dt` (m/s) and its integral over time (m).
    grav: Vector3<f64>,
    grav_int: Vector3<f64>,
    c_n0_n: Matrix3<f64>,
    /// Antenna position, NED from the first fix (m), and the measured velocity if any.
    pos_n: Vector3<f64>,
    vel_n: Option<Vector3<f64>>,
}

/// The attitude (and start velocity) found over a window.
#[derive(Clone, Copy, Debug)]
pub struct MotionFix {
    /// The window's first fix, and the time the attitude applies at: the first IMU sample
    /// after it (s).
    pub origin: GnssSample,
    pub t0_s: f64,
    pub q_nb: UnitQuaternion<f64>,
    /// Std of the attitude error about N, E, D (rad).
    pub att_std_rad: Vector3<f64>,
    /// Velocity at `t0_s` (NED, m/s) and its std.
    pub v_n: Vector3<f64>,
    pub vel_std_mps: Vector3<f64>,
    /// Window length (s) and the number of vector pairs used.
    pub window_s: f64,
    pub pairs: usize,
}

/// Accumulates the window; feed every IMU sample and GNSS epoch in time order.
#[derive(Clone, Debug)]
pub struct MotionAlign {
    origin: Option<GnssSample>,
    t0: f64,
    t: f64,
    q_b0_b: UnitQuaternion<f64>,
    q_n0_n: UnitQuaternion<f64>,
    alpha: Vector3<f64>,
    alpha_int: Vector3<f64>,
    grav: Vector3<f64>,
    grav_int: Vector3<f64>,
    /// Latest specific force in `b0` and integrand of `grav`, to place an epoch between samples.
    f_b0: Vector3<f64>,
    g_rate: Vector3<f64>,
    omega_ie_n: Vector3<f64>,
    omega_in_n: Vector3<f64>,
    g_n: Vector3<f64>,
    v_n: Vector3<f64>,
    epochs: Vec<Epoch>,
}

/// Longest IMU interval integrated; a longer hole restarts the window (s).
const MAX_IMU_GAP_S: f64 = 1.0;
/// Longest gap between fixes that still makes a mean-velocity interval (s).
const MAX_INTERVAL_S: f64 = 2.5;
/// Most epochs kept (a 20 Hz receiver over a long window).
const MAX_EPOCHS: usize = 20_000;

impl Default for MotionAlign {
    fn default() -> Self {
        Self::new()
    }
}

impl MotionAlign {
    pub fn new() -> Self {
        MotionAlign {
            origin: None,
            t0: f64::NAN,
            t: f64::NAN,
            q_b0_b: UnitQuaternion::identity(),
            q_n0_n: UnitQuaternion::identity(),
            alpha: Vector3::zeros(),
            alpha_int: Vector3::zeros(),
            grav: Vector3::zeros(),
            grav_int: Vector3::zeros(),
            f_b0: Vector3::zeros(),
            g_rate: Vector3::zeros(),
            omega_ie_n: Vector3::zeros(),
            omega_in_n: Vector3::zeros(),
            g_n: Vector3::zeros(),
            v_n: Vector3::zeros(),
            epochs: Vec::new(),
        }
    }

    /// Seconds of IMU integrated since the window's start.
    pub fn window_s(&self) -> f64 {
        if self.t0.is_finite() {
            self.t - self.t0
        } else {
            0.0
        }
    }

    pub fn imu(&mut self, s: &ImuSample) {
        if self.origin.is_none() || !s.is_finite() || s.dt_s <= 0.0 {
            return;
        }
        if self.t0.is_nan() {
            // The navigator's state applies at the end of the first sample it is given.
            self.t0 = s.t_s;
            self.t = s.t_s;
            return;
        }
        let dt = s.t_s - self.t;
        if !(dt > 0.0 && dt < MAX_IMU_GAP_S) {
            // A hole in the IMU stream (or time going back): the integrals cannot span it.
            // Start the window again at the next fix.
            *self = MotionAlign::new();
            return;
        }
        // Velocity increment resolved at mid-interval (rotation compensation).
        let dv_b0 = self.q_b0_b * (s.dvel_b + 0.5 * s.dtheta_b.cross(&s.dvel_b));
        self.alpha_int += self.alpha * dt + 0.5 * dv_b0 * dt;
        self.alpha += dv_b0;
        self.q_b0_b *= quat_exp(&s.dtheta_b);
        let g_rate = self.q_n0_n * (self.omega_ie_n.cross(&self.v_n) - self.g_n);
        self.grav_int += self.grav * dt + 0.5 * g_rate * dt * dt;
        self.grav += g_rate * dt;
        self.q_n0_n *= quat_exp(&(self.omega_in_n * dt));
        self.f_b0 = dv_b0 / dt;
        self.g_rate = g_rate;
        self.t = s.t_s;
    }

    /// A GNSS epoch at its time of validity `t_s` (already less any receiver delay).
    pub fn gnss(&mut self, g: &GnssSample) {
        if !g.is_finite() || self.epochs.len() >= MAX_EPOCHS {
            return;
        }
        let Some(o) = self.origin else {
            self.origin = Some(*g);
            self.g_n = Vector3::new(0.0, 0.0, wgs84::normal_gravity(g.lat_rad, g.height_m));
            self.omega_ie_n = wgs84::omega_ie_n(g.lat_rad);
            self.epochs.push(Epoch {
                t_s: g.t_s,
                alpha: Vector3::zeros(),
                alpha_int: Vector3::zeros(),
                grav: Vector3::zeros(),
                grav_int: Vector3::zeros(),
                c_n0_n: Matrix3::identity(),
                pos_n: Vector3::zeros(),
                vel_n: g.vel_n_mps,
            });
            if let Some(v) = g.vel_n_mps {
                self.set_velocity(v);
            }
            return;
        };
        if self.t0.is_nan() || self.epochs.last().is_some_and(|e| g.t_s <= e.t_s) {
            return;
        }
        let pos_n = wgs84::ned_offset(
            o.lat_rad, o.lon_rad, o.height_m, g.lat_rad, g.lon_rad, g.height_m,
        );
        // Place the epoch between IMU samples with the latest rates (a fraction of a sample).
        let x = g.t_s - self.t;
        let alpha = self.alpha + self.f_b0 * x;
        let grav = self.grav + self.g_rate * x;
        let prev = *self.epochs.last().expect("origin epoch");
        let v = match g.vel_n_mps {
            Some(v) => v,
            None if g.t_s - prev.t_s <= MAX_INTERVAL_S => (pos_n - prev.pos_n) / (g.t_s - prev.t_s),
            None => self.v_n,
        };
        self.set_velocity(v);
        self.epochs.push(Epoch {
            t_s: g.t_s,
            alpha,
            alpha_int: self.alpha_int + self.alpha * x + 0.5 * self.f_b0 * x * x,
            grav,
            grav_int: self.grav_int + self.grav * x + 0.5 * self.g_rate * x * x,
            c_n0_n: self.q_n0_n.to_rotation_matrix().into_inner(),
            pos_n,
            vel_n: g.vel_n_mps,
        });
    }

    fn set_velocity(&mut self, v: Vector3<f64>) {
        let Some(o) = self.origin else { return };
        self.v_n = v;
        self.omega_in_n = self.omega_ie_n + wgs84::omega_en_n(o.lat_rad, o.height_m, &v);
    }

    /// The vector pairs `(beta in n0, alpha in b0)` and, for the position form, the per-interval
    /// `(u, mean alpha)` from which the start velocity is recovered.
    fn pairs(&self) -> Pairs {
        let e = &self.epochs;
        let measured = e.len() >= 2 && e.iter().all(|x| x.vel_n.is_some());
        let mut out = Pairs::default();
        if measured {
            let v0 = e[0].vel_n.expect("measured");
            for x in &e[1..] {
                let beta = x.c_n0_n * x.vel_n.expect("measured") - v0 + x.grav;
                out.pairs.push((beta, x.alpha));
            }
            out.v0 = Some(v0);
            return out;
        }
        // Mean velocity over each interval between successive fixes, and the means of the
        // integrands over it.
        for w in e.windows(2) {
            let dt = w[1].t_s - w[0].t_s;
            if !(dt > 0.0 && dt <= MAX_INTERVAL_S) {
                continue;
            }
            let u =
                w[0].c_n0_n * (w[1].pos_n - w[0].pos_n) / dt + (w[1].grav_int - w[0].grav_int) / dt;
            let a = (w[1].alpha_int - w[0].alpha_int) / dt;
            out.intervals.push((u, a));
        }
        // u_j = v0 + c_n0_b0 alpha_j with v0 unknown: about their centroids the translation
        // drops out (Kabsch). Differencing against one interval instead would put that
        // interval's noise into every pair, a common error the fit reads as tilt.
        let m = out.intervals.len() as f64;
        if m >= 2.0 {
            let (mut su, mut sa) = (Vector3::zeros(), Vector3::zeros());
            for (u, a) in &out.intervals {
                su += u;
                sa += a;
            }
            let (cu, ca) = (su / m, sa / m);
            for &(u, a) in &out.intervals {
                out.pairs.push((u - cu, a - ca));
            }
        }
        out
    }

    /// Solve over the window so far; `None` until there are enough pairs.
    pub fn solve(&self, min_pairs: usize) -> Option<MotionFix> {
        let p = self.pairs();
        if p.pairs.len() < min_pairs.max(3) {
            return None;
        }
        let mut b = Matrix3::zeros();
        for (beta, alpha) in &p.pairs {
            b += beta * alpha.transpose();
        }
        let svd = b.svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let d = (u.determinant() * v_t.determinant()).signum();
        let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
        if !r.iter().all(|x| x.is_finite()) {
            return None;
        }
        // Attitude uncertainty from the residuals: a small rotation phi of the estimate moves
        // each fitted vector by phi x (r alpha). Successive pairs share their reference
        // (the first velocity, the integrated biases), so their errors are far from
        // independent: the information is counted as if from a handful of pairs.
        let n = p.pairs.len() as f64;
        let (mut ss, mut info) = (0.0, Matrix3::zeros());
        for (beta, alpha) in &p.pairs {
            let fitted = r * alpha;
            ss += (beta - fitted).norm_squared();
            let j = skew(&fitted);
            info += j.transpose() * j;
        }
        let var = ss / (3.0 * n - 3.0).max(1.0);
        let independent = n.min(INDEPENDENT_PAIRS);
        let cov = info.try_inverse()? * var * (n / independent);
        let att_std = cov.diagonal().map(|x| x.max(0.0).sqrt());
        let q_nb = UnitQuaternion::from_matrix(&r);
        let (v0, vel_std) = match p.v0 {
            Some(v0) => (v0, Vector3::repeat(var.sqrt().max(0.05))),
            None => {
                // u_j = v0 + r alpha_j for every interval: v0 is their mean difference.
                let mut sum = Vector3::zeros();
                for &(u, a) in &p.intervals {
                    sum += u - r * a;
                }
                let m = p.intervals.len() as f64;
                let v0 = sum / m;
                let mut ss = Vector3::zeros();
                for &(u, a) in &p.intervals {
                    ss += (u - r * a - v0).map(|x| x * x);
                }
                // The spread about the fit, and the attitude's own error seen through the mean
                // alpha (a tilt error turns g T / 2 of it into the start velocity).
                let mut ma = Vector3::zeros();
                for (_, a) in &p.intervals {
                    ma += a;
                }
                let j = skew(&(r * (ma / m)));
                let through_att = (j * cov * j.transpose()).diagonal();
                let std = (ss / (m - 1.0).max(1.0))
                    .map(|x| x / independent.min(m))
                    .zip_map(&through_att, |a, b| (a + b.max(0.0)).sqrt());
                (v0, std.map(|x| x.max(0.1)))
            }
        };
        Some(MotionFix {
            origin: self.origin?,
            t0_s: self.t0,
            q_nb,
            att_std_rad: att_std,
            v_n: v0,
            vel_std_mps: vel_std,
            window_s: self.window_s(),
            pairs: p.pairs.len(),
        })
    }
}

/// Pairs counted as independent for the attitude's uncertainty.
const INDEPENDENT_PAIRS: f64 = 4.0;

#[derive(Default)]
struct Pairs {
    pairs: Vec<(Vector3<f64>, Vector3<f64>)>,
    intervals: Vec<(Vector3<f64>, Vector3<f64>)>,
    v0: Option<Vector3<f64>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use navfuse_core::rotation::quat_log;
    use navfuse_core::units::DEG;
    use navfuse_sim::{simulate, GnssConfig, ImuErrors, Scenario, SimConfig, SimRun};

    /// The simulated car (60 s at rest, then straight legs, turns, hills and stops).
    fn car(imu: ImuErrors, gnss: GnssConfig, seed: u64) -> SimRun {
        let mut cfg = SimConfig::new(Scenario::car(300.0));
        cfg.imu_errors = imu;
        cfg.gnss = Some(gnss);
        cfg.seed = seed;
        simulate(&cfg).expect("simulation")
    }

    /// Fit a window of `window_s` starting at the first fix at or after `start_s`.
    fn fit(run: &SimRun, start_s: f64, window_s: f64) -> Option<(MotionFix, f64)> {
        let mut a = MotionAlign::new();
        let mut gi = run.gnss.iter().filter(|g| g.t_s >= start_s).peekable();
        let first = *gi.next()?;
        a.gnss(&first);
        for s in run.imu.iter().filter(|s| s.t_s > first.t_s) {
            while let Some(g) = gi.peek() {
                if g.t_s > s.t_s {
                    break;
                }
                a.gnss(g);
                gi.next();
            }
            a.imu(s);
            if a.window_s() >= window_s {
                break;
            }
        }
        let fix = a.solve(5)?;
        Some((fix, first.t_s))
    }

    /// Attitude error about N, E, D of the fit at its `t0_s` against the truth (rad).
    fn error(run: &SimRun, fix: &MotionFix) -> Vector3<f64> {
        let truth = run
            .truth
            .iter()
            .min_by(|a, b| {
                (a.t_s - fix.t0_s)
                    .abs()
                    .total_cmp(&(b.t_s - fix.t0_s).abs())
            })
            .expect("truth");
        quat_log(&(fix.q_nb * truth.q_nb().inverse()))
    }

    /// Error-free IMU and GNSS velocity: the fit finds tilt to hundredths of a degree anywhere,
    /// and yaw once the window holds a change of speed or course; its std covers its error.
    #[test]
    fn error_free_car_from_any_start() {
        let gnss = GnssConfig::new(1.0, Vector3::repeat(0.01)).with_velocity(Vector3::repeat(0.01));
        let run = car(ImuErrors::error_free(), gnss, 1);
        let mut yaw_found = 0;
        for start in (70..290).step_by(10) {
            let (fix, _) = fit(&run, start as f64, 10.0).expect("a fit");
            let e = error(&run, &fix);
            // What is left is the fit's own timing: each fix placed between IMU samples with
            // the latest rates.
            assert!(
                e.x.abs().max(e.y.abs()) < 0.05 * DEG,
                "start {start}: tilt error {e}"
            );
            // Against the std the alignment claims: the fit's, floored as align.rs floors it
            // (error-free residuals say nothing of the fit's small systematic errors).
            for k in 0..3 {
                let floor = if k < 2 { 0.05 * DEG } else { 0.2 * DEG };
                assert!(
                    e[k].abs() <= 3.0 * fix.att_std_rad[k].max(floor),
                    "start {start}: axis {k} error {} against std {}",
                    e[k] / DEG,
                    fix.att_std_rad[k] / DEG
                );
            }
            if fix.att_std_rad.z < 1.0 * DEG {
                yaw_found += 1;
            }
        }
        assert!(yaw_found >= 8, "yaw resolved from {yaw_found} of 22 starts");
    }

    /// MEMS IMU and position-only GNSS (1 m, differenced over each 1 s interval: about
    /// 1.4 m/s of noise per vector pair), the start velocity recovered, and every error within
    /// three times the claimed std.
    #[test]
    fn mems_car_without_gnss_velocity() {
        for seed in [11, 12, 13] {
            let run = car(
                ImuErrors::mems(),
                GnssConfig::new(1.0, Vector3::repeat(1.0)),
                seed,
            );
            for start in [75.0, 110.0, 150.0, 200.0, 250.0] {
                let (fix, t_fix) = fit(&run, start, 10.0).expect("a fit");
                let e = error(&run, &fix);
                for k in 0..3 {
                    assert!(
                        e[k].abs() <= 3.0 * fix.att_std_rad[k].max(0.3 * DEG),
                        "seed {seed} start {start}: axis {k} error {} deg against std {} deg",
                        e[k] / DEG,
                        fix.att_std_rad[k] / DEG
                    );
                }
                let v = run
                    .truth
                    .iter()
                    .find(|r| r.t_s >= t_fix - 1e-9)
                    .expect("truth")
                    .v_n;
                let dv = fix.v_n - v;
                for k in 0..3 {
                    assert!(
                        dv[k].abs() <= 3.0 * fix.vel_std_mps[k],
                        "seed {seed} start {start}: velocity error {dv} against std {}",
                        fix.vel_std_mps
                    );
                }
            }
        }
    }
}
