//! The two ROS serialisations, behind one reader so that each message is decoded once.
//!
//! * ROS 1 (`.bag`): little-endian, packed (no alignment), strings and sequences prefixed by a
//!   `u32` length, `std_msgs/Header` = `seq: u32, stamp: (u32 sec, u32 nsec), frame_id`.
//! * ROS 2 (CDR, XCDR1 as rosbag2 and MCAP write it): a 4-byte encapsulation header (`00 01`
//!   little-endian, `00 00` big-endian), then every primitive aligned to its own size counted
//!   from the end of that header; strings carry their terminating NUL in the length;
//!   `std_msgs/Header` = `stamp: (i32 sec, u32 nanosec), frame_id` (no `seq`).
//!
//! Written here rather than taken from a crate: the messages navfuse reads are a handful of
//! fixed layouts, and the crates for ROS message decoding either need a ROS installation
//! (message generation at build time) or decode into dynamic values that would then be walked
//! again; a bounds-checked cursor of 100 lines decodes them directly and never panics.

/// Which serialisation a payload uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Ros1,
    Cdr,
}

/// Decoding stopped: the payload is shorter than its layout or holds an impossible length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Short;

/// A bounds-checked cursor over one message payload.
pub struct Wire<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Where CDR alignment is counted from (after the encapsulation header).
    origin: usize,
    big_endian: bool,
    enc: Encoding,
}

/// Longest string or sequence accepted (elements); longer is corruption.
const MAX_LEN: usize = 1 << 20;

/// Largest integer count of nanoseconds that a double holds exactly (2^53, about 104 days).
const EXACT_NS: i128 = 1 << 53;

/// Seconds of a `(sec, nsec)` stamp. Below 2^53 ns the count is exact in a double and one
/// correctly rounded division gives the double nearest the stamp, the one a text time of the
/// same value (`1.43`) parses to; `sec + nsec * 1e-9` rounds twice and gave
/// 1.4300000000000002, which moved every schedule keyed on time (the zero-velocity updates'
/// 0.1 s) by a sample against a replay of the same data as CSV. Larger stamps (the Unix
/// epoch) are `sec + nsec / 1e9`, within a unit in the last place.
pub fn stamp_seconds(sec: i64, nsec: u32) -> f64 {
    let total = i128::from(sec) * 1_000_000_000 + i128::from(nsec);
    if total.abs() < EXACT_NS {
        total as f64 / 1e9
    } else {
        sec as f64 + f64::from(nsec) / 1e9
    }
}

/// Seconds of a count of nanoseconds (a container's log time), as [`stamp_seconds`].
pub fn ns_seconds(ns: u64) -> f64 {
    stamp_seconds((ns / 1_000_000_000) as i64, (ns % 1_000_000_000) as u32)
}

impl<'a> Wire<'a> {
    /// A cursor over `buf`; for CDR the encapsulation header is read and checked here.
    pub fn new(buf: &'a [u8], enc: Encoding) -> Result<Self, Short> {
        let mut w = Wire {
            buf,
            pos: 0,
            origin: 0,
            big_endian: false,
            enc,
        };
        if enc == Encoding::Cdr {
            let head = w.take(4)?;
            w.big_endian = match head[1] {
                0 | 2 => true,
                1 | 3 => false,
                _ => return Err(Short),
            };
            w.origin = 4;
        }
        Ok(w)
    }

    fn align(&mut self, n: usize) -> Result<(), Short> {
        if self.enc == Encoding::Cdr {
            let off = (self.pos - self.origin) % n;
            if off != 0 {
                self.take(n - off)?;
            }
        }
        Ok(())
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], Short> {
        let end = self.pos.checked_add(n).ok_or(Short)?;
        let s = self.buf.get(self.pos..end).ok_or(Short)?;
        self.pos = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], Short> {
        self.align(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        if self.big_endian {
            a.reverse();
        }
        Ok(a)
    }

    pub fn u8(&mut self) -> Result<u8, Short> {
        Ok(self.take(1)?[0])
    }

    pub fn i8(&mut self) -> Result<i8, Short> {
        Ok(self.u8()? as i8)
    }

    pub fn u16(&mut self) -> Result<u16, Short> {
        Ok(u16::from_le_bytes(self.array()?))
    }

    pub fn u32(&mut self) -> Result<u32, Short> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    pub fn i32(&mut self) -> Result<i32, Short> {
        Ok(i32::from_le_bytes(self.array()?))
    }

    pub fn f64(&mut self) -> Result<f64, Short> {
        Ok(f64::from_le_bytes(self.array()?))
    }

    pub fn vec3(&mut self) -> Result<[f64; 3], Short> {
        Ok([self.f64()?, self.f64()?, self.f64()?])
    }

    /// `geometry_msgs/Quaternion` as `[x, y, z, w]`.
    pub fn quat(&mut self) -> Result<[f64; 4], Short> {
        Ok([self.f64()?, self.f64()?, self.f64()?, self.f64()?])
    }

    pub fn f64s<const N: usize>(&mut self) -> Result<[f64; N], Short> {
        let mut a = [0.0; N];
        for x in &mut a {
            *x = self.f64()?;
        }
        Ok(a)
    }

    /// A sequence length.
    pub fn seq_len(&mut self) -> Result<usize, Short> {
        let n = self.u32()? as usize;
        if n > MAX_LEN || n > self.buf.len() {
            return Err(Short);
        }
        Ok(n)
    }

    pub fn string(&mut self) -> Result<String, Short> {
        let n = self.seq_len()?;
        let s = self.take(n)?;
        let s = match (self.enc, s.split_last()) {
            (Encoding::Cdr, Some((0, head))) => head,
            _ => s,
        };
        Ok(String::from_utf8_lossy(s).into_owned())
    }

    /// `std_msgs/Header`: stamp (s since the Unix epoch, as the recorder's clock gave it) and
    /// frame id.
    pub fn header(&mut self) -> Result<(f64, String), Short> {
        let t = match self.enc {
            Encoding::Ros1 => {
                let _seq = self.u32()?;
                let s = self.u32()?;
                let ns = self.u32()?;
                stamp_seconds(i64::from(s), ns)
            }
            Encoding::Cdr => {
                let s = self.i32()?;
                let ns = self.u32()?;
                stamp_seconds(i64::from(s), ns)
            }
        };
        Ok((t, self.string()?))
    }
}

/// Encoders for the same layouts, for writers and for tests that make their own bags.
pub struct WireOut {
    pub buf: Vec<u8>,
    enc: Encoding,
}

impl WireOut {
    pub fn new(enc: Encoding) -> Self {
        let buf = match enc {
            Encoding::Ros1 => Vec::new(),
            Encoding::Cdr => vec![0, 1, 0, 0],
        };
        Self { buf, enc }
    }

    fn align(&mut self, n: usize) {
        if self.enc == Encoding::Cdr {
            while !(self.buf.len() - 4).is_multiple_of(n) {
                self.buf.push(0);
            }
        }
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    pub fn u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }

    pub fn string(&mut self, s: &str) {
        match self.enc {
            Encoding::Ros1 => {
                self.u32(s.len() as u32);
                self.buf.extend_from_slice(s.as_bytes());
            }
            Encoding::Cdr => {
                self.u32(s.len() as u32 + 1);
                self.buf.extend_from_slice(s.as_bytes());
                self.buf.push(0);
            }
        }
    }

    /// `std_msgs/Header` at time `t_s` (s since the Unix epoch).
    pub fn header(&mut self, t_s: f64, frame_id: &str) {
        let sec = t_s.floor();
        let nsec = (((t_s - sec) * 1e9).round() as u32).min(999_999_999);
        match self.enc {
            Encoding::Ros1 => {
                self.u32(0);
                self.u32(sec as u32);
                self.u32(nsec);
            }
            Encoding::Cdr => {
                self.i32(sec as i32);
                self.u32(nsec);
            }
        }
        self.string(frame_id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stamp reads back as the double its time's text parses to (issue 20: the bag replay
    /// against the CSV replay of the same data).
    #[test]
    fn stamps_read_as_the_nearest_double() {
        for k in 0..200_000u64 {
            let text = format!("{}.{:02}", k / 100, k % 100);
            let t: f64 = text.parse().expect("number");
            assert_eq!(
                stamp_seconds((k / 100) as i64, (k % 100) as u32 * 10_000_000),
                t,
                "{text}"
            );
            assert_eq!(ns_seconds(k * 10_000_000), t, "{text}");
        }
        assert_ne!(1.0 + 430_000_000.0 * 1e-9, 1.43, "the old rounding");
        // Unix-epoch stamps: within a unit in the last place.
        let t: f64 = "1700000000.123456789".parse().expect("number");
        let s = stamp_seconds(1_700_000_000, 123_456_789);
        assert!((s - t).abs() <= f64::EPSILON * t, "{s} {t}");
        assert_eq!(stamp_seconds(-2, 500_000_000), -1.5);
    }

    #[test]
    fn both_encodings_round_trip_and_cdr_aligns() {
        for enc in [Encoding::Ros1, Encoding::Cdr] {
            let mut o = WireOut::new(enc);
            o.header(1_432_223_153.25, "imu_link");
            o.u8(3);
            o.f64(-9.5);
            o.string("x");
            o.u16(7);
            let mut w = Wire::new(&o.buf, enc).expect("header");
            let (t, f) = w.header().expect("header");
            assert!((t - 1_432_223_153.25).abs() < 1e-6 && f == "imu_link");
            assert_eq!(w.u8(), Ok(3));
            assert_eq!(w.f64(), Ok(-9.5));
            assert_eq!(w.string().as_deref(), Ok("x"));
            assert_eq!(w.u16(), Ok(7));
            assert_eq!(w.u8(), Err(Short));
        }
        // CDR: the f64 after one byte starts 8 bytes after the encapsulation header's end.
        let mut o = WireOut::new(Encoding::Cdr);
        o.u8(1);
        o.f64(2.0);
        assert_eq!(o.buf.len(), 4 + 16);
    }

    #[test]
    fn a_length_past_the_end_is_short_not_a_panic() {
        let buf = [0xff, 0xff, 0xff, 0x7f, 1, 2];
        let mut w = Wire::new(&buf, Encoding::Ros1).expect("ros1 has no header");
        assert_eq!(w.string(), Err(Short));
        assert!(Wire::new(&[0, 9], Encoding::Cdr).is_err());
    }
}
