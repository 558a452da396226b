//! ROS `sensor_msgs/PointCloud2` messages, as recorded in MCAP files ([`crate::recording`]):
//! ROS 2's CDR serialization (`sensor_msgs/msg/PointCloud2`, message encoding `cdr`) and ROS 1's
//! (`sensor_msgs/PointCloud2`, encoding `ros1`).
//!
//! The points' `x`, `y`, `z` fields (FLOAT32 or FLOAT64) are read in metres, in the message's
//! `header.frame_id` (REP-103; a depth camera driver's is its optical frame, z forward, as every
//! cloud here is); `rgb` or `rgba` (a FLOAT32 or UINT32 packing 0x00RRGGBB) and `label` (any
//! integer type) when present. A message with `height` > 1 is an organized cloud. Big-endian
//! point data is read too.

use crate::error::ParseError;
use crate::Cloud;

/// Which serialization a message uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// ROS 2: OMG CDR with its 4-byte encapsulation header, fields aligned to their size.
    Cdr,
    /// ROS 1: little-endian, packed, strings and arrays prefixed by a u32 length.
    Ros1,
}

/// The `std_msgs/Header` of a message.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header {
    /// The stamp's seconds (ROS 1: `secs`, a u32; ROS 2: `sec`, an i32), as recorded.
    pub sec: i64,
    /// The stamp's nanoseconds (ROS 1: `nsecs`; ROS 2: `nanosec`), as recorded (a sender may
    /// leave it ≥ 10⁹).
    pub nanosec: u32,
    /// The frame the points are given in.
    pub frame_id: String,
}

impl Header {
    /// The stamp in nanoseconds since the epoch.
    pub fn stamp_ns(&self) -> i128 {
        self.sec as i128 * 1_000_000_000 + self.nanosec as i128
    }

    /// A header at `stamp_ns` (normalized: 0 ≤ nanosec < 10⁹) in `frame_id`.
    pub fn at(stamp_ns: i128, frame_id: &str) -> Self {
        Self {
            sec: stamp_ns.div_euclid(1_000_000_000) as i64,
            nanosec: stamp_ns.rem_euclid(1_000_000_000) as u32,
            frame_id: frame_id.to_string(),
        }
    }
}

/// A `sensor_msgs/PointField` datatype: its size in bytes, or None for an unknown code.
fn datatype_size(t: u8) -> Option<usize> {
    match t {
        1 | 2 => Some(1), // INT8, UINT8
        3 | 4 => Some(2), // INT16, UINT16
        5..=7 => Some(4), // INT32, UINT32, FLOAT32
        8 => Some(8),     // FLOAT64
        _ => None,
    }
}

/// A cursor over a serialized message.
pub(crate) struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    /// CDR aligns each primitive to its size, counted from `origin` (after the 4-byte header).
    align: bool,
    origin: usize,
    big_endian: bool,
}

impl<'a> Reader<'a> {
    fn err(&self, message: impl Into<String>) -> ParseError {
        ParseError::byte(self.pos, message)
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], ParseError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.data.len());
        let Some(end) = end else {
            return Err(self.err(format!(
                "the message ends inside `{what}` ({n} bytes needed, {} left)",
                self.data.len() - self.pos.min(self.data.len())
            )));
        };
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn pad(&mut self, size: usize) {
        if self.align && size > 1 {
            let off = (self.pos - self.origin) % size;
            if off != 0 {
                self.pos += size - off;
            }
        }
    }

    pub(crate) fn f64(&mut self, what: &str) -> Result<f64, ParseError> {
        self.pad(8);
        let b: [u8; 8] = self
            .take(8, what)?
            .try_into()
            .map_err(|_| self.err(format!("`{what}`: 8 bytes expected")))?;
        Ok(if self.big_endian {
            f64::from_be_bytes(b)
        } else {
            f64::from_le_bytes(b)
        })
    }

    fn u8(&mut self, what: &str) -> Result<u8, ParseError> {
        Ok(self.take(1, what)?[0])
    }

    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, ParseError> {
        self.pad(4);
        let b: [u8; 4] = self
            .take(4, what)?
            .try_into()
            .map_err(|_| self.err(format!("`{what}`: 4 bytes expected")))?;
        Ok(if self.big_endian {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    pub(crate) fn string(&mut self, what: &str) -> Result<String, ParseError> {
        let n = self.u32(what)? as usize;
        let at = self.pos;
        let b = self.take(n, what)?;
        // CDR strings count their terminating NUL (one, stripped); ROS 1's have none, and a NUL
        // at the end of one is part of it.
        let b = if self.align {
            b.strip_suffix(&[0]).unwrap_or(b)
        } else {
            b
        };
        String::from_utf8(b.to_vec())
            .map_err(|_| ParseError::byte(at, format!("`{what}` is not UTF-8")))
    }
}

/// One `PointField`.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Field {
    name: String,
    offset: usize,
    datatype: u8,
    count: u32,
}

/// A reader at the start of a message's fields (past CDR's encapsulation header).
pub(crate) fn reader(data: &[u8], encoding: Encoding) -> Result<Reader<'_>, ParseError> {
    Ok(match encoding {
        Encoding::Cdr => {
            if data.len() < 4 {
                return Err(ParseError::byte(
                    0,
                    "shorter than the 4-byte CDR encapsulation header",
                ));
            }
            let big_endian = match (data[0], data[1]) {
                (0, 0) => true,
                (0, 1) => false,
                (a, b) => {
                    return Err(ParseError::byte(
                        0,
                        format!("CDR encapsulation {a:#04x} {b:#04x}: expected plain CDR (00 00 big- or 00 01 little-endian)"),
                    ))
                }
            };
            Reader {
                data,
                pos: 4,
                align: true,
                origin: 4,
                big_endian,
            }
        }
        Encoding::Ros1 => Reader {
            data,
            pos: 0,
            align: false,
            origin: 0,
            big_endian: false,
        },
    })
}

impl Reader<'_> {
    /// A `std_msgs/Header` (ROS 1's leads with a seq; its stamp's secs is a u32, ROS 2's sec an
    /// i32); `what` names it in errors (`header`, `transforms[3].header`).
    pub(crate) fn header(&mut self, what: &str) -> Result<Header, ParseError> {
        let ros1 = !self.align;
        if ros1 {
            self.u32(&format!("{what}.seq"))?;
        }
        let sec = self.u32(&format!(
            "{what}.stamp.{}",
            if ros1 { "secs" } else { "sec" }
        ))?;
        let nanosec = self.u32(&format!(
            "{what}.stamp.{}",
            if ros1 { "nsecs" } else { "nanosec" }
        ))?;
        Ok(Header {
            sec: if ros1 { sec as i64 } else { sec as i32 as i64 },
            nanosec,
            frame_id: self.string(&format!("{what}.frame_id"))?,
        })
    }
}

/// Decodes one `sensor_msgs/PointCloud2` message into a cloud (and its header). Every length
/// is checked against the message before use: a truncated or inconsistent message is an error
/// naming the field, never a panic.
pub fn decode_pointcloud2(data: &[u8], encoding: Encoding) -> Result<(Cloud, Header), ParseError> {
    let mut r = reader(data, encoding)?;
    let header = r.header("header")?;
    let height = r.u32("height")? as usize;
    let width = r.u32("width")? as usize;
    let n_fields = r.u32("fields")? as usize;
    // Each field takes at least 13 bytes: a bound before any allocation.
    if n_fields > data.len() / 13 + 1 {
        return Err(r.err(format!(
            "`fields` claims {n_fields} fields in a {}-byte message",
            data.len()
        )));
    }
    let mut fields = Vec::with_capacity(n_fields);
    for k in 0..n_fields {
        let name = r.string(&format!("fields[{k}].name"))?;
        let offset = r.u32(&format!("fields[{k}].offset"))? as usize;
        let datatype = r.u8(&format!("fields[{k}].datatype"))?;
        let count = r.u32(&format!("fields[{k}].count"))?;
        fields.push(Field {
            name,
            offset,
            datatype,
            count,
        });
    }
    let big_endian = r.u8("is_bigendian")? != 0;
    let point_step = r.u32("point_step")? as usize;
    let row_step = r.u32("row_step")? as usize;
    let n_data = r.u32("data")? as usize;
    let data_at = r.pos;
    let bytes = r.take(n_data, "data")?;
    let points = height
        .checked_mul(width)
        .filter(|&n| n <= bytes.len().max(1))
        .ok_or_else(|| {
            ParseError::byte(
                data_at,
                format!("height × width = {height} × {width} points do not fit in {n_data} bytes of `data`"),
            )
        })?;
    if points > 0 && (point_step == 0 || width.checked_mul(point_step).is_none_or(|w| w > row_step))
    {
        return Err(ParseError::byte(
            data_at,
            format!("point_step {point_step} × width {width} exceeds row_step {row_step}"),
        ));
    }
    if height > 0 && row_step.checked_mul(height).is_none_or(|n| n > bytes.len()) {
        return Err(ParseError::byte(
            data_at,
            format!("row_step {row_step} × height {height} exceeds the {n_data} bytes of `data`"),
        ));
    }
    let field = |name: &str| fields.iter().find(|f| f.name == name);
    let check = |f: &Field| -> Result<usize, ParseError> {
        let size = datatype_size(f.datatype).ok_or_else(|| {
            ParseError::byte(
                data_at,
                format!(
                    "field `{}` has datatype {}, not one of PointField's 1-8",
                    f.name, f.datatype
                ),
            )
        })?;
        if f.count == 0 || f.offset.checked_add(size).is_none_or(|e| e > point_step) {
            return Err(ParseError::byte(
                data_at,
                format!(
                    "field `{}` (offset {}, {size} bytes) does not fit in point_step {point_step}",
                    f.name, f.offset
                ),
            ));
        }
        Ok(size)
    };
    let mut xyz = Vec::with_capacity(3);
    for name in ["x", "y", "z"] {
        let f = field(name).ok_or_else(|| {
            let have: Vec<&str> = fields.iter().map(|f| f.name.as_str()).collect();
            ParseError::byte(
                data_at,
                format!("no `{name}` field (fields: {})", have.join(", ")),
            )
        })?;
        check(f)?;
        if f.datatype != 7 && f.datatype != 8 {
            return Err(ParseError::byte(
                data_at,
                format!(
                    "field `{name}` has datatype {}: x, y and z must be FLOAT32 (7) or FLOAT64 (8)",
                    f.datatype
                ),
            ));
        }
        xyz.push(f.clone());
    }
    let colour = field("rgb").or_else(|| field("rgba")).cloned();
    if let Some(f) = &colour {
        check(f)?;
        if datatype_size(f.datatype) != Some(4) {
            return Err(ParseError::byte(
                data_at,
                format!(
                    "field `{}` has datatype {}: a packed colour is 4 bytes",
                    f.name, f.datatype
                ),
            ));
        }
    }
    let label = field("label").cloned();
    if let Some(f) = &label {
        check(f)?;
    }
    let mut pts = Vec::with_capacity(points);
    let mut rgba = colour.as_ref().map(|_| Vec::with_capacity(points));
    let mut labels = label.as_ref().map(|_| Vec::with_capacity(points));
    let label_size = label
        .as_ref()
        .and_then(|f| datatype_size(f.datatype))
        .unwrap_or(1);
    let b = big_endian;
    // Each row's points (checked above: width × point_step ≤ row_step, the rows inside `data`;
    // point_step may be 0 only when there are no points).
    for row in (0..height).take_while(|_| points > 0) {
        let first = row * row_step;
        for rec in bytes[first..first + width * point_step].chunks_exact(point_step) {
            pts.push([
                float(rec, &xyz[0], b),
                float(rec, &xyz[1], b),
                float(rec, &xyz[2], b),
            ]);
            if let (Some(f), Some(v)) = (&colour, rgba.as_mut()) {
                v.push(0xff00_0000 | (word(rec, f.offset, b) & 0x00ff_ffff));
            }
            if let (Some(f), Some(v)) = (&label, labels.as_mut()) {
                v.push(read(rec, f.offset, label_size, b) as u32);
            }
        }
    }
    let (width, height) = if height <= 1 {
        (pts.len(), 1)
    } else {
        (width, height)
    };
    Ok((
        Cloud {
            width,
            height,
            points: pts,
            rgba,
            label: labels,
            ..Cloud::default()
        },
        header,
    ))
}

/// One record's field value: `size` bytes at `at` of `rec`, in the message's byte order.
#[inline(always)]
fn read(rec: &[u8], at: usize, size: usize, big_endian: bool) -> u64 {
    let b = &rec[at..at + size];
    let mut v = 0u64;
    if big_endian {
        for &x in b {
            v = (v << 8) | x as u64;
        }
    } else {
        for &x in b.iter().rev() {
            v = (v << 8) | x as u64;
        }
    }
    v
}

/// A 4-byte field value of a record.
#[inline(always)]
fn word(rec: &[u8], at: usize, big_endian: bool) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&rec[at..at + 4]);
    if big_endian {
        u32::from_be_bytes(b)
    } else {
        u32::from_le_bytes(b)
    }
}

/// A FLOAT32 or FLOAT64 field of a record, as f32.
#[inline(always)]
fn float(rec: &[u8], f: &Field, big_endian: bool) -> f32 {
    if f.datatype == 8 {
        f64::from_bits(read(rec, f.offset, 8, big_endian)) as f32
    } else {
        f32::from_bits(word(rec, f.offset, big_endian))
    }
}

/// Encodes `cloud` as a `sensor_msgs/PointCloud2` message (x, y, z FLOAT32; `rgb` as a UINT32
/// 0x00RRGGBB and `label` UINT32 when the cloud has them), little-endian: what a ROS driver
/// records. For tests, fuzz seeds and examples.
pub fn encode_pointcloud2(cloud: &Cloud, header: &Header, encoding: Encoding) -> Vec<u8> {
    let mut w = Writer::new(encoding);
    w.header(header);
    w.u32(cloud.height as u32);
    w.u32(cloud.width as u32);
    let mut fields = vec![("x", 0u32, 7u8), ("y", 4, 7), ("z", 8, 7)];
    let mut step = 12u32;
    if cloud.rgba.is_some() {
        fields.push(("rgb", step, 6));
        step += 4;
    }
    if cloud.label.is_some() {
        fields.push(("label", step, 6));
        step += 4;
    }
    w.u32(fields.len() as u32);
    for (name, offset, datatype) in &fields {
        w.string(name);
        w.u32(*offset);
        w.out.push(*datatype);
        w.u32(1);
    }
    w.out.push(0); // is_bigendian
    w.u32(step);
    w.u32(step * cloud.width as u32);
    w.u32(step * cloud.points.len() as u32);
    for (i, p) in cloud.points.iter().enumerate() {
        for v in p {
            w.out.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(c) = &cloud.rgba {
            w.out.extend_from_slice(&(c[i] & 0x00ff_ffff).to_le_bytes());
        }
        if let Some(l) = &cloud.label {
            w.out.extend_from_slice(&l[i].to_le_bytes());
        }
    }
    w.out.push(1); // is_dense (not read)
    w.out
}

/// A little-endian serializer: ROS 2's CDR (its encapsulation header, then every primitive
/// aligned to its size from there) or ROS 1's (packed). For the encoders of tests and seeds.
pub(crate) struct Writer {
    /// The bytes so far.
    pub(crate) out: Vec<u8>,
    cdr: bool,
}

impl Writer {
    pub(crate) fn new(encoding: Encoding) -> Self {
        let cdr = encoding == Encoding::Cdr;
        Writer {
            out: if cdr { vec![0, 1, 0, 0] } else { Vec::new() },
            cdr,
        }
    }

    fn pad(&mut self, size: usize) {
        if self.cdr {
            while (self.out.len() - 4) % size != 0 {
                self.out.push(0);
            }
        }
    }

    pub(crate) fn u32(&mut self, v: u32) {
        self.pad(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn f64(&mut self, v: f64) {
        self.pad(8);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    /// CDR strings count a terminating NUL; ROS 1's have none.
    pub(crate) fn string(&mut self, s: &str) {
        self.u32((s.len() + usize::from(self.cdr)) as u32);
        self.out.extend_from_slice(s.as_bytes());
        if self.cdr {
            self.out.push(0);
        }
    }

    /// A `std_msgs/Header`: ROS 1's leads with a seq (0); its secs and ROS 2's sec are the same
    /// 32 bits, as recorded.
    pub(crate) fn header(&mut self, h: &Header) {
        if !self.cdr {
            self.u32(0);
        }
        self.u32(h.sec as u32);
        self.u32(h.nanosec);
        self.string(&h.frame_id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Cloud {
        Cloud {
            width: 3,
            height: 2,
            points: vec![
                [0.1, 0.2, 1.0],
                [f32::NAN, f32::NAN, f32::NAN],
                [-0.3, 0.0, 0.9],
                [0.0, -0.1, 1.2],
                [0.5, 0.5, 1.5],
                [0.25, -0.25, 0.75],
            ],
            rgba: Some(vec![
                0xff102030, 0xff405060, 0xff708090, 0xffa0b0c0, 0xffd0e0f0, 0xff000000,
            ]),
            label: Some(vec![0, 1, 20, 20, 31, 40]),
            ..Cloud::default()
        }
    }

    fn same(a: &Cloud, b: &Cloud) {
        assert_eq!((a.width, a.height), (b.width, b.height));
        for (p, q) in a.points.iter().zip(&b.points) {
            for k in 0..3 {
                assert!(
                    p[k] == q[k] || (p[k].is_nan() && q[k].is_nan()),
                    "{p:?} {q:?}"
                );
            }
        }
        assert_eq!(a.rgba, b.rgba);
        assert_eq!(a.label, b.label);
    }

    #[test]
    fn both_encodings_round_trip_an_organized_cloud_with_colour_and_labels() {
        let c = sample();
        let h = Header::at(1_700_000_000_123_456_789, "camera_depth_optical_frame");
        for e in [Encoding::Cdr, Encoding::Ros1] {
            let (back, hb) = decode_pointcloud2(&encode_pointcloud2(&c, &h, e), e).unwrap();
            same(&c, &back);
            assert_eq!(hb, h, "{e:?}");
        }
    }

    /// A hand-made ROS 2 message, bytes as a CDR encoder lays them out: two FLOAT64 points,
    /// big-endian point data, a field padded by alignment after the 1-byte datatype.
    #[test]
    fn a_hand_laid_cdr_message_with_float64_big_endian_points_decodes() {
        let mut m = vec![0u8, 1, 0, 0];
        let u32_ = |m: &mut Vec<u8>, v: u32| {
            while (m.len() - 4) % 4 != 0 {
                m.push(0);
            }
            m.extend_from_slice(&v.to_le_bytes());
        };
        u32_(&mut m, 5); // sec
        u32_(&mut m, 7); // nanosec
        u32_(&mut m, 2); // frame_id "m\0"
        m.extend_from_slice(b"m\0");
        u32_(&mut m, 1); // height
        u32_(&mut m, 2); // width
        u32_(&mut m, 3); // fields
        for (name, off) in [("x", 0u32), ("y", 8), ("z", 16)] {
            u32_(&mut m, 2);
            m.extend_from_slice(name.as_bytes());
            m.push(0);
            u32_(&mut m, off);
            m.push(8); // FLOAT64
            u32_(&mut m, 1);
        }
        m.push(1); // is_bigendian
        u32_(&mut m, 24);
        u32_(&mut m, 48);
        u32_(&mut m, 48);
        for v in [1.0f64, 2.0, 3.0, -0.5, 0.25, 0.75] {
            m.extend_from_slice(&v.to_be_bytes());
        }
        m.push(1);
        let (c, h) = decode_pointcloud2(&m, Encoding::Cdr).unwrap();
        assert_eq!(h.stamp_ns(), 5_000_000_007);
        assert_eq!(h.frame_id, "m");
        assert_eq!(c.points, vec![[1.0, 2.0, 3.0], [-0.5, 0.25, 0.75]]);
        assert_eq!((c.width, c.height), (2, 1));
    }

    #[test]
    fn truncated_and_inconsistent_messages_name_the_field() {
        let h = Header::default();
        let m = encode_pointcloud2(&sample(), &h, Encoding::Cdr);
        for cut in [0, 3, 9, 20, 40, m.len() - 10] {
            let e = decode_pointcloud2(&m[..cut], Encoding::Cdr).unwrap_err();
            assert!(
                ["ends inside", "shorter", "claims"]
                    .iter()
                    .any(|w| e.message.contains(w)),
                "{cut}: {e}"
            );
        }
        // No z field.
        let mut c = sample();
        c.rgba = None;
        c.label = None;
        let mut m = encode_pointcloud2(&c, &h, Encoding::Ros1);
        // The third field's name "z" (u32 length 1, then the byte) is the only 'z' byte after
        // the header: rename it "w".
        let at = m.iter().position(|&b| b == b'z').unwrap();
        m[at] = b'w';
        let e = decode_pointcloud2(&m, Encoding::Ros1).unwrap_err();
        assert!(
            e.message.starts_with("no `z` field (fields: x, y, w)"),
            "{e}"
        );
        assert!(decode_pointcloud2(&[0x12, 0x34, 0, 0, 0], Encoding::Cdr)
            .unwrap_err()
            .message
            .contains("CDR encapsulation 0x12 0x34"));
    }
}
