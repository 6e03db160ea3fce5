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

/// Whether a state count carries the scale-factor blocks.
#[inline]
pub const fn has_scale(n: usize) -> bool {
    n >= WITH_SCALE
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
    }
}
