//! ROS 2 bags in SQLite storage (`.db3`, rosbag2's default before Iron), read with
//! `rusqlite` (SQLite compiled in, the `bundled` feature, so no system library is needed).
//! rosbag2's schema: `topics(id, name, type, serialization_format, ...)` and
//! `messages(id, topic_id, timestamp, data)`, timestamps in ns, data CDR.

use std::collections::HashMap;

use super::wire::Encoding;
use super::{Conn, Container, Msg};
use crate::types::{LogFormat, ReadStats};
use crate::LogError;

pub const MAGIC: &[u8] = b"SQLite format 3\0";

fn bad(e: impl std::fmt::Display) -> LogError {
    LogError::malformed(LogFormat::RosDb3, 0, e.to_string())
}

pub(crate) fn read(bytes: &[u8]) -> Result<(Container, HashMap<u32, usize>), LogError> {
    let mut db = rusqlite::Connection::open_in_memory().map_err(bad)?;
    db.deserialize_read_exact(rusqlite::MAIN_DB, bytes, bytes.len(), true)
        .map_err(bad)?;
    let mut c = Container {
        format: LogFormat::RosDb3,
        conns: Vec::new(),
        msgs: Vec::new(),
        stats: ReadStats::new(bytes.len()),
    };
    let mut ids = HashMap::new();
    {
        let mut q = db
            .prepare("SELECT id, name, type, serialization_format FROM topics")
            .map_err(|e| bad(format!("no rosbag2 topics table: {e}")))?;
        let rows = q
            .query_map([], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, String>(3)?,
                ))
            })
            .map_err(bad)?;
        for row in rows {
            let (id, name, type_name, ser) = row.map_err(bad)?;
            if ser == "cdr" {
                if let Ok(id) = u32::try_from(id) {
                    ids.insert(id, c.conns.len());
                    c.conns.push(Conn {
                        topic: name,
                        type_name,
                        encoding: Encoding::Cdr,
                        definition: String::new(),
                    });
                }
            }
        }
    }
    let mut q = db
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(|e| bad(format!("no rosbag2 messages table: {e}")))?;
    let rows = q
        .query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, i64>(1)?,
                r.get::<_, Vec<u8>>(2)?,
            ))
        })
        .map_err(bad)?;
    for row in rows {
        let (topic_id, t_ns, data) = row.map_err(bad)?;
        c.stats.records += 1;
        if let (Ok(id), Ok(t)) = (u32::try_from(topic_id), u64::try_from(t_ns)) {
            if ids.contains_key(&id) {
                c.msgs.push(Msg {
                    conn_id: id,
                    log_time_ns: t,
                    data,
                });
            }
        }
    }
    c.stats.bytes_in_records = bytes.len() as u64;
    Ok((c, ids))
}
