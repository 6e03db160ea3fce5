//! ROS 1 bag v2.0 framing, from the format's specification (ros.org wiki "Bags/Format/2.0").
//!
//! Written here rather than with the `rosbag` crate (0.6, the one maintained crate for this
//! format): it only opens a file path through a memory map (this crate reads from memory, for
//! `read_bytes` and the fuzz tests), and it slices its data at the header's `index_pos`
//! without a check, which panics on a cut file or on a bag whose recording was not closed
//! (`index_pos` past the end, or 0). The format is small enough to frame here with every
//! length checked, the way the other readers of this crate frame their records:
//!
//! * the file starts with `#ROSBAG V2.0\n`;
//! * then records, each `u32 header_len, header, u32 data_len, data`, the header a list of
//!   `u32 len, name=value` fields with `op` the record type: 0x03 bag header, 0x05 chunk
//!   (`compression` none / bz2 / lz4, `size` uncompressed; its data holds connection and
//!   message records), 0x07 connection (`conn` id, `topic`; data = the connection header with
//!   `type`), 0x02 message data (`conn`, `time`), 0x04 index data, 0x06 chunk info.
//!
//! The whole file is scanned in order, chunks decompressed as met, so an unindexed bag (a
//! recording that was killed) reads as well as a closed one; the index records are not needed.
//! bz2 chunks are decoded by the `bzip2` crate, lz4 ones (roslz4 writes the LZ4 frame format)
//! by `lz4_flex`.

use std::collections::HashMap;
use std::io::Read;

use super::{Conn, Container, Msg};
use crate::types::{LogFormat, ReadStats, SkipReason};

pub const MAGIC: &[u8] = b"#ROSBAG V2.0\n";

/// Largest decompressed chunk accepted (bytes); rosbag writes 768 KiB chunks by default.
const MAX_CHUNK_BYTES: u64 = 512 << 20;

const OP_MSG_DATA: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_CHUNK: u8 = 0x05;
const OP_CONNECTION: u8 = 0x07;

/// One record: its header fields and its data.
struct Record<'a> {
    fields: Vec<(&'a str, &'a [u8])>,
    data: &'a [u8],
    len: usize,
}

impl<'a> Record<'a> {
    fn field(&self, name: &str) -> Option<&'a [u8]> {
        self.fields
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
    }
    fn op(&self) -> Option<u8> {
        self.field("op").and_then(|v| v.first().copied())
    }
    fn u32(&self, name: &str) -> Option<u32> {
        let v = self.field(name)?;
        Some(u32::from_le_bytes(v.try_into().ok()?))
    }
}

enum Frame<'a> {
    Record(Record<'a>),
    /// The buffer ends inside a record.
    Cut,
    /// A record whose header does not parse.
    Bad,
}

fn le_u32(b: &[u8], at: usize) -> Option<usize> {
    let s = b.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize)
}

/// The record starting at `buf[0]`.
fn record(buf: &[u8]) -> Frame<'_> {
    let Some(hlen) = le_u32(buf, 0) else {
        return Frame::Cut;
    };
    let Some(header) = buf.get(4..4 + hlen) else {
        return Frame::Cut;
    };
    let Some(dlen) = le_u32(buf, 4 + hlen) else {
        return Frame::Cut;
    };
    let start = 8 + hlen;
    let Some(data) = buf.get(start..start + dlen) else {
        return Frame::Cut;
    };
    let mut fields = Vec::new();
    let mut p = 0;
    while p < header.len() {
        let Some(flen) = le_u32(header, p) else {
            return Frame::Bad;
        };
        let Some(f) = header.get(p + 4..p + 4 + flen) else {
            return Frame::Bad;
        };
        let Some(eq) = f.iter().position(|&c| c == b'=') else {
            return Frame::Bad;
        };
        let Ok(name) = std::str::from_utf8(&f[..eq]) else {
            return Frame::Bad;
        };
        fields.push((name, &f[eq + 1..]));
        p += 4 + flen;
    }
    Frame::Record(Record {
        fields,
        data,
        len: start + dlen,
    })
}

/// The `name=value` fields of a connection header (the data of a connection record).
fn connection_fields(data: &[u8]) -> HashMap<String, String> {
    let mut m = HashMap::new();
    let mut p = 0;
    while let Some(flen) = le_u32(data, p) {
        let Some(f) = data.get(p + 4..p + 4 + flen) else {
            break;
        };
        if let Some(eq) = f.iter().position(|&c| c == b'=') {
            m.insert(
                String::from_utf8_lossy(&f[..eq]).into_owned(),
                String::from_utf8_lossy(&f[eq + 1..]).into_owned(),
            );
        }
        p += 4 + flen;
    }
    m
}

fn decompress(kind: &[u8], data: &[u8], size: u64) -> Result<Vec<u8>, String> {
    if size > MAX_CHUNK_BYTES {
        return Err(format!("chunk of {size} bytes, over the limit"));
    }
    let mut out = Vec::with_capacity(size as usize);
    let r = match kind {
        b"none" => {
            out.extend_from_slice(data);
            Ok(out.len())
        }
        b"bz2" => bzip2::read::BzDecoder::new(data)
            .take(size + 1)
            .read_to_end(&mut out),
        b"lz4" => lz4_flex::frame::FrameDecoder::new(data)
            .take(size + 1)
            .read_to_end(&mut out),
        other => {
            return Err(format!(
                "unknown compression {:?}",
                String::from_utf8_lossy(other)
            ))
        }
    };
    match r {
        Ok(n) if n as u64 == size => Ok(out),
        Ok(n) => Err(format!(
            "chunk decompresses to {n} bytes, its header says {size}"
        )),
        Err(e) => Err(e.to_string()),
    }
}

/// Connection and message records of one buffer (a chunk's data, or the file's record
/// section for an uncompressed layout), appended to `c`.
fn scan(buf: &[u8], base: u64, in_chunk: bool, c: &mut Container, ids: &mut HashMap<u32, usize>) {
    let mut p = 0usize;
    while p < buf.len() {
        let rec = match record(&buf[p..]) {
            Frame::Record(r) => r,
            Frame::Cut => {
                let n = (buf.len() - p) as u64;
                if in_chunk {
                    c.stats
                        .skip(SkipReason::Malformed, 1, 0, Some(base + p as u64));
                } else {
                    c.stats.truncated = true;
                    c.stats
                        .skip(SkipReason::Truncated, 1, n, Some(base + p as u64));
                }
                return;
            }
            Frame::Bad => {
                // Lengths framed it but the header is garbage: nothing after it can be trusted.
                let n = (buf.len() - p) as u64;
                c.stats.skip(
                    SkipReason::Malformed,
                    1,
                    if in_chunk { 0 } else { n },
                    Some(base + p as u64),
                );
                return;
            }
        };
        let at = base + p as u64;
        let len = rec.len;
        p += len;
        let ok = match rec.op() {
            Some(OP_CONNECTION) => match rec.u32("conn") {
                Some(id) => {
                    let f = connection_fields(rec.data);
                    let topic = rec
                        .field("topic")
                        .map(|t| String::from_utf8_lossy(t).into_owned())
                        .or_else(|| f.get("topic").cloned())
                        .unwrap_or_default();
                    let type_name = f.get("type").cloned().unwrap_or_default();
                    if let std::collections::hash_map::Entry::Vacant(e) = ids.entry(id) {
                        e.insert(c.conns.len());
                        c.conns.push(Conn {
                            topic,
                            type_name,
                            encoding: super::wire::Encoding::Ros1,
                            definition: f.get("message_definition").cloned().unwrap_or_default(),
                        });
                    }
                    true
                }
                None => false,
            },
            Some(OP_MSG_DATA) => match (rec.u32("conn"), rec.field("time")) {
                (Some(id), Some(t)) if t.len() == 8 => {
                    let sec = u32::from_le_bytes([t[0], t[1], t[2], t[3]]) as u64;
                    let nsec = u32::from_le_bytes([t[4], t[5], t[6], t[7]]) as u64;
                    c.msgs.push(Msg {
                        conn_id: id,
                        log_time_ns: sec * 1_000_000_000 + nsec,
                        data: rec.data.to_vec(),
                    });
                    true
                }
                _ => false,
            },
            Some(OP_CHUNK) if !in_chunk => {
                let size = rec.u32("size").map(u64::from);
                match (rec.field("compression"), size) {
                    (Some(kind), Some(size)) => match decompress(kind, rec.data, size) {
                        Ok(inner) => {
                            // Offsets inside a chunk are not file offsets: report the chunk's.
                            scan(&inner, at, true, c, ids);
                            true
                        }
                        Err(_) => false,
                    },
                    _ => false,
                }
            }
            Some(_) => true,
            None => false,
        };
        if !in_chunk {
            if ok {
                c.stats.bytes_in_records += len as u64;
                c.stats.records += 1;
            } else {
                c.stats.skip(SkipReason::Malformed, 1, len as u64, Some(at));
            }
        } else if !ok {
            c.stats.skip(SkipReason::Malformed, 1, 0, Some(at));
        }
    }
}

/// Every connection and message of a ROS 1 bag held in memory. Messages of a connection
/// whose record never appears keep their id, and are counted as unused by the caller.
pub(crate) fn read(bytes: &[u8]) -> (Container, HashMap<u32, usize>) {
    let mut c = Container {
        format: LogFormat::RosBag1,
        conns: Vec::new(),
        msgs: Vec::new(),
        stats: ReadStats::new(bytes.len()),
    };
    let mut ids = HashMap::new();
    c.stats.bytes_in_records += MAGIC.len() as u64;
    // The bag header record is checked like any other; its index fields are not needed.
    if let Frame::Record(r) = record(&bytes[MAGIC.len().min(bytes.len())..]) {
        if r.op() != Some(OP_BAG_HEADER) {
            c.stats
                .skip(SkipReason::Malformed, 0, 0, Some(MAGIC.len() as u64));
        }
    }
    scan(
        &bytes[MAGIC.len().min(bytes.len())..],
        MAGIC.len() as u64,
        false,
        &mut c,
        &mut ids,
    );
    (c, ids)
}

/// Encoding of a ROS 1 bag (uncompressed or bz2 chunks), for tests and converters.
pub mod write {
    use std::io::Write;

    /// How chunks are compressed.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Chunks {
        None,
        Bz2,
        Lz4,
    }

    fn field(out: &mut Vec<u8>, name: &str, value: &[u8]) {
        out.extend_from_slice(&((name.len() + 1 + value.len()) as u32).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.push(b'=');
        out.extend_from_slice(value);
    }

    fn record(out: &mut Vec<u8>, fields: &[(&str, &[u8])], data: &[u8]) {
        let mut h = Vec::new();
        for (n, v) in fields {
            field(&mut h, n, v);
        }
        out.extend_from_slice(&(h.len() as u32).to_le_bytes());
        out.extend_from_slice(&h);
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
    }

    /// A bag being written: connections by topic and type, messages in order; chunks of about
    /// `chunk_bytes`, compressed as `chunks` says. The index section is not written (readers
    /// that need it, such as `rosbag info`, can rebuild it with `rosbag reindex`).
    pub struct BagWriter {
        out: Vec<u8>,
        chunk: Vec<u8>,
        conns: Vec<(String, String)>,
        chunks: Chunks,
        chunk_bytes: usize,
    }

    impl BagWriter {
        pub fn new(chunks: Chunks) -> Self {
            let mut out = super::MAGIC.to_vec();
            let mut h = Vec::new();
            field(&mut h, "op", &[super::OP_BAG_HEADER]);
            field(&mut h, "index_pos", &0u64.to_le_bytes());
            field(&mut h, "conn_count", &0u32.to_le_bytes());
            field(&mut h, "chunk_count", &0u32.to_le_bytes());
            // The bag header record is padded to 4096 bytes in all.
            let pad = 4096 - 8 - h.len();
            out.extend_from_slice(&(h.len() as u32).to_le_bytes());
            out.extend_from_slice(&h);
            out.extend_from_slice(&(pad as u32).to_le_bytes());
            out.extend(std::iter::repeat_n(b' ', pad));
            Self {
                out,
                chunk: Vec::new(),
                conns: Vec::new(),
                chunks,
                chunk_bytes: 64 << 10,
            }
        }

        /// Add message `data` (ROS 1 serialised) on `topic` of `type_name`, received at `t_s`.
        pub fn message(&mut self, topic: &str, type_name: &str, t_s: f64, data: &[u8]) {
            let id = match self.conns.iter().position(|(t, _)| t == topic) {
                Some(i) => i as u32,
                None => {
                    self.conns.push((topic.to_string(), type_name.to_string()));
                    let id = (self.conns.len() - 1) as u32;
                    let mut c = Vec::new();
                    field(&mut c, "topic", topic.as_bytes());
                    field(&mut c, "type", type_name.as_bytes());
                    field(&mut c, "md5sum", b"*");
                    field(&mut c, "message_definition", b"");
                    record(
                        &mut self.chunk,
                        &[
                            ("op", &[super::OP_CONNECTION]),
                            ("conn", &id.to_le_bytes()),
                            ("topic", topic.as_bytes()),
                        ],
                        &c,
                    );
                    id
                }
            };
            let sec = t_s.floor();
            let nsec = ((t_s - sec) * 1e9).round().min(999_999_999.0) as u32;
            let mut time = (sec as u32).to_le_bytes().to_vec();
            time.extend_from_slice(&nsec.to_le_bytes());
            record(
                &mut self.chunk,
                &[
                    ("op", &[super::OP_MSG_DATA]),
                    ("conn", &id.to_le_bytes()),
                    ("time", &time),
                ],
                data,
            );
            if self.chunk.len() >= self.chunk_bytes {
                self.flush();
            }
        }

        fn flush(&mut self) {
            if self.chunk.is_empty() {
                return;
            }
            let size = (self.chunk.len() as u32).to_le_bytes();
            // Writing into a Vec cannot fail.
            let (kind, data): (&[u8], Vec<u8>) = match self.chunks {
                Chunks::Bz2 => {
                    let mut e =
                        bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::default());
                    let _ = e.write_all(&self.chunk);
                    (b"bz2", e.finish().unwrap_or_default())
                }
                Chunks::Lz4 => {
                    let mut e = lz4_flex::frame::FrameEncoder::new(Vec::new());
                    let _ = e.write_all(&self.chunk);
                    (b"lz4", e.finish().unwrap_or_default())
                }
                Chunks::None => (b"none", self.chunk.clone()),
            };
            record(
                &mut self.out,
                &[
                    ("op", &[super::OP_CHUNK]),
                    ("compression", kind),
                    ("size", &size),
                ],
                &data,
            );
            self.chunk.clear();
        }

        pub fn finish(mut self) -> Vec<u8> {
            self.flush();
            self.out
        }
    }
}
