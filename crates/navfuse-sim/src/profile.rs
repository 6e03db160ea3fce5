//! Smooth scalar time functions with analytic derivatives.
//!
//! A [`Profile`] is an initial value plus a sum of [`Ramp`]s, each a septic smoothstep that
//! moves the value by `delta` over `[start_s, start_s + duration_s]`. The septic blend has zero
//! first, second and third derivatives at both ends, so a profile is C3 everywhere and
//! polynomial between its knots (ramp ends). The simulator differentiates trajectories through
//! these closed forms, never numerically, and splits its quadrature at the knots so that every
//! integrand it sees is a smooth function.

use crate::SimError;

/// One smooth transition of a [`Profile`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ramp {
    /// Time the transition starts (s).
    pub start_s: f64,
    /// Length of the transition (s), positive.
    pub duration_s: f64,
    /// Total change of the profile value over the transition.
    pub delta: f64,
}

impl Ramp {
    /// End time of the transition (s).
    #[inline]
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// Value, first and second time derivative of this ramp's contribution at `t`.
    #[inline]
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let x = (t - self.start_s) / self.duration_s;
        if x <= 0.0 {
            (0.0, 0.0, 0.0)
        } else if x >= 1.0 {
            (self.delta, 0.0, 0.0)
        } else {
            let y = 1.0 - x;
            let x2 = x * x;
            // S(x) = x^4 (35 - 84 x + 70 x^2 - 20 x^3), S' = 140 x^3 y^3, S'' = 420 x^2 y^2 (1 - 2x).
            let s = x2 * x2 * (35.0 + x * (-84.0 + x * (70.0 - 20.0 * x)));
            let xy = x * y;
            let ds = 140.0 * xy * xy * xy;
            let dds = 420.0 * xy * xy * (1.0 - 2.0 * x);
            let inv = 1.0 / self.duration_s;
            (
                self.delta * s,
                self.delta * ds * inv,
                self.delta * dds * inv * inv,
            )
        }
    }
}

/// A smooth scalar function of time: `initial` plus the sum of its ramps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Profile {
    /// Value before the first ramp starts.
    pub initial: f64,
    /// Transitions; they may overlap, and their order does not matter.
    pub ramps: Vec<Ramp>,
}

impl Profile {
    /// A profile that stays at `value`.
    pub fn constant(value: f64) -> Self {
        Profile {
            initial: value,
            ramps: Vec::new(),
        }
    }

    /// Add a transition by `delta` over `[start_s, start_s + duration_s]` (builder style).
    pub fn ramp(mut self, start_s: f64, duration_s: f64, delta: f64) -> Self {
        self.ramps.push(Ramp {
            start_s,
            duration_s,
            delta,
        });
        self
    }

    /// Value, first and second time derivative at `t`.
    #[inline]
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let mut v = self.initial;
        let mut d1 = 0.0;
        let mut d2 = 0.0;
        for r in &self.ramps {
            let (a, b, c) = r.eval(t);
            v += a;
            d1 += b;
            d2 += c;
        }
        (v, d1, d2)
    }

    /// Value at `t`.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        self.eval(t).0
    }

    /// Value after every ramp has finished.
    pub fn final_value(&self) -> f64 {
        self.initial + self.ramps.iter().map(|r| r.delta).sum::<f64>()
    }

    /// Start and end times of all ramps (unsorted): the only places where the profile is not
    /// analytic.
    pub fn knots(&self) -> impl Iterator<Item = f64> + '_ {
        self.ramps.iter().flat_map(|r| [r.start_s, r.end_s()])
    }

    /// Check that every number is finite and every ramp has a positive duration.
    pub fn validate(&self, what: &'static str) -> Result<(), SimError> {
        if !self.initial.is_finite() {
            return Err(SimError::NotFinite {
                what,
                value: self.initial,
            });
        }
        for r in &self.ramps {
            if !(r.duration_s.is_finite() && r.duration_s > 0.0) {
                return Err(SimError::NotPositive {
                    what,
                    value: r.duration_s,
                });
            }
            for value in [r.start_s, r.delta] {
                if !value.is_finite() {
                    return Err(SimError::NotFinite { what, value });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_reaches_delta_and_is_smooth_at_ends() {
        let r = Ramp {
            start_s: 2.0,
            duration_s: 4.0,
            delta: 3.0,
        };
        assert_eq!(r.eval(1.0), (0.0, 0.0, 0.0));
        assert_eq!(r.eval(6.5), (3.0, 0.0, 0.0));
        assert!((r.eval(4.0).0 - 1.5).abs() < 1e-15);
        let near = r.eval(2.0 + 1e-4);
        assert!(near.0.abs() < 1e-12 && near.1.abs() < 1e-9 && near.2.abs() < 1e-6);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let p = Profile::constant(0.5)
            .ramp(1.0, 3.0, 2.0)
            .ramp(2.0, 1.5, -0.7);
        let h = 1e-5;
        for &t in &[1.3, 2.2, 2.9, 3.4] {
            let (_, d1, d2) = p.eval(t);
            let fd1 = (p.value(t + h) - p.value(t - h)) / (2.0 * h);
            let fd2 = (p.eval(t + h).1 - p.eval(t - h).1) / (2.0 * h);
            assert!((d1 - fd1).abs() < 1e-8, "t {t}: {d1} vs {fd1}");
            assert!((d2 - fd2).abs() < 1e-7, "t {t}: {d2} vs {fd2}");
        }
        assert!((p.final_value() - 1.8).abs() < 1e-15);
        assert!((p.value(10.0) - 1.8).abs() < 1e-15);
    }
}
