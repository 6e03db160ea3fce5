//! The study's speed baseline: one [`SpeedKf2`](crate::SpeedKf2) over a GNSS speed series,
//! giving the distance travelled; plus the plain speed CSV reader and speed from any GNSS
//! input with velocity.

use crate::config::SeedKfConfig;
use crate::error::BaselineError;
use crate::TrackPoint;
use navfuse_core::GnssSample;
use navfuse_io::ReadError;
use std::path::Path;

/// The filter's state at one measurement epoch (after its update).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpeedRow {
    pub t_s: f64,
    pub distance_m: f64,
    pub speed_mps: f64,
    pub distance_std_m: f64,
    pub speed_std_mps: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SpeedBaselineResult {
    /// One row per input epoch; never empty.
    pub series: Vec<SpeedRow>,
}

impl SpeedBaselineResult {
    pub fn last(&self) -> &SpeedRow {
        // `run_speed_baseline` never returns an empty series.
        &self.series[self.series.len() - 1]
    }

    /// Distance travelled from the first epoch to the last (m).
    pub fn distance_m(&self) -> f64 {
        self.last().distance_m
    }

    /// Filtered speed at the last epoch (m/s).
    pub fn final_speed_mps(&self) -> f64 {
        self.last().speed_mps
    }

    /// Distance and speed series, for [`crate::compare_table`].
    pub fn track(&self) -> Vec<TrackPoint> {
        self.series
            .iter()
            .map(|r| TrackPoint {
                t_s: r.t_s,
                distance_m: r.distance_m,
                speed_mps: Some(r.speed_mps),
            })
            .collect()
    }
}

/// Run the speed filter over `(t_s, speed_mps)` pairs, strictly increasing in time.
///
/// The first epoch initialises the state to `[0, speed_0]` with `P0` (distance counted from
/// there; the study's `P0 = I` equals its `R = I`, so this is the first measurement taken at
/// its own variance); every later epoch is a predict over the time since the previous one and
/// an update with its speed.
pub fn run_speed_baseline(
    speeds: &[(f64, f64)],
    cfg: &SeedKfConfig,
) -> Result<SpeedBaselineResult, BaselineError> {
    let Some(&(t_first, v_first)) = speeds.first() else {
        return Err(BaselineError::EmptySpeedSeries);
    };
    for (index, &(t_s, speed_mps)) in speeds.iter().enumerate() {
        if !(t_s.is_finite() && speed_mps.is_finite()) {
            return Err(BaselineError::NonFiniteSpeed {
                index,
                t_s,
                speed_mps,
            });
        }
        if index > 0 && t_s <= speeds[index - 1].0 {
            return Err(BaselineError::TimeNotIncreasing {
                index,
                t_s,
                t_prev_s: speeds[index - 1].0,
            });
        }
    }
    let mut kf = cfg.speed_kf2(v_first);
    let row = |t_s: f64, kf: &crate::kf::SpeedKf2| {
        let p = kf.covariance();
        SpeedRow {
            t_s,
            distance_m: kf.distance_m(),
            speed_mps: kf.speed_mps(),
            distance_std_m: p[(0, 0)].max(0.0).sqrt(),
            speed_std_mps: p[(1, 1)].max(0.0).sqrt(),
        }
    };
    let mut series = Vec::with_capacity(speeds.len());
    series.push(row(t_first, &kf));
    for w in speeds.windows(2) {
        let ((t_prev, _), (t_s, speed_mps)) = (w[0], w[1]);
        kf.predict(t_s - t_prev)
            .and_then(|()| kf.update(speed_mps))
            .map_err(|source| BaselineError::Filter { t_s, source })?;
        series.push(row(t_s, &kf));
    }
    Ok(SpeedBaselineResult { series })
}

/// Horizontal GNSS speed `hypot(v_north, v_east)` at every epoch that carries a velocity
/// (epochs without one are left out), in the GNSS time base.
pub fn gnss_speed_series(gnss: &[GnssSample]) -> Vec<(f64, f64)> {
    gnss.iter()
        .filter_map(|g| g.vel_n_mps.map(|v| (g.t_s, v.x.hypot(v.y))))
        .collect()
}

/// Read a plain speed CSV: header row with `t_s` and `speed_mps` (extra columns ignored;
/// `#` starts a comment line; gzip accepted), then one row per epoch, strictly increasing in
/// time. Any bad row is an error naming the file and line.
pub fn read_speed_csv(path: &Path) -> Result<Vec<(f64, f64)>, ReadError> {
    let inner = navfuse_io::text::open(path)?;
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(inner);
    let format = |msg: String| ReadError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let headers = rdr
        .headers()
        .map_err(|e| format(format!("cannot read the header row: {e}")))?
        .clone();
    let col = |name: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(name));
    let (Some(ti), Some(vi)) = (col("t_s"), col("speed_mps")) else {
        return Err(format(format!(
            "expected a header row with columns t_s and speed_mps, found {:?}",
            headers.iter().collect::<Vec<_>>()
        )));
    };
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut rec = csv::StringRecord::new();
    loop {
        let more = rdr.read_record(&mut rec).map_err(|e| ReadError::Parse {
            path: path.to_path_buf(),
            line: e.position().map_or(0, |p| p.line()),
            msg: e.to_string(),
        })?;
        if !more {
            break;
        }
        let line = rec.position().map_or(0, |p| p.line());
        let parse = |name: &str, i: usize| -> Result<f64, ReadError> {
            let cell = rec.get(i).unwrap_or("");
            match cell.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(ReadError::Parse {
                    path: path.to_path_buf(),
                    line,
                    msg: format!("{name} is not a finite number: {cell:?}"),
                }),
            }
        };
        let t = parse("t_s", ti)?;
        let v = parse("speed_mps", vi)?;
        if let Some(&(t_prev, _)) = out.last() {
            if t <= t_prev {
                return Err(ReadError::Parse {
                    path: path.to_path_buf(),
                    line,
                    msg: format!("t_s = {t} is not after the previous row's {t_prev}"),
                });
            }
        }
        out.push((t, v));
    }
    if out.is_empty() {
        return Err(format("no data rows after the header".to_string()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn constant_speed_gives_speed_times_time() {
        let speeds: Vec<(f64, f64)> = (0..=10).map(|k| (k as f64, 5.0)).collect();
        let r = run_speed_baseline(&speeds, &SeedKfConfig::default()).expect("runs");
        assert_eq!(r.series.len(), 11);
        assert!((r.distance_m() - 50.0).abs() < 1e-12, "{}", r.distance_m());
        assert!((r.final_speed_mps() - 5.0).abs() < 1e-12);
    }

    #[test]
    fn bad_series_are_errors() {
        let cfg = SeedKfConfig::default();
        assert!(matches!(
            run_speed_baseline(&[], &cfg),
            Err(BaselineError::EmptySpeedSeries)
        ));
        assert!(matches!(
            run_speed_baseline(&[(0.0, 1.0), (0.0, 1.0)], &cfg),
            Err(BaselineError::TimeNotIncreasing { index: 1, .. })
        ));
        assert!(matches!(
            run_speed_baseline(&[(0.0, 1.0), (1.0, f64::NAN)], &cfg),
            Err(BaselineError::NonFiniteSpeed { index: 1, .. })
        ));
    }

    #[test]
    fn gnss_speed_is_the_horizontal_norm() {
        let g = |t_s: f64, vel: Option<Vector3<f64>>| GnssSample {
            t_s,
            lat_rad: 0.5,
            lon_rad: 2.0,
            height_m: 20.0,
            pos_std_m: None,
            vel_n_mps: vel,
            vel_std_mps: None,
            vel_axes: navfuse_core::VelAxes::Ned,
            fix: Default::default(),
            heading: None,
        };
        let s = gnss_speed_series(&[
            g(1.0, Some(Vector3::new(3.0, -4.0, 12.0))),
            g(2.0, None),
            g(3.0, Some(Vector3::new(0.0, 1.5, 0.0))),
        ]);
        assert_eq!(s, vec![(1.0, 5.0), (3.0, 1.5)]);
    }
}
