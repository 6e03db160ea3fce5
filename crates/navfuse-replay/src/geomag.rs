//! Magnetic declination from the World Magnetic Model (the `world_magnetic_model` crate, the
//! NOAA coefficients compiled in), for logs whose config does not give `[mag] declination_deg`.

use navfuse_core::units::DEG;
use world_magnetic_model::time::{Date, OffsetDateTime};
use world_magnetic_model::uom::si::angle::degree;
use world_magnetic_model::uom::si::f32::{Angle, Length};
use world_magnetic_model::uom::si::length::meter;
use world_magnetic_model::{Error, GeomagneticField};

/// Declination east of true north (rad) at a place and UTC time, and a sentence saying where it
/// came from. Dates outside the bundled models' validity are clamped to the nearest valid day
/// (the field drifts by about 0.1 deg a year); without a date the newest model's epoch is used.
pub fn declination(
    lat_rad: f64,
    lon_rad: f64,
    height_m: f64,
    utc_s: Option<f64>,
) -> Option<(f64, String)> {
    let fallback = Date::from_ordinal_date(2025, 1).ok()?;
    let (date, mut how) =
        match utc_s.and_then(|t| OffsetDateTime::from_unix_timestamp(t as i64).ok()) {
            Some(t) => (t.date(), format!("on {}", t.date())),
            None => (fallback, format!("on {fallback} (the log states no date)")),
        };
    let at = |date: Date| {
        GeomagneticField::new(
            Length::new::<meter>(height_m.clamp(-500.0, 100_000.0) as f32),
            Angle::new::<degree>((lat_rad / DEG) as f32),
            Angle::new::<degree>((lon_rad / DEG) as f32),
            date,
        )
    };
    let field = match at(date) {
        Ok(f) => f,
        Err(Error::DateOutsideOfValidityRange { min_date, max_date }) => {
            let clamped = date.clamp(min_date, max_date);
            how = format!(
                "{how}, evaluated on {clamped} (the model covers {min_date} to {max_date})"
            );
            at(clamped).ok()?
        }
        Err(_) => return None,
    };
    let d = f64::from(field.declination().get::<degree>());
    let sentence = format!(
        "magnetic declination {d:.2} deg from the World Magnetic Model at {:.4} N {:.4} E {how}",
        lat_rad / DEG,
        lon_rad / DEG
    );
    Some((d * DEG, sentence))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// NOAA's calculator gives about +3.2 deg (east) for Zurich in March 2024 and about
    /// +13.0 deg for San Francisco in 2025 (values to a tenth of a degree).
    #[test]
    fn known_sites() {
        let zurich = declination(47.3977 * DEG, 8.5456 * DEG, 488.0, Some(1_710_773_360.0))
            .expect("in range");
        assert!((zurich.0 / DEG - 3.2).abs() < 0.3, "{}", zurich.1);
        let sf =
            declination(37.77 * DEG, -122.42 * DEG, 0.0, Some(1_735_689_600.0)).expect("in range");
        assert!((sf.0 / DEG - 13.0).abs() < 0.4, "{}", sf.1);
        let old = declination(47.3977 * DEG, 8.5456 * DEG, 488.0, Some(1_370_000_000.0))
            .expect("in range");
        assert!(old.1.contains("evaluated on 2020-01-01"), "{}", old.1);
        assert!(declination(47.0 * DEG, 8.0 * DEG, 0.0, None)
            .expect("in range")
            .1
            .contains("no date"));
    }
}
