//! Thinning long series for plotting without losing what the eye looks for.
//!
//! A 56-minute drive at 200 Hz is 670 k rows; a plot is about a thousand pixels wide. Each
//! series is cut into `buckets` equal time slices and keeps, per slice, its first, lowest,
//! highest and last sample in time order (the "M4" rule): every extreme survives, so a spike
//! or the peak error of an outage is drawn at its true height. Bands keep the upper envelope's
//! maximum and the lower envelope's minimum per slice, so a band is never drawn narrower than
//! it was. Non-finite values break a line instead of being bridged.

/// Runs of consecutive finite `(x, y)` samples, also cut where `y` jumps by more than
/// `wrap_jump` (an angle wrapping through +-180 deg), each run thinned to at most four points
/// per bucket of the whole series' x span.
pub fn lines(x: &[f64], y: &[f64], buckets: usize, wrap_jump: Option<f64>) -> Vec<Vec<(f64, f64)>> {
    let Some((x0, x1)) = span(x) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (a, b) in runs(x, y, wrap_jump) {
        let pts = m4(&x[a..b], &y[a..b], x0, x1, buckets);
        if !pts.is_empty() {
            out.push(pts);
        }
    }
    out
}

/// Closed polygons of a band `[lo, hi]` (one per run of finite values), thinned to the
/// per-bucket envelope.
pub fn bands(x: &[f64], lo: &[f64], hi: &[f64], buckets: usize) -> Vec<Vec<(f64, f64)>> {
    let Some((x0, x1)) = span(x) else {
        return Vec::new();
    };
    let both: Vec<f64> = lo
        .iter()
        .zip(hi)
        .map(|(l, h)| {
            if l.is_finite() && h.is_finite() {
                0.0
            } else {
                f64::NAN
            }
        })
        .collect();
    let mut out = Vec::new();
    for (a, b) in runs(x, &both, None) {
        let mut upper: Vec<(f64, f64)> = Vec::new();
        let mut lower: Vec<(f64, f64)> = Vec::new();
        let width = (x1 - x0).max(f64::MIN_POSITIVE) / buckets.max(1) as f64;
        let mut cur: Option<(i64, f64, f64, f64, f64)> = None; // bucket, x first, x last, min, max
        let flush =
            |c: (i64, f64, f64, f64, f64), u: &mut Vec<(f64, f64)>, l: &mut Vec<(f64, f64)>| {
                u.push((c.1, c.4));
                l.push((c.1, c.3));
                if c.2 > c.1 {
                    u.push((c.2, c.4));
                    l.push((c.2, c.3));
                }
            };
        for i in a..b {
            let k = ((x[i] - x0) / width).floor() as i64;
            match &mut cur {
                Some(c) if c.0 == k => {
                    c.2 = x[i];
                    c.3 = c.3.min(lo[i]);
                    c.4 = c.4.max(hi[i]);
                }
                _ => {
                    if let Some(c) = cur.take() {
                        flush(c, &mut upper, &mut lower);
                    }
                    cur = Some((k, x[i], x[i], lo[i], hi[i]));
                }
            }
        }
        if let Some(c) = cur {
            flush(c, &mut upper, &mut lower);
        }
        lower.reverse();
        upper.extend(lower);
        if upper.len() >= 3 {
            out.push(upper);
        }
    }
    out
}

/// Thin a path in the plane: keep a point when it is at least `min_step` from the last kept
/// one, and always the first and last. Extremes of a track are its turning points, which
/// distance thinning keeps to within `min_step`.
pub fn path(pts: &[(f64, f64)], min_step: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(pts.len().min(100_000));
    for (i, &p) in pts.iter().enumerate() {
        let keep = match out.last() {
            None => true,
            Some(q) => i + 1 == pts.len() || (p.0 - q.0).hypot(p.1 - q.1) >= min_step,
        };
        if keep && p.0.is_finite() && p.1.is_finite() {
            out.push(p);
        }
    }
    out
}

fn span(x: &[f64]) -> Option<(f64, f64)> {
    let mut it = x.iter().copied().filter(|v| v.is_finite());
    let first = it.next()?;
    let (lo, hi) = it.fold((first, first), |(a, b), v| (a.min(v), b.max(v)));
    Some((lo, hi))
}

/// Index ranges `[a, b)` of consecutive finite samples.
fn runs(x: &[f64], y: &[f64], wrap_jump: Option<f64>) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    let n = x.len().min(y.len());
    for i in 0..n {
        let ok = x[i].is_finite() && y[i].is_finite();
        let jump = match (start, wrap_jump) {
            (Some(_), Some(j)) if i > 0 => ok && (y[i] - y[i - 1]).abs() > j,
            _ => false,
        };
        match (start, ok) {
            (None, true) => start = Some(i),
            (Some(s), false) => {
                out.push((s, i));
                start = None;
            }
            (Some(s), true) if jump => {
                out.push((s, i));
                start = Some(i);
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, n));
    }
    out
}

/// First, min, max, last of each bucket, in index order, duplicates removed.
fn m4(x: &[f64], y: &[f64], x0: f64, x1: f64, buckets: usize) -> Vec<(f64, f64)> {
    let width = (x1 - x0).max(f64::MIN_POSITIVE) / buckets.max(1) as f64;
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut i = 0;
    while i < x.len() {
        let k = ((x[i] - x0) / width).floor();
        let first = i;
        let (mut lo, mut hi) = (i, i);
        while i < x.len() && ((x[i] - x0) / width).floor() == k {
            if y[i] < y[lo] {
                lo = i;
            }
            if y[i] > y[hi] {
                hi = i;
            }
            i += 1;
        }
        let last = i - 1;
        let mut idx = [first, lo, hi, last];
        idx.sort_unstable();
        let mut prev = usize::MAX;
        for j in idx {
            if j != prev {
                out.push((x[j], y[j]));
                prev = j;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extremes_survive_and_size_is_bounded() {
        let n = 200_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64 * 0.005).collect();
        let mut y: Vec<f64> = x.iter().map(|t| (t * 0.1).sin()).collect();
        y[123_457] = 50.0;
        y[7] = -40.0;
        let l = lines(&x, &y, 500, None);
        assert_eq!(l.len(), 1);
        assert!(l[0].len() <= 4 * 500 + 4, "{}", l[0].len());
        let max = l[0].iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let min = l[0].iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert_eq!((max, min), (50.0, -40.0));
        assert_eq!(l[0][0], (x[0], y[0]));
        assert_eq!(*l[0].last().expect("points"), (x[n - 1], y[n - 1]));
    }

    #[test]
    fn gaps_and_wraps_cut_lines() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [170.0, 178.0, -179.0, f64::NAN, -170.0, -160.0];
        let l = lines(&x, &y, 100, Some(180.0));
        assert_eq!(l.len(), 3);
        assert_eq!(l[0], vec![(0.0, 170.0), (1.0, 178.0)]);
    }

    #[test]
    fn band_envelope_covers_every_sample() {
        let n = 10_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let hi: Vec<f64> = x.iter().map(|t| 1.0 + (t * 0.37).sin()).collect();
        let lo: Vec<f64> = hi.iter().map(|h| -h).collect();
        let b = bands(&x, &lo, &hi, 50);
        assert_eq!(b.len(), 1);
        let top = b[0].iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let bottom = b[0].iter().map(|p| p.1).fold(f64::MAX, f64::min);
        let want = hi.iter().copied().fold(f64::MIN, f64::max);
        assert_eq!(top, want);
        assert_eq!(bottom, -want);
        assert!(b[0].len() <= 4 * 50 + 4);
    }

    #[test]
    fn path_thinning_keeps_ends() {
        let pts: Vec<(f64, f64)> = (0..1000).map(|i| (i as f64 * 0.01, 0.0)).collect();
        let p = path(&pts, 1.0);
        assert_eq!(p.first(), Some(&(0.0, 0.0)));
        assert_eq!(p.last(), Some(&(9.99, 0.0)));
        assert!(p.len() <= 12);
    }
}
