//! ROS 1 bags (format 2.0: what `rosbag record` writes, and ROS 1's Kinova driver users record):
//! the records, the chunks (stored, bz2 or lz4), and the connections they carry.
//!
//! Our own reader, about 250 lines, not the `rosbag` crate (0.6.3): that one reads only a path,
//! through an `unsafe` memory map; it slices the file at the header's `index_pos` without a
//! check, so an unindexed bag (a recording cut short, `index_pos` 0) or a corrupt one panics;
//! and it allocates a chunk's claimed size before decompressing it. Here every length is
//! checked against the bytes there are, a chunk is decompressed to at most its claimed size,
//! and a claim past [`crate::recording::MAX_CHUNK_RATIO`] times the compressed size is an
//! error. The chunk section is read in file order (as `rosbag record` wrote it) up to the
//! index, or to the end of an unindexed bag; the index section is not needed.
//!
//! The format: <http://wiki.ros.org/Bags/Format/2.0>. Every record is a header (u32 length,
//! then `name=value` fields, each u32-length-prefixed) and data (u32 length, bytes).

use crate::recording::MAX_CHUNK_RATIO;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::ops::ControlFlow;

/// The first bytes of every bag file of format 2.0.
pub const MAGIC: &[u8] = b"#ROSBAG V2.0\n";

const OP_MESSAGE: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_INDEX: u8 = 0x04;
const OP_CHUNK: u8 = 0x05;
const OP_CHUNK_INFO: u8 = 0x06;
const OP_CONNECTION: u8 = 0x07;

/// A connection of a bag: a topic and its message type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Connection {
    /// The topic.
    pub topic: String,
    /// The message type, ROS 1 style (`sensor_msgs/PointCloud2`).
    pub type_name: String,
}

/// A record header's fields: (name, value) byte strings.
type Fields<'a> = Vec<(&'a [u8], &'a [u8])>;

/// One record: its header fields, its data, and the offset just past it.
struct Record<'a> {
    fields: Fields<'a>,
    data: &'a [u8],
    end: usize,
}

impl<'a> Record<'a> {
    fn field(&self, name: &str) -> Option<&'a [u8]> {
        self.fields
            .iter()
            .find(|(n, _)| *n == name.as_bytes())
            .map(|(_, v)| *v)
    }

    fn op(&self) -> Option<u8> {
        match self.field("op") {
            Some([op]) => Some(*op),
            _ => None,
        }
    }

    fn u32_field(&self, name: &str, at: usize) -> Result<u32, String> {
        match self.field(name) {
            Some(v) if v.len() == 4 => Ok(u32::from_le_bytes([v[0], v[1], v[2], v[3]])),
            Some(v) => Err(format!(
                "the record at byte {at}: field {name} has {} bytes, not 4",
                v.len()
            )),
            None => Err(format!("the record at byte {at} has no {name} field")),
        }
    }

    fn string_field(&self, name: &str, at: usize) -> Result<String, String> {
        let v = self
            .field(name)
            .ok_or_else(|| format!("the record at byte {at} has no {name} field"))?;
        String::from_utf8(v.to_vec())
            .map_err(|_| format!("the record at byte {at}: field {name} is not UTF-8"))
    }
}

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// The `name=value` fields of a record header.
fn fields(header: &[u8], at: usize) -> Result<Fields<'_>, String> {
    let mut out = Vec::new();
    let mut k = 0usize;
    while k < header.len() {
        let len = u32_at(header, k).ok_or_else(|| {
            format!("the record at byte {at}: its header ends inside a field's length")
        })? as usize;
        let body = header
            .get(k + 4..(k + 4).saturating_add(len))
            .filter(|b| b.len() == len)
            .ok_or_else(|| {
                format!("the record at byte {at}: a header field claims {len} bytes, past the header's end")
            })?;
        let eq = body.iter().position(|&b| b == b'=').ok_or_else(|| {
            format!("the record at byte {at}: a header field has no '=' (name=value)")
        })?;
        out.push((&body[..eq], &body[eq + 1..]));
        k += 4 + len;
    }
    Ok(out)
}

/// The record at `at` of `bytes` (`base` is the offset of `bytes` in the file, for messages).
fn record(bytes: &[u8], at: usize, base: usize) -> Result<Record<'_>, String> {
    let pos = base + at;
    let part = |what: &str, from: usize| -> Result<(&[u8], usize), String> {
        let len = u32_at(bytes, from).ok_or_else(|| {
            format!("the record at byte {pos} is cut short (its {what} length is past the end)")
        })? as usize;
        let start = from + 4;
        match bytes.get(start..start.saturating_add(len)) {
            Some(b) if b.len() == len => Ok((b, start + len)),
            _ => Err(format!(
                "the record at byte {pos} claims {len} bytes of {what}, past the end ({} bytes left)",
                bytes.len().saturating_sub(start)
            )),
        }
    };
    let (header, next) = part("header", at)?;
    let (data, end) = part("data", next)?;
    Ok(Record {
        fields: fields(header, pos)?,
        data,
        end,
    })
}

/// A chunk's records, decompressed to exactly its claimed `size`.
fn chunk_data<'a>(r: &Record<'a>, pos: usize) -> Result<Cow<'a, [u8]>, String> {
    use std::io::Read;
    let size = r.u32_field("size", pos)? as u64;
    let compression = r.field("compression").unwrap_or(b"none");
    let stored = r.data.len() as u64;
    if compression == b"none" {
        if size != stored {
            return Err(format!(
                "the chunk at byte {pos} claims {size} bytes, stored uncompressed in {stored}"
            ));
        }
        return Ok(Cow::Borrowed(r.data));
    }
    if size
        > stored
            .saturating_mul(MAX_CHUNK_RATIO)
            .saturating_add(1 << 20)
    {
        return Err(format!(
            "the chunk at byte {pos} claims {size} bytes uncompressed from {stored} compressed (more than {MAX_CHUNK_RATIO}×)"
        ));
    }
    let mut out = Vec::new();
    let read = match compression {
        b"bz2" => bzip2::read::BzDecoder::new(r.data)
            .take(size + 1)
            .read_to_end(&mut out),
        b"lz4" => lz4::Decoder::new(r.data).and_then(|d| d.take(size + 1).read_to_end(&mut out)),
        other => {
            return Err(format!(
            "the chunk at byte {pos} is compressed as {:?} (a bag's chunks are none, bz2 or lz4)",
            String::from_utf8_lossy(other)
        ))
        }
    };
    read.map_err(|e| format!("the chunk at byte {pos} does not decompress ({e})"))?;
    if out.len() as u64 != size {
        return Err(format!(
            "the chunk at byte {pos} decompresses to {} bytes, not the {size} it claims",
            out.len()
        ));
    }
    Ok(Cow::Owned(out))
}

/// Calls `f` with every message of the bag in `bytes`, in file order: its connection, its data
/// (the serialized ROS 1 message) and its receive time, ns; stops where `f` breaks.
pub fn for_each_message(
    bytes: &[u8],
    mut f: impl FnMut(&Connection, &[u8], u64) -> ControlFlow<()>,
) -> Result<(), String> {
    if !bytes.starts_with(MAGIC) {
        return Err("it does not start with \"#ROSBAG V2.0\" (ROS 1 bags of format 2.0 do)".into());
    }
    let header = record(bytes, MAGIC.len(), 0)?;
    if header.op() != Some(OP_BAG_HEADER) {
        return Err(format!(
            "the record at byte {} is not the bag header (op 0x03)",
            MAGIC.len()
        ));
    }
    let start = header.end;
    // The chunk section ends at the index; an unindexed bag (a recording cut short, or one
    // still being written) says 0, and runs to the end of the file.
    let index_pos = match header.field("index_pos") {
        Some(v) if v.len() == 8 => u64::from_le_bytes(v.try_into().unwrap_or([0; 8])),
        _ => {
            return Err(format!(
                "the bag header at byte {} has no 8-byte index_pos field",
                MAGIC.len()
            ))
        }
    };
    let end = usize::try_from(index_pos)
        .ok()
        .filter(|&p| p >= start && p <= bytes.len())
        .unwrap_or(bytes.len());
    let mut connections: BTreeMap<u32, Connection> = BTreeMap::new();
    let mut at = start;
    while at < end {
        let r = record(&bytes[..end], at, 0)?;
        match r.op() {
            Some(OP_CHUNK) => {
                let data = chunk_data(&r, at)?;
                // Positions inside a chunk are named from the chunk's data.
                let base = r.end - r.data.len();
                let mut k = 0usize;
                while k < data.len() {
                    let inner = record(&data, k, base)
                        .map_err(|e| format!("in the chunk at byte {at}: {e}"))?;
                    if visit(&inner, base + k, &mut connections, &mut f)?.is_break() {
                        return Ok(());
                    }
                    k = inner.end;
                }
            }
            Some(OP_MESSAGE | OP_CONNECTION) => {
                if visit(&r, at, &mut connections, &mut f)?.is_break() {
                    return Ok(());
                }
            }
            Some(OP_INDEX | OP_CHUNK_INFO | OP_BAG_HEADER) | None | Some(_) => {}
        }
        at = r.end;
    }
    Ok(())
}

/// A connection or a message record (inside a chunk, or at the top level).
fn visit(
    r: &Record<'_>,
    pos: usize,
    connections: &mut BTreeMap<u32, Connection>,
    f: &mut impl FnMut(&Connection, &[u8], u64) -> ControlFlow<()>,
) -> Result<ControlFlow<()>, String> {
    match r.op() {
        Some(OP_CONNECTION) => {
            let id = r.u32_field("conn", pos)?;
            let topic = r.string_field("topic", pos)?;
            // The data is the connection header: type, md5sum, message_definition, …
            let inner = Record {
                fields: fields(r.data, pos)?,
                data: &[],
                end: 0,
            };
            let type_name = inner.string_field("type", pos)?;
            connections.insert(id, Connection { topic, type_name });
            Ok(ControlFlow::Continue(()))
        }
        Some(OP_MESSAGE) => {
            let id = r.u32_field("conn", pos)?;
            let time = match r.field("time") {
                Some(v) if v.len() == 8 => {
                    let s = u32_at(v, 0).unwrap_or(0) as u64;
                    let ns = u32_at(v, 4).unwrap_or(0) as u64;
                    s * 1_000_000_000 + ns
                }
                _ => {
                    return Err(format!(
                        "the message at byte {pos} has no 8-byte time field"
                    ))
                }
            };
            let c = connections.get(&id).ok_or_else(|| {
                format!("the message at byte {pos} is on connection {id}, which no connection record before it declares")
            })?;
            Ok(f(c, r.data, time))
        }
        _ => Ok(ControlFlow::Continue(())),
    }
}

/// The ROS 1 definition of `sensor_msgs/PointCloud2` as a bag's connection header carries it
/// (with its dependencies), and its MD5 sum.
const POINTCLOUD2_DEFINITION: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\nbool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n================================================================================\nMSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n================================================================================\nMSG: sensor_msgs/PointField\nuint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\nuint8 UINT32=6\nuint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n";
const POINTCLOUD2_MD5: &str = "1158d486dd51d683ce2f1be655c3c181";

/// One message to write: topic, type, MD5 sum, definition, serialized ROS 1 data, time (ns).
pub struct BagMessage<'a> {
    /// Its topic.
    pub topic: &'a str,
    /// Its type (ROS 1 style).
    pub type_name: &'a str,
    /// The type's MD5 sum.
    pub md5sum: &'a str,
    /// The type's full definition.
    pub definition: &'a str,
    /// The serialized message (ROS 1).
    pub data: Cow<'a, [u8]>,
    /// Receive time, ns.
    pub time_ns: u64,
}

impl<'a> BagMessage<'a> {
    /// A `sensor_msgs/PointCloud2` message.
    pub fn pointcloud2(topic: &'a str, data: Vec<u8>, time_ns: u64) -> Self {
        BagMessage {
            topic,
            type_name: "sensor_msgs/PointCloud2",
            md5sum: POINTCLOUD2_MD5,
            definition: POINTCLOUD2_DEFINITION,
            data: Cow::Owned(data),
            time_ns,
        }
    }
}

fn put_record(out: &mut Vec<u8>, fields: &[(&str, &[u8])], data: &[u8]) {
    let header_len: usize = fields.iter().map(|(n, v)| 4 + n.len() + 1 + v.len()).sum();
    out.extend_from_slice(&(header_len as u32).to_le_bytes());
    for (n, v) in fields {
        out.extend_from_slice(&((n.len() + 1 + v.len()) as u32).to_le_bytes());
        out.extend_from_slice(n.as_bytes());
        out.push(b'=');
        out.extend_from_slice(v);
    }
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
}

fn time_bytes(ns: u64) -> [u8; 8] {
    let mut t = [0u8; 8];
    t[..4].copy_from_slice(&((ns / 1_000_000_000) as u32).to_le_bytes());
    t[4..].copy_from_slice(&((ns % 1_000_000_000) as u32).to_le_bytes());
    t
}

/// How a written bag's chunk is compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// Stored (`rosbag record`'s default).
    #[default]
    None,
    /// bz2 (`rosbag record --bz2`).
    Bz2,
    /// lz4 frames (`rosbag record --lz4`).
    Lz4,
}

/// Writes an indexed bag of format 2.0 holding `messages`, in one chunk compressed as asked,
/// with the index section `rosbag` reads (connections, chunk info, per-connection index): for
/// tests, fuzz seeds and examples. The file is written whole to memory.
pub fn write_bag_bytes(
    messages: &[BagMessage<'_>],
    compression: Compression,
) -> std::io::Result<Vec<u8>> {
    // Connections in order of first appearance.
    let mut conns: Vec<&BagMessage<'_>> = Vec::new();
    let conn_record = |out: &mut Vec<u8>, id: u32, m: &BagMessage<'_>| {
        let mut data = Vec::new();
        for (n, v) in [
            ("topic", m.topic),
            ("type", m.type_name),
            ("md5sum", m.md5sum),
            ("message_definition", m.definition),
        ] {
            data.extend_from_slice(&((n.len() + 1 + v.len()) as u32).to_le_bytes());
            data.extend_from_slice(n.as_bytes());
            data.push(b'=');
            data.extend_from_slice(v.as_bytes());
        }
        put_record(
            out,
            &[
                ("op", &[OP_CONNECTION]),
                ("conn", &id.to_le_bytes()),
                ("topic", m.topic.as_bytes()),
            ],
            &data,
        );
    };
    let mut chunk = Vec::new();
    let mut index: BTreeMap<u32, Vec<(u64, u32)>> = BTreeMap::new();
    for m in messages {
        let id = match conns.iter().position(|c| c.topic == m.topic) {
            Some(k) => k as u32,
            None => {
                conns.push(m);
                let id = (conns.len() - 1) as u32;
                conn_record(&mut chunk, id, m);
                id
            }
        };
        index
            .entry(id)
            .or_default()
            .push((m.time_ns, chunk.len() as u32));
        put_record(
            &mut chunk,
            &[
                ("op", &[OP_MESSAGE]),
                ("conn", &id.to_le_bytes()),
                ("time", &time_bytes(m.time_ns)),
            ],
            &m.data,
        );
    }
    let start_time = messages.iter().map(|m| m.time_ns).min().unwrap_or(0);
    let end_time = messages.iter().map(|m| m.time_ns).max().unwrap_or(0);
    // The bag header record is padded to 4096 bytes, so it can be rewritten in place.
    let header_at = MAGIC.len();
    let chunk_at = header_at + 4096;
    let (name, stored): (&[u8], Vec<u8>) = match compression {
        Compression::None => (b"none", chunk.clone()),
        Compression::Bz2 => {
            use std::io::Write;
            let mut e = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::best());
            e.write_all(&chunk)?;
            (b"bz2", e.finish()?)
        }
        Compression::Lz4 => {
            use std::io::Write;
            let mut e = lz4::EncoderBuilder::new().build(Vec::new())?;
            e.write_all(&chunk)?;
            let (out, r) = e.finish();
            r?;
            (b"lz4", out)
        }
    };
    let mut body = Vec::new();
    put_record(
        &mut body,
        &[
            ("op", &[OP_CHUNK]),
            ("compression", name),
            ("size", &(chunk.len() as u32).to_le_bytes()),
        ],
        &stored,
    );
    for (id, entries) in &index {
        let mut data = Vec::new();
        for (t, off) in entries {
            data.extend_from_slice(&time_bytes(*t));
            data.extend_from_slice(&off.to_le_bytes());
        }
        put_record(
            &mut body,
            &[
                ("op", &[OP_INDEX]),
                ("ver", &1u32.to_le_bytes()),
                ("conn", &id.to_le_bytes()),
                ("count", &(entries.len() as u32).to_le_bytes()),
            ],
            &data,
        );
    }
    let index_pos = (chunk_at + body.len()) as u64;
    for (id, m) in conns.iter().enumerate() {
        conn_record(&mut body, id as u32, m);
    }
    let mut counts = Vec::new();
    for (id, entries) in &index {
        counts.extend_from_slice(&id.to_le_bytes());
        counts.extend_from_slice(&(entries.len() as u32).to_le_bytes());
    }
    put_record(
        &mut body,
        &[
            ("op", &[OP_CHUNK_INFO]),
            ("ver", &1u32.to_le_bytes()),
            ("chunk_pos", &(chunk_at as u64).to_le_bytes()),
            ("start_time", &time_bytes(start_time)),
            ("end_time", &time_bytes(end_time)),
            ("count", &(index.len() as u32).to_le_bytes()),
        ],
        &counts,
    );
    let mut out = MAGIC.to_vec();
    let mut header = Vec::new();
    let fields: [(&str, &[u8]); 4] = [
        ("op", &[OP_BAG_HEADER]),
        ("index_pos", &index_pos.to_le_bytes()),
        ("conn_count", &(conns.len() as u32).to_le_bytes()),
        ("chunk_count", &1u32.to_le_bytes()),
    ];
    let header_len: usize = fields.iter().map(|(n, v)| 4 + n.len() + 1 + v.len()).sum();
    put_record(&mut header, &fields, &vec![b' '; 4096 - 8 - header_len]);
    out.extend_from_slice(&header);
    out.extend_from_slice(&body);
    Ok(out)
}
