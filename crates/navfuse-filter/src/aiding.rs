//! The record every aiding module fills, and the shared gate-then-apply step.

use crate::eskf::Eskf;
use nalgebra::{SMatrix, SVector};

/// Why a measurement was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rejection {
    /// Normalised innovation beyond the chi-square gate.
    Gate,
    /// Innovation covariance not positive definite, or a non-finite residual.
    Numerical,
    /// The sample itself was unusable (NaN, out of range).
    BadSample,
    /// Dropped by the user (outage window) or a quality check.
    Excluded,
}

/// Innovation, its variance, the gate's test ratio and the verdict of one measurement.
#[derive(Clone, Copy, Debug)]
pub struct AidingStatus<const M: usize> {
    pub innovation: SVector<f64, M>,
    pub innovation_var: SVector<f64, M>,
    /// NIS divided by the gate threshold: above 1 is rejected.
    pub test_ratio: f64,
    pub nis: f64,
    /// ln det S, for likelihoods (yaw-hypothesis weights).
    pub log_det_s: f64,
    pub rejected: Option<Rejection>,
}

impl<const M: usize> AidingStatus<M> {
    pub fn accepted(&self) -> bool {
        self.rejected.is_none()
    }

    pub(crate) fn rejected(reason: Rejection, y: SVector<f64, M>) -> Self {
        AidingStatus {
            innovation: y,
            innovation_var: SVector::repeat(f64::NAN),
            test_ratio: f64::INFINITY,
            nis: f64::INFINITY,
            log_det_s: f64::INFINITY,
            rejected: Some(reason),
        }
    }
}

/// Log-likelihood of the innovation, up to a constant: `-(NIS + ln det S) / 2`.
impl<const M: usize> AidingStatus<M> {
    pub fn log_likelihood(&self) -> f64 {
        if self.nis.is_finite() && self.log_det_s.is_finite() {
            -0.5 * (self.nis + self.log_det_s)
        } else {
            f64::NEG_INFINITY
        }
    }
}

/// Form the innovation, gate it at `gate` (a chi-square threshold on the NIS; infinite
/// disables the gate) and apply it when accepted.
pub fn gate_and_apply<const N: usize, const M: usize>(
    f: &mut Eskf<N>,
    y: SVector<f64, M>,
    h: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
    gate: f64,
) -> AidingStatus<M> {
    gate_and_apply_holding(f, y, h, r, gate, 0..0)
}

/// [`gate_and_apply`] leaving the states in `held` uncorrected ([`Eskf::apply_holding`]).
pub fn gate_and_apply_holding<const N: usize, const M: usize>(
    f: &mut Eskf<N>,
    y: SVector<f64, M>,
    h: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
    gate: f64,
    held: std::ops::Range<usize>,
) -> AidingStatus<M> {
    if !y.iter().all(|v| v.is_finite()) || !r.iter().all(|v| v.is_finite()) {
        return AidingStatus::rejected(Rejection::Numerical, y);
    }
    let Some(inn) = f.innovation(y, h, r) else {
        return AidingStatus::rejected(Rejection::Numerical, y);
    };
    let test_ratio = inn.nis / gate;
    let mut status = AidingStatus {
        innovation: y,
        innovation_var: inn.s.diagonal(),
        test_ratio,
        nis: inn.nis,
        log_det_s: inn.log_det_s,
        rejected: None,
    };
    if test_ratio > 1.0 {
        status.rejected = Some(Rejection::Gate);
    } else if held.is_empty() && f.apply(&inn, h, r).is_err()
        || !held.is_empty() && f.apply_holding(&inn, h, r, held).is_err()
    {
        status.rejected = Some(Rejection::Numerical);
    }
    status
}

/// The aiding sources, as the innovation log names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Source {
    GnssPos,
    GnssVel,
    /// Zero-velocity update.
    Zupt,
    /// Zero-angular-rate update.
    Zaru,
    /// Non-holonomic constraint.
    Nhc,
    /// Wheel speed.
    Odo,
    /// Magnetometer heading.
    Mag,
    /// Barometric height.
    Baro,
    /// Dual-antenna GNSS heading.
    GnssHeading,
}

impl Source {
    pub const ALL: [Source; 9] = [
        Source::GnssPos,
        Source::GnssVel,
        Source::Zupt,
        Source::Zaru,
        Source::Nhc,
        Source::Odo,
        Source::Mag,
        Source::Baro,
        Source::GnssHeading,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Source::GnssPos => "gnss_pos",
            Source::GnssVel => "gnss_vel",
            Source::Zupt => "zupt",
            Source::Zaru => "zaru",
            Source::Nhc => "nhc",
            Source::Odo => "odo",
            Source::Mag => "mag",
            Source::Baro => "baro",
            Source::GnssHeading => "gnss_heading",
        }
    }

    pub fn parse(s: &str) -> Option<Source> {
        Source::ALL.into_iter().find(|x| x.as_str() == s)
    }
}

/// One aiding update as the innovation log keeps it: the source, its degrees of freedom, the
/// normalised innovation squared, the gate's test ratio (NIS over the threshold) and the
/// verdict. A numerical rejection has an infinite NIS and test ratio.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InnovationRecord {
    pub t_s: f64,
    pub source: Source,
    pub dof: usize,
    pub nis: f64,
    pub test_ratio: f64,
    pub accepted: bool,
}

impl InnovationRecord {
    pub fn new<const M: usize>(t_s: f64, source: Source, st: &AidingStatus<M>) -> Self {
        InnovationRecord {
            t_s,
            source,
            dof: M,
            nis: st.nis,
            test_ratio: st.test_ratio,
            accepted: st.accepted(),
        }
    }
}
