//! MAVLink connection strings and the byte links behind them.
//!
//! `udpin:[HOST:]PORT` listens (replies go to the latest sender), `udpout:HOST:PORT` sends to a
//! peer, `tcpin:[HOST:]PORT` accepts one client at a time, `tcpout:HOST:PORT` connects (and
//! reconnects with backoff), `serial:PATH:BAUD` opens a port (and reopens it with backoff). A
//! listening address without a host binds 127.0.0.1: nothing is exposed beyond this machine
//! unless the config names an address.
//!
//! `tlog:PATH` plays a telemetry log (a recording of this source, or any ground station's) as
//! the link: each record's frame arrives with the record's receive stamp as its time of
//! arrival, as fast as the filter takes them, and the link ends at the end of the file. A
//! live run and the replay of its recording therefore differ only in this link.
//!
//! Every read waits at most [`READ_TIMEOUT`], so the caller can send heartbeats and see a stop
//! request. A UDP datagram over `max_datagram_bytes` is dropped whole and counted. Each read
//! carries its arrival time ([`Link::stamp_us`], Unix microseconds as a tlog records it).

use crate::serial::{Counters, Port, Read, READ_TIMEOUT};
use std::io::{Read as _, Write as _};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const LOOPBACK: &str = "127.0.0.1";
const RECONNECT_MIN: Duration = Duration::from_millis(100);
const RECONNECT_MAX: Duration = Duration::from_secs(2);

/// Our HEARTBEAT (source and sink alike): an onboard controller, not an autopilot, so ground
/// stations and autopilots do not take us for a vehicle to control.
pub fn heartbeat() -> mavlink::dialects::ardupilotmega::MavMessage {
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// A wall-clock period: `due` is true at the first call and then once per period.
pub struct Every {
    period: Duration,
    last: Option<Instant>,
}

impl Every {
    pub fn new(period: Duration) -> Self {
        Every { period, last: None }
    }

    pub fn due(&mut self, now: Instant) -> bool {
        let due = self.last.is_none_or(|t| now - t >= self.period);
        if due {
            self.last = Some(now);
        }
        due
    }
}

/// A parsed connection string.
#[derive(Clone, Debug, PartialEq)]
pub enum Address {
    UdpIn(SocketAddr),
    UdpOut(SocketAddr),
    TcpIn(SocketAddr),
    TcpOut(SocketAddr),
    Serial { path: String, baud: u32 },
    Tlog(PathBuf),
}

fn socket(s: &str, default_host: bool) -> Result<SocketAddr, String> {
    let spec = if default_host && !s.contains(':') {
        format!("{LOOPBACK}:{s}")
    } else if let Some(port) = s.strip_prefix(':') {
        format!("{LOOPBACK}:{port}")
    } else {
        s.to_string()
    };
    spec.to_socket_addrs()
        .map_err(|e| format!("{s}: {e}"))?
        .next()
        .ok_or_else(|| format!("{s}: no address"))
}

impl Address {
    /// Parse `udpin:`, `udpout:`, `tcpin:`, `tcpout:`, `serial:` or `tlog:` strings.
    pub fn parse(s: &str) -> Result<Address, String> {
        let (kind, rest) = s.split_once(':').ok_or_else(|| {
            format!("{s}: expected KIND:ADDRESS (udpin, udpout, tcpin, tcpout, serial, tlog)")
        })?;
        match kind {
            "udpin" => Ok(Address::UdpIn(socket(rest, true)?)),
            "udpout" => Ok(Address::UdpOut(socket(rest, false)?)),
            "tcpin" => Ok(Address::TcpIn(socket(rest, true)?)),
            "tcpout" => Ok(Address::TcpOut(socket(rest, false)?)),
            "serial" => {
                let (path, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| format!("{s}: expected serial:PATH:BAUD"))?;
                let baud = baud
                    .parse()
                    .map_err(|_| format!("{s}: baud {baud:?} is not a number"))?;
                Ok(Address::Serial {
                    path: path.to_string(),
                    baud,
                })
            }
            "tlog" if !rest.is_empty() => Ok(Address::Tlog(PathBuf::from(rest))),
            "tlog" => Err(format!("{s}: expected tlog:PATH")),
            _ => Err(format!(
                "{s}: unknown kind {kind:?} (udpin, udpout, tcpin, tcpout, serial, tlog)"
            )),
        }
    }
}

/// A local address to send from that reaches `peer` (loopback for a loopback peer).
fn local_for(peer: &SocketAddr) -> SocketAddr {
    let host = if peer.ip().is_loopback() {
        LOOPBACK
    } else {
        "0.0.0.0"
    };
    SocketAddr::new(host.parse().expect("literal address"), 0)
}

enum Kind {
    Udp {
        sock: UdpSocket,
        peer: Option<SocketAddr>,
        /// udpout: the peer is the configured address; udpin: the latest sender.
        fixed: bool,
    },
    TcpIn {
        listener: TcpListener,
        stream: Option<TcpStream>,
    },
    TcpOut {
        addr: SocketAddr,
        stream: Option<TcpStream>,
        next_try: Instant,
        backoff: Duration,
    },
    Serial(Port),
    /// A telemetry log played back: its bytes and the next record's offset.
    Tlog {
        bytes: Vec<u8>,
        pos: usize,
    },
}

/// One open link.
pub struct Link {
    kind: Kind,
    max_datagram: usize,
    counters: Arc<Counters>,
    dgram: Vec<u8>,
    /// Arrival time of the last read's bytes (Unix us).
    stamp_us: u64,
    ended: bool,
}

/// The host's clock as a tlog stamps a record (Unix us; 0 before 1970).
pub fn unix_now_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

fn timed_out(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::Interrupted
    )
}

impl Link {
    /// A UDP link (`udpin`/`udpout`): datagrams that come while it goes unread overflow the
    /// socket's buffer and are lost.
    pub fn is_udp(&self) -> bool {
        matches!(self.kind, Kind::Udp { .. })
    }

    /// Open (bind, listen or prepare) the link; connecting and serial opening happen lazily.
    pub fn open(
        addr: &Address,
        max_datagram: usize,
        counters: Arc<Counters>,
    ) -> std::io::Result<Link> {
        let kind = match addr {
            Address::UdpIn(a) => {
                let sock = UdpSocket::bind(a)?;
                sock.set_read_timeout(Some(READ_TIMEOUT))?;
                Kind::Udp {
                    sock,
                    peer: None,
                    fixed: false,
                }
            }
            Address::UdpOut(a) => {
                let sock = UdpSocket::bind(local_for(a))?;
                sock.set_read_timeout(Some(READ_TIMEOUT))?;
                Kind::Udp {
                    sock,
                    peer: Some(*a),
                    fixed: true,
                }
            }
            Address::TcpIn(a) => {
                let listener = TcpListener::bind(a)?;
                listener.set_nonblocking(true)?;
                Kind::TcpIn {
                    listener,
                    stream: None,
                }
            }
            Address::TcpOut(a) => Kind::TcpOut {
                addr: *a,
                stream: None,
                next_try: Instant::now(),
                backoff: RECONNECT_MIN,
            },
            Address::Serial { path, baud } => {
                Kind::Serial(Port::new(path, *baud, counters.clone()))
            }
            Address::Tlog(path) => Kind::Tlog {
                bytes: std::fs::read(path)?,
                pos: 0,
            },
        };
        Ok(Link {
            kind,
            max_datagram,
            counters,
            dgram: vec![0; max_datagram + 1],
            stamp_us: 0,
            ended: false,
        })
    }

    /// When the bytes of the last [`Link::recv`] arrived (Unix us): the host clock at the
    /// read, or a played-back record's own stamp.
    pub fn stamp_us(&self) -> u64 {
        self.stamp_us
    }

    /// A played-back log has given all its records (a live link never ends).
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// The bound local address of a network link.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match &self.kind {
            Kind::Udp { sock, .. } => sock.local_addr().ok(),
            Kind::TcpIn { listener, .. } => listener.local_addr().ok(),
            _ => None,
        }
    }

    /// Received bytes go to `out` (appended); waits at most [`READ_TIMEOUT`].
    pub fn recv(&mut self, out: &mut Vec<u8>) -> Read {
        if let Kind::Tlog { bytes, pos } = &mut self.kind {
            let r = next_record(bytes, pos, out, &self.counters);
            match r {
                Some(stamp) => {
                    self.stamp_us = stamp;
                    return Read::Data(out.len());
                }
                None => {
                    self.ended = true;
                    return Read::Closed;
                }
            }
        }
        let r = self.recv_live(out);
        if matches!(r, Read::Data(_)) {
            self.stamp_us = unix_now_us();
        }
        r
    }

    fn recv_live(&mut self, out: &mut Vec<u8>) -> Read {
        let c = &self.counters;
        match &mut self.kind {
            Kind::Udp { sock, peer, fixed } => match sock.recv_from(&mut self.dgram) {
                Ok((n, from)) => {
                    c.bytes.fetch_add(n as u64, Relaxed);
                    if n > self.max_datagram {
                        c.size_dropped.fetch_add(1, Relaxed);
                        return Read::Nothing;
                    }
                    if !*fixed {
                        *peer = Some(from);
                    }
                    out.extend_from_slice(&self.dgram[..n]);
                    Read::Data(n)
                }
                Err(e) if timed_out(&e) => Read::Nothing,
                // ICMP port unreachable from an earlier send shows up here: not fatal for UDP.
                Err(_) => {
                    std::thread::sleep(READ_TIMEOUT);
                    Read::Nothing
                }
            },
            Kind::TcpIn { listener, stream } => {
                if stream.is_none() {
                    match listener.accept() {
                        Ok((s, _)) => {
                            let _ = s.set_nodelay(true);
                            if s.set_read_timeout(Some(READ_TIMEOUT)).is_ok() {
                                *stream = Some(s);
                            }
                        }
                        Err(_) => {
                            std::thread::sleep(READ_TIMEOUT);
                            return Read::Nothing;
                        }
                    }
                }
                read_stream(stream, &mut self.dgram, out, c)
            }
            Kind::TcpOut {
                addr,
                stream,
                next_try,
                backoff,
            } => {
                if stream.is_none() {
                    let now = Instant::now();
                    if now < *next_try {
                        std::thread::sleep((*next_try - now).min(READ_TIMEOUT));
                        return Read::Nothing;
                    }
                    match TcpStream::connect_timeout(addr, READ_TIMEOUT) {
                        Ok(s) if s.set_read_timeout(Some(READ_TIMEOUT)).is_ok() => {
                            let _ = s.set_nodelay(true);
                            *stream = Some(s);
                            *backoff = RECONNECT_MIN;
                        }
                        _ => {
                            c.open_failures.fetch_add(1, Relaxed);
                            *next_try = now + *backoff;
                            *backoff = (*backoff * 2).min(RECONNECT_MAX);
                            return Read::Nothing;
                        }
                    }
                }
                read_stream(stream, &mut self.dgram, out, c)
            }
            Kind::Serial(port) => match port.read(&mut self.dgram) {
                Read::Data(n) => {
                    out.extend_from_slice(&self.dgram[..n]);
                    Read::Data(n)
                }
                r => r,
            },
            Kind::Tlog { .. } => Read::Closed,
        }
    }

    /// Send one frame to the peer (dropped while there is none).
    pub fn send(&mut self, frame: &[u8]) {
        match &mut self.kind {
            Kind::Udp { sock, peer, .. } => {
                if let Some(p) = peer {
                    let _ = sock.send_to(frame, *p);
                }
            }
            Kind::TcpIn { stream, .. } | Kind::TcpOut { stream, .. } => {
                if let Some(s) = stream {
                    if s.write_all(frame).is_err() {
                        *stream = None;
                    }
                }
            }
            Kind::Serial(port) => port.write(frame),
            // A recording does not answer.
            Kind::Tlog { .. } => {}
        }
    }
}

/// The next record of a tlog from `pos`: its frame appended to `out`, its stamp returned;
/// `None` at the end. Bytes that do not start a checked frame after a stamp are skipped one
/// at a time and counted, as the tlog reader does; a frame cut by the end of the file is
/// counted and ends the log.
fn next_record(bytes: &[u8], pos: &mut usize, out: &mut Vec<u8>, c: &Counters) -> Option<u64> {
    const STAMP: usize = 8;
    while *pos + STAMP < bytes.len() {
        let at = *pos;
        let stamp = u64::from_be_bytes(bytes[at..at + STAMP].try_into().ok()?);
        match navfuse_logs::mavmsg::check_frame(&bytes[at + STAMP..]) {
            navfuse_logs::mavmsg::Frame::Good { len, .. } => {
                let frame = &bytes[at + STAMP..at + STAMP + len];
                c.bytes.fetch_add((STAMP + len) as u64, Relaxed);
                out.extend_from_slice(frame);
                *pos = at + STAMP + len;
                return Some(stamp);
            }
            navfuse_logs::mavmsg::Frame::PastEnd => break,
            navfuse_logs::mavmsg::Frame::Bad => {
                c.corrupt_bytes.fetch_add(1, Relaxed);
                *pos += 1;
            }
        }
    }
    let rest = bytes.len().saturating_sub(*pos);
    c.corrupt_bytes.fetch_add(rest as u64, Relaxed);
    *pos = bytes.len();
    None
}

fn read_stream(
    stream: &mut Option<TcpStream>,
    buf: &mut [u8],
    out: &mut Vec<u8>,
    c: &Counters,
) -> Read {
    let Some(s) = stream.as_mut() else {
        return Read::Nothing;
    };
    match s.read(buf) {
        Ok(0) => {
            *stream = None;
            Read::Closed
        }
        Ok(n) => {
            c.bytes.fetch_add(n as u64, Relaxed);
            out.extend_from_slice(&buf[..n]);
            Read::Data(n)
        }
        Err(e) if timed_out(&e) => Read::Nothing,
        Err(_) => {
            *stream = None;
            Read::Closed
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A HEARTBEAT frame (MAVLink 2) as the dialect writes it.
    fn heartbeat_frame(seq: u8) -> Vec<u8> {
        let mut out = Vec::new();
        let header = mavlink::MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: seq,
        };
        mavlink::write_versioned_msg(&mut out, mavlink::MavlinkVersion::V2, header, &heartbeat())
            .expect("frame");
        out
    }

    #[test]
    fn a_played_back_tlog_gives_each_frame_with_its_stamp_and_skips_junk() {
        let (a, b) = (heartbeat_frame(1), heartbeat_frame(2));
        let mut bytes = Vec::new();
        bytes.extend(1_000_u64.to_be_bytes());
        bytes.extend(&a);
        bytes.extend([0x55; 5]); // junk between records
        bytes.extend(2_500_u64.to_be_bytes());
        bytes.extend(&b);
        bytes.extend(3_000_u64.to_be_bytes());
        bytes.extend(&a[..4]); // a record cut by the end of the file
        let c = Counters::default();
        let (mut pos, mut out) = (0, Vec::new());
        assert_eq!(next_record(&bytes, &mut pos, &mut out, &c), Some(1_000));
        assert_eq!(out, a);
        out.clear();
        assert_eq!(next_record(&bytes, &mut pos, &mut out, &c), Some(2_500));
        assert_eq!(out, b);
        out.clear();
        assert_eq!(next_record(&bytes, &mut pos, &mut out, &c), None);
        assert!(out.is_empty());
        assert_eq!(pos, bytes.len());
        assert_eq!(c.corrupt_bytes.load(Relaxed), 5 + 8 + 4);
        assert_eq!(next_record(&bytes, &mut pos, &mut out, &c), None);
    }

    #[test]
    fn connection_strings() {
        assert_eq!(
            Address::parse("udpin:14550"),
            Ok(Address::UdpIn("127.0.0.1:14550".parse().expect("addr")))
        );
        assert_eq!(
            Address::parse("udpin:0.0.0.0:14550"),
            Ok(Address::UdpIn("0.0.0.0:14550".parse().expect("addr")))
        );
        assert_eq!(
            Address::parse("tcpout:127.0.0.1:5760"),
            Ok(Address::TcpOut("127.0.0.1:5760".parse().expect("addr")))
        );
        assert_eq!(
            Address::parse("serial:/dev/ttyACM0:57600"),
            Ok(Address::Serial {
                path: "/dev/ttyACM0".into(),
                baud: 57600
            })
        );
        assert_eq!(
            Address::parse("tlog:flights/a b.tlog"),
            Ok(Address::Tlog(PathBuf::from("flights/a b.tlog")))
        );
        assert!(Address::parse("tlog:").is_err());
        assert!(Address::parse("udp:1").is_err());
        assert!(Address::parse("serial:/dev/x").is_err());
        assert!(Address::parse("udpout:14550").is_err());
    }
}
