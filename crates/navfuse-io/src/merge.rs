//! Time-ordered merge of an IMU stream and pre-read aiding samples (GNSS epochs, wheel
//! speeds) into one `Sample` stream: the single path replay sources feed the navigator
//! through.

use crate::error::ReadError;
use navfuse_core::{GnssSample, ImuSample, Sample};

/// Merges a streaming IMU source with a (small, pre-read) list of aiding samples. An aiding
/// sample is released just before the first IMU sample whose time reaches it, so the
/// navigator can split that IMU interval at a GNSS epoch.
pub struct Merged<I> {
    imu: I,
    gnss: std::vec::IntoIter<Sample>,
    next_gnss: Option<Sample>,
    held_imu: Option<ImuSample>,
}

impl<I: Iterator<Item = Result<ImuSample, ReadError>>> Merged<I> {
    pub fn new(imu: I, gnss: Vec<GnssSample>) -> Self {
        Self::with_aiding(imu, gnss.into_iter().map(Sample::Gnss).collect())
    }

    /// Any aiding samples, in any order (sorted here by time, stable, so samples with equal
    /// times keep their given order).
    pub fn with_aiding(imu: I, mut aiding: Vec<Sample>) -> Self {
        aiding.sort_by(|a, b| a.t_s().total_cmp(&b.t_s()));
        let mut gnss = aiding.into_iter();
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
            (Some(s), Some(g)) if g.t_s() <= s.t_s => {
                self.held_imu = Some(s);
                self.next_gnss = self.gnss.next();
                Some(Ok(g))
            }
            (Some(s), _) => Some(Ok(Sample::Imu(s))),
            // IMU finished: remaining GNSS epochs have nothing to land on and are not emitted.
            (None, _) => None,
        }
    }
}
