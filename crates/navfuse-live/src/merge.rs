//! A small bounded reorder window: samples from several live sources, each in its own time
//! order, come out in one time order.
//!
//! A held sample is released when every source has delivered something at least as late
//! (nothing earlier can still come), or when the newest sample seen is more than `window_s`
//! later (a source that lags further is late, not waited for), or when more than `capacity`
//! samples are held. At equal times GNSS goes before IMU, as in the file merge
//! (`navfuse_io::Merged`), so the navigator can split the IMU interval at the epoch. A sample
//! older than one already released is dropped and counted in `late`.

use navfuse_core::Sample;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

struct Held {
    t: f64,
    rank: u8,
    seq: u64,
    sample: Sample,
}

impl Held {
    fn key(&self) -> (f64, u8, u64) {
        (self.t, self.rank, self.seq)
    }
}

impl PartialEq for Held {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Held {}
impl PartialOrd for Held {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Held {
    /// Reversed: the heap's top is the earliest sample.
    fn cmp(&self, o: &Self) -> Ordering {
        let (a, b) = (self.key(), o.key());
        b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)).then(b.2.cmp(&a.2))
    }
}

/// The reorder window.
pub struct ReorderWindow {
    window_s: f64,
    capacity: usize,
    heap: BinaryHeap<Held>,
    watermark: Vec<f64>,
    newest: f64,
    last_released: f64,
    seq: u64,
    /// Samples dropped because one later had already been released.
    pub late: u64,
    /// Samples with a non-finite time, dropped.
    pub bad_time: u64,
}

impl ReorderWindow {
    pub fn new(sources: usize, window_s: f64, capacity: usize) -> Self {
        ReorderWindow {
            window_s,
            capacity: capacity.max(1),
            heap: BinaryHeap::new(),
            watermark: vec![f64::NEG_INFINITY; sources],
            newest: f64::NEG_INFINITY,
            last_released: f64::NEG_INFINITY,
            seq: 0,
            late: 0,
            bad_time: 0,
        }
    }

    /// Take a sample from source `src`.
    pub fn push(&mut self, src: usize, sample: Sample) {
        let t = sample.t_s();
        if !t.is_finite() {
            self.bad_time += 1;
            return;
        }
        if t < self.last_released {
            self.late += 1;
            return;
        }
        if let Some(w) = self.watermark.get_mut(src) {
            *w = w.max(t);
        }
        self.newest = self.newest.max(t);
        let rank = match sample {
            Sample::Gnss(_) => 0,
            Sample::Imu(_) => 2,
            _ => 1,
        };
        self.seq += 1;
        self.heap.push(Held {
            t,
            rank,
            seq: self.seq,
            sample,
        });
    }

    /// The earliest held sample, if it may go now.
    pub fn pop_ready(&mut self) -> Option<Sample> {
        let head = self.heap.peek()?;
        let safe = self.watermark.iter().fold(f64::INFINITY, |a, &w| a.min(w));
        if head.t <= safe || self.newest - head.t > self.window_s || self.heap.len() > self.capacity
        {
            self.pop()
        } else {
            None
        }
    }

    /// The earliest held sample regardless (end of run).
    pub fn drain(&mut self) -> Option<Sample> {
        self.pop()
    }

    fn pop(&mut self) -> Option<Sample> {
        let h = self.heap.pop()?;
        self.last_released = h.t;
        Some(h.sample)
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use navfuse_core::{GnssSample, ImuSample, VelAxes};

    fn imu(t: f64) -> Sample {
        Sample::Imu(ImuSample::from_rates(
            t,
            0.01,
            Vector3::zeros(),
            Vector3::zeros(),
        ))
    }
    fn gnss(t: f64) -> Sample {
        Sample::Gnss(GnssSample {
            t_s: t,
            lat_rad: 0.0,
            lon_rad: 0.0,
            height_m: 0.0,
            pos_std_m: None,
            vel_n_mps: None,
            vel_std_mps: None,
            vel_axes: VelAxes::Ned,
            fix: Default::default(),
            heading: None,
        })
    }

    #[test]
    fn orders_across_sources_and_counts_late() {
        let mut w = ReorderWindow::new(2, 0.2, 1000);
        let mut out = Vec::new();
        for k in 0..=10 {
            w.push(0, imu(k as f64 * 0.01));
            while let Some(s) = w.pop_ready() {
                out.push(s);
            }
        }
        // Nothing from GNSS yet, and the window (0.2 s) not passed: all held.
        assert!(out.is_empty());
        w.push(1, gnss(0.05));
        while let Some(s) = w.pop_ready() {
            out.push(s);
        }
        let times: Vec<f64> = out.iter().map(|s| s.t_s()).collect();
        assert_eq!(times.len(), 7);
        // GNSS at 0.05 before the IMU sample at 0.05.
        assert!(matches!(out[5], Sample::Gnss(_)));
        assert!(times.windows(2).all(|p| p[0] <= p[1]));
        // The window releases IMU when GNSS lags by more than 0.2 s.
        for k in 11..40 {
            w.push(0, imu(k as f64 * 0.01));
        }
        while w.pop_ready().is_some() {}
        w.push(1, gnss(0.06));
        assert_eq!(w.late, 1);
    }
}
