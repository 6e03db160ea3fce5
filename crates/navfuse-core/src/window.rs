//! A time window `[start, start + duration)` in an input's time base (s): a GNSS outage that
//! a replay makes, or the span an evaluation scores.

/// A `START:DURATION` window (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    pub start: f64,
    pub duration: f64,
}

impl Window {
    pub fn contains(&self, t: f64) -> bool {
        t >= self.start && t < self.start + self.duration
    }
}

/// Why a `START:DURATION` text is not a window.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseWindowError(String);

impl std::fmt::Display for ParseWindowError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ParseWindowError {}

impl std::str::FromStr for Window {
    type Err = ParseWindowError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |msg: String| ParseWindowError(msg);
        let (a, b) = s
            .split_once(':')
            .ok_or_else(|| bad(format!("expected START:DURATION, got {s:?}")))?;
        let start: f64 = a
            .trim()
            .parse()
            .map_err(|_| bad(format!("START is not a number: {a:?}")))?;
        let duration: f64 = b
            .trim()
            .parse()
            .map_err(|_| bad(format!("DURATION is not a number: {b:?}")))?;
        if !(start.is_finite() && duration.is_finite() && duration > 0.0) {
            return Err(bad(format!(
                "need a finite START and a positive DURATION, got {s:?}"
            )));
        }
        Ok(Window { start, duration })
    }
}

#[cfg(test)]
mod tests {
    use super::Window;

    #[test]
    fn parses_start_and_duration_and_refuses_the_rest() {
        let w: Window = " 10.5 : 30 ".parse().unwrap();
        assert_eq!((w.start, w.duration), (10.5, 30.0));
        assert!(w.contains(10.5) && w.contains(40.4) && !w.contains(40.5));
        for bad in ["10", "a:3", "1:b", "1:0", "1:-2", "nan:3", "1:inf"] {
            assert!(bad.parse::<Window>().is_err(), "{bad}");
        }
    }
}
