//! Clouds from ROS recordings: MCAP files (ROS 2's default bag format since Iron, read with the
//! `mcap` crate) and ROS 1 bags (format 2.0, [`crate::bag`]), told apart by their first bytes.
//!
//! A recording's `sensor_msgs/PointCloud2` channels are found by their schema name
//! (`sensor_msgs/msg/PointCloud2` with message encoding `cdr`, or `sensor_msgs/PointCloud2`
//! with `ros1`; a bag's connections by their type); one message of one of them is decoded
//! ([`crate::ros`]). Which: the `topic` (needed when the recording has more than one such
//! topic) and the 0-based `index` of the message on it, in the order recorded. The whole file is
//! read into memory; chunks are decompressed (zstd, lz4; a bag's bz2, lz4) as the reader
//! reaches them.

use crate::ros::{decode_pointcloud2, Encoding, Header};
use crate::{Cloud, ParseError};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::Path;

/// Which message of a recording to read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Pick<'a> {
    /// The topic; None: the recording's only PointCloud2 topic.
    pub topic: Option<&'a str>,
    /// The message's 0-based index on that topic.
    pub index: usize,
}

/// A cloud read from a recording, and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// The points, in `header.frame_id`.
    pub cloud: Cloud,
    /// The message's header.
    pub header: Header,
    /// Its topic.
    pub topic: String,
    /// Its 0-based index on the topic.
    pub index: usize,
    /// The recording's log time of the message, ns.
    pub log_time_ns: u64,
}

/// A PointCloud2 topic of a recording, as the stream has seen it.
#[derive(Clone)]
struct CloudTopic {
    /// Its serialization.
    encoding: Encoding,
    /// Its messages so far (all of them, unless the stream stopped at the one asked for).
    messages: usize,
}

/// What is wrong with a recording, or with the message asked of it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The MCAP container is malformed or truncated.
    #[error("not a readable MCAP file: {0}")]
    Mcap(String),
    /// The ROS 1 bag container is malformed or truncated.
    #[error("not a readable ROS bag: {0}")]
    Bag(String),
    /// The ROS 2 bag's SQLite database is malformed, or not rosbag2's.
    #[error("not a readable ROS 2 bag (SQLite): {0}")]
    Db3(String),
    /// A zstd-compressed storage file (rosbag2's `compression_mode: file`) that does not decode.
    #[error("not a readable zstd-compressed ROS 2 bag file: {0}")]
    Zstd(String),
    /// No channel carries PointCloud2 messages.
    #[error("no sensor_msgs/PointCloud2 topic in the recording (its topics: {0})")]
    NoCloudTopic(String),
    /// Several do, and none was chosen.
    #[error("{0}: several PointCloud2 topics; choose one with --topic")]
    ChooseTopic(String),
    /// The topic asked for is not a PointCloud2 topic of the recording.
    #[error("no PointCloud2 topic {topic:?} in the recording (its PointCloud2 topics: {have})")]
    NoSuchTopic {
        /// The topic asked for.
        topic: String,
        /// The PointCloud2 topics there are.
        have: String,
    },
    /// The topic has fewer messages than the index asked for.
    #[error("topic {topic} has {count} message{}; --message {index} is past the last (they count from 0)", if *count == 1 { "" } else { "s" })]
    NoSuchMessage {
        /// The topic.
        topic: String,
        /// Its messages.
        count: usize,
        /// The index asked for.
        index: usize,
    },
    /// The message could not be decoded.
    #[error("topic {topic}, message {index}: {source}")]
    Message {
        /// The topic.
        topic: String,
        /// The message's index.
        index: usize,
        /// Where in the message and what.
        source: ParseError,
    },
}

/// What a channel carries, as far as reading a cloud goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Carries {
    /// `sensor_msgs/PointCloud2`.
    Cloud(Encoding),
    /// `tf2_msgs/TFMessage` (or ROS 1's older `tf/tfMessage`, the same layout).
    Tf(Encoding),
    /// Anything else.
    Other,
}

fn carries(encoding: Encoding, type_name: &str) -> Carries {
    match type_name {
        "sensor_msgs/msg/PointCloud2" | "sensor_msgs/PointCloud2" => Carries::Cloud(encoding),
        "tf2_msgs/msg/TFMessage" | "tf2_msgs/TFMessage" | "tf/tfMessage" => Carries::Tf(encoding),
        _ => Carries::Other,
    }
}

fn mcap_carries(ch: &mcap::Channel<'_>) -> Carries {
    let Some(schema) = ch.schema.as_ref() else {
        return Carries::Other;
    };
    match ch.message_encoding.as_str() {
        "cdr" if schema.name.contains("/msg/") => carries(Encoding::Cdr, &schema.name),
        "ros1" if !schema.name.contains("/msg/") => carries(Encoding::Ros1, &schema.name),
        _ => Carries::Other,
    }
}

/// Reads one PointCloud2 message of a recording held in `bytes`, MCAP or a ROS 1 bag ([`Pick`]
/// says which).
///
/// The mcap crate (0.26) can panic on a malformed chunk (a slice index past a decompressed
/// record's end: `crates/cloud/tests/fuzz_regressions.rs`). The read runs under
/// `catch_unwind`, with the panic hook silenced on this thread meanwhile, so such a file is an
/// error like any other malformed one.
pub fn read_recording_bytes(bytes: &[u8], pick: Pick<'_>) -> Result<Recorded, RecordingError> {
    guarded(bytes, || read_unguarded(bytes, pick, false).map(|r| r.0))
}

/// Runs a read of `bytes` under [`quiet_catch`], a panic becoming the container's error.
fn guarded<R>(
    bytes: &[u8],
    read: impl FnOnce() -> Result<R, RecordingError>,
) -> Result<R, RecordingError> {
    quiet_catch(read).unwrap_or_else(|why| {
        Err(if bytes.starts_with(crate::bag::MAGIC) {
            RecordingError::Bag(format!("the bag reader failed on it ({why})"))
        } else {
            RecordingError::Mcap(format!("the mcap reader failed on it ({why})"))
        })
    })
}

thread_local! {
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f`, returning a panic's message instead of unwinding; the panic hook stays silent for
/// panics on this thread while `f` runs (other threads' panics are reported as before).
fn quiet_catch<R>(f: impl FnOnce() -> R) -> Result<R, String> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                previous(info);
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    r.map_err(|e| {
        e.downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| e.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into())
    })
}

/// The largest ratio of a chunk's uncompressed to compressed size believed. zstd and lz4 reach
/// a few hundred on the most repetitive sensor data (an organized cloud that is mostly NaN);
/// the mcap crate allocates whatever a chunk claims before decompressing it, so a claim past
/// this is an error here rather than an allocation of exabytes.
pub const MAX_CHUNK_RATIO: u64 = 1024;

/// The most a chunk of `compressed` bytes may claim uncompressed: [`MAX_CHUNK_RATIO`] times
/// them, plus 1 MiB.
fn compressed_bound(compressed: u64) -> u64 {
    compressed
        .saturating_mul(MAX_CHUNK_RATIO)
        .saturating_add(1 << 20)
}

/// Checks every top-level chunk's claimed uncompressed size before the mcap crate allocates it:
/// stored chunks must claim their own size, compressed ones at most [`MAX_CHUNK_RATIO`] times
/// it (plus 1 MiB). Stops quietly where the framing itself breaks (the reader reports that).
fn check_chunks(bytes: &[u8]) -> Result<(), RecordingError> {
    const MAGIC: usize = 8;
    let u64_at = |at: usize| -> Option<u64> {
        Some(u64::from_le_bytes(bytes.get(at..at + 8)?.try_into().ok()?))
    };
    let u32_at = |at: usize| -> Option<u32> {
        Some(u32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?))
    };
    let mut at = MAGIC;
    while let (Some(&op), Some(len)) = (bytes.get(at), u64_at(at + 1)) {
        let body = at + 9;
        if op == 0x06 {
            // Chunk: start u64, end u64, uncompressed_size u64, crc u32, compression string,
            // records (u64 length + bytes). The reader decompresses a chunk as its bytes come,
            // even one that runs past the end of the file: bound the claim by what is there.
            let claimed = u64_at(body + 16);
            let name_len = u32_at(body + 28).map(|n| n as usize);
            if let (Some(claimed), Some(name_len)) = (claimed, name_len) {
                let name_at = body + 32;
                let stored = u64_at(name_at + name_len);
                let compression = bytes.get(name_at..name_at + name_len);
                if let (Some(stored), Some(compression)) = (stored, compression) {
                    let there = bytes.len().saturating_sub(name_at + name_len + 8) as u64;
                    let bound = if compression.is_empty() {
                        stored
                    } else {
                        compressed_bound(stored.min(there))
                    };
                    if claimed > bound {
                        return Err(RecordingError::Mcap(format!(
                            "the chunk at byte {at} claims {claimed} bytes uncompressed from {} {}",
                            stored.min(there),
                            if compression.is_empty() {
                                "stored uncompressed".to_string()
                            } else {
                                format!("compressed (more than {MAX_CHUNK_RATIO}×)")
                            }
                        )));
                    }
                    // The crate reads a chunk's records with the same reader, chunks included,
                    // which the format does not allow there: a chunk inside one is an error.
                    let data_at = name_at + name_len + 8;
                    let data_end = data_at.saturating_add(stored.min(there) as usize);
                    if let Some(data) = bytes.get(data_at..data_end.min(bytes.len())) {
                        let inner = decompress(compression, data, claimed).map_err(|e| {
                            RecordingError::Mcap(format!(
                                "the chunk at byte {at} does not decompress ({e})"
                            ))
                        })?;
                        if let Some(inner) = inner {
                            if let Err(why) = chunk_records_fit(&inner) {
                                return Err(RecordingError::Mcap(format!(
                                    "the chunk at byte {at} {why}"
                                )));
                            }
                        }
                    }
                }
            }
        }
        if op == 0x02 {
            // Footer: the data and summary sections end here.
            return Ok(());
        }
        match usize::try_from(len).ok().and_then(|l| body.checked_add(l)) {
            Some(end) if end <= bytes.len() => at = end,
            // The framing breaks here: the reader reports it.
            _ => return Ok(()),
        }
    }
    Ok(())
}

/// A chunk's records, decompressed to at most `limit` bytes: Ok(None) for a compression this
/// reader does not know (the crate reports it), Err for a stream that does not decode (the
/// crate would act on the records decoded before the fault).
fn decompress(compression: &[u8], data: &[u8], limit: u64) -> Result<Option<Vec<u8>>, String> {
    use std::io::Read;
    let mut out = Vec::new();
    let r = match compression {
        b"" => return Ok(Some(data.to_vec())),
        b"zstd" => {
            zstd::stream::read::Decoder::new(data).and_then(|d| d.take(limit).read_to_end(&mut out))
        }
        b"lz4" => lz4::Decoder::new(data).and_then(|d| d.take(limit).read_to_end(&mut out)),
        _ => return Ok(None),
    };
    r.map(|_| Some(out)).map_err(|e| e.to_string())
}

/// Checks a chunk's records (opcode u8, length u64, body) before the crate reads them: each
/// ends inside the chunk (the crate sizes a buffer to a record's claim), and none is a chunk.
fn chunk_records_fit(records: &[u8]) -> Result<(), String> {
    let mut at = 0usize;
    while let (Some(&op), Some(len)) = (
        records.get(at),
        records
            .get(at + 1..at + 9)
            .and_then(|b| b.try_into().ok())
            .map(u64::from_le_bytes),
    ) {
        if op == 0x06 {
            return Err(
                "holds a chunk record (a chunk holds schemas, channels and messages only)".into(),
            );
        }
        match usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
        {
            Some(end) if end <= records.len() => at = end,
            _ => {
                return Err(format!(
                    "holds a record (opcode {op:#04x}) claiming {len} bytes, past the chunk's {}",
                    records.len()
                ))
            }
        }
    }
    Ok(())
}

/// The message selection both containers share: every topic seen (for the messages),
/// PointCloud2 ones with their counts, and for each of those its `index`-th message once seen.
#[derive(Clone)]
struct Selector<'p> {
    pick: Pick<'p>,
    /// Also gather `/tf` and `/tf_static` (and read to the end of the recording for them).
    tf: Option<crate::tf::TfTree>,
    /// The count of transform messages per topic, for errors.
    tf_messages: BTreeMap<String, usize>,
    /// The first transform message that does not decode.
    tf_error: Option<RecordingError>,
    /// The message asked for is in hand: no more files to read.
    done: bool,
    all_topics: BTreeMap<String, String>,
    clouds: BTreeMap<String, CloudTopic>,
    wanted: BTreeMap<String, (Vec<u8>, u64)>,
}

impl<'p> Selector<'p> {
    fn new(pick: Pick<'p>) -> Self {
        Selector {
            pick,
            tf: None,
            tf_messages: BTreeMap::new(),
            tf_error: None,
            done: false,
            all_topics: BTreeMap::new(),
            clouds: BTreeMap::new(),
            wanted: BTreeMap::new(),
        }
    }

    /// One message of the recording, in its order; Break once the message asked for is seen
    /// on the topic asked for.
    fn offer(
        &mut self,
        topic: &str,
        kind: &dyn Fn() -> String,
        what: Carries,
        data: &[u8],
        log_time: u64,
    ) -> ControlFlow<()> {
        // Keyed by topic, inserted once: no allocation per message.
        if !self.all_topics.contains_key(topic) {
            self.all_topics.insert(topic.to_string(), kind());
        }
        let encoding = match what {
            Carries::Cloud(e) => e,
            Carries::Tf(e) => {
                if let Some(tree) = self.tf.as_mut() {
                    let n = self.tf_messages.entry(topic.to_string()).or_insert(0);
                    match crate::tf::decode_tf_message(data, e) {
                        Ok(t) => tree.add(&t, topic.ends_with("tf_static")),
                        Err(source) => {
                            self.tf_error.get_or_insert(RecordingError::Message {
                                topic: topic.to_string(),
                                index: *n,
                                source,
                            });
                        }
                    }
                    *n += 1;
                }
                return ControlFlow::Continue(());
            }
            Carries::Other => return ControlFlow::Continue(()),
        };
        if !self.clouds.contains_key(topic) {
            let t = CloudTopic {
                encoding,
                messages: 0,
            };
            self.clouds.insert(topic.to_string(), t);
        }
        let Some(t) = self.clouds.get_mut(topic) else {
            return ControlFlow::Continue(());
        };
        let pick = self.pick;
        if t.messages == pick.index && pick.topic.is_none_or(|p| p == topic) {
            self.wanted
                .insert(topic.to_string(), (data.to_vec(), log_time));
            if pick.topic.is_some() && self.tf.is_none() {
                t.messages += 1;
                self.done = true;
                return ControlFlow::Break(());
            }
        }
        t.messages += 1;
        ControlFlow::Continue(())
    }

    fn finish(mut self) -> Result<(Recorded, crate::tf::TfTree), RecordingError> {
        if let Some(e) = self.tf_error.take() {
            return Err(e);
        }
        let tree = self.tf.take().unwrap_or_default();
        let pick = self.pick;
        let list = |it: &mut dyn Iterator<Item = String>| {
            let v: Vec<String> = it.collect();
            if v.is_empty() {
                "none".to_string()
            } else {
                v.join(", ")
            }
        };
        if self.clouds.is_empty() {
            return Err(RecordingError::NoCloudTopic(list(
                &mut self.all_topics.iter().map(|(t, s)| format!("{t} ({s})")),
            )));
        }
        let topic = match pick.topic {
            Some(t) => {
                if !self.clouds.contains_key(t) {
                    return Err(RecordingError::NoSuchTopic {
                        topic: t.to_string(),
                        have: list(&mut self.clouds.keys().cloned()),
                    });
                }
                t.to_string()
            }
            None if self.clouds.len() == 1 => {
                self.clouds.keys().next().cloned().unwrap_or_default()
            }
            None => {
                return Err(RecordingError::ChooseTopic(list(
                    &mut self.clouds.iter().map(|(topic, t)| {
                        let s = if t.messages == 1 { "" } else { "s" };
                        format!("{topic} ({} message{s})", t.messages)
                    }),
                )))
            }
        };
        let info = &self.clouds[&topic];
        let Some((data, log_time_ns)) = self.wanted.remove(&topic) else {
            return Err(RecordingError::NoSuchMessage {
                topic,
                count: info.messages,
                index: pick.index,
            });
        };
        let (cloud, header) =
            decode_pointcloud2(&data, info.encoding).map_err(|source| RecordingError::Message {
                topic: topic.clone(),
                index: pick.index,
                source,
            })?;
        Ok((
            Recorded {
                cloud,
                header,
                topic,
                index: pick.index,
                log_time_ns,
            },
            tree,
        ))
    }
}

fn read_unguarded(
    bytes: &[u8],
    pick: Pick<'_>,
    tf: bool,
) -> Result<(Recorded, crate::tf::TfTree), RecordingError> {
    let mut sel = Selector::new(pick);
    if tf {
        sel.tf = Some(crate::tf::TfTree::default());
    }
    feed(bytes, &mut sel)?;
    sel.finish()
}

/// Offers every message of one recording file (MCAP, ROS 1 bag or rosbag2 SQLite, told apart by
/// their first bytes) to `sel`, until it has what it asked for.
fn feed(bytes: &[u8], sel: &mut Selector<'_>) -> Result<(), RecordingError> {
    if sel.done {
        return Ok(());
    }
    if bytes.starts_with(&ZSTD_MAGIC) {
        // rosbag2's file compression (`ros2 bag record --compression-mode file`): the whole
        // storage file (`bag_0.db3.zstd`, `bag_0.mcap.zstd`) is one zstd stream.
        let inner = unzstd_file(bytes)?;
        if inner.starts_with(&ZSTD_MAGIC) {
            return Err(RecordingError::Zstd(
                "it decompresses to another zstd stream".into(),
            ));
        }
        return feed(&inner, sel);
    }
    if bytes.starts_with(crate::bag::MAGIC) {
        return crate::bag::for_each_message(bytes, |c, data, time| {
            let what = carries(Encoding::Ros1, &c.type_name);
            sel.offer(&c.topic, &|| c.type_name.clone(), what, data, time)
        })
        .map_err(RecordingError::Bag);
    }
    if bytes.starts_with(crate::rosbag2::MAGIC) {
        return crate::rosbag2::for_each_message(bytes, |t, data, time| {
            let what = if t.serialization == "cdr" {
                carries(Encoding::Cdr, &t.type_name)
            } else {
                Carries::Other
            };
            sel.offer(&t.name, &|| t.type_name.clone(), what, data, time)
        })
        .map_err(RecordingError::Db3);
    }
    // One pass that decompresses each chunk once; where the file is anything but well formed,
    // it is read again from the same state the checked way, which reports what is wrong.
    let before = sel.clone();
    if feed_mcap(bytes, sel).is_ok() {
        return Ok(());
    }
    *sel = before;
    feed_mcap_checked(bytes, sel)
}

/// Reads an MCAP file into `sel` the checked way: every chunk's bounds first
/// ([`check_chunks`]), then the mcap crate's `MessageStream`, whose errors name what is wrong.
fn feed_mcap_checked(bytes: &[u8], sel: &mut Selector<'_>) -> Result<(), RecordingError> {
    check_chunks(bytes)?;
    let stream =
        mcap::MessageStream::new(bytes).map_err(|e| RecordingError::Mcap(e.to_string()))?;
    for m in stream {
        let m = m.map_err(|e| RecordingError::Mcap(e.to_string()))?;
        let ch = &m.channel;
        let kind = || {
            ch.schema
                .as_ref()
                .map_or_else(|| ch.message_encoding.clone(), |s| s.name.clone())
        };
        if sel
            .offer(&ch.topic, &kind, mcap_carries(ch), &m.data, m.log_time)
            .is_break()
        {
            break;
        }
    }
    Ok(())
}

/// Reads a well-formed MCAP file's messages into `sel` in one pass, decompressing each chunk
/// once: the records as the mcap crate's `MessageStream` yields them (its `parse_record` and
/// `ChannelAccumulator`, so the same channels and schemas), after the same bounds as
/// [`check_chunks`] on every chunk, those after the message asked for included. Err(()) where
/// anything is out of the ordinary (a bound, a record cut short, a missing header, footer or
/// end magic, an unknown channel or compression, a chunk that does not decompress to its
/// claimed size): the caller then reads the file the checked way, which reports the fault in
/// its own words, or reads what the crate reads.
fn feed_mcap(bytes: &[u8], sel: &mut Selector<'_>) -> Result<(), ()> {
    use mcap::records::Record;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(());
    }
    let frame = |buf: &[u8], at: usize| -> Result<(u8, usize, usize), ()> {
        let op = *buf.get(at).ok_or(())?;
        let len = u64::from_le_bytes(
            buf.get(at + 1..at + 9)
                .ok_or(())?
                .try_into()
                .map_err(|_| ())?,
        );
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
            .filter(|&e| e <= buf.len())
            .ok_or(())?;
        Ok((op, at + 9, end))
    };
    let mut acc = mcap::read::ChannelAccumulator::default();
    let mut offering = true;
    let mut each = |record: Record<'_>, offering: &mut bool| -> Result<(), ()> {
        match record {
            Record::Schema { header, data } => acc.add_schema_from_slice(header, &data),
            Record::Channel(c) => acc.add_channel(c),
            Record::Message { header, data } if *offering => {
                let ch = acc.get(header.channel_id).ok_or(())?;
                let kind = || {
                    ch.schema
                        .as_ref()
                        .map_or_else(|| ch.message_encoding.clone(), |s| s.name.clone())
                };
                let what = mcap_carries(&ch);
                if sel
                    .offer(&ch.topic, &kind, what, &data, header.log_time)
                    .is_break()
                {
                    *offering = false;
                }
                Ok(())
            }
            _ => Ok(()),
        }
        .map_err(|_| ())
    };
    let mut at = mcap::MAGIC.len();
    let mut first = true;
    loop {
        let (op, body, end) = frame(bytes, at)?;
        if std::mem::take(&mut first) && op != 0x01 {
            return Err(());
        }
        if op == 0x02 {
            // The footer, then the end magic and nothing more.
            return if &bytes[end..] == mcap::MAGIC {
                Ok(())
            } else {
                Err(())
            };
        }
        if op == 0x06 {
            let Record::Chunk { header, data } =
                mcap::parse_record(op, &bytes[body..end]).map_err(|_| ())?
            else {
                return Err(());
            };
            // check_chunks' bound: a stored chunk claims its own size, a compressed one at
            // most compressed_bound of its bytes.
            let stored = data.len() as u64;
            let bound = if header.compression.is_empty() {
                stored
            } else {
                compressed_bound(stored)
            };
            if header.uncompressed_size > bound {
                return Err(());
            }
            let inner = decompress(
                header.compression.as_bytes(),
                &data,
                header.uncompressed_size,
            )
            .ok()
            .flatten()
            .filter(|d| d.len() as u64 == header.uncompressed_size)
            .ok_or(())?;
            chunk_records_fit(&inner).map_err(|_| ())?;
            if offering {
                let mut k = 0;
                while k < inner.len() {
                    let (op, body, end) = frame(&inner, k)?;
                    each(
                        mcap::parse_record(op, &inner[body..end]).map_err(|_| ())?,
                        &mut offering,
                    )?;
                    k = end;
                }
            }
        } else if offering {
            each(
                mcap::parse_record(op, &bytes[body..end]).map_err(|_| ())?,
                &mut offering,
            )?;
        }
        at = end;
    }
}

/// The first bytes of a zstd frame.
const ZSTD_MAGIC: [u8; 4] = [0x28, 0xB5, 0x2F, 0xFD];

/// A whole zstd-compressed storage file, decompressed to at most [`MAX_CHUNK_RATIO`] times its
/// size (plus 1 MiB): a claim past that is refused, as a chunk's is.
fn unzstd_file(bytes: &[u8]) -> Result<Vec<u8>, RecordingError> {
    use std::io::Read;
    let limit = compressed_bound(bytes.len() as u64);
    let mut out = Vec::new();
    zstd::stream::read::Decoder::new(bytes)
        .and_then(|d| d.take(limit + 1).read_to_end(&mut out))
        .map_err(|e| RecordingError::Zstd(e.to_string()))?;
    if out.len() as u64 > limit {
        return Err(RecordingError::Zstd(format!(
            "it decompresses past {MAX_CHUNK_RATIO} times its {} bytes",
            bytes.len()
        )));
    }
    Ok(out)
}

/// Whether a storage file of a ROS 2 bag folder: `.db3`, `.mcap`, or either compressed whole
/// (`.db3.zstd`, `.mcap.zstd`).
fn is_storage_file(p: &Path) -> bool {
    let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let name = name.to_ascii_lowercase();
    let name = name.strip_suffix(".zstd").unwrap_or(&name);
    name.ends_with(".db3") || name.ends_with(".mcap")
}

/// The storage files of a ROS 2 bag folder, in recorded order: `metadata.yaml`'s
/// `relative_file_paths` when it lists them, else its `*.db3` and `*.mcap` files (or those
/// compressed whole, `*.db3.zstd`) by their split number (`name_0`, `name_1`, …, `name_10`).
pub fn bag_folder_files(dir: &Path) -> Result<Vec<std::path::PathBuf>, crate::CloudError> {
    let listed: Vec<std::path::PathBuf> = std::fs::read_to_string(dir.join("metadata.yaml"))
        .map(|m| {
            let mut out = Vec::new();
            let mut inside = false;
            for line in m.lines() {
                let t = line.trim();
                if t.starts_with("relative_file_paths:") {
                    inside = true;
                } else if inside {
                    match t.strip_prefix("- ") {
                        Some(f) => out.push(dir.join(f.trim().trim_matches(['"', '\''].as_ref()))),
                        None => inside = false,
                    }
                }
            }
            out
        })
        .unwrap_or_default();
    if !listed.is_empty() {
        return Ok(listed);
    }
    let io = |source| crate::CloudError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut files: Vec<(u64, String, std::path::PathBuf)> = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io)? {
        let p = e.map_err(io)?.path();
        if is_storage_file(&p) {
            // `run_2.db3` or `run_2.db3.zstd`: the name before its extensions.
            let name = p.file_name().and_then(|s| s.to_str()).unwrap_or("");
            let stem = name.split('.').next().unwrap_or("").to_string();
            let split = stem
                .rsplit('_')
                .next()
                .and_then(|n| n.parse().ok())
                .unwrap_or(0);
            files.push((split, stem, p));
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(crate::CloudError::Io {
            path: dir.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "a folder, but not a ROS 2 bag: no metadata.yaml listing its files, and no .db3 or .mcap file in it",
            ),
        });
    }
    Ok(files.into_iter().map(|f| f.2).collect())
}

/// Reads one PointCloud2 message (and with `tf`, every transform) of the recording at `path`:
/// a file, or a ROS 2 bag folder read file after file, the message counted across them. An
/// error names the file it is in.
fn read_path(
    path: &Path,
    pick: Pick<'_>,
    tf: bool,
) -> Result<(Recorded, crate::tf::TfTree), crate::CloudError> {
    let files = if path.is_dir() {
        bag_folder_files(path)?
    } else {
        vec![path.to_path_buf()]
    };
    let mut sel = Selector::new(pick);
    if tf {
        sel.tf = Some(crate::tf::TfTree::default());
    }
    for f in &files {
        let bytes = crate::io::read_bytes(f)?;
        guarded(&bytes, || feed(&bytes, &mut sel)).map_err(|source| {
            crate::CloudError::Recording {
                path: f.clone(),
                source,
            }
        })?;
    }
    sel.finish().map_err(|source| crate::CloudError::Recording {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads one PointCloud2 message of a recording held in `bytes` ([`Pick`] says which), and every
/// `/tf` and `/tf_static` transform of the recording (the whole file is read for them).
pub fn read_recording_tf_bytes(
    bytes: &[u8],
    pick: Pick<'_>,
) -> Result<(Recorded, crate::tf::TfTree), RecordingError> {
    guarded(bytes, || read_unguarded(bytes, pick, true))
}

/// [`read_recording_tf_bytes`] of the recording at `path` (a file, or a ROS 2 bag folder).
pub fn read_recording_tf(
    path: &Path,
    pick: Pick<'_>,
) -> Result<(Recorded, crate::tf::TfTree), crate::CloudError> {
    read_path(path, pick, true)
}

/// Whether `path` names a recording [`read_recording`] reads: an `.mcap`, `.bag` or `.db3` file
/// (the last two also compressed whole, `.db3.zstd`, `.mcap.zstd`), or a folder (a ROS 2 bag's).
pub fn is_recording(path: &Path) -> bool {
    path.is_dir()
        || is_storage_file(path)
        || path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("bag"))
}

/// Reads one PointCloud2 message of the recording at `path`: an MCAP file, a ROS 1 bag, a
/// rosbag2 SQLite database (`.db3`), or a ROS 2 bag folder (its files in order).
pub fn read_recording(path: &Path, pick: Pick<'_>) -> Result<Recorded, crate::CloudError> {
    read_path(path, pick, false).map(|r| r.0)
}

/// Writes an MCAP recording of PointCloud2 messages: on each of `topics` (name, clouds) its
/// clouds, one every 100 ms from `header`'s stamp (`encoding`'s schema, zstd chunks): for
/// tests, fuzz seeds and examples. The file is written whole to memory.
pub fn write_recording_bytes(
    topics: &[(&str, &[Cloud])],
    header: &Header,
    encoding: Encoding,
) -> Result<Vec<u8>, RecordingError> {
    use std::borrow::Cow;
    use std::sync::Arc;
    let err = |e: mcap::McapError| RecordingError::Mcap(e.to_string());
    let mut buf = Vec::new();
    {
        let mut w = mcap::WriteOptions::new()
            .profile(match encoding {
                Encoding::Cdr => "ros2",
                Encoding::Ros1 => "ros1",
            })
            .create(std::io::Cursor::new(&mut buf))
            .map_err(err)?;
        let (name, enc, schema_enc) = match encoding {
            Encoding::Cdr => ("sensor_msgs/msg/PointCloud2", "cdr", "ros2msg"),
            Encoding::Ros1 => ("sensor_msgs/PointCloud2", "ros1", "ros1msg"),
        };
        let schema = Arc::new(mcap::Schema {
            id: 1,
            name: name.into(),
            encoding: schema_enc.into(),
            data: Cow::Borrowed(b""),
        });
        for (c_id, (topic, clouds)) in topics.iter().enumerate() {
            let channel = Arc::new(mcap::Channel {
                id: c_id as u16,
                topic: (*topic).into(),
                schema: Some(schema.clone()),
                message_encoding: enc.into(),
                metadata: BTreeMap::new(),
            });
            for (k, c) in clouds.iter().enumerate() {
                let h = Header::at(
                    header.stamp_ns() + k as i128 * 100_000_000,
                    &header.frame_id,
                );
                let t = u64::try_from(h.stamp_ns()).unwrap_or(0);
                w.write(&mcap::Message {
                    channel: channel.clone(),
                    sequence: k as u32,
                    log_time: t,
                    publish_time: t,
                    data: Cow::Owned(crate::ros::encode_pointcloud2(c, &h, encoding)),
                })
                .map_err(err)?;
            }
        }
        w.finish().map_err(err)?;
    }
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(z: f32) -> Cloud {
        Cloud {
            width: 2,
            height: 2,
            points: vec![[0.0, 0.0, z], [0.1, 0.0, z], [0.0, 0.1, z], [0.1, 0.1, z]],
            ..Cloud::default()
        }
    }

    fn header() -> Header {
        Header::at(1_000_000_000, "camera_depth_optical_frame")
    }

    #[test]
    fn the_message_asked_for_is_read_in_both_encodings() {
        for e in [Encoding::Cdr, Encoding::Ros1] {
            let clouds = [cloud(1.0), cloud(2.0), cloud(3.0)];
            let b =
                write_recording_bytes(&[("/camera/depth/points", &clouds)], &header(), e).unwrap();
            let r = read_recording_bytes(
                &b,
                Pick {
                    topic: None,
                    index: 1,
                },
            )
            .unwrap();
            assert_eq!(r.cloud.points[0], [0.0, 0.0, 2.0], "{e:?}");
            assert_eq!(r.topic, "/camera/depth/points");
            assert_eq!(r.header.stamp_ns(), 1_100_000_000);
            assert_eq!(r.header.frame_id, "camera_depth_optical_frame");
            assert_eq!((r.cloud.width, r.cloud.height), (2, 2));
            let r = read_recording_bytes(
                &b,
                Pick {
                    topic: Some("/camera/depth/points"),
                    index: 2,
                },
            )
            .unwrap();
            assert_eq!(r.cloud.points[3], [0.1, 0.1, 3.0]);
        }
    }

    #[test]
    fn a_missing_topic_or_message_is_named() {
        let one = [cloud(1.0)];
        let b = write_recording_bytes(&[("/points", &one)], &header(), Encoding::Cdr).unwrap();
        let e = read_recording_bytes(
            &b,
            Pick {
                topic: Some("/other"),
                index: 0,
            },
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "no PointCloud2 topic \"/other\" in the recording (its PointCloud2 topics: /points)"
        );
        let e = read_recording_bytes(
            &b,
            Pick {
                topic: None,
                index: 3,
            },
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "topic /points has 1 message; --message 3 is past the last (they count from 0)"
        );
        let two = write_recording_bytes(&[("/a", &one), ("/b", &one)], &header(), Encoding::Ros1)
            .unwrap();
        let e = read_recording_bytes(&two, Pick::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "/a (1 message), /b (1 message): several PointCloud2 topics; choose one with --topic"
        );
        let r = read_recording_bytes(
            &two,
            Pick {
                topic: Some("/b"),
                index: 0,
            },
        )
        .unwrap();
        assert_eq!(r.topic, "/b");
        let e = read_recording_bytes(&b[..b.len() / 2], Pick::default()).unwrap_err();
        assert!(e.to_string().starts_with("not a readable MCAP file"), "{e}");
        let e = read_recording_bytes(b"not an mcap", Pick::default()).unwrap_err();
        assert!(e.to_string().starts_with("not a readable MCAP file"), "{e}");
    }
}

#[cfg(test)]
mod bag_tests {
    use super::*;
    use crate::bag::{write_bag_bytes, BagMessage, Compression};

    fn cloud(z: f32) -> Cloud {
        Cloud {
            width: 2,
            height: 1,
            points: vec![[0.0, 0.0, z], [0.1, 0.0, z]],
            ..Cloud::default()
        }
    }

    fn bag(topics: &[(&'static str, usize)]) -> Vec<u8> {
        let mut msgs = Vec::new();
        // Interleaved, as a recorder receives them: message k of every topic at 10 s + k·0.1 s.
        let most = topics.iter().map(|t| t.1).max().unwrap_or(0);
        for k in 0..most {
            for (topic, n) in topics {
                if k < *n {
                    let t = 10_000_000_000 + k as u64 * 100_000_000;
                    let h = Header::at(t as i128, "camera_depth_optical_frame");
                    let data =
                        crate::ros::encode_pointcloud2(&cloud(1.0 + k as f32), &h, Encoding::Ros1);
                    msgs.push(BagMessage::pointcloud2(topic, data, t));
                }
            }
        }
        write_bag_bytes(&msgs, Compression::None).unwrap()
    }

    #[test]
    fn a_bag_reads_the_message_asked_for_like_an_mcap() {
        let b = bag(&[("/camera/depth/points", 3)]);
        for k in 0..3 {
            let r = read_recording_bytes(
                &b,
                Pick {
                    topic: None,
                    index: k,
                },
            )
            .unwrap();
            assert_eq!(r.cloud.points[1], [0.1, 0.0, 1.0 + k as f32]);
            assert_eq!(r.topic, "/camera/depth/points");
            assert_eq!(r.header.frame_id, "camera_depth_optical_frame");
            assert_eq!(
                r.header.stamp_ns(),
                10_000_000_000 + k as i128 * 100_000_000
            );
            assert_eq!(r.log_time_ns, 10_000_000_000 + k as u64 * 100_000_000);
        }
        let e = read_recording_bytes(
            &b,
            Pick {
                topic: None,
                index: 3,
            },
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "topic /camera/depth/points has 3 messages; --message 3 is past the last (they count from 0)"
        );
        let two = bag(&[("/a", 2), ("/b", 1)]);
        let e = read_recording_bytes(&two, Pick::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "/a (2 messages), /b (1 message): several PointCloud2 topics; choose one with --topic"
        );
        let r = read_recording_bytes(
            &two,
            Pick {
                topic: Some("/a"),
                index: 1,
            },
        )
        .unwrap();
        assert_eq!(r.cloud.points[0], [0.0, 0.0, 2.0]);
    }

    /// The one-pass read (each chunk decompressed once) is what a well-formed MCAP file takes,
    /// and it gives what the checked read (the chunks' bounds, then the mcap crate's stream)
    /// gives, message for message, whichever message is asked for; a file cut short, or with a
    /// chunk claiming more than it holds, is left to the checked read and its words.
    #[test]
    fn the_one_pass_mcap_read_gives_the_checked_reads_messages() {
        let clouds: Vec<Cloud> = (0..3).map(|k| cloud(1.0 + k as f32)).collect();
        for enc in [Encoding::Ros1, Encoding::Cdr] {
            let one =
                write_recording_bytes(&[("/a", &clouds)], &Header::at(1_000_000_000, "cam"), enc)
                    .unwrap();
            let two = write_recording_bytes(
                &[("/a", &clouds), ("/b", &clouds[..1])],
                &Header::at(1_000_000_000, "cam"),
                enc,
            )
            .unwrap();
            for (bytes, picks) in [
                (
                    &one,
                    vec![
                        Pick::default(),
                        Pick {
                            topic: None,
                            index: 2,
                        },
                        Pick {
                            topic: None,
                            index: 3,
                        },
                    ],
                ),
                (
                    &two,
                    vec![
                        Pick::default(),
                        Pick {
                            topic: Some("/a"),
                            index: 1,
                        },
                        Pick {
                            topic: Some("/b"),
                            index: 0,
                        },
                        Pick {
                            topic: Some("/c"),
                            index: 0,
                        },
                    ],
                ),
            ] {
                for pick in picks {
                    for tf in [false, true] {
                        let start = || {
                            let mut sel = Selector::new(pick);
                            if tf {
                                sel.tf = Some(crate::tf::TfTree::default());
                            }
                            sel
                        };
                        let mut fast = start();
                        assert_eq!(feed_mcap(bytes, &mut fast), Ok(()), "{enc:?} {pick:?}");
                        let mut checked = start();
                        feed_mcap_checked(bytes, &mut checked).unwrap();
                        assert_eq!(fast.finish(), checked.finish(), "{enc:?} {pick:?} tf {tf}");
                    }
                }
            }
            // Cut short, or a chunk's claim raised past what it holds: not the one pass's.
            let mut sel = Selector::new(Pick::default());
            assert_eq!(feed_mcap(&one[..one.len() / 2], &mut sel), Err(()));
            assert_eq!(feed_mcap(&one[..one.len() - 1], &mut sel), Err(()));
            let mut lie = one.clone();
            // The first chunk record, walking the records from the magic.
            let mut at = mcap::MAGIC.len();
            while lie[at] != 0x06 {
                at += 9 + u64::from_le_bytes(lie[at + 1..at + 9].try_into().unwrap()) as usize;
            }
            let claimed = at + 9 + 16;
            let size = u64::from_le_bytes(lie[claimed..claimed + 8].try_into().unwrap());
            lie[claimed..claimed + 8].copy_from_slice(&(size + 1).to_le_bytes());
            assert_eq!(feed_mcap(&lie, &mut sel), Err(()));
            assert!(read_recording_bytes(&lie, Pick::default()).is_err());
        }
    }

    #[test]
    fn compressed_chunks_read_as_stored_ones_and_a_false_size_is_named() {
        let h = Header::at(5, "cam");
        let data = crate::ros::encode_pointcloud2(&cloud(2.5), &h, Encoding::Ros1);
        let msgs = [BagMessage::pointcloud2("/points", data, 5)];
        let plain = write_bag_bytes(&msgs, Compression::None).unwrap();
        let want = read_recording_bytes(&plain, Pick::default()).unwrap();
        for c in [Compression::Bz2, Compression::Lz4] {
            let b = write_bag_bytes(&msgs, c).unwrap();
            assert_ne!(b, plain, "{c:?}");
            assert_eq!(
                read_recording_bytes(&b, Pick::default()).unwrap(),
                want,
                "{c:?}"
            );
            // The chunk's claimed size, one byte more than it holds.
            let mut lie = b.clone();
            let at = lie.windows(5).position(|w| w == b"size=").unwrap() + 5;
            let size = u32::from_le_bytes(lie[at..at + 4].try_into().unwrap());
            lie[at..at + 4].copy_from_slice(&(size + 1).to_le_bytes());
            let e = read_recording_bytes(&lie, Pick::default()).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("not a readable ROS bag: the chunk at byte 4109 decompresses to {size} bytes, not the {} it claims", size + 1),
                "{c:?}"
            );
            // A claim past 1024× the compressed bytes is refused before any decompression.
            lie[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
            let e = read_recording_bytes(&lie, Pick::default()).unwrap_err();
            assert!(e.to_string().contains("(more than 1024×)"), "{c:?}: {e}");
        }
    }

    #[test]
    fn an_unindexed_bag_reads_to_its_end_and_a_cut_one_names_the_record() {
        let b = bag(&[("/points", 2)]);
        // index_pos 0: a recording cut short before rosbag wrote its index.
        let mut unindexed = b.clone();
        let at = unindexed
            .windows(10)
            .position(|w| w == b"index_pos=")
            .unwrap()
            + 10;
        unindexed[at..at + 8].copy_from_slice(&0u64.to_le_bytes());
        let r = read_recording_bytes(
            &unindexed,
            Pick {
                topic: None,
                index: 1,
            },
        )
        .unwrap();
        assert_eq!(r.cloud.points[0], [0.0, 0.0, 2.0]);
        // Cut inside the chunk: an error naming where, never a panic.
        let cut = &b[..4200];
        let e = read_recording_bytes(cut, Pick::default()).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("not a readable ROS bag: the record at byte 4109 claims"),
            "{e}"
        );
        let e = read_recording_bytes(b"#ROSBAG V2.0\n", Pick::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "not a readable ROS bag: the record at byte 13 is cut short (its header length is past the end)"
        );
        let e = read_recording_bytes(b"#ROSBAG V1.2\n", Pick::default()).unwrap_err();
        assert!(e.to_string().starts_with("not a readable MCAP file"), "{e}");
    }

    #[test]
    fn a_bag_without_clouds_lists_its_topics() {
        let msgs = [BagMessage {
            topic: "/joint_states",
            type_name: "sensor_msgs/JointState",
            md5sum: "3066dcd76a6cfaef579bd0f34173e9fd",
            definition: "",
            data: std::borrow::Cow::Borrowed(&[0u8; 4][..]),
            time_ns: 1,
        }];
        let e = read_recording_bytes(
            &write_bag_bytes(&msgs, Compression::None).unwrap(),
            Pick::default(),
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "no sensor_msgs/PointCloud2 topic in the recording (its topics: /joint_states (sensor_msgs/JointState))"
        );
    }
}

#[cfg(test)]
mod db3_tests {
    use super::*;
    use crate::rosbag2::write_db3_bytes;

    fn msg(z: f32, stamp: u64) -> Vec<u8> {
        let c = Cloud {
            width: 1,
            height: 1,
            points: vec![[0.0, 0.0, z]],
            ..Cloud::default()
        };
        crate::ros::encode_pointcloud2(&c, &Header::at(stamp as i128, "cam"), Encoding::Cdr)
    }

    const PC2: &str = "sensor_msgs/msg/PointCloud2";

    #[test]
    fn a_db3_reads_like_an_mcap_and_a_folder_counts_across_its_files() {
        let (a, b, c) = (msg(1.0, 10), msg(2.0, 20), msg(3.0, 30));
        let odom = [0u8, 1, 0, 0, 7, 7];
        let one = write_db3_bytes(&[
            ("/points", PC2, &a, 10),
            ("/odom", "nav_msgs/msg/Odometry", &odom, 15),
            ("/points", PC2, &b, 20),
        ])
        .unwrap();
        let r = read_recording_bytes(
            &one,
            Pick {
                topic: None,
                index: 1,
            },
        )
        .unwrap();
        assert_eq!(
            (r.cloud.points[0][2], r.log_time_ns, r.topic.as_str()),
            (2.0, 20, "/points")
        );
        let e = read_recording_bytes(
            &one,
            Pick {
                topic: None,
                index: 2,
            },
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "topic /points has 2 messages; --message 2 is past the last (they count from 0)"
        );
        // A folder split in two files, the second named _10 (after _2 in number, not in text),
        // without metadata.yaml: read in split order, the count running on across files.
        let dir = std::env::temp_dir().join(format!("pg-db3-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("run_2.db3"), &one).unwrap();
        let two = write_db3_bytes(&[("/points", PC2, &c, 30)]).unwrap();
        std::fs::write(dir.join("run_10.db3"), &two).unwrap();
        let r = read_recording(
            &dir,
            Pick {
                topic: Some("/points"),
                index: 2,
            },
        )
        .unwrap();
        assert_eq!(r.cloud.points[0][2], 3.0);
        // metadata.yaml's order wins.
        std::fs::write(
            dir.join("metadata.yaml"),
            "rosbag2_bagfile_information:\n  version: 5\n  relative_file_paths:\n    - run_10.db3\n    - run_2.db3\n  duration:\n    nanoseconds: 1\n",
        )
        .unwrap();
        let r = read_recording(
            &dir,
            Pick {
                topic: None,
                index: 0,
            },
        )
        .unwrap();
        assert_eq!(r.cloud.points[0][2], 3.0);
        // A broken file in the folder is named.
        std::fs::write(dir.join("run_10.db3"), &two[..two.len() / 3]).unwrap();
        let e = read_recording(&dir, Pick::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!(
                "{}: not a readable ROS 2 bag (SQLite): ",
                dir.join("run_10.db3").display()
            )),
            "{e}"
        );
        let empty = dir.join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let e = read_recording(&empty, Pick::default())
            .unwrap_err()
            .to_string();
        assert!(e.ends_with("a folder, but not a ROS 2 bag: no metadata.yaml listing its files, and no .db3 or .mcap file in it"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_storage_file_compressed_whole_reads_as_itself_and_a_bomb_is_refused() {
        // `ros2 bag record --compression-mode file --compression-format zstd`: each split file
        // becomes `run_N.db3.zstd`, listed so in metadata.yaml.
        let (a, b) = (msg(5.0, 10), msg(6.0, 20));
        let one = write_db3_bytes(&[("/points", PC2, &a, 10)]).unwrap();
        let two = write_db3_bytes(&[("/points", PC2, &b, 20)]).unwrap();
        let dir = std::env::temp_dir().join(format!("pg-db3z-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("run_0.db3.zstd"),
            zstd::encode_all(&one[..], 3).unwrap(),
        )
        .unwrap();
        std::fs::write(
            dir.join("run_1.db3.zstd"),
            zstd::encode_all(&two[..], 3).unwrap(),
        )
        .unwrap();
        assert!(is_recording(&dir.join("run_1.db3.zstd")));
        // By split number without metadata.yaml, and in metadata.yaml's order with it.
        let z = |d: &Path, index| {
            read_recording(d, Pick { topic: None, index })
                .unwrap()
                .cloud
                .points[0][2]
        };
        assert_eq!((z(&dir, 0), z(&dir, 1)), (5.0, 6.0));
        assert_eq!(z(&dir.join("run_1.db3.zstd"), 0), 6.0);
        std::fs::write(
            dir.join("metadata.yaml"),
            "rosbag2_bagfile_information:\n  compression_format: zstd\n  compression_mode: FILE\n  relative_file_paths:\n    - run_1.db3.zstd\n    - run_0.db3.zstd\n",
        )
        .unwrap();
        assert_eq!((z(&dir, 0), z(&dir, 1)), (6.0, 5.0));
        // A cut stream, and one claiming more than MAX_CHUNK_RATIO times its size, are named.
        let whole = zstd::encode_all(&one[..], 3).unwrap();
        let e = read_recording_bytes(&whole[..whole.len() / 2], Pick::default()).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("not a readable zstd-compressed ROS 2 bag file: "),
            "{e}"
        );
        let zeros = vec![0u8; 4 << 20];
        let bomb = zstd::encode_all(&zeros[..], 19).unwrap();
        assert!(
            (bomb.len() as u64) * MAX_CHUNK_RATIO + (1 << 20) < zeros.len() as u64,
            "{}",
            bomb.len()
        );
        let e = read_recording_bytes(&bomb, Pick::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "not a readable zstd-compressed ROS 2 bag file: it decompresses past 1024 times its {} bytes",
                bomb.len()
            )
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn zstd_compressed_messages_and_foreign_databases() {
        let a = msg(4.0, 1);
        let z = zstd::encode_all(&a[..], 3).unwrap();
        let db = write_db3_bytes(&[("/points", PC2, &z, 1)]).unwrap();
        let r = read_recording_bytes(&db, Pick::default()).unwrap();
        assert_eq!(r.cloud.points[0][2], 4.0);
        // A SQLite database that is not a rosbag2 one.
        let mut other = rusqlite::Connection::open_in_memory().unwrap();
        other.execute_batch("CREATE TABLE t(x INTEGER);").unwrap();
        let bytes = other.serialize(rusqlite::MAIN_DB).unwrap().to_vec();
        let e = read_recording_bytes(&bytes, Pick::default()).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("not a readable ROS 2 bag (SQLite): it has no rosbag2 topics table"),
            "{e}"
        );
        // A message on a topic the topics table lacks.
        let db = write_db3_bytes(&[("/points", PC2, &a, 1)]).unwrap();
        let mut c = rusqlite::Connection::open_in_memory().unwrap();
        c.deserialize_read_exact(rusqlite::MAIN_DB, &db[..], db.len(), false)
            .unwrap();
        c.execute("UPDATE messages SET topic_id = 9", []).unwrap();
        let bytes = c.serialize(rusqlite::MAIN_DB).unwrap().to_vec();
        let e = read_recording_bytes(&bytes, Pick::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "not a readable ROS 2 bag (SQLite): message 1 is on topic 9, which its topics table lacks"
        );
    }
}
