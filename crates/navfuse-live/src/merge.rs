//! A small bounded reorder window: samples from several live sources, each in its own time
//! order, come out in one time order.
//!
//! A held sample is released when every source has delivered something at least as late
//! (nothing earlier can still come), or when the newest sample seen is more than `window_s`
//! later (a source that lags further is late, not waited for), or when more than `capacity`
//! samples are held. At equal times GNSS goes before IMU, as in the file merge
//! (`navfuse_io::Merged`), so the navigator can split the IMU interval at the epoch. A sample
//! older than one already released is dropped and counted in `late`.
//!
//! A sample more than [`navfuse_io::NEW_SEGMENT_BACKSTEP_S`] older than its own source's
//! previous one is not late: the sender's clock restarted (an autopilot reboot sends `time_boot_ms` from zero
//! again). Everything held from before is released first, in order; then
//! [`ReorderWindow::take_restart`] says so once, so the caller can start a new segment as a
//! replay of the same log does; then the new clock's samples follow, ordered afresh.

use navfuse_core::Sample;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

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
    /// Samples of the segment before a clock restart, in time order, still to release.
    before_restart: VecDeque<Sample>,
    /// A restart whose older samples are not all released yet, or not yet taken.
    restart_pending: bool,
    /// Samples dropped because one later had already been released.
    pub late: u64,
    /// Samples with a non-finite time, dropped.
    pub bad_time: u64,
    /// Clock restarts seen.
    pub restarts: u64,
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
            before_restart: VecDeque::new(),
            restart_pending: false,
            late: 0,
            bad_time: 0,
            restarts: 0,
        }
    }

    /// Take a sample from source `src`.
    pub fn push(&mut self, src: usize, sample: Sample) {
        let t = sample.t_s();
        if !t.is_finite() {
            self.bad_time += 1;
            return;
        }
        // A source's own clock going back is a restart; behind another source it is only
        // late (one serial device can lag another by more than the back step).
        let own = self
            .watermark
            .get(src)
            .copied()
            .unwrap_or(f64::NEG_INFINITY);
        if t < own - navfuse_io::NEW_SEGMENT_BACKSTEP_S {
            self.restart();
        } else if t < self.last_released {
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

    /// The clock restarted: what is held goes out first, the new clock starts afresh.
    fn restart(&mut self) {
        self.restarts += 1;
        while let Some(h) = self.heap.pop() {
            self.before_restart.push_back(h.sample);
        }
        self.restart_pending = true;
        self.watermark.fill(f64::NEG_INFINITY);
        self.newest = f64::NEG_INFINITY;
        self.last_released = f64::NEG_INFINITY;
    }

    /// True once per clock restart, when every sample from before it has been released: the
    /// caller closes its segment here. Until then [`ReorderWindow::pop_ready`] gives nothing of
    /// the new clock.
    pub fn take_restart(&mut self) -> bool {
        if self.restart_pending && self.before_restart.is_empty() {
            self.restart_pending = false;
            return true;
        }
        false
    }

    /// The earliest held sample, if it may go now.
    pub fn pop_ready(&mut self) -> Option<Sample> {
        if let Some(s) = self.before_restart.pop_front() {
            return Some(s);
        }
        if self.restart_pending {
            return None;
        }
        let head = self.heap.peek()?;
        let safe = self.watermark.iter().fold(f64::INFINITY, |a, &w| a.min(w));
        if head.t <= safe || self.newest - head.t > self.window_s || self.heap.len() > self.capacity
        {
            self.pop()
        } else {
            None
        }
    }

    /// The earliest held sample regardless (end of run); `None` also at a pending restart,
    /// which [`ReorderWindow::take_restart`] then takes.
    pub fn drain(&mut self) -> Option<Sample> {
        if let Some(s) = self.before_restart.pop_front() {
            return Some(s);
        }
        if self.restart_pending {
            return None;
        }
        self.pop()
    }

    fn pop(&mut self) -> Option<Sample> {
        let h = self.heap.pop()?;
        self.last_released = h.t;
        Some(h.sample)
    }

    pub fn len(&self) -> usize {
        self.heap.len() + self.before_restart.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0 && !self.restart_pending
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

    /// An autopilot reboot: both streams restart near zero. Everything from before comes out
    /// in order, then the restart once, then the new clock's samples in order; nothing is
    /// counted late and nothing is lost.
    #[test]
    fn a_clock_restart_releases_the_old_segment_then_starts_afresh() {
        let mut w = ReorderWindow::new(2, 0.2, 1000);
        let mut out: Vec<Option<f64>> = Vec::new();
        let run = |w: &mut ReorderWindow, out: &mut Vec<Option<f64>>| loop {
            if w.take_restart() {
                out.push(None);
            }
            match w.pop_ready() {
                Some(s) => out.push(Some(s.t_s())),
                None if w.take_restart() => out.push(None),
                None => break,
            }
        };
        for k in 0..100 {
            let t = 100.0 + k as f64 * 0.01;
            w.push(0, imu(t));
            if k % 10 == 0 {
                w.push(1, gnss(t));
            }
            run(&mut w, &mut out);
        }
        let held = w.len();
        assert!(held > 0, "the window holds the newest samples");
        for k in 0..100 {
            let t = 0.5 + k as f64 * 0.01;
            w.push(0, imu(t));
            if k % 10 == 0 {
                w.push(1, gnss(t));
            }
            run(&mut w, &mut out);
        }
        while let Some(s) = w.drain() {
            out.push(Some(s.t_s()));
        }
        assert_eq!((w.late, w.restarts), (0, 1));
        let cut = out.iter().position(Option::is_none).expect("the restart");
        assert_eq!(out.iter().filter(|x| x.is_none()).count(), 1);
        let before: Vec<f64> = out[..cut].iter().flatten().copied().collect();
        let after: Vec<f64> = out[cut + 1..].iter().flatten().copied().collect();
        assert_eq!(
            before.len(),
            110,
            "every sample of the first boot, the held ones too"
        );
        assert!(before.windows(2).all(|p| p[0] <= p[1]) && before[0] == 100.0);
        assert!(after.windows(2).all(|p| p[0] <= p[1]) && after[0] == 0.5);
        assert_eq!(after.len(), 110);
    }

    /// One source lagging another by more than the back step (a GNSS port behind a fast IMU
    /// port) is late, not a restart: only a source's own clock going back starts a segment.
    #[test]
    fn a_source_lagging_another_is_not_a_restart() {
        let mut w = ReorderWindow::new(2, 0.2, 100_000);
        for k in 0..3000 {
            w.push(0, imu(k as f64 * 0.01));
            while w.pop_ready().is_some() {}
        }
        w.push(1, gnss(1.0));
        assert!(!w.take_restart());
        assert_eq!((w.restarts, w.late), (0, 1));
    }
}
