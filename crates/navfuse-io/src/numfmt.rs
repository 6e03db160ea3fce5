//! Numbers for people: report text, HTML tables, summaries and `config check` messages.
//!
//! A fixed number of decimals turns small figures into zeros (a test-ratio median of 0.00043
//! printed `{:.3}` reads `0.000`). [`Sig`] and [`fmt_sig`] print a chosen number of
//! *significant* digits instead:
//! - magnitudes from 1e-4 up to 1e6 in plain decimal notation (`0.000430`, `12.3`, `45600`);
//! - anything smaller or larger in scientific notation (`4.30e-5`, `1.71e9`);
//! - trailing zeros kept (they are significant: `0.500` says three digits);
//! - zero as `0`, non-finite values as `NaN`, `inf`, `-inf`.
//!
//! A non-zero value therefore never prints as zero. Machine-readable outputs (CSV, JSON) keep
//! their shortest round-trip formatting; this module is for text read by people.

use std::fmt;

/// Smallest magnitude printed in plain decimal notation.
const PLAIN_MIN_EXP: i32 = -4;
/// Magnitudes from `10^PLAIN_MAX_EXP` on are printed in scientific notation.
const PLAIN_MAX_EXP: i32 = 6;

/// `x` with `digits` significant digits (at least one), as a [`fmt::Display`] value:
/// `format!("rms {} m", Sig(x, 3))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sig(pub f64, pub usize);

impl fmt::Display for Sig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Sig(x, digits) = *self;
        let digits = digits.max(1);
        if x.is_nan() {
            return f.write_str("NaN");
        }
        if x.is_infinite() {
            return f.write_str(if x > 0.0 { "inf" } else { "-inf" });
        }
        if x == 0.0 {
            return f.write_str("0");
        }
        // The decimal exponent after rounding to `digits` (9.996 at 3 digits is 1.00e1).
        let sci = format!("{:.*e}", digits - 1, x);
        let exp: i32 = sci
            .rsplit_once('e')
            .and_then(|(_, e)| e.parse().ok())
            .unwrap_or(0);
        if (PLAIN_MIN_EXP..PLAIN_MAX_EXP).contains(&exp) {
            let decimals = (digits as i32 - 1 - exp).max(0) as usize;
            write!(f, "{x:.decimals$}")
        } else {
            f.write_str(&sci)
        }
    }
}

/// `x` with `digits` significant digits (see the module docs for the notation).
pub fn fmt_sig(x: f64, digits: usize) -> String {
    Sig(x, digits).to_string()
}

/// A value as a person would write it in a config: `digits` significant digits with trailing
/// zeros dropped (a key's value has no implied precision), scientific notation below 1e-3
/// and from 1e6 (`5e-5`, `1.5e-4`, `0.003`, `12.5`, `14400`, `2.5e6`). Never rounded to zero.
pub fn fmt_value(x: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if !x.is_finite() || x == 0.0 {
        return Sig(x, digits).to_string();
    }
    let trim = |s: &str| -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    let sci = format!("{:.*e}", digits - 1, x);
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    if !(-3..PLAIN_MAX_EXP).contains(&exp) {
        return format!("{}e{exp}", trim(mantissa));
    }
    let decimals = (digits as i32 - 1 - exp).max(0) as usize;
    trim(&format!("{x:.decimals$}"))
}

/// [`fmt_value`] of each element, in brackets: `[0.136, -0.301, 5e-5]`.
pub fn fmt_values(v: &[f64], digits: usize) -> String {
    let parts: Vec<String> = v.iter().map(|x| fmt_value(*x, digits)).collect();
    format!("[{}]", parts.join(", "))
}

#[cfg(test)]
mod tests {
    #[test]
    fn config_values_keep_their_digits_without_trailing_zeros() {
        use super::fmt_value;
        assert_eq!(fmt_value(5e-5, 4), "5e-5");
        assert_eq!(fmt_value(1.5e-4, 4), "1.5e-4");
        assert_eq!(fmt_value(-2.346e-7, 3), "-2.35e-7");
        assert_eq!(fmt_value(0.003, 4), "0.003");
        assert_eq!(fmt_value(0.136, 4), "0.136");
        assert_eq!(fmt_value(14400.0, 4), "14400");
        assert_eq!(fmt_value(9.99996, 4), "10");
        assert_eq!(fmt_value(2.5e6, 4), "2.5e6");
        assert_eq!(fmt_value(0.0, 4), "0");
        assert_eq!(fmt_value(f64::NAN, 4), "NaN");
    }

    use super::*;

    #[test]
    fn small_values_keep_their_digits() {
        assert_eq!(fmt_sig(0.00043, 3), "0.000430");
        assert_eq!(fmt_sig(0.00043, 2), "0.00043");
        assert_eq!(fmt_sig(4.3e-5, 3), "4.30e-5");
        assert_eq!(fmt_sig(-1.234e-9, 2), "-1.2e-9");
        assert_eq!(fmt_sig(0.1, 3), "0.100");
    }

    #[test]
    fn ordinary_and_large_values() {
        assert_eq!(fmt_sig(1.0, 3), "1.00");
        assert_eq!(fmt_sig(12.345, 3), "12.3");
        assert_eq!(fmt_sig(-12.355, 2), "-12");
        assert_eq!(fmt_sig(45_600.0, 3), "45600");
        assert_eq!(fmt_sig(999_999.0, 3), "1.00e6");
        assert_eq!(fmt_sig(1.710_773_35e9, 3), "1.71e9");
    }

    #[test]
    fn rounding_that_carries_into_a_new_digit() {
        assert_eq!(fmt_sig(9.996, 3), "10.0");
        assert_eq!(fmt_sig(0.099_96, 3), "0.100");
        assert_eq!(fmt_sig(9.9996e-5, 3), "0.000100");
    }

    #[test]
    fn zero_and_non_finite() {
        assert_eq!(fmt_sig(0.0, 3), "0");
        assert_eq!(fmt_sig(-0.0, 3), "0");
        assert_eq!(fmt_sig(f64::NAN, 3), "NaN");
        assert_eq!(fmt_sig(f64::INFINITY, 3), "inf");
        assert_eq!(fmt_sig(f64::NEG_INFINITY, 3), "-inf");
        // Zero digits asked for still gives one.
        assert_eq!(fmt_sig(0.00043, 0), "0.0004");
    }

    /// Whatever the value, a non-zero finite number never prints as zero, and reads back
    /// within the requested relative precision.
    #[test]
    fn never_rounds_to_zero_and_reads_back() {
        let mut x = 3.7e-12;
        while x < 1e12 {
            for v in [x, -x] {
                for d in 1..=6 {
                    let s = fmt_sig(v, d);
                    let back: f64 = s.parse().expect("parses");
                    assert!(back != 0.0, "{v} at {d} digits printed {s}");
                    let tol = 0.5 * 10f64.powi(1 - d as i32) * 1.000_001;
                    assert!(((back - v) / v).abs() <= tol, "{v} at {d} digits: {s}");
                }
            }
            x *= 1.37;
        }
    }
}
