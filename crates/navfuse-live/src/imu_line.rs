//! The serial CSV-line IMU protocol: one line per sample, `t_s,gx,gy,gz,ax,ay,az` with the
//! device time (s), angular rates (rad/s) and specific force (m/s^2), body FRD, as the rows of
//! `imu.csv`. A header line starting with a letter is ignored.
//!
//! Rates become increments with the forward-hold rule of the CSV file reader
//! (`navfuse_io::csvfmt::RateHold::Forward`): row k holds over `[t_k, t_k+1)`, so the sample
//! ending at `t_k+1` carries row k's rates; the first row only fixes the start time.

use crate::serial::LineDecoder;
use nalgebra::Vector3;
use navfuse_core::{ImuSample, Sample};

/// Snapshot rates -> increments with the forward hold of the CSV file reader: the rates of
/// sample k hold over `[t_k, t_k+1)`. Shared by the line protocol and MAVLink's IMU messages.
#[derive(Debug, Default)]
pub struct ForwardHold {
    prev: Option<(f64, Vector3<f64>, Vector3<f64>)>,
}

impl ForwardHold {
    /// The sample ending at `t` (rates `omega_ib_b` rad/s and `f_b` m/s^2 measured at `t`).
    pub fn push(&mut self, t: f64, w: Vector3<f64>, f: Vector3<f64>) -> ImuSample {
        let Some((t0, w0, f0)) = self.prev else {
            self.prev = Some((t, w, f));
            return ImuSample {
                t_s: t,
                dt_s: 0.0,
                dtheta_b: Vector3::zeros(),
                dvel_b: Vector3::zeros(),
            };
        };
        // Written as in the CSV file reader: a NaN time is a time fault too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(t > t0) {
            if t < t0 - navfuse_io::NEW_SEGMENT_BACKSTEP_S {
                self.prev = Some((t, w, f));
            }
            // A zero-length sample lets the navigator see and count the time fault.
            return ImuSample {
                t_s: t,
                dt_s: 0.0,
                dtheta_b: w * 0.0,
                dvel_b: f * 0.0,
            };
        }
        self.prev = Some((t, w, f));
        ImuSample::from_rates(t, t - t0, w0, f0)
    }
}

/// Line -> IMU sample, with the forward hold.
#[derive(Debug, Default)]
pub struct ImuLineDecoder {
    hold: ForwardHold,
}

impl ImuLineDecoder {
    pub fn new() -> Self {
        Self::default()
    }

    fn parse(line: &str) -> Option<(f64, Vector3<f64>, Vector3<f64>)> {
        let mut it = line.split(',').map(|c| c.trim().parse::<f64>());
        let mut v = [0.0; 7];
        for x in v.iter_mut() {
            *x = it.next()?.ok()?;
        }
        if it.next().is_some() {
            return None;
        }
        Some((
            v[0],
            Vector3::new(v[1], v[2], v[3]),
            Vector3::new(v[4], v[5], v[6]),
        ))
    }
}

impl LineDecoder for ImuLineDecoder {
    fn decode(&mut self, line: &str) -> Result<Option<Sample>, ()> {
        let line = line.trim();
        if line.is_empty()
            || line.starts_with('#')
            || line.starts_with(|c: char| c.is_ascii_alphabetic())
        {
            return Ok(None);
        }
        let (t, w, f) = Self::parse(line).ok_or(())?;
        Ok(Some(Sample::Imu(self.hold.push(t, w, f))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_hold_and_bad_lines() {
        let mut d = ImuLineDecoder::new();
        assert_eq!(d.decode("t_s,gx,gy,gz,ax,ay,az"), Ok(None));
        let first = d.decode("0.0,1,0,0,0,0,-9.8").expect("ok").expect("sample");
        assert_eq!(first.t_s(), 0.0);
        let Some(Sample::Imu(s)) = d.decode("0.01,2,0,0,0,0,-9.8").expect("ok") else {
            panic!("no sample");
        };
        // Row 0's rate held over [0, 0.01).
        assert!((s.dtheta_b.x - 0.01).abs() < 1e-15);
        assert!((s.dvel_b.z + 0.098).abs() < 1e-15);
        assert!(d.decode("0.02,x,0,0,0,0,1").is_err());
        assert!(d.decode("0.02,1,0,0,0,0").is_err());
    }
}
