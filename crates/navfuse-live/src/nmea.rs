//! NMEA 0183 GNSS: GGA position, RMC or VTG speed and course (horizontal NED velocity), GST
//! position std, GSA fix mode and DOP, and HDT/THS true heading when present, assembled into
//! one [`GnssSample`] per epoch.
//!
//! * Time: NMEA carries UTC time of day only. With device time an epoch's `t_s` is the seconds
//!   of day of its GGA (or RMC/GST) time plus `time_offset_s`; a jump back of more than 12 h is
//!   taken as the midnight rollover and adds a day. With host time it is the reception of the
//!   epoch's first sentence less `latency_s` (the time of day still groups the sentences).
//! * Fix quality: GGA's quality, satellites and HDOP; a GSA fix mode of 2-D or none lowers the
//!   fix type to 2 or 0 (GGA says only "GPS fix", which would pass as 3-D), and GSA's HDOP
//!   stands in when GGA has none. GSA carries no time: it belongs to the epoch being assembled,
//!   or, arriving after an epoch was released, is that epoch's late sentence (receivers send it
//!   after GGA), and later epochs wait for it. PDOP has no field in the sample and is not used.
//! * Height: GGA altitude (above mean sea level) plus the geoid separation, i.e. ellipsoidal.
//! * Velocity: north/east from speed over ground and true course, a horizontal-only velocity
//!   ([`VelAxes::Horizontal`]): NMEA has no vertical velocity, and none is made up (the filter
//!   updates north and east only, with the config's `gnss.vel_std_mps`, since NMEA carries no
//!   velocity std either).
//! * Position std: GST's latitude, longitude and altitude std when the receiver sends GST.
//! * Heading: HDT (true heading) or THS (true heading with a mode: only `A`, autonomous, is
//!   valid) of a dual-antenna receiver, without time like GSA, so of the epoch being
//!   assembled; NMEA gives no std (the config's `[gnss.heading] heading_std_deg` is used).
//! * Epoch completion: an epoch is released as soon as it holds the sentence kinds the previous
//!   epoch held (so after the first epoch there is no extra second of latency), or when a
//!   sentence of a later time arrives.

use crate::config::GnssTime;
use crate::serial::{LineDecoder, RxTime};
use nalgebra::Vector3;
use navfuse_core::units::DEG;
use navfuse_core::{GnssFix, GnssHeading, GnssSample, HeadingOf, Sample, VelAxes};
use nmea::sentences::gsa::GsaMode2;
use nmea::sentences::FixType;
use nmea::ParseResult;

/// Knots to metres per second (exact by definition of the international knot).
pub const KNOT_MPS: f64 = 1852.0 / 3600.0;

const DAY_S: f64 = 86_400.0;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Kinds {
    gga: bool,
    vel: bool,
    gst: bool,
    gsa: bool,
    /// A true heading (HDT or THS).
    hdg: bool,
}

/// A sentence as the epoch assembly sees it: one the `nmea` crate parsed, or a heading
/// decoded here. (Lives on the stack for one call: the size difference costs nothing.)
#[allow(clippy::large_enum_variant)]
enum Item {
    Nmea(ParseResult),
    Heading(Option<GnssHeading>),
}

#[derive(Clone, Copy, Debug, Default)]
struct Pending {
    tod_s: f64,
    kinds: Kinds,
    lat_deg: f64,
    lon_deg: f64,
    height_m: f64,
    fix: GnssFix,
    valid: bool,
    vel_n: Option<Vector3<f64>>,
    pos_std: Option<Vector3<f64>>,
    /// The best GSA fix mode of the epoch: 1 none, 2 2-D, 3 3-D.
    gsa_mode: Option<u8>,
    gsa_hdop: Option<f64>,
    heading: Option<GnssHeading>,
    /// Host time when the epoch's first sentence was received (s).
    rx_s: f64,
}

/// Sentences -> GNSS epochs.
#[derive(Debug)]
pub struct NmeaDecoder {
    time: GnssTime,
    /// Reception of the sentence being decoded (host time, s).
    rx_s: f64,
    pending: Option<Pending>,
    expect: Option<Kinds>,
    day: f64,
    last_tod: Option<f64>,
    ready: Option<GnssSample>,
    /// Well-formed sentences of kinds not used here (GSV, GSA, TXT...).
    pub ignored: u64,
}

impl NmeaDecoder {
    /// Device time: UTC seconds of day + `time_offset_s`.
    pub fn new(time_offset_s: f64) -> Self {
        Self::with_time(GnssTime::Device { time_offset_s })
    }

    pub fn with_time(time: GnssTime) -> Self {
        NmeaDecoder {
            time,
            rx_s: f64::NAN,
            pending: None,
            expect: None,
            day: 0.0,
            last_tod: None,
            ready: None,
            ignored: 0,
        }
    }

    /// Close the pending epoch (at end of stream).
    pub fn flush(&mut self) -> Option<GnssSample> {
        self.pending.take().and_then(|p| self.finish(p))
    }

    fn finish(&mut self, p: Pending) -> Option<GnssSample> {
        if !(p.kinds.gga && p.valid) {
            return None;
        }
        self.expect = Some(p.kinds);
        if let Some(last) = self.last_tod {
            if p.tod_s < last - DAY_S / 2.0 {
                self.day += DAY_S;
            }
        }
        self.last_tod = Some(p.tod_s);
        let mut fix = p.fix;
        // GGA's "GPS fix" (3) is only as good as GSA's mode says.
        fix.fix_type = match (fix.fix_type, p.gsa_mode) {
            (f, None) => f,
            (Some(f), Some(m)) if m >= 3 => Some(f),
            (Some(f), Some(2)) => Some(f.min(2)),
            (None, Some(m)) if m >= 2 => Some(m),
            (_, Some(_)) => Some(0),
        };
        fix.hdop = fix.hdop.or(p.gsa_hdop);
        Some(GnssSample {
            t_s: match self.time {
                GnssTime::Device { time_offset_s } => p.tod_s + self.day + time_offset_s,
                GnssTime::Host { latency_s } => p.rx_s - latency_s,
            },
            lat_rad: p.lat_deg * DEG,
            lon_rad: p.lon_deg * DEG,
            height_m: p.height_m,
            pos_std_m: p.pos_std,
            vel_n_mps: p.vel_n,
            vel_std_mps: None,
            vel_axes: VelAxes::Horizontal,
            fix,
            heading: p.heading,
        })
    }

    /// The epoch for `tod`: a different time closes the pending one first (one begun by a
    /// sentence without time takes the first time that comes).
    fn epoch(&mut self, tod: Option<f64>) -> &mut Pending {
        if let (Some(t), Some(p)) = (tod, &self.pending) {
            if !p.tod_s.is_nan() && p.tod_s != t {
                let old = self.pending.take().expect("checked");
                if let Some(g) = self.finish(old) {
                    self.ready = Some(g);
                }
            }
        }
        let rx_s = self.rx_s;
        self.pending.get_or_insert_with(|| Pending {
            tod_s: tod.unwrap_or(f64::NAN),
            rx_s,
            ..Pending::default()
        })
    }

    /// Feed one parsed sentence; returns an epoch when one is complete.
    pub fn sentence(&mut self, s: ParseResult) -> Option<GnssSample> {
        self.item(Item::Nmea(s))
    }

    /// A true heading (HDT, or THS decoded here); `None` for an empty heading field.
    pub fn heading(&mut self, h: Option<GnssHeading>) -> Option<GnssSample> {
        self.item(Item::Heading(h))
    }

    /// One sentence into its epoch (or, late, into what later epochs wait for); returns an
    /// epoch when one is complete.
    fn item(&mut self, s: Item) -> Option<GnssSample> {
        let Some((t, kind)) = s.time_and_kind() else {
            self.ignored += 1;
            return None;
        };
        let late = self.pending.is_none()
            && match t {
                Some(_) => t == self.last_tod,
                // Without a time: after a released epoch, before the next one's sentences.
                None => self.last_tod.is_some(),
            };
        if late {
            // A sentence of an epoch already released: the receiver sends this kind too, so
            // wait for it from the next epoch on.
            if let Some(e) = &mut self.expect {
                e.gga |= kind.gga;
                e.vel |= kind.vel;
                e.gst |= kind.gst;
                e.gsa |= kind.gsa;
                e.hdg |= kind.hdg;
            }
            return None;
        }
        let p = self.epoch(t);
        if p.tod_s.is_nan() {
            p.tod_s = t.unwrap_or(f64::NAN);
        }
        p.take(s);
        if let Some(g) = self.ready.take() {
            return Some(g);
        }
        let complete = match (&self.pending, self.expect) {
            (Some(p), Some(k)) => {
                (p.kinds.gga || !k.gga)
                    && (p.kinds.vel || !k.vel)
                    && (p.kinds.gst || !k.gst)
                    && (p.kinds.gsa || !k.gsa)
                    && (p.kinds.hdg || !k.hdg)
            }
            _ => false,
        };
        if complete {
            return self.flush();
        }
        None
    }
}

impl Item {
    /// The sentence's UTC time of day (s), when it has one, and its kind; `None` for a
    /// sentence not used here.
    fn time_and_kind(&self) -> Option<(Option<f64>, Kinds)> {
        let tod = |t: Option<chrono::NaiveTime>| {
            t.map(|t| {
                use chrono::Timelike;
                f64::from(t.num_seconds_from_midnight()) + f64::from(t.nanosecond()) * 1e-9
            })
        };
        Some(match self {
            Item::Nmea(ParseResult::GGA(g)) => (
                tod(g.fix_time),
                Kinds {
                    gga: true,
                    ..Kinds::default()
                },
            ),
            Item::Nmea(ParseResult::RMC(r)) => (
                tod(r.fix_time),
                Kinds {
                    vel: true,
                    ..Kinds::default()
                },
            ),
            Item::Nmea(ParseResult::VTG(_)) => (
                None,
                Kinds {
                    vel: true,
                    ..Kinds::default()
                },
            ),
            Item::Nmea(ParseResult::GST(g)) => (
                tod(g.time),
                Kinds {
                    gst: true,
                    ..Kinds::default()
                },
            ),
            Item::Nmea(ParseResult::GSA(_)) => (
                None,
                Kinds {
                    gsa: true,
                    ..Kinds::default()
                },
            ),
            // HDT and THS carry no time: they belong to the epoch being assembled, like GSA.
            Item::Nmea(ParseResult::HDT(_)) | Item::Heading(_) => (
                None,
                Kinds {
                    hdg: true,
                    ..Kinds::default()
                },
            ),
            _ => return None,
        })
    }
}

impl Pending {
    /// Take what a sentence of this epoch says.
    fn take(&mut self, s: Item) {
        let p = self;
        match s {
            Item::Nmea(ParseResult::GGA(g)) => {
                p.kinds.gga = true;
                p.valid = g.fix_type.is_some_and(|f| f.is_valid())
                    && g.latitude.is_some()
                    && g.longitude.is_some()
                    && g.fix_time.is_some();
                p.lat_deg = g.latitude.unwrap_or(f64::NAN);
                p.lon_deg = g.longitude.unwrap_or(f64::NAN);
                p.height_m = g.altitude.map_or(f64::NAN, f64::from)
                    + g.geoid_separation.map_or(0.0, f64::from);
                p.valid &= p.height_m.is_finite();
                p.fix = GnssFix {
                    fix_type: g.fix_type.map(fix_code),
                    num_sats: g.fix_satellites.map(|n| n.min(255) as u8),
                    hdop: g.hdop.map(f64::from),
                };
            }
            Item::Nmea(ParseResult::RMC(r)) => {
                if let (Some(sog), Some(cog)) = (r.speed_over_ground, r.true_course) {
                    p.kinds.vel = true;
                    p.vel_n = Some(velocity(sog, cog));
                }
            }
            Item::Nmea(ParseResult::VTG(v)) => {
                if let (Some(sog), Some(cog)) = (v.speed_over_ground, v.true_course) {
                    p.kinds.vel = true;
                    p.vel_n = Some(velocity(sog, cog));
                }
            }
            Item::Nmea(ParseResult::GST(g)) => {
                if let (Some(n), Some(e), Some(d)) = (g.lat_sd, g.long_sd, g.alt_sd) {
                    p.kinds.gst = true;
                    p.pos_std = Some(Vector3::new(f64::from(n), f64::from(e), f64::from(d)));
                }
            }
            Item::Nmea(ParseResult::GSA(g)) => {
                p.kinds.gsa = true;
                let mode = match g.mode2 {
                    GsaMode2::NoFix => 1,
                    GsaMode2::Fix2D => 2,
                    GsaMode2::Fix3D => 3,
                };
                // One GSA per constellation on multi-GNSS receivers: the best one speaks for
                // the solution.
                p.gsa_mode = Some(p.gsa_mode.map_or(mode, |m| m.max(mode)));
                p.gsa_hdop = p.gsa_hdop.or(g.hdop.map(f64::from));
            }
            Item::Nmea(ParseResult::HDT(h)) => {
                p.kinds.hdg = true;
                p.heading = h.heading.map(|d| true_heading(f64::from(d), true));
            }
            Item::Heading(h) => {
                p.kinds.hdg = true;
                p.heading = h;
            }
            _ => {}
        }
    }
}

/// North and east velocity from speed over ground and true course; the down component is not
/// measured (0, and the epoch says [`VelAxes::Horizontal`]).
fn velocity(sog_kn: f32, cog_deg: f32) -> Vector3<f64> {
    let v = f64::from(sog_kn) * KNOT_MPS;
    let c = f64::from(cog_deg) * DEG;
    Vector3::new(v * c.cos(), v * c.sin(), 0.0)
}

/// A receiver's true heading (deg) as the sample's heading: of the antenna baseline (a
/// receiver with its own heading offset configured reports the vehicle's: then
/// `[gnss.heading] baseline_yaw_deg` is 0). NMEA gives no std: the config's fallback is used.
fn true_heading(deg: f64, valid: bool) -> GnssHeading {
    GnssHeading {
        heading_rad: navfuse_core::wgs84::wrap_pi(deg * DEG),
        std_rad: None,
        valid: valid && deg.is_finite(),
        of: HeadingOf::Baseline,
    }
}

/// THS (true heading and status), which the `nmea` crate 0.8 does not parse:
/// `$--THS,x.x,a*hh` with the heading in degrees and a mode indicator (A autonomous,
/// E estimated / dead reckoning, M manual, S simulator, V not valid); only A counts as a
/// measured heading. `None` when the line is not a THS sentence; `Err` for a bad checksum or
/// a malformed one. Written by hand for that reason, checksum included.
fn parse_ths(line: &str) -> Option<Result<Option<GnssHeading>, ()>> {
    let body = line.strip_prefix('$')?;
    if body.get(2..6) != Some("THS,") {
        return None;
    }
    let Some((data, cs)) = body.split_once('*') else {
        return Some(Err(()));
    };
    let sum = data.bytes().fold(0u8, |a, b| a ^ b);
    if u8::from_str_radix(cs.trim(), 16).ok() != Some(sum) {
        return Some(Err(()));
    }
    let mut f = data[6..].split(',');
    let (Some(h), Some(mode), None) = (f.next(), f.next(), f.next()) else {
        return Some(Err(()));
    };
    if h.is_empty() {
        return Some(Ok(None));
    }
    let Ok(deg) = h.parse::<f64>() else {
        return Some(Err(()));
    };
    if !(0.0..=360.0).contains(&deg) {
        return Some(Err(()));
    }
    Some(Ok(Some(true_heading(deg, mode == "A"))))
}

/// GGA quality -> the sample's fix scale (see `GnssFix::fix_type`).
fn fix_code(f: FixType) -> u8 {
    match f {
        FixType::Invalid => 0,
        FixType::Estimated => 1,
        FixType::DGps => 6,
        FixType::FloatRtk => 7,
        FixType::Rtk => 8,
        _ => 3,
    }
}

impl LineDecoder for NmeaDecoder {
    fn decode(&mut self, line: &str, rx: RxTime) -> Result<Option<Sample>, ()> {
        self.rx_s = rx.by_s;
        let line = line.trim();
        if line.is_empty() {
            return Ok(None);
        }
        if let Some(ths) = parse_ths(line) {
            return Ok(self.heading(ths?).map(Sample::Gnss));
        }
        match nmea::parse_str(line) {
            Ok(s) => Ok(self.sentence(s).map(Sample::Gnss)),
            Err(nmea::Error::Unsupported(_)) | Err(nmea::Error::DisabledSentence) => {
                self.ignored += 1;
                Ok(None)
            }
            Err(_) => Err(()),
        }
    }

    fn start(&self) -> u8 {
        b'$'
    }

    fn finish(&mut self) -> Option<Sample> {
        self.flush().map(Sample::Gnss)
    }
}

/// Append the `*hh` checksum and CRLF to a sentence body starting with `$` (tests, simulators).
pub fn with_checksum(body: &str) -> String {
    let cs = body.bytes().skip(1).fold(0u8, |a, b| a ^ b);
    format!("{body}*{cs:02X}\r\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(d: &mut NmeaDecoder, body: &str) -> Option<GnssSample> {
        feed_at(d, body, 0.0)
    }

    fn feed_at(d: &mut NmeaDecoder, body: &str, rx_s: f64) -> Option<GnssSample> {
        let s = with_checksum(body);
        d.decode(&s, RxTime::at(rx_s))
            .expect("parses")
            .map(|s| match s {
                Sample::Gnss(g) => g,
                _ => panic!("not gnss"),
            })
    }

    #[test]
    fn epochs_assemble_and_release_without_waiting_after_the_first() {
        let mut d = NmeaDecoder::new(-3600.0);
        let gga = |t: &str| {
            format!("$GPGGA,{t},3724.0000000,N,12206.0000000,W,1,10,0.9,31.000,M,0.0,M,,")
        };
        let rmc =
            |t: &str| format!("$GPRMC,{t},A,3724.0000000,N,12206.0000000,W,10.0,90.0,010125,,,A");
        let gst = |t: &str| format!("$GPGST,{t},1.0,1.5,1.5,0.0,1.5,1.5,3.0");
        assert!(feed(&mut d, &gga("010000.00")).is_none());
        assert!(feed(&mut d, &rmc("010000.00")).is_none());
        assert!(feed(&mut d, &gst("010000.00")).is_none());
        // The first epoch closes on the next epoch's first sentence.
        let g0 = feed(&mut d, &gga("010001.00")).expect("epoch 0");
        assert_eq!(g0.t_s, 0.0);
        assert!((g0.lat_rad / DEG - 37.4).abs() < 1e-12);
        assert!((g0.lon_rad / DEG + 122.1).abs() < 1e-12);
        let v = g0.vel_n_mps.expect("vel");
        assert!(v.x.abs() < 1e-9 && (v.y - 10.0 * KNOT_MPS).abs() < 1e-9);
        assert_eq!(g0.vel_axes, VelAxes::Horizontal);
        assert_eq!(g0.pos_std_m, Some(Vector3::new(1.5, 1.5, 3.0)));
        assert!(feed(&mut d, &rmc("010001.00")).is_none());
        // Later epochs close as soon as their kinds are complete.
        assert_eq!(feed(&mut d, &gst("010001.00")).map(|g| g.t_s), Some(1.0));
        assert!(d.decode("$GPGGA,bad*00", RxTime::at(0.0)).is_err());
        // A receiver that sends RMC after GST: the late RMC teaches the decoder to wait for it.
        let mut d = NmeaDecoder::new(0.0);
        for t in ["000000.00", "000001.00"] {
            feed(&mut d, &gga(t));
            feed(&mut d, &gst(t));
            feed(&mut d, &rmc(t));
        }
        feed(&mut d, &gga("000002.00"));
        assert!(feed(&mut d, &gst("000002.00")).is_none());
        let g = feed(&mut d, &rmc("000002.00")).expect("complete with velocity");
        assert_eq!(g.t_s, 2.0);
        assert!(g.vel_n_mps.is_some());
    }

    fn gga(t: &str) -> String {
        format!("$GPGGA,{t},3724.0000000,N,12206.0000000,W,1,10,0.9,31.000,M,0.0,M,,")
    }
    fn rmc(t: &str) -> String {
        format!("$GPRMC,{t},A,3724.0000000,N,12206.0000000,W,10.0,90.0,010125,,,A")
    }

    /// Issue 25, item 11: speed and course over ground (RMC or VTG) measure north and east
    /// only; the epoch says so instead of claiming a down velocity of 0.
    #[test]
    fn issue_25_rmc_and_vtg_give_a_horizontal_only_velocity() {
        let vtg = "$GPVTG,45.0,T,,M,10.0,N,18.5,K,A";
        let mut d = NmeaDecoder::new(0.0);
        let mut out = Vec::new();
        for body in [gga("000000.00"), rmc("000000.00"), gga("000001.00")] {
            out.extend(feed(&mut d, &body));
        }
        out.extend(feed(&mut d, &rmc("000001.00")));
        out.extend(feed(&mut d, &gga("000002.00")));
        out.extend(feed(&mut d, vtg));
        assert_eq!(out.len(), 3);
        let last = out[2];
        for g in &out {
            assert_eq!(g.vel_axes, VelAxes::Horizontal, "{g:?}");
            assert_eq!(g.vel_ned_mps(), None);
            assert_eq!(g.vel_std_mps, None);
        }
        let v = last.vel_n_mps.expect("VTG velocity");
        let h = 10.0 * KNOT_MPS / std::f64::consts::SQRT_2;
        assert!((v.x - h).abs() < 1e-6 && (v.y - h).abs() < 1e-6, "{v:?}");
        let (speed, _) = last.measured_speed(&Vector3::repeat(0.1)).expect("speed");
        assert!((speed - 10.0 * KNOT_MPS).abs() < 1e-6);
    }

    /// GSA follows GGA (as receivers send it) and carries the fix mode: a 2-D fix or none must
    /// not pass as the 3-D fix GGA's quality 1 would be taken for.
    #[test]
    fn gsa_fix_mode_and_hdop_reach_the_fix() {
        let gsa =
            |mode: u8, hdop: &str| format!("$GPGSA,A,{mode},03,07,11,19,,,,,,,,,2.5,{hdop},2.0");
        let mut d = NmeaDecoder::new(0.0);
        let mut out = Vec::new();
        for (k, mode) in [3u8, 3, 2, 1, 3].iter().enumerate() {
            let t = format!("00000{k}.00");
            for body in [gga(&t), gsa(*mode, "1.8"), rmc(&t)] {
                out.extend(feed(&mut d, &body));
            }
        }
        out.extend(d.flush());
        let fix: Vec<Option<u8>> = out.iter().map(|g| g.fix.fix_type).collect();
        assert_eq!(fix, [Some(3), Some(3), Some(2), Some(0), Some(3)]);
        // GGA's HDOP wins; GSA's stands in when GGA has none.
        // (NMEA numbers come as f32.)
        assert!(out.iter().all(|g| g.fix.hdop == Some(f64::from(0.9f32))));
        assert_eq!(d.ignored, 0);
        let mut d = NmeaDecoder::new(0.0);
        let no_hdop = |t: &str| format!("$GPGGA,{t},3724.0,N,12206.0,W,1,10,,31.0,M,0.0,M,,");
        feed(&mut d, &no_hdop("000000.00"));
        feed(&mut d, &gsa(3, "1.8"));
        let g = feed(&mut d, &no_hdop("000001.00")).expect("epoch 0");
        assert_eq!(g.fix.hdop, Some(f64::from(1.8f32)));
        // The quality gate of the filter sees the 2-D fix as below its minimum of 3.
        let q = navfuse_filter::params::QualityParams::default();
        assert!(fix[2].is_some_and(|f| f < q.min_fix_type));
    }

    /// An epoch released before its GSA (the receiver added it later): the late GSA makes the
    /// next epochs wait for theirs.
    #[test]
    fn a_late_gsa_is_waited_for_from_the_next_epoch_on() {
        let gsa2 = "$GNGSA,A,2,03,07,,,,,,,,,,,3.1,2.2,2.0";
        let mut d = NmeaDecoder::new(0.0);
        feed(&mut d, &gga("000000.00"));
        feed(&mut d, &rmc("000000.00"));
        assert!(feed(&mut d, &gga("000001.00")).is_some());
        // Epoch 1 completes on its RMC (what epoch 0 held); its GSA comes after.
        assert_eq!(
            feed(&mut d, &rmc("000001.00")).map(|g| g.fix.fix_type),
            Some(Some(3))
        );
        assert!(feed(&mut d, gsa2).is_none());
        feed(&mut d, &gga("000002.00"));
        assert!(feed(&mut d, &rmc("000002.00")).is_none(), "waits for GSA");
        let g = feed(&mut d, gsa2).expect("complete with GSA");
        assert_eq!(g.fix.fix_type, Some(2));
    }

    /// Host time: the reception of the epoch's first sentence less the latency, whatever the
    /// time of day says.
    #[test]
    fn host_time_is_the_first_sentence_less_latency() {
        let mut d = NmeaDecoder::with_time(GnssTime::Host { latency_s: 0.12 });
        feed_at(&mut d, &gga("235959.00"), 100.0);
        feed_at(&mut d, &rmc("235959.00"), 100.05);
        let g = feed_at(&mut d, &gga("000000.00"), 101.0).expect("epoch 0");
        assert!((g.t_s - 99.88).abs() < 1e-12, "{}", g.t_s);
        let g = feed_at(&mut d, &rmc("000000.00"), 101.07).expect("epoch 1");
        assert!((g.t_s - 100.88).abs() < 1e-12, "{}", g.t_s);
    }

    /// Issue 24: HDT (through the `nmea` crate) and THS (decoded here) give the epoch they
    /// arrive in its true heading; THS's mode says whether it is valid; a bad checksum or a
    /// malformed THS is a bad line; an empty heading field is an epoch without one.
    #[test]
    fn issue_24_hdt_and_ths_give_the_epoch_a_heading() {
        let mut d = NmeaDecoder::new(0.0);
        let mut epochs = Vec::new();
        let mut push = |g: Option<GnssSample>| epochs.extend(g);
        push(feed(&mut d, &gga("000000.00")));
        push(feed(&mut d, &rmc("000000.00")));
        push(feed(&mut d, "$GPHDT,359.50,T"));
        push(feed(&mut d, &gga("000001.00")));
        push(feed(&mut d, &rmc("000001.00")));
        push(feed(&mut d, "$GNTHS,90.25,A"));
        push(feed(&mut d, &gga("000002.00")));
        push(feed(&mut d, &rmc("000002.00")));
        push(feed(&mut d, "$GNTHS,45.00,V"));
        push(feed(&mut d, &gga("000003.00")));
        push(feed(&mut d, &rmc("000003.00")));
        push(feed(&mut d, "$GNTHS,,V"));
        push(d.flush());
        let t: Vec<f64> = epochs.iter().map(|g| g.t_s).collect();
        assert_eq!(t, [0.0, 1.0, 2.0, 3.0]);
        let h0 = epochs[0].heading.expect("HDT");
        assert!((h0.heading_rad / DEG + 0.5).abs() < 1e-4 && h0.valid && h0.std_rad.is_none());
        assert_eq!(h0.of, HeadingOf::Baseline);
        let h1 = epochs[1].heading.expect("THS");
        assert!(
            (h1.heading_rad / DEG - 90.25).abs() < 1e-9 && h1.valid,
            "{h1:?}"
        );
        let h2 = epochs[2].heading.expect("THS, not valid");
        assert!(!h2.valid && (h2.heading_rad / DEG - 45.0).abs() < 1e-9);
        assert_eq!(epochs[3].heading, None);
        // Bad checksum, malformed fields, out of range: bad lines, never a heading.
        for bad in [
            "$GNTHS,90.25,A*00\r\n".to_string(),
            with_checksum("$GNTHS,abc,A"),
            with_checksum("$GNTHS,90.0"),
            with_checksum("$GNTHS,400.0,A"),
            "$GNTHS,90.25,A".to_string(),
        ] {
            assert!(d.decode(&bad, RxTime::at(0.0)).is_err(), "{bad:?}");
        }
        assert_eq!(parse_ths("$GPGGA,1,2"), None);
    }
}
