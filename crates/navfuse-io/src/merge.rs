//! Time-ordered merge of an IMU stream and GNSS epochs into one `Sample` stream: the single
//! path replay and live sources feed the navigator through.

use crate::error::ReadError;
use navfuse_core::{GnssSample, ImuSample, Sample};

/// Merges a streaming IMU source with a (small, pre-read) GNSS list. A GNSS epoch is released
/// just before the first IMU sample whose time reaches it, so the navigator can split that
/// IMU interval at the epoch.
pub struct Merged<I> {
    imu: I,
    gnss: std::vec::IntoIter<GnssSample>,
    next_gnss: Option<GnssSample>,
    held_imu: Option<ImuSample>,
}

impl<I: Iterator<Item = Result<ImuSample, ReadError>>> Merged<I> {
    pub fn new(imu: I, gnss: Vec<GnssSample>) -> Self {
        let mut gnss = gnss.into_iter();
        let next_gnss = gnss.next();
        Merged {
            imu,
            gnss,
            next_gnss,
            held_imu: None,
        }
    }
}

impl<I: Iterator<Item = Result<ImuSample, ReadError>>> Iterator for Merged<I> {
    type Item = Result<Sample, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        let imu = match self.held_imu.take() {
            Some(s) => Some(s),
            None => match self.imu.next() {
                Some(Ok(s)) => Some(s),
                Some(Err(e)) => return Some(Err(e)),
                None => None,
            },
        };
        match (imu, self.next_gnss) {
            (Some(s), Some(g)) if g.t_s <= s.t_s => {
                self.held_imu = Some(s);
                self.next_gnss = self.gnss.next();
                Some(Ok(Sample::Gnss(g)))
            }
            (Some(s), _) => Some(Ok(Sample::Imu(s))),
            // IMU finished: remaining GNSS epochs have nothing to land on and are not emitted.
            (None, _) => None,
        }
    }
}
