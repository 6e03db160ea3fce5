//! The error-state layout, declared once. Every other module indexes the state through these
//! ranges; no literal offsets elsewhere.

use std::ops::Range;

/// Position error, NED (m): estimate minus truth.
pub const POS: Range<usize> = 0..3;
/// Velocity error, NED (m/s): estimate minus truth.
pub const VEL: Range<usize> = 3..6;
/// Attitude error phi (rad), `c_nb_est = (I - [phi x]) c_nb_true`.
pub const ATT: Range<usize> = 6..9;
/// Gyro bias (rad/s): truth minus estimate, fed back by addition.
pub const BG: Range<usize> = 9..12;
/// Accelerometer bias (m/s^2): truth minus estimate, fed back by addition.
pub const BA: Range<usize> = 12..15;
/// Core state count.
pub const CORE: usize = 15;
/// Gyro scale factor (ratio), when enabled.
pub const SG: Range<usize> = 15..18;
/// Accelerometer scale factor (ratio), when enabled.
pub const SA: Range<usize> = 18..21;
/// State count with scale factors.
pub const WITH_SCALE: usize = 21;

/// Calibration block, appended after the sensor states when any calibration is enabled:
/// GNSS antenna lever arm (3, body FRD, m), GNSS time offset (1, s), odometer scale (1),
/// barometer offset (1, m), magnetometer heading offset (1, rad). All are truth minus
/// estimate, fed back by addition. A calibration the config does not enable keeps zero
/// variance, so it never moves. (Seven states also keep 15 + 7 and 21 + 7 apart from 21.)
pub const CAL_LEN: usize = 7;

/// Whether a state count carries the scale-factor blocks.
#[inline]
pub const fn has_scale(n: usize) -> bool {
    n == WITH_SCALE || n == WITH_SCALE + CAL_LEN
}

/// Whether a state count carries the calibration block.
#[inline]
pub const fn has_cal(n: usize) -> bool {
    n == CORE + CAL_LEN || n == WITH_SCALE + CAL_LEN
}

/// The state counts a filter can be built with.
pub const fn is_valid(n: usize) -> bool {
    n == CORE || has_scale(n) || has_cal(n)
}

/// GNSS antenna lever-arm error (m, body FRD), in an `n`-state filter with calibration.
#[inline]
pub const fn lever_arm(n: usize) -> Range<usize> {
    n - CAL_LEN..n - CAL_LEN + 3
}

/// GNSS time-offset error (s): the fix is older than its stamp by this much more.
#[inline]
pub const fn time_offset(n: usize) -> usize {
    n - CAL_LEN + 3
}

/// Odometer scale-factor error (ratio): measured speed = (1 + k) true speed.
#[inline]
pub const fn odo_scale(n: usize) -> usize {
    n - CAL_LEN + 4
}

/// Barometer offset error (m): baro altitude = height + offset.
#[inline]
pub const fn baro_offset(n: usize) -> usize {
    n - CAL_LEN + 5
}

/// Magnetometer heading offset error (rad): the field's horizontal direction is true north
/// plus the declination plus this offset (declination model error, residual soft iron).
#[inline]
pub const fn mag_heading(n: usize) -> usize {
    n - CAL_LEN + 6
}

/// Evaluate `$body` with the constant `$n` bound to the state count `$count` when it is one
/// the layout defines, else `$other`: the one place that turns a run-time count into the
/// filter's compile-time size.
#[macro_export]
macro_rules! with_state_count {
    ($count:expr, $n:ident => $body:expr, _ => $other:expr) => {
        match $count {
            15 => {
                const $n: usize = 15;
                $body
            }
            21 => {
                const $n: usize = 21;
                $body
            }
            22 => {
                const $n: usize = 22;
                $body
            }
            28 => {
                const $n: usize = 28;
                $body
            }
            _ => $other,
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_tile_the_state() {
        let core = [POS, VEL, ATT, BG, BA];
        let mut next = 0;
        for r in core.iter().chain([SG, SA].iter()) {
            assert_eq!(r.start, next);
            assert_eq!(r.len(), 3);
            next = r.end;
        }
        assert_eq!(BA.end, CORE);
        assert_eq!(SA.end, WITH_SCALE);
        for n in [CORE + CAL_LEN, WITH_SCALE + CAL_LEN] {
            assert!(has_cal(n) && is_valid(n));
            assert_eq!(lever_arm(n).start, n - CAL_LEN);
            assert_eq!(time_offset(n), lever_arm(n).end);
            assert_eq!(odo_scale(n), time_offset(n) + 1);
            assert_eq!(baro_offset(n), odo_scale(n) + 1);
            assert_eq!(mag_heading(n), n - 1);
        }
        assert!(!has_cal(CORE) && !has_cal(WITH_SCALE) && !has_scale(CORE + CAL_LEN));
        assert!(!is_valid(16) && !is_valid(30));
        for n in 0..40 {
            let listed = with_state_count!(n, M => M == n, _ => false);
            assert_eq!(listed, is_valid(n), "{n}");
        }
    }
}
