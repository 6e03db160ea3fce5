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

    fn rejected(reason: Rejection, y: SVector<f64, M>) -> Self {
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
    } else if f.apply(&inn, h, r).is_err() {
        status.rejected = Some(Rejection::Numerical);
    }
    status
}
