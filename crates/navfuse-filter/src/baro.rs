//! Barometric height aiding with an estimated barometer offset (a random-walk state of the
//! calibration block): baro altitude = height + offset + noise.

use crate::aiding::{gate_and_apply, AidingStatus};
use crate::eskf::Eskf;
use crate::layout::{self, has_cal, POS};
use nalgebra::{SMatrix, SVector};
use navfuse_core::BaroSample;

/// ICAO standard-atmosphere altitude (m) of a static pressure (Pa), troposphere.
pub fn pressure_altitude_m(pressure_pa: f64) -> f64 {
    44_330.77 * (1.0 - (pressure_pa / 101_325.0).powf(0.190_263))
}

/// The sample's altitude: the device's own when it reports one, else from the pressure.
pub fn altitude_m(s: &BaroSample) -> Option<f64> {
    s.altitude_m
        .filter(|a| a.is_finite())
        .or_else(|| {
            s.pressure_pa
                .filter(|p| p.is_finite() && *p > 1_000.0 && *p < 120_000.0)
                .map(pressure_altitude_m)
        })
        .filter(|a| a.abs() < 20_000.0)
}

/// Start the offset state at `altitude - height`: its error is minus the height error (plus
/// the baro noise), so it starts fully correlated with the height.
pub fn init_offset<const N: usize>(f: &mut Eskf<N>, altitude: f64, std_m: f64) {
    if !has_cal(N) {
        return;
    }
    let b = layout::baro_offset(N);
    let d = POS.start + 2;
    f.cal.baro_offset_m = altitude - f.nav.height_m;
    // Offset error = h_est - h_true - noise = -(down error) - noise.
    for j in 0..N {
        let c = -f.p[(d, j)];
        f.p[(b, j)] = c;
        f.p[(j, b)] = c;
    }
    f.p[(b, b)] = f.p[(d, d)] + std_m * std_m;
}

/// Height update. Residual `z - (h + offset)` in the down sense: `down error + offset error`.
pub fn update_height<const N: usize>(
    f: &mut Eskf<N>,
    altitude: f64,
    std_m: f64,
    gate: f64,
) -> AidingStatus<1> {
    let mut h = SMatrix::<f64, 1, N>::zeros();
    h[(0, POS.start + 2)] = 1.0;
    if has_cal(N) {
        h[(0, layout::baro_offset(N))] = 1.0;
    }
    let y = altitude - f.nav.height_m - f.cal.baro_offset_m;
    let r = SMatrix::<f64, 1, 1>::new(std_m * std_m);
    gate_and_apply(f, SVector::<f64, 1>::new(y), &h, &r, gate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_atmosphere_known_values() {
        // ICAO tables: 0 m at 101325 Pa, 1000 m at 89875 Pa, 5000 m at 54020 Pa.
        assert!(pressure_altitude_m(101_325.0).abs() < 1e-9);
        assert!((pressure_altitude_m(89_874.6) - 1000.0).abs() < 1.0);
        assert!((pressure_altitude_m(54_019.9) - 5000.0).abs() < 3.0);
        let s = BaroSample {
            t_s: 0.0,
            pressure_pa: Some(f64::NAN),
            altitude_m: None,
            temperature_k: None,
        };
        assert_eq!(altitude_m(&s), None);
    }
}
