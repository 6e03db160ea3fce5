//! The serial CSV-line IMU protocol: one line per sample, `t_s,gx,gy,gz,ax,ay,az` with the
//! device time (s), angular rates (rad/s) and specific force (m/s^2), body FRD, as the rows of
//! `imu.csv`. A header line starting with a letter is ignored.
//!
//! Rates become increments with the forward-hold rule of the CSV file reader
//! (`navfuse_io::csvfmt::RateHold::Forward`): row k holds over `[t_k, t_k+1)`, so the sample
//! ending at `t_k+1` carries row k's rates; the first row only fixes the start time.

use crate::serial::LineDecoder;
use nalgebra::Vector3;
use navfuse_core::Sample;

/// Snapshot rates -> increments with the forward hold of the CSV file reader (the same code):
/// the rates of sample k hold over `[t_k, t_k+1)`. Shared by the line protocol and MAVLink's
/// IMU messages.
pub type ForwardHold = navfuse_io::csvfmt::RateSampler;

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
