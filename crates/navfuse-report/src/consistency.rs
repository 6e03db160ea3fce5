//! Filter consistency from a solution CSV: the normalised innovation squared (NIS) of each
//! aiding source the solution carries, and, with a reference, the normalised estimation error
//! squared (NEES) of position, velocity and attitude, each against chi-square bounds, with a
//! verdict in plain words.
//!
//! What the solution gives, and what it does not:
//! * `gnss_pos_test_ratio` / `gnss_vel_test_ratio` are the NIS of the last GNSS position /
//!   velocity update divided by the gate, `chi2_quantile(gate_probability, 3)` (navfuse-filter's
//!   `aiding::gate_and_apply`); the NIS is the ratio times that gate. The column holds its value
//!   until the next update, so one update is one change of value (updates between two output
//!   rows are not seen: write the solution at least at the GNSS rate). A ratio of exactly 0
//!   means the gate was off (an infinite gate) and the NIS is lost; such rows and `aligning`
//!   rows are left out.
//! * Zero-velocity, magnetometer and non-holonomic updates have no column: they cannot be
//!   judged from a solution (see [`MISSING`]), only from the innovation log the replay writes
//!   with `--innovations` ([`assess_with_innovations`]): one NIS per update of every source,
//!   with its degrees of freedom, rejected updates included. With the log, the GNSS checks
//!   come from it too (every update, not one per change of a held column).
//! * The std columns are the diagonal of the covariance only, so the NEES here ignores the
//!   correlations between axes; attitude errors (roll, pitch, yaw) are turned into tilt about
//!   north and east with the solution's yaw before being divided by the N/E/D attitude std.
//!
//! Statistics: for `n` independent samples of a chi-square of `dof` degrees of freedom, the
//! mean divided by `dof` lies inside `chi2(0.025, n dof) / (n dof) .. chi2(0.975, n dof) /
//! (n dof)` 95% of the time (Bar-Shalom et al. 2001, ch. 5.4). Innovations of a consistent filter
//! are white, so every update counts. Estimation errors of one run are strongly correlated in
//! time, so the NEES mean is judged with an effective sample count from the lag-one
//! autocorrelation of the series, `n (1 - rho) / (1 + rho)`: a single run is a weak test, the
//! Monte Carlo runs of navfuse-filter's consistency tests are the strict one.

use crate::compare;
use crate::report::SummaryRow;
use crate::table::{names, SolutionTable, Status};
use navfuse_core::units::DEG;
use navfuse_filter::chi2::chi2_quantile;
use navfuse_io::innovations::InnovationRow;
use navfuse_io::Sig;
use navfuse_io::TrajectoryRow;

/// Two-sided band probability of the per-sample and mean bounds.
pub const BAND: f64 = 0.95;
/// Fewer samples (or effective samples below [`MIN_EFFECTIVE`]) give no verdict.
pub const MIN_SAMPLES: usize = 10;
pub const MIN_EFFECTIVE: f64 = 3.0;
/// A normalised error within this factor of the predicted one is called close to consistent
/// even when the mean is statistically outside its bounds: with thousands of updates the bounds
/// are a few percent wide, tighter than any sensor's stated std is known.
pub const NEAR_FACTOR: f64 = 1.25;
/// Share of samples above the per-sample 97.5% bound that marks heavy tails when the bulk
/// (the median) is consistent: four times the expected 2.5%.
pub const OUTLIER_SHARE: f64 = 0.10;
/// Degrees of freedom of every check here (three axes).
pub const DOF: usize = 3;
/// The gate probability the filter uses unless the config sets `gnss.gate_probability`.
pub fn default_gate_probability() -> f64 {
    navfuse_filter::params::GnssParams::default().gate_probability
}

/// Aiding sources the solution columns do not carry, and what the filter would have to write.
pub const MISSING: &str = "zero-velocity, magnetometer and non-holonomic updates are not in the \
solution columns and are not judged; the filter would need to log, per update, the source, its \
NIS and degrees of freedom and whether it was accepted (an innovation log beside the solution)";

/// What a chi-square check concluded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    TooFew,
    Consistent,
    /// Statistically outside the bounds but within [`NEAR_FACTOR`] of the prediction.
    NearlyConsistent,
    /// The bulk is consistent, the tail is heavy (occasional gross errors).
    Outliers,
    /// Errors larger than predicted: the stated std is too small.
    TooOptimistic,
    /// Errors smaller than predicted: the stated std is too large.
    TooPessimistic,
}

/// Chi-square statistics of one series of normalised squared errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChiSquareCheck {
    pub n: usize,
    /// Independent samples the mean bounds assume.
    pub n_eff: f64,
    pub dof: usize,
    /// Mean of the samples divided by `dof` (1 when consistent).
    pub mean_per_dof: f64,
    /// [`BAND`] bounds of `mean_per_dof` for a consistent filter.
    pub bounds_per_dof: (f64, f64),
    /// Shares of samples below the per-sample 2.5% and above the 97.5% quantile (2.5% each
    /// when consistent).
    pub below: f64,
    pub above: f64,
    /// sqrt(median / median of chi2(dof)): how many times larger than predicted the errors
    /// are, robust to outliers.
    pub scale: f64,
    pub verdict: Verdict,
}

impl ChiSquareCheck {
    /// Share of samples outside the per-sample [`BAND`] (5% when consistent).
    pub fn outside(&self) -> f64 {
        self.below + self.above
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}

/// Check `values` (squared normalised errors of `dof` degrees of freedom; non-finite ones are
/// dropped) against chi-square bounds. `n_eff` is the number of independent samples the mean
/// bounds assume (`None`: every sample is independent).
pub fn check(values: &[f64], dof: usize, n_eff: Option<f64>) -> ChiSquareCheck {
    let mut v: Vec<f64> = values
        .iter()
        .copied()
        .filter(|x| x.is_finite() && *x >= 0.0)
        .collect();
    let n = v.len();
    let n_eff = n_eff.unwrap_or(n as f64).clamp(0.0, n as f64);
    let k = dof.max(1) as f64;
    let mean_per_dof = v.iter().sum::<f64>() / (n as f64 * k);
    let tail = (1.0 - BAND) / 2.0;
    let pooled = ((n_eff * k).round() as usize).max(1);
    let bounds_per_dof = (
        chi2_quantile(tail, pooled) / pooled as f64,
        chi2_quantile(1.0 - tail, pooled) / pooled as f64,
    );
    let (lo1, hi1) = (chi2_quantile(tail, dof), chi2_quantile(1.0 - tail, dof));
    let share = |f: &dyn Fn(f64) -> bool| v.iter().filter(|x| f(**x)).count() as f64 / n as f64;
    let below = share(&|x| x < lo1);
    let above = share(&|x| x > hi1);
    // The median of chi2(3) by Wilson-Hilferty is 0.8% high: 0.4% on the scale.
    let chi2_median = chi2_quantile(0.5, dof);
    let scale = (median(&mut v) / chi2_median).sqrt();
    let mut c = ChiSquareCheck {
        n,
        n_eff,
        dof,
        mean_per_dof,
        bounds_per_dof,
        below,
        above,
        scale,
        verdict: Verdict::TooFew,
    };
    c.verdict = verdict(&c);
    c
}

fn verdict(c: &ChiSquareCheck) -> Verdict {
    if c.n < MIN_SAMPLES || c.n_eff < MIN_EFFECTIVE {
        return Verdict::TooFew;
    }
    let (lo, hi) = c.bounds_per_dof;
    let near = |f: f64| (1.0 / NEAR_FACTOR..=NEAR_FACTOR).contains(&f);
    let mean_factor = c.mean_per_dof.sqrt();
    if c.mean_per_dof > hi {
        if near(c.scale) && c.above > OUTLIER_SHARE {
            Verdict::Outliers
        } else if near(mean_factor) {
            Verdict::NearlyConsistent
        } else {
            Verdict::TooOptimistic
        }
    } else if c.mean_per_dof < lo {
        if near(mean_factor) {
            Verdict::NearlyConsistent
        } else {
            Verdict::TooPessimistic
        }
    } else {
        Verdict::Consistent
    }
}

/// What was checked: an aiding source's innovations or an estimated state's errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    GnssPositionNis,
    GnssVelocityNis,
    ZeroVelocityNis,
    ZeroRateNis,
    NhcNis,
    OdometerNis,
    MagnetometerNis,
    BaroNis,
    GnssHeadingNis,
    PositionNees,
    VelocityNees,
    AttitudeNees,
}

impl Quantity {
    pub fn label(self) -> &'static str {
        match self {
            Quantity::GnssPositionNis => "GNSS position NIS",
            Quantity::GnssVelocityNis => "GNSS velocity NIS",
            Quantity::ZeroVelocityNis => "zero-velocity NIS",
            Quantity::ZeroRateNis => "zero-rate NIS",
            Quantity::NhcNis => "non-holonomic NIS",
            Quantity::OdometerNis => "wheel-speed NIS",
            Quantity::MagnetometerNis => "magnetometer heading NIS",
            Quantity::BaroNis => "barometric height NIS",
            Quantity::GnssHeadingNis => "GNSS dual-antenna heading NIS",
            Quantity::PositionNees => "position NEES",
            Quantity::VelocityNees => "velocity NEES",
            Quantity::AttitudeNees => "attitude NEES",
        }
    }

    fn is_nis(self) -> bool {
        !matches!(
            self,
            Quantity::PositionNees | Quantity::VelocityNees | Quantity::AttitudeNees
        )
    }

    /// The check of an innovation-log source name (`gnss_pos`, `zupt`, ...).
    pub fn of_source(name: &str) -> Option<Quantity> {
        Some(match name {
            "gnss_pos" => Quantity::GnssPositionNis,
            "gnss_vel" => Quantity::GnssVelocityNis,
            "zupt" => Quantity::ZeroVelocityNis,
            "zaru" => Quantity::ZeroRateNis,
            "nhc" => Quantity::NhcNis,
            "odo" => Quantity::OdometerNis,
            "mag" => Quantity::MagnetometerNis,
            "baro" => Quantity::BaroNis,
            "gnss_heading" => Quantity::GnssHeadingNis,
            _ => return None,
        })
    }

    /// The subject of the verdict sentence and the likely causes each way.
    fn words(self) -> (&'static str, &'static str, &'static str) {
        match self {
            Quantity::GnssPositionNis => (
                "GNSS position innovations",
                "GNSS position std too optimistic or latency unmodelled",
                "GNSS position std too pessimistic: GNSS is under-weighted",
            ),
            Quantity::GnssVelocityNis => (
                "GNSS velocity innovations",
                "GNSS velocity std too optimistic, or lever arm / latency unmodelled",
                "GNSS velocity std too pessimistic: GNSS velocity is under-weighted",
            ),
            Quantity::ZeroVelocityNis => (
                "zero-velocity innovations",
                "the stops are less still than the update's std allows (creep, or a detector too \
                 permissive)",
                "zero-velocity std too pessimistic: the stops are stiller than it allows",
            ),
            Quantity::ZeroRateNis => (
                "zero-rate innovations",
                "the stopped vehicle turns more than `[zupt] rate_std_dph`, or the gyro noise is \
                 understated",
                "zero-rate std too pessimistic: `[zupt] rate_std_dph` could be smaller",
            ),
            Quantity::NhcNis => (
                "non-holonomic innovations",
                "lateral / vertical std too small, or the mounting rotation is off",
                "lateral / vertical std too pessimistic: the constraint is under-weighted",
            ),
            Quantity::OdometerNis => (
                "wheel-speed innovations",
                "speed std too small, or the scale or lever arm is off",
                "speed std too pessimistic: the odometer is under-weighted",
            ),
            Quantity::MagnetometerNis => (
                "magnetometer heading innovations",
                "heading std too small, or declination / interference unmodelled",
                "heading std too pessimistic: the magnetometer is under-weighted",
            ),
            Quantity::BaroNis => (
                "barometric height innovations",
                "baro std too small, or its offset drifts faster than modelled",
                "baro std too pessimistic: the barometer is under-weighted",
            ),
            Quantity::GnssHeadingNis => (
                "GNSS heading innovations",
                "heading std too optimistic, or `[gnss.heading]` baseline orientation off",
                "heading std too pessimistic: the dual-antenna heading is under-weighted",
            ),
            Quantity::PositionNees | Quantity::VelocityNees | Quantity::AttitudeNees => (
                match self {
                    Quantity::PositionNees => "position errors",
                    Quantity::VelocityNees => "velocity errors",
                    _ => "attitude errors",
                },
                "the filter is overconfident (process noise or aiding std too small)",
                "the filter is too cautious (process noise or aiding std too large)",
            ),
        }
    }
}

/// One line of the consistency verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceCheck {
    pub quantity: Quantity,
    pub check: ChiSquareCheck,
}

impl SourceCheck {
    /// The verdict in plain words.
    pub fn sentence(&self) -> String {
        let c = &self.check;
        let (subject, optimistic, pessimistic) = self.quantity.words();
        let predicted = if self.quantity.is_nis() {
            "predicted"
        } else {
            "the solution's std"
        };
        let what = if self.quantity.is_nis() {
            "updates"
        } else {
            "epochs"
        };
        // The factor of the mean: outliers have their own verdict, so it is not dominated
        // by a few of them here (the median's is noisier and its chi2 median approximate).
        let f = c.mean_per_dof.sqrt();
        match c.verdict {
            Verdict::TooFew => format!(
                "{subject}: too few {what} to judge ({}, {:.0} independent)",
                c.n, c.n_eff
            ),
            Verdict::Consistent => format!("{subject} as large as {predicted}: consistent"),
            Verdict::NearlyConsistent => format!(
                "{subject} {f:.2}x {predicted}: close to consistent (the difference is \
                 significant over {:.0} independent {what})",
                c.n_eff
            ),
            Verdict::Outliers => format!(
                "{subject} mostly as {predicted}, but {:.1}% of {what} beyond the 97.5% bound \
                 (2.5% expected): occasional errors far beyond the std (multipath, jumps)",
                100.0 * c.above
            ),
            Verdict::TooOptimistic => {
                format!("{subject} {f:.1}x larger than {predicted}: {optimistic}")
            }
            Verdict::TooPessimistic => {
                format!(
                    "{subject} {:.1}x smaller than {predicted}: {pessimistic}",
                    1.0 / f
                )
            }
        }
    }

    /// The figures behind the verdict, one line.
    pub fn figures(&self) -> String {
        let c = &self.check;
        if c.n == 0 {
            // No statistic of nothing: no NaN in the text.
            return "n 0".to_string();
        }
        format!(
            "n {} ({:.0} independent), mean/dof {} (95% bounds {}..{}), outside the \
             per-sample 95% band {}% (below {}%, above {}%; 5% expected), median-based \
             scale {}",
            c.n,
            c.n_eff,
            Sig(c.mean_per_dof, 3),
            Sig(c.bounds_per_dof.0, 3),
            Sig(c.bounds_per_dof.1, 3),
            Sig(100.0 * c.outside(), 2),
            Sig(100.0 * c.below, 2),
            Sig(100.0 * c.above, 2),
            Sig(c.scale, 2),
        )
    }
}

/// The consistency of one solution.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Consistency {
    pub checks: Vec<SourceCheck>,
    /// What could not be judged and why.
    pub notes: Vec<String>,
}

impl Consistency {
    /// One summary-table row per check (verdict, then figures) plus the notes.
    pub fn summary_rows(&self) -> Vec<SummaryRow> {
        let g = "consistency (NIS / NEES vs chi-square)";
        let mut out = Vec::new();
        for c in &self.checks {
            out.push(SummaryRow::new(g, c.quantity.label(), c.sentence()));
            out.push(SummaryRow::new(
                g,
                format!("{} figures", c.quantity.label()),
                c.figures(),
            ));
        }
        for n in &self.notes {
            out.push(SummaryRow::new(g, "not judged", n.clone()));
        }
        out
    }

    /// The verdict as text lines (for `navfuse evaluate`).
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        for c in &self.checks {
            out.push(c.sentence());
            out.push(format!("  {}", c.figures()));
        }
        for n in &self.notes {
            out.push(format!("not judged: {n}"));
        }
        out
    }
}

/// Which rows count, and the gate the filter used.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// `gnss.gate_probability` of the run's config.
    pub gate_probability: f64,
    /// Only rows at or after / before these times.
    pub start_s: Option<f64>,
    pub end_s: Option<f64>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            gate_probability: default_gate_probability(),
            start_s: None,
            end_s: None,
        }
    }
}

/// NIS of each update of a held test-ratio column: one sample per change of value, among the
/// rows `keep` allows; zero ratios (gate off) and non-finite ones are skipped.
pub fn nis_from_ratios(ratios: &[f64], keep: &[bool], gate: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut prev = f64::NAN;
    for (i, &r) in ratios.iter().enumerate() {
        let changed = r != prev;
        prev = r;
        if changed && keep.get(i).copied().unwrap_or(false) && r.is_finite() && r > 0.0 {
            out.push(r * gate);
        }
    }
    out
}

/// Per-epoch sum of three squared normalised errors (`NaN` where an error or std is missing).
pub fn nees3(err: [&[f64]; 3], std: [&[f64]; 3], keep: &[bool]) -> Vec<f64> {
    (0..err[0].len())
        .filter(|&i| keep.get(i).copied().unwrap_or(false))
        .map(|i| {
            (0..3)
                .map(|k| {
                    let s = std[k][i];
                    if s > 0.0 {
                        (err[k][i] / s).powi(2)
                    } else {
                        f64::NAN
                    }
                })
                .sum()
        })
        .collect()
}

/// Roll, pitch, yaw errors (deg) as attitude errors about north, east and down, using the
/// solution's yaw (deg): for small tilts the body-x/y tilt (roll, pitch) turns with the heading.
pub fn attitude_errors_ned(rpy_err_deg: [&[f64]; 3], yaw_deg: &[f64]) -> [Vec<f64>; 3] {
    let n = rpy_err_deg[0].len();
    let mut out = [vec![f64::NAN; n], vec![f64::NAN; n], vec![f64::NAN; n]];
    for i in 0..n {
        let (s, c) = (yaw_deg[i] * DEG).sin_cos();
        let (dr, dp) = (rpy_err_deg[0][i], rpy_err_deg[1][i]);
        out[0][i] = c * dr - s * dp;
        out[1][i] = s * dr + c * dp;
        out[2][i] = rpy_err_deg[2][i];
    }
    out
}

/// Independent samples in a time-correlated series: `n (1 - rho) / (1 + rho)` with `rho` its
/// lag-one autocorrelation (an AR(1) approximation).
pub fn effective_samples(v: &[f64]) -> f64 {
    let x: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let n = x.len();
    if n < 3 {
        return n as f64;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let var: f64 = x.iter().map(|a| (a - mean).powi(2)).sum();
    if var <= 0.0 {
        return 1.0;
    }
    let cov: f64 = x.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum();
    let rho = (cov / var).clamp(0.0, 0.999_999);
    (n as f64 * (1.0 - rho) / (1.0 + rho)).max(1.0)
}

/// One check per source of an innovation log, in the log's source order: the NIS of every
/// update inside the time window (rejected ones too: the gate truncates a consistent
/// distribution only beyond its probability), at the source's degrees of freedom. The mean
/// bounds use the effective sample count, since updates of a pseudo-measurement made from
/// overlapping windows (zero velocity at 10 Hz over a 1 s window) are not independent.
pub fn innovation_checks(rows: &[InnovationRow], opt: &Options) -> Vec<SourceCheck> {
    let mut order: Vec<(&str, usize)> = Vec::new();
    for r in rows {
        if !order.iter().any(|(s, _)| *s == r.source) {
            order.push((&r.source, r.dof));
        }
    }
    order
        .into_iter()
        .filter_map(|(source, dof)| {
            let quantity = Quantity::of_source(source)?;
            let nis: Vec<f64> = rows
                .iter()
                .filter(|r| {
                    r.source == source
                        && r.dof == dof
                        && opt.start_s.is_none_or(|s| r.t_s >= s)
                        && opt.end_s.is_none_or(|e| r.t_s < e)
                })
                .map(|r| r.nis)
                .filter(|x| x.is_finite())
                .collect();
            let n_eff = effective_samples(&nis);
            Some(SourceCheck {
                quantity,
                check: check(&nis, dof, Some(n_eff)),
            })
        })
        .collect()
}

/// The consistency of a solution, with the NEES when a reference is given.
pub fn assess(
    sol: &SolutionTable,
    reference: Option<&[TrajectoryRow]>,
    opt: &Options,
) -> Consistency {
    assess_with_innovations(sol, reference, None, opt)
}

/// [`assess`] with the run's innovation log: every source it holds is judged, the GNSS ones
/// from the log rather than the solution's test-ratio columns.
pub fn assess_with_innovations(
    sol: &SolutionTable,
    reference: Option<&[TrajectoryRow]>,
    innovations: Option<&[InnovationRow]>,
    opt: &Options,
) -> Consistency {
    let t = sol.t_s();
    let keep: Vec<bool> = (0..t.len())
        .map(|i| {
            let aligning = sol
                .status
                .as_ref()
                .is_some_and(|s| s.get(i) == Some(&Status::Aligning));
            !aligning && opt.start_s.is_none_or(|s| t[i] >= s) && opt.end_s.is_none_or(|e| t[i] < e)
        })
        .collect();
    let gate = chi2_quantile(opt.gate_probability, DOF);
    let mut out = Consistency::default();
    if let Some(rows) = innovations {
        out.checks = innovation_checks(rows, opt);
    }
    for (col, q) in [
        (names::POS_TEST_RATIO, Quantity::GnssPositionNis),
        (names::VEL_TEST_RATIO, Quantity::GnssVelocityNis),
    ] {
        if innovations.is_some() {
            break;
        }
        if let Some(r) = sol.col_with_values(col) {
            let nis = nis_from_ratios(r, &keep, gate);
            out.checks.push(SourceCheck {
                quantity: q,
                check: check(&nis, DOF, None),
            });
        }
    }
    if let Some(reference) = reference {
        let rows = sol.trajectory();
        let e = compare::errors(&rows, reference);
        let mut push = |q: Quantity, err: [Vec<f64>; 3], std: Option<[&[f64]; 3]>| {
            let Some(std) = std else { return };
            if err[0].iter().all(|x| !x.is_finite()) {
                return;
            }
            let v = nees3(err.each_ref().map(|v| v.as_slice()), std, &keep);
            let n_eff = effective_samples(&v);
            out.checks.push(SourceCheck {
                quantity: q,
                check: check(&v, DOF, Some(n_eff)),
            });
        };
        push(
            Quantity::PositionNees,
            e.pos_m.clone(),
            sol.triple(names::POS_STD),
        );
        push(
            Quantity::VelocityNees,
            e.vel_mps.clone(),
            sol.triple(names::VEL_STD),
        );
        if let Some(yaw) = sol.col(names::RPY[2]) {
            let att = attitude_errors_ned(e.att_deg.each_ref().map(|v| v.as_slice()), yaw);
            push(Quantity::AttitudeNees, att, sol.triple(names::ATT_STD));
        }
    }
    if innovations.is_none() {
        out.notes.push(MISSING.to_string());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    /// Squared norms of `n` 3-vectors of independent normal errors of std `scale`.
    fn chi2_samples(n: usize, scale: f64, seed: u64) -> Vec<f64> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                (0..3)
                    .map(|_| {
                        let z: f64 = rng.sample(StandardNormal);
                        (scale * z).powi(2)
                    })
                    .sum()
            })
            .collect()
    }

    fn nis_check(scale: f64, seed: u64) -> SourceCheck {
        SourceCheck {
            quantity: Quantity::GnssPositionNis,
            check: check(&chi2_samples(2000, scale, seed), DOF, None),
        }
    }

    #[test]
    fn consistent_innovations_are_consistent() {
        for seed in 0..8 {
            let c = nis_check(1.0, seed);
            // 95% bounds: one seed in twenty may fall outside; then it is still "close".
            assert!(
                matches!(
                    c.check.verdict,
                    Verdict::Consistent | Verdict::NearlyConsistent
                ),
                "seed {seed}: {}",
                c.figures()
            );
            assert!((c.check.outside() - 0.05).abs() < 0.02, "{}", c.figures());
            assert!((c.check.scale - 1.0).abs() < 0.1, "{}", c.figures());
        }
        let c = nis_check(1.0, 1);
        assert_eq!(c.check.verdict, Verdict::Consistent, "{}", c.figures());
        assert_eq!(
            c.sentence(),
            "GNSS position innovations as large as predicted: consistent"
        );
    }

    #[test]
    fn inflated_innovations_are_too_optimistic() {
        let c = nis_check(3.0, 2);
        assert_eq!(c.check.verdict, Verdict::TooOptimistic, "{}", c.figures());
        assert!((c.check.scale - 3.0).abs() < 0.2, "{}", c.figures());
        let s = c.sentence();
        assert!(
            s.starts_with("GNSS position innovations 3.0x larger than predicted"),
            "{s}"
        );
        assert!(s.contains("too optimistic"), "{s}");
        assert!(c.check.above > 0.5, "{}", c.figures());
    }

    #[test]
    fn deflated_innovations_are_too_pessimistic() {
        let c = nis_check(0.5, 3);
        assert_eq!(c.check.verdict, Verdict::TooPessimistic, "{}", c.figures());
        let s = c.sentence();
        assert!(
            s.starts_with("GNSS position innovations 2.0x smaller than predicted"),
            "{s}"
        );
        assert!(s.contains("too pessimistic"), "{s}");
        assert!(c.check.below > 0.08, "{}", c.figures());
    }

    #[test]
    fn slight_inflation_is_close_and_gross_outliers_are_named() {
        let c = nis_check(1.1, 4);
        assert_eq!(
            c.check.verdict,
            Verdict::NearlyConsistent,
            "{}",
            c.figures()
        );
        // 15% of epochs 10x off, the rest consistent.
        let mut v = chi2_samples(2000, 1.0, 5);
        for x in v.iter_mut().step_by(7) {
            *x *= 100.0;
        }
        let c = check(&v, DOF, None);
        assert_eq!(c.verdict, Verdict::Outliers);
    }

    /// Every source of a log gets its own check at its own degrees of freedom: a consistent
    /// one, and one whose innovations are twice their predicted size.
    #[test]
    fn innovation_log_sources_are_judged_per_source() {
        let mut rows = Vec::new();
        let mut rng = rand::rngs::StdRng::seed_from_u64(18);
        for k in 0..2000 {
            let t = k as f64 * 0.1;
            let z: f64 = rng.sample(StandardNormal);
            rows.push(InnovationRow {
                t_s: t,
                source: "odo".into(),
                dof: 1,
                nis: z * z,
                test_ratio: z * z / 15.1,
                accepted: true,
            });
            let (a, b): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
            let nis = 4.0 * (a * a + b * b);
            rows.push(InnovationRow {
                t_s: t,
                source: "nhc".into(),
                dof: 2,
                nis,
                test_ratio: nis / 18.4,
                accepted: nis < 18.4,
            });
        }
        let c = innovation_checks(&rows, &Options::default());
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].quantity, Quantity::OdometerNis);
        assert_eq!(c[0].check.dof, 1);
        assert_eq!(
            c[0].check.verdict,
            Verdict::Consistent,
            "{}",
            c[0].figures()
        );
        assert_eq!(c[1].quantity, Quantity::NhcNis);
        assert_eq!(c[1].check.dof, 2);
        assert_eq!(
            c[1].check.verdict,
            Verdict::TooOptimistic,
            "{}",
            c[1].figures()
        );
        assert!(
            c[1].sentence().contains("2.0x larger"),
            "{}",
            c[1].sentence()
        );
    }

    #[test]
    fn too_few_samples_give_no_verdict() {
        let c = check(&chi2_samples(5, 3.0, 6), DOF, None);
        assert_eq!(c.verdict, Verdict::TooFew);
        // Many samples but strongly correlated: few independent ones.
        let c = check(&chi2_samples(500, 3.0, 7), DOF, Some(2.0));
        assert_eq!(c.verdict, Verdict::TooFew);
    }

    #[test]
    fn held_ratios_give_one_nis_per_update() {
        let gate = 10.0;
        let r = [0.1, 0.1, 0.1, 0.2, 0.2, 0.0, 0.0, 0.3, f64::NAN, 0.4, 0.4];
        let mut keep = vec![true; r.len()];
        let v = nis_from_ratios(&r, &keep, gate);
        assert_eq!(v, vec![1.0, 2.0, 3.0, 4.0]);
        keep[0] = false;
        let v = nis_from_ratios(&r, &keep, gate);
        assert_eq!(v, vec![2.0, 3.0, 4.0]);
    }

    #[test]
    fn nees_of_consistent_and_overconfident_errors() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(8);
        let n = 3000;
        let std = [vec![2.0; n], vec![1.0; n], vec![0.5; n]];
        // Errors as an AR(1) process of std 1 per axis (time-correlated, like a filter's).
        let phi: f64 = 0.9;
        let mut e = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        for (k, ek) in e.iter_mut().enumerate() {
            let mut x = 0.0;
            for v in ek.iter_mut() {
                let z: f64 = rng.sample(StandardNormal);
                x = phi * x + (1.0 - phi * phi).sqrt() * z;
                *v = x * std[k][0];
            }
        }
        let keep = vec![true; n];
        let stds = std.each_ref().map(|v| v.as_slice());
        let v = nees3(e.each_ref().map(|v| v.as_slice()), stds, &keep);
        let n_eff = effective_samples(&v);
        assert!(n_eff > 50.0 && n_eff < 2000.0, "{n_eff}");
        let c = SourceCheck {
            quantity: Quantity::PositionNees,
            check: check(&v, DOF, Some(n_eff)),
        };
        assert_eq!(c.check.verdict, Verdict::Consistent, "{}", c.figures());
        // The same errors with the std claimed 3x too small.
        let small = std
            .each_ref()
            .map(|v| v.iter().map(|s| s / 3.0).collect::<Vec<_>>());
        let v = nees3(
            e.each_ref().map(|v| v.as_slice()),
            small.each_ref().map(|v| v.as_slice()),
            &keep,
        );
        let c = SourceCheck {
            quantity: Quantity::PositionNees,
            check: check(&v, DOF, Some(effective_samples(&v))),
        };
        assert_eq!(c.check.verdict, Verdict::TooOptimistic, "{}", c.figures());
        assert!(
            c.sentence()
                .starts_with("position errors 3.0x larger than the solution's std"),
            "{}",
            c.sentence()
        );
    }

    #[test]
    fn attitude_errors_turn_with_heading() {
        // Heading east: a roll error is a tilt about east, a pitch error about south.
        let a = attitude_errors_ned([&[1.0, 0.0], &[0.0, 1.0], &[0.5, 0.5]], &[90.0, 90.0]);
        assert!(a[0][0].abs() < 1e-12 && (a[1][0] - 1.0).abs() < 1e-12);
        assert!((a[0][1] + 1.0).abs() < 1e-12 && a[1][1].abs() < 1e-12);
        assert_eq!(a[2], vec![0.5, 0.5]);
    }
}
