//! u-blox UBX binary GNSS: NAV-PVT epochs through the `ublox` crate's streaming parser.
//!
//! * Position: latitude, longitude, height above the ellipsoid; std from hAcc (north and east)
//!   and vAcc (down).
//! * Velocity: the NED velocity, with sAcc as the std of every component.
//! * Fix: fixType, raised to DGPS / RTK float / RTK fixed by the carrier and differential flags;
//!   a solution without gnssFixOK counts as no fix (the filter rejects it).
//! * Time: the device's iTOW (GPS time of week, ms) plus `time_offset_s`; a jump back of more than
//!   half a week is the week rollover and adds a week. With host time: the reception of the
//!   frame less `latency_s`.
//!
//! * Heading (moving-base / dual-antenna receivers): NAV-RELPOSNED version 1 (64 bytes, F9P),
//!   relPosHeading with accHeading as its std, valid only with gnssFixOK, relPosValid,
//!   relPosHeadingValid and a carrier solution (float or fixed); attached to the NAV-PVT epoch
//!   of the same iTOW. Once a RELPOSNED has been seen, a NAV-PVT waits for its epoch's
//!   RELPOSNED (or NAV-EOE, or the next epoch) before it is given out; until then nothing waits.
//!
//! Other UBX messages are counted and ignored. Bytes between frames and frames whose checksum
//! fails are counted as corrupt; nothing panics on bad input.

use crate::config::GnssTime;
use crate::serial::{Counters, RxTime, StreamDecoder};
use nalgebra::Vector3;
use navfuse_core::units::DEG;
use navfuse_core::{GnssFix, GnssHeading, GnssSample, HeadingOf, Sample, VelAxes};
use std::collections::VecDeque;
use std::sync::atomic::Ordering::Relaxed;
use ublox::nav_pvt::common::NavPvtFlags;
use ublox::nav_pvt::proto23::NavPvtRef;
use ublox::proto23::PacketRef;
use ublox::proto23::Proto23;
use ublox::{GnssFixType, Parser, UbxPacket};

const WEEK_S: f64 = 7.0 * 86_400.0;
const SYNC: [u8; 2] = [0xB5, 0x62];
/// Sync, class, id, 2 length bytes.
const HEADER: usize = 6;
const CHECKSUM: usize = 2;
/// Longest payload accepted; a longer length field is a false sync (NAV-PVT is 92 bytes).
pub const MAX_PAYLOAD: usize = 1024;

/// NAV-PVT `flags` bits 6-7 (carrier solution: 1 float, 2 fixed).
const CARR_SOLN_SHIFT: u8 = 6;
/// NAV-PVT `flags` bit 1 (differential corrections applied).
const DIFF_SOLN: u8 = 0x02;

/// UBX class NAV and the ids read here besides NAV-PVT.
const NAV: u8 = 0x01;
const NAV_RELPOSNED: u8 = 0x3C;
const NAV_EOE: u8 = 0x61;
/// NAV-RELPOSNED version 1 (u-blox F9 and later): 64 bytes.
const RELPOSNED_V1_LEN: usize = 64;

/// The heading of one NAV-RELPOSNED (version 1) payload, with its iTOW (ms); `None` for
/// another version or length (version 0, 40 bytes, carries no heading).
///
/// Decoded by hand: the `ublox` crate 0.10 has only version 0 under the protocol-23 parser
/// the NAV-PVT path uses; its version-1 type (protocol 27) has no relPosHeadingValid bit, and
/// its carrier-solution accessor panics on the reserved value 3, which corrupt or future
/// frames can carry. Offsets and scales from the u-blox F9 interface description.
pub fn relposned_heading(payload: &[u8]) -> Option<(u32, GnssHeading)> {
    if payload.len() != RELPOSNED_V1_LEN || payload[0] != 0x01 {
        return None;
    }
    let u32_at =
        |i: usize| u32::from_le_bytes([payload[i], payload[i + 1], payload[i + 2], payload[i + 3]]);
    let itow = u32_at(4);
    let heading_deg = f64::from(u32_at(24) as i32) * 1e-5;
    let acc_deg = f64::from(u32_at(52)) * 1e-5;
    let flags = u32_at(60);
    let fix_ok = flags & 0x1 != 0;
    let rel_pos_valid = flags & 0x4 != 0;
    // carrSoln: 0 none, 1 float, 2 fixed (3 reserved: not a solution).
    let carrier = (flags >> 3) & 0x3;
    let heading_valid = flags & 0x100 != 0;
    Some((
        itow,
        GnssHeading {
            heading_rad: navfuse_core::wgs84::wrap_pi(heading_deg * DEG),
            std_rad: (acc_deg > 0.0).then_some(acc_deg * DEG),
            valid: fix_ok && rel_pos_valid && heading_valid && matches!(carrier, 1 | 2),
            of: HeadingOf::Baseline,
        },
    ))
}

/// The 8-bit Fletcher checksum of UBX over class, id, length and payload.
pub fn checksum(data: &[u8]) -> [u8; 2] {
    let (mut a, mut b) = (0u8, 0u8);
    for &x in data {
        a = a.wrapping_add(x);
        b = b.wrapping_add(a);
    }
    [a, b]
}

/// A complete UBX frame (sync, header, payload, checksum); used by tests and benchmarks.
pub fn frame(class: u8, id: u8, payload: &[u8]) -> Vec<u8> {
    let len = payload.len() as u16;
    let mut f = SYNC.to_vec();
    f.extend_from_slice(&[class, id]);
    f.extend_from_slice(&len.to_le_bytes());
    f.extend_from_slice(payload);
    let ck = checksum(&f[2..]);
    f.extend_from_slice(&ck);
    f
}

/// NAV-PVT payload -> epoch, with the week count.
struct PvtTime {
    time: GnssTime,
    week: f64,
    last_tow_s: Option<f64>,
}

impl PvtTime {
    fn epoch(&mut self, p: &NavPvtRef<'_>, rx: RxTime) -> GnssSample {
        let tow = f64::from(p.itow()) * 1e-3;
        if let Some(last) = self.last_tow_s {
            if tow < last - WEEK_S / 2.0 {
                self.week += WEEK_S;
            }
        }
        self.last_tow_s = Some(tow);
        let raw = p.flags_raw();
        let fix_type = if !p.flags().contains(NavPvtFlags::GPS_FIX_OK) {
            0
        } else {
            match p.fix_type() {
                GnssFixType::NoFix => 0,
                GnssFixType::DeadReckoningOnly => 1,
                GnssFixType::Fix2D => 2,
                GnssFixType::Fix3D => match raw >> CARR_SOLN_SHIFT {
                    2 => 8,
                    1 => 7,
                    _ if raw & DIFF_SOLN != 0 => 6,
                    _ => 3,
                },
                GnssFixType::GPSPlusDeadReckoning => 4,
                GnssFixType::TimeOnlyFix => 5,
                _ => 0,
            }
        };
        let (h, v, s) = (
            p.horizontal_accuracy(),
            p.vertical_accuracy(),
            p.speed_accuracy(),
        );
        GnssSample {
            t_s: match self.time {
                GnssTime::Device { time_offset_s } => tow + self.week + time_offset_s,
                GnssTime::Host { latency_s } => crate::host_time::stamp_once(rx, latency_s),
            },
            lat_rad: p.latitude() * DEG,
            lon_rad: p.longitude() * DEG,
            height_m: p.height_above_ellipsoid(),
            pos_std_m: (h > 0.0 && v > 0.0).then(|| Vector3::new(h, h, v)),
            vel_n_mps: Some(Vector3::new(p.vel_north(), p.vel_east(), p.vel_down())),
            vel_std_mps: (s > 0.0).then(|| Vector3::new(s, s, s)),
            vel_axes: VelAxes::Ned,
            fix: GnssFix {
                fix_type: Some(fix_type),
                num_sats: Some(p.num_satellites()),
                hdop: None,
            },
            heading: None,
        }
    }
}

/// UBX bytes -> GNSS epochs. Frames are found and checksummed here (so junk and bad frames are
/// counted exactly, and a bad frame moves the search on by one byte); each good frame's payload
/// is decoded by the `ublox` crate.
pub struct UbxDecoder {
    buf: Vec<u8>,
    parser: Parser<ublox::FixedBuffer<{ MAX_PAYLOAD + HEADER + CHECKSUM }>, Proto23>,
    time: PvtTime,
    /// Good frames of other message types.
    pub ignored: u64,
    /// The receiver sends NAV-RELPOSNED: NAV-PVT epochs wait for their heading.
    relpos_seen: bool,
    /// A NAV-PVT epoch (its iTOW, ms) waiting for its RELPOSNED, and the last RELPOSNED
    /// heading that came before its NAV-PVT.
    waiting: Option<(u32, GnssSample)>,
    early: Option<(u32, GnssHeading)>,
}

impl UbxDecoder {
    /// Device time: iTOW + `time_offset_s`.
    pub fn new(time_offset_s: f64) -> Self {
        Self::with_time(GnssTime::Device { time_offset_s })
    }

    pub fn with_time(time: GnssTime) -> Self {
        UbxDecoder {
            buf: Vec::with_capacity(2 * (MAX_PAYLOAD + HEADER + CHECKSUM)),
            parser: ublox::ParserBuilder::new()
                .with_protocol::<Proto23>()
                .with_fixed_buffer(),
            time: PvtTime {
                time,
                week: 0.0,
                last_tow_s: None,
            },
            ignored: 0,
            relpos_seen: false,
            waiting: None,
            early: None,
        }
    }

    /// Give out the epoch waiting for its heading, if any.
    fn flush(&mut self, c: &Counters, out: &mut VecDeque<Sample>) {
        if let Some((_, g)) = self.waiting.take() {
            c.samples.fetch_add(1, Relaxed);
            out.push_back(Sample::Gnss(g));
        }
    }

    /// A NAV-RELPOSNED frame's payload: the heading of the waiting epoch of the same iTOW, or
    /// kept for the NAV-PVT still to come.
    fn relposned(&mut self, payload: &[u8], c: &Counters, out: &mut VecDeque<Sample>) {
        let Some((itow, h)) = relposned_heading(payload) else {
            self.ignored += 1;
            return;
        };
        self.relpos_seen = true;
        match &mut self.waiting {
            Some((t, g)) if *t == itow => {
                g.heading = Some(h);
                self.flush(c, out);
            }
            _ => {
                self.flush(c, out);
                self.early = Some((itow, h));
            }
        }
    }

    /// One checked frame -> at most one sample.
    fn decode(&mut self, f: &[u8], rx: RxTime, c: &Counters, out: &mut VecDeque<Sample>) {
        match (f[2], f[3]) {
            (NAV, NAV_RELPOSNED) => return self.relposned(&f[HEADER..f.len() - CHECKSUM], c, out),
            (NAV, NAV_EOE) => self.flush(c, out),
            _ => {}
        }
        let mut epoch = None;
        {
            let Self {
                parser,
                time,
                ignored,
                ..
            } = self;
            let mut it = parser.consume_ubx(f);
            match it.next() {
                Some(Ok(UbxPacket::Proto23(PacketRef::NavPvt(p)))) => {
                    epoch = Some((p.itow(), time.epoch(&p, rx)));
                }
                Some(Ok(_)) => *ignored += 1,
                // Checksum good but the crate refuses the payload (a wrong length for its type).
                Some(Err(_)) | None => {
                    c.bad_lines.fetch_add(1, Relaxed);
                    c.corrupt_bytes.fetch_add(f.len() as u64, Relaxed);
                }
            }
            // The frame was whole: nothing may stay behind for the next one.
            while it.next().is_some() {}
        }
        if let Some((itow, mut g)) = epoch {
            self.flush(c, out);
            match self.early.take() {
                Some((t, h)) if t == itow => g.heading = Some(h),
                _ if self.relpos_seen => {
                    self.waiting = Some((itow, g));
                    return;
                }
                _ => {}
            }
            c.samples.fetch_add(1, Relaxed);
            out.push_back(Sample::Gnss(g));
        }
    }
}

impl StreamDecoder for UbxDecoder {
    fn feed(&mut self, bytes: &[u8], rx: RxTime, c: &Counters, out: &mut VecDeque<Sample>) {
        self.buf.extend_from_slice(bytes);
        let mut pos = 0;
        let mut junk = 0u64;
        while pos < self.buf.len() {
            let rest = &self.buf[pos..];
            if rest[0] != SYNC[0] || rest.get(1).is_some_and(|&b| b != SYNC[1]) {
                junk += 1;
                pos += 1;
                continue;
            }
            if rest.len() < HEADER {
                break;
            }
            let len = usize::from(u16::from_le_bytes([rest[4], rest[5]]));
            if len > MAX_PAYLOAD {
                junk += 1;
                pos += 1;
                continue;
            }
            let n = HEADER + len + CHECKSUM;
            if rest.len() < n {
                // A damaged header can claim a long frame and hold back the good frames
                // behind it until that many bytes arrive: when a whole, checksummed frame
                // already starts later in the buffer, this candidate is junk.
                if good_frame_after(rest) {
                    c.lines.fetch_add(1, Relaxed);
                    c.bad_lines.fetch_add(1, Relaxed);
                    junk += 1;
                    pos += 1;
                    continue;
                }
                break;
            }
            c.lines.fetch_add(1, Relaxed);
            if checksum(&rest[2..HEADER + len]) != [rest[n - 2], rest[n - 1]] {
                c.bad_lines.fetch_add(1, Relaxed);
                junk += 1;
                pos += 1;
                continue;
            }
            let f = rest[..n].to_vec();
            self.decode(&f, rx, c, out);
            pos += n;
        }
        c.corrupt_bytes.fetch_add(junk, Relaxed);
        self.buf.drain(..pos);
    }

    fn reset(&mut self, c: &Counters) {
        c.corrupt_bytes.fetch_add(self.buf.len() as u64, Relaxed);
        self.buf.clear();
        // A reconnect: the epoch waiting for its heading will not get it.
        self.early = None;
        self.waiting = None;
    }
}

/// Whether a complete frame with a good checksum starts somewhere after the first byte.
fn good_frame_after(buf: &[u8]) -> bool {
    (1..buf.len().saturating_sub(HEADER - 1)).any(|i| {
        let r = &buf[i..];
        if r[..2] != SYNC {
            return false;
        }
        let len = usize::from(u16::from_le_bytes([r[4], r[5]]));
        let n = HEADER + len + CHECKSUM;
        len <= MAX_PAYLOAD && r.len() >= n && checksum(&r[2..HEADER + len]) == [r[n - 2], r[n - 1]]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pvt(itow_ms: u32) -> Vec<u8> {
        let mut p = vec![0u8; 92];
        p[0..4].copy_from_slice(&itow_ms.to_le_bytes());
        p[20] = 3; // 3D
        p[21] = 0x01 | (2 << CARR_SOLN_SHIFT); // gnssFixOK, RTK fixed
        p[23] = 17;
        p[28..32].copy_from_slice(&473_769_243i32.to_le_bytes());
        p[40..44].copy_from_slice(&20u32.to_le_bytes()); // hAcc 2 cm
        p[44..48].copy_from_slice(&30u32.to_le_bytes());
        frame(0x01, 0x07, &p)
    }

    #[test]
    fn frames_split_anywhere_junk_and_week_rollover() {
        let c = Counters::default();
        let mut d = UbxDecoder::new(10.0);
        let mut out = VecDeque::new();
        let mut bytes = vec![0xB5, 0x00, 0x62];
        bytes.extend(pvt(WEEK_S as u32 * 1000 - 500));
        // A frame of another kind (NAV-CLOCK, 20 bytes) is ignored, not corrupt.
        bytes.extend(frame(0x01, 0x22, &[0u8; 20]));
        bytes.extend(pvt(500));
        for chunk in bytes.chunks(7) {
            d.feed(chunk, RxTime::at(0.0), &c, &mut out);
        }
        let t: Vec<f64> = out.iter().map(Sample::t_s).collect();
        assert_eq!(t.len(), 2);
        assert!((t[0] - (WEEK_S - 0.5 + 10.0)).abs() < 1e-9, "{t:?}");
        assert!((t[1] - (WEEK_S + 0.5 + 10.0)).abs() < 1e-9, "{t:?}");
        let Some(Sample::Gnss(g)) = out.front() else {
            panic!("no epoch");
        };
        assert_eq!(g.fix.fix_type, Some(8));
        assert_eq!(g.fix.num_sats, Some(17));
        assert_eq!(g.pos_std_m, Some(Vector3::new(0.02, 0.02, 0.03)));
        assert!((g.lat_rad / DEG - 47.3769243).abs() < 1e-12);
        assert_eq!(d.ignored, 1);
        assert_eq!(c.corrupt_bytes.load(Relaxed), 3);
        assert_eq!(c.bad_lines.load(Relaxed), 0);
    }

    #[test]
    fn host_time_is_the_frame_reception_less_latency() {
        let c = Counters::default();
        let mut d = UbxDecoder::with_time(GnssTime::Host { latency_s: 0.05 });
        let mut out = VecDeque::new();
        let f = pvt(123_000);
        let (a, b) = f.split_at(40);
        d.feed(a, RxTime::at(7.0), &c, &mut out);
        assert!(out.is_empty());
        // The read that completes the frame stamps it.
        d.feed(b, RxTime::at(7.25), &c, &mut out);
        let t = out.front().map(Sample::t_s).expect("epoch");
        assert!((t - 7.2).abs() < 1e-12, "{t}");
    }

    /// A NAV-RELPOSNED version 1 payload: heading (deg), its accuracy (deg) and flags.
    fn relposned(itow_ms: u32, heading_deg: f64, acc_deg: f64, flags: u32) -> Vec<u8> {
        let mut p = vec![0u8; RELPOSNED_V1_LEN];
        p[0] = 1;
        p[4..8].copy_from_slice(&itow_ms.to_le_bytes());
        p[20..24].copy_from_slice(&120i32.to_le_bytes()); // 1.2 m baseline
        p[24..28].copy_from_slice(&((heading_deg * 1e5).round() as i32).to_le_bytes());
        p[52..56].copy_from_slice(&((acc_deg * 1e5).round() as u32).to_le_bytes());
        p[60..64].copy_from_slice(&flags.to_le_bytes());
        frame(NAV, NAV_RELPOSNED, &p)
    }

    /// gnssFixOK, relPosValid, carrier solution `carr`, relPosHeadingValid.
    fn flags(carr: u32, heading_valid: bool) -> u32 {
        0x1 | 0x4 | (carr << 3) | if heading_valid { 0x100 } else { 0 }
    }

    fn epochs(bytes: &[u8], chunk: usize) -> (Vec<GnssSample>, UbxDecoder, Counters) {
        let c = Counters::default();
        let mut d = UbxDecoder::new(0.0);
        let mut out = VecDeque::new();
        for part in bytes.chunks(chunk) {
            d.feed(part, RxTime::at(0.0), &c, &mut out);
        }
        let g = out
            .into_iter()
            .map(|s| match s {
                Sample::Gnss(g) => g,
                other => panic!("{other:?}"),
            })
            .collect();
        (g, d, c)
    }

    /// Issue 24: NAV-RELPOSNED frames written here, after or before their NAV-PVT, split
    /// anywhere: each epoch gets its own heading, with accHeading as the std, valid only with
    /// relPosValid, relPosHeadingValid and a float or fixed carrier solution.
    #[test]
    fn issue_24_relposned_heading_joins_its_epoch() {
        // 0: before the first RELPOSNED nothing waits: this epoch goes out without heading.
        let mut bytes = pvt(0);
        bytes.extend(relposned(0, 10.0, 0.25, flags(2, true)));
        // 1: PVT then RELPOSNED, RTK fixed, 359.5 deg (wrapped to -0.5).
        bytes.extend(pvt(1000));
        bytes.extend(relposned(1000, 359.5, 0.25, flags(2, true)));
        // 2: RELPOSNED first, float.
        bytes.extend(relposned(2000, 90.0, 0.8, flags(1, true)));
        bytes.extend(pvt(2000));
        // 3: heading not valid; 4: no carrier solution; 5: the reserved carrier value.
        bytes.extend(pvt(3000));
        bytes.extend(relposned(3000, 45.0, 0.3, flags(2, false)));
        bytes.extend(pvt(4000));
        bytes.extend(relposned(4000, 45.0, 0.3, flags(0, true)));
        bytes.extend(pvt(5000));
        bytes.extend(relposned(5000, 45.0, 0.3, flags(3, true)));
        // 6: no RELPOSNED for this epoch: given out at the end of the epoch, without heading.
        bytes.extend(pvt(6000));
        bytes.extend(frame(NAV, NAV_EOE, &6000u32.to_le_bytes()));
        // 7: a version-0 RELPOSNED (40 bytes) has no heading: ignored; then the next PVT.
        bytes.extend(pvt(7000));
        bytes.extend(frame(NAV, NAV_RELPOSNED, &[0u8; 40]));
        bytes.extend(pvt(8000));
        bytes.extend(relposned(8000, -170.0, 0.0, flags(2, true)));
        for chunk in [1, 5, 64, 4096] {
            let (g, d, c) = epochs(&bytes, chunk);
            let t: Vec<f64> = g.iter().map(|g| g.t_s).collect();
            assert_eq!(
                t,
                [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0],
                "chunk {chunk}"
            );
            assert_eq!(g[0].heading, None);
            let h: Vec<Option<GnssHeading>> = g[1..].iter().map(|g| g.heading).collect();
            let h1 = h[0].expect("heading 1");
            assert!(
                (h1.heading_rad / DEG + 0.5).abs() < 1e-9 && h1.valid,
                "{h1:?}"
            );
            assert!((h1.std_rad.expect("std") / DEG - 0.25).abs() < 1e-12);
            assert_eq!(h1.of, HeadingOf::Baseline);
            let h2 = h[1].expect("heading 2");
            assert!(
                (h2.heading_rad / DEG - 90.0).abs() < 1e-9 && h2.valid,
                "{h2:?}"
            );
            assert!((h2.std_rad.expect("std") / DEG - 0.8).abs() < 1e-12);
            for k in [2, 3, 4] {
                assert!(
                    !h[k].expect("heading, flagged").valid,
                    "epoch {}: {:?}",
                    k + 1,
                    h[k]
                );
            }
            assert_eq!(h[5], None);
            assert_eq!(h[6], None);
            let h8 = h[7].expect("heading 8");
            assert!((h8.heading_rad / DEG + 170.0).abs() < 1e-9 && h8.std_rad.is_none());
            assert_eq!(d.ignored, 2, "NAV-EOE and the version-0 frame");
            assert_eq!(c.bad_lines.load(Relaxed), 0);
            assert_eq!(c.samples.load(Relaxed), 9);
        }
    }

    /// Without RELPOSNED from the receiver an epoch is given out at once, as before.
    #[test]
    fn issue_24_without_relposned_nothing_waits() {
        let c = Counters::default();
        let mut d = UbxDecoder::new(0.0);
        let mut out = VecDeque::new();
        d.feed(&pvt(1000), RxTime::at(0.0), &c, &mut out);
        assert_eq!(out.len(), 1);
    }
}
