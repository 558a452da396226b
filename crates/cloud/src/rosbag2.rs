//! ROS 2 bags in SQLite storage (`.db3`: what `ros2 bag record` writes by default through
//! Humble), read with rusqlite (the SQLite library itself, bundled).
//!
//! rosbag2's schema: a `topics` table (`id`, `name`, `type`, `serialization_format`) and a
//! `messages` table (`id`, `topic_id`, `timestamp` ns, `data`: the CDR message). Messages are
//! read in `id` order, the order rosbag2 stored them; a message compressed alone (`ros2 bag
//! record --compression-mode message --compression-format zstd`) is decompressed, to at most
//! [`crate::recording::MAX_CHUNK_RATIO`] times its size. A bag folder (`metadata.yaml` beside
//! `*_0.db3`, `*_1.db3`, …) is read file after file ([`crate::recording::read_recording`]).
//! The database is opened from memory, read-only.

use crate::recording::MAX_CHUNK_RATIO;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::ops::ControlFlow;

/// The first bytes of every SQLite 3 database.
pub const MAGIC: &[u8] = b"SQLite format 3\0";

/// The first bytes of a zstd frame.
const ZSTD_MAGIC: [u8; 4] = [0x28, 0xb5, 0x2f, 0xfd];

/// A topic of a rosbag2 database.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic {
    /// Its name.
    pub name: String,
    /// Its type, ROS 2 style (`sensor_msgs/msg/PointCloud2`).
    pub type_name: String,
    /// Its serialization (`cdr`).
    pub serialization: String,
}

/// Calls `f` with every message of the rosbag2 SQLite database in `bytes`, in stored order: its
/// topic, its data (the serialized message) and its timestamp, ns; stops where `f` breaks.
pub fn for_each_message(
    bytes: &[u8],
    mut f: impl FnMut(&Topic, &[u8], u64) -> ControlFlow<()>,
) -> Result<(), String> {
    let sql = |e: rusqlite::Error| format!("SQLite cannot read it ({e})");
    let mut db = rusqlite::Connection::open_in_memory().map_err(sql)?;
    db.deserialize_read_exact(rusqlite::MAIN_DB, bytes, bytes.len(), true)
        .map_err(sql)?;
    let mut topics: BTreeMap<i64, Topic> = BTreeMap::new();
    {
        let mut st = db
            .prepare("SELECT id, name, type, serialization_format FROM topics")
            .map_err(|e| schema_error("topics", e))?;
        let rows = st
            .query_map([], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    Topic {
                        name: r.get(1)?,
                        type_name: r.get(2)?,
                        serialization: r.get(3)?,
                    },
                ))
            })
            .map_err(sql)?;
        for row in rows {
            let (id, t) = row.map_err(|e| format!("a row of its topics table: {e}"))?;
            topics.insert(id, t);
        }
    }
    let mut st = db
        .prepare("SELECT id, topic_id, timestamp, data FROM messages ORDER BY id")
        .map_err(|e| schema_error("messages", e))?;
    let mut rows = st.query([]).map_err(sql)?;
    while let Some(row) = rows.next().map_err(sql)? {
        let bad = |e: rusqlite::Error| format!("a row of its messages table: {e}");
        let id: i64 = row.get(0).map_err(bad)?;
        let topic_id: i64 = row.get(1).map_err(bad)?;
        let stamp: i64 = row.get(2).map_err(bad)?;
        let data = row
            .get_ref(3)
            .map_err(bad)?
            .as_blob()
            .map_err(|e| format!("message {id}: its data is not a blob ({e})"))?;
        let topic = topics.get(&topic_id).ok_or_else(|| {
            format!("message {id} is on topic {topic_id}, which its topics table lacks")
        })?;
        let data: Cow<'_, [u8]> = if data.starts_with(&ZSTD_MAGIC) {
            Cow::Owned(unzstd(data).map_err(|e| format!("message {id}: {e}"))?)
        } else {
            Cow::Borrowed(data)
        };
        if f(topic, &data, u64::try_from(stamp).unwrap_or(0)).is_break() {
            break;
        }
    }
    Ok(())
}

/// A query of rosbag2's `table` that SQLite refused: a damaged file, or a database that is not
/// rosbag2's.
fn schema_error(table: &str, e: rusqlite::Error) -> String {
    use rusqlite::ErrorCode::{DatabaseCorrupt, NotADatabase};
    match e.sqlite_error_code() {
        Some(DatabaseCorrupt | NotADatabase) => format!("SQLite cannot read it ({e})"),
        _ => format!("it has no rosbag2 {table} table ({e})"),
    }
}

/// A zstd frame, decompressed to at most [`MAX_CHUNK_RATIO`] times its size (plus 1 MiB).
fn unzstd(data: &[u8]) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let limit = (data.len() as u64)
        .saturating_mul(MAX_CHUNK_RATIO)
        .saturating_add(1 << 20);
    let mut out = Vec::new();
    zstd::stream::read::Decoder::new(data)
        .and_then(|d| d.take(limit + 1).read_to_end(&mut out))
        .map_err(|e| format!("its zstd compression does not decode ({e})"))?;
    if out.len() as u64 > limit {
        return Err(format!(
            "it decompresses to more than {MAX_CHUNK_RATIO}× its {} bytes",
            data.len()
        ));
    }
    Ok(out)
}

/// Writes a rosbag2 SQLite database holding `messages` (topic, type, CDR data, timestamp ns),
/// with rosbag2's schema: for tests, fuzz seeds and examples.
pub fn write_db3_bytes(messages: &[(&str, &str, &[u8], u64)]) -> Result<Vec<u8>, String> {
    let sql = |e: rusqlite::Error| e.to_string();
    let mut db = rusqlite::Connection::open_in_memory().map_err(sql)?;
    db.execute_batch(
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
         INSERT INTO schema VALUES (3, 'humble');
         CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL, metadata TEXT NOT NULL);
         CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
             serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
         CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
             timestamp INTEGER NOT NULL, data BLOB NOT NULL);
         CREATE INDEX timestamp_idx ON messages (timestamp ASC);",
    )
    .map_err(sql)?;
    let mut ids: Vec<&str> = Vec::new();
    for (topic, type_name, data, stamp) in messages {
        let id = match ids.iter().position(|t| t == topic) {
            Some(k) => k + 1,
            None => {
                ids.push(topic);
                db.execute(
                    "INSERT INTO topics VALUES (?1, ?2, ?3, 'cdr', '')",
                    rusqlite::params![ids.len() as i64, topic, type_name],
                )
                .map_err(sql)?;
                ids.len()
            }
        };
        db.execute(
            "INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
            rusqlite::params![id as i64, *stamp as i64, data],
        )
        .map_err(sql)?;
    }
    let data = db.serialize(rusqlite::MAIN_DB).map_err(sql)?;
    Ok(data.to_vec())
}
