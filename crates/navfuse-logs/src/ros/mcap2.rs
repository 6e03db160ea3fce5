//! ROS 2 bags in MCAP storage, read with the `mcap` crate's message stream (chunks
//! decompressed by it, lz4 and zstd). Channels whose message encoding is `cdr` are decoded;
//! their schema name is the ROS type (`sensor_msgs/msg/Imu`).

use std::collections::HashMap;

use super::wire::Encoding;
use super::{Conn, Container, Msg};
use crate::types::{LogFormat, ReadStats, SkipReason};

pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";

pub(crate) fn read(bytes: &[u8]) -> (Container, HashMap<u32, usize>) {
    let mut c = Container {
        format: LogFormat::RosMcap,
        conns: Vec::new(),
        msgs: Vec::new(),
        stats: ReadStats::new(bytes.len()),
    };
    let mut ids: HashMap<u32, usize> = HashMap::new();
    let stream = match mcap::MessageStream::new(bytes) {
        Ok(s) => s,
        Err(_) => {
            c.stats.truncated = true;
            c.stats
                .skip(SkipReason::Truncated, 1, bytes.len() as u64, Some(0));
            return (c, ids);
        }
    };
    let mut last_ok = true;
    for m in stream {
        match m {
            Ok(m) => {
                let id = u32::from(m.channel.id);
                if let std::collections::hash_map::Entry::Vacant(e) = ids.entry(id) {
                    if m.channel.message_encoding == "cdr" {
                        e.insert(c.conns.len());
                        c.conns.push(Conn {
                            topic: m.channel.topic.clone(),
                            type_name: m
                                .channel
                                .schema
                                .as_ref()
                                .map(|s| s.name.clone())
                                .unwrap_or_default(),
                            encoding: Encoding::Cdr,
                            definition: m
                                .channel
                                .schema
                                .as_ref()
                                .map(|s| String::from_utf8_lossy(&s.data).into_owned())
                                .unwrap_or_default(),
                        });
                    }
                }
                if ids.contains_key(&id) {
                    c.msgs.push(Msg {
                        conn_id: id,
                        log_time_ns: m.log_time,
                        data: m.data.into_owned(),
                    });
                }
                c.stats.records += 1;
            }
            Err(e) => {
                // The stream stops at the first damage: a cut file ends it early.
                last_ok = false;
                let cut = matches!(
                    e,
                    mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc
                );
                if cut {
                    c.stats.truncated = true;
                    c.stats.skip(SkipReason::Truncated, 1, 0, None);
                } else {
                    c.stats.skip(SkipReason::Malformed, 1, 0, None);
                }
                break;
            }
        }
    }
    // The mcap stream does not say how many bytes it framed: count the whole file as framed
    // when it read to the end, else as skipped after the messages it gave.
    if last_ok {
        c.stats.bytes_in_records = bytes.len() as u64;
    }
    (c, ids)
}
