//! PCD v0.7 (PCL's Point Cloud Data format): read and write.
//!
//! Reading accepts DATA `ascii`, `binary` and `binary_compressed` (LZF, field-major), and any
//! FIELDS/SIZE/TYPE/COUNT combination. Fields are found by name: `x`, `y`, `z` (required),
//! `rgb` or `rgba` (packed colour, kept as `0xAARRGGBB`) and `label` (kept); every other field,
//! `_` padding included, is skipped by its declared size. Organized clouds keep their NaN points
//! in place. `VIEWPOINT` is parsed (PCD writes its quaternion `w x y z`).
//!
//! In `ascii` data a packed `rgb` of TYPE F may be written either as a float (its bit pattern is
//! the colour) or, as PCL's writer does, as a plain unsigned integer; a token of digits only is
//! read as the integer.

use crate::{io, Cloud, CloudError, ParseError, Viewpoint};
use std::path::Path;

/// The DATA encodings of PCD.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataFormat {
    /// One text line per point.
    Ascii,
    /// Little-endian records, point after point.
    Binary,
    /// LZF-compressed, field after field.
    BinaryCompressed,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    F,
    I,
    U,
}

#[derive(Debug, Clone)]
struct Field {
    name: String,
    size: usize,
    kind: Kind,
    count: usize,
    /// Byte offset of the field within a binary record.
    offset: usize,
}

#[derive(Debug)]
struct Header {
    fields: Vec<Field>,
    width: usize,
    height: usize,
    points: usize,
    viewpoint: Viewpoint,
    data: DataFormat,
    /// Byte offset of the first data byte.
    data_start: usize,
    /// Line number of the DATA line.
    data_line: usize,
    record_size: usize,
}

/// Reads a PCD file.
pub fn read_pcd(path: &Path) -> Result<Cloud, CloudError> {
    let bytes = io::read_bytes(path)?;
    read_pcd_bytes(&bytes).map_err(|source| CloudError::Parse {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses PCD bytes (the whole file).
pub fn read_pcd_bytes(bytes: &[u8]) -> Result<Cloud, ParseError> {
    let h = parse_header(bytes)?;
    let n = h.points;
    let find = |name: &str| h.fields.iter().position(|f| f.name == name);
    let (ix, iy, iz) = match (find("x"), find("y"), find("z")) {
        (Some(x), Some(y), Some(z)) => (x, y, z),
        _ => {
            return Err(ParseError::line(
                h.data_line,
                "FIELDS has no x, y and z: this is not a point cloud with positions",
            ))
        }
    };
    let irgb = find("rgba").or_else(|| find("rgb"));
    let ilabel = find("label");
    for &i in [irgb, ilabel].iter().flatten() {
        if h.fields[i].size > 4 && h.fields[i].kind != Kind::F
            || h.fields[i].size != 4 && irgb == Some(i)
        {
            return Err(ParseError::line(
                h.data_line,
                format!(
                    "field {} has SIZE {}: expected 4 for a packed colour or label",
                    h.fields[i].name, h.fields[i].size
                ),
            ));
        }
    }
    let mut cloud = Cloud {
        width: h.width,
        height: h.height,
        points: Vec::with_capacity(n.min(bytes.len())),
        rgba: irgb.map(|_| Vec::with_capacity(n.min(bytes.len()))),
        label: ilabel.map(|_| Vec::with_capacity(n.min(bytes.len()))),
        viewpoint: h.viewpoint,
    };
    match h.data {
        DataFormat::Ascii => read_ascii(bytes, &h, [ix, iy, iz], irgb, ilabel, &mut cloud)?,
        DataFormat::Binary => {
            let need = n
                .checked_mul(h.record_size)
                .ok_or_else(|| ParseError::line(h.data_line, "POINTS × record size overflows"))?;
            let body = &bytes[h.data_start..];
            if body.len() < need {
                return Err(ParseError::byte(
                    bytes.len(),
                    format!(
                        "truncated binary data: {n} points of {} bytes need {need} bytes, the file has {}",
                        h.record_size,
                        body.len()
                    ),
                ));
            }
            read_columns(&h, &body[..need], [ix, iy, iz], irgb, ilabel, &mut cloud);
        }
        DataFormat::BinaryCompressed => {
            let body = &bytes[h.data_start..];
            if body.len() < 8 {
                return Err(ParseError::byte(
                    h.data_start,
                    "truncated binary_compressed data: the 8-byte size header is missing",
                ));
            }
            let csize = u32::from_le_bytes([body[0], body[1], body[2], body[3]]) as usize;
            let usize_ = u32::from_le_bytes([body[4], body[5], body[6], body[7]]) as usize;
            let need = n
                .checked_mul(h.record_size)
                .ok_or_else(|| ParseError::line(h.data_line, "POINTS × record size overflows"))?;
            if usize_ != need {
                return Err(ParseError::byte(
                    h.data_start + 4,
                    format!(
                        "uncompressed size {usize_} ≠ POINTS {n} × record size {} = {need}",
                        h.record_size
                    ),
                ));
            }
            if body.len() - 8 < csize {
                return Err(ParseError::byte(
                    bytes.len(),
                    format!(
                        "truncated binary_compressed data: header says {csize} compressed bytes, the file has {}",
                        body.len() - 8
                    ),
                ));
            }
            // LZF expands at most ~132× (a 2-byte back reference copies up to 264 bytes).
            if need > csize.saturating_mul(140) + 64 {
                return Err(ParseError::byte(
                    h.data_start,
                    format!("bad LZF block: {csize} compressed bytes cannot expand to {need}"),
                ));
            }
            read_compressed_columns(
                &h,
                &body[8..8 + csize],
                need,
                [ix, iy, iz],
                irgb,
                ilabel,
                crate::lzf::WINDOW,
                &mut cloud,
            )
            .map_err(|(off, msg)| {
                ParseError::byte(h.data_start + 8 + off, format!("bad LZF block: {msg}"))
            })?;
        }
    }
    Ok(cloud)
}

/// What a decoded field becomes: a coordinate of the points, their packed colours or labels.
#[derive(Debug, Clone, Copy)]
enum Role {
    Coord(usize),
    Rgb,
    Label,
}

/// The fields decoded, in FIELDS order, with their roles.
fn roles(xyz: [usize; 3], irgb: Option<usize>, ilabel: Option<usize>) -> Vec<(usize, Role)> {
    let mut r: Vec<(usize, Role)> = (0..3).map(|k| (xyz[k], Role::Coord(k))).collect();
    r.extend(irgb.map(|f| (f, Role::Rgb)));
    r.extend(ilabel.map(|f| (f, Role::Label)));
    r.sort_by_key(|&(f, _)| f);
    r
}

/// Decodes field `f`'s values of points `first..` into `cloud` as `role`: `data` holds whole
/// `stride`-byte records, each with the value `offset` bytes in. Colours and labels are appended,
/// so they must come in point order.
fn put_values(
    f: &Field,
    role: Role,
    data: &[u8],
    offset: usize,
    stride: usize,
    first: usize,
    cloud: &mut Cloud,
) {
    let size = f.size;
    let r = data
        .chunks_exact(stride)
        .map(move |r| &r[offset..offset + size]);
    match role {
        Role::Coord(k) => {
            let points = cloud.points[first..].iter_mut().zip(r);
            if (f.kind, f.size) == (Kind::F, 4) {
                for (p, r) in points {
                    p[k] = f32::from_le_bytes([r[0], r[1], r[2], r[3]]);
                }
            } else {
                for (p, r) in points {
                    p[k] = value(f, r) as f32;
                }
            }
        }
        Role::Rgb => {
            if let Some(v) = cloud.rgba.as_mut() {
                debug_assert_eq!(v.len(), first);
                v.extend(r.map(|r| u32::from_le_bytes([r[0], r[1], r[2], r[3]])));
            }
        }
        Role::Label => {
            if let Some(v) = cloud.label.as_mut() {
                debug_assert_eq!(v.len(), first);
                match (f.kind, f.size) {
                    (Kind::U | Kind::I, 1) => v.extend(r.map(|r| r[0] as u32)),
                    (Kind::U | Kind::I, 2) => {
                        v.extend(r.map(|r| u16::from_le_bytes([r[0], r[1]]) as u32))
                    }
                    (Kind::U | Kind::I, 4) => {
                        v.extend(r.map(|r| u32::from_le_bytes([r[0], r[1], r[2], r[3]])))
                    }
                    _ => v.extend(r.map(|r| value(f, r) as u32)),
                }
            }
        }
    }
}

/// Decodes the positions, colours and labels of all `h.points` points from `binary` data, one
/// field at a time. The caller has checked that `data` holds every record.
fn read_columns(
    h: &Header,
    data: &[u8],
    xyz: [usize; 3],
    irgb: Option<usize>,
    ilabel: Option<usize>,
    cloud: &mut Cloud,
) {
    let n = h.points;
    cloud.points.resize(n, [0.0; 3]);
    for (fi, role) in roles(xyz, irgb, ilabel) {
        let f = &h.fields[fi];
        put_values(
            f,
            role,
            &data[..n * h.record_size],
            f.offset,
            h.record_size,
            0,
            cloud,
        );
    }
}

/// [`read_columns`] for `binary_compressed` data: the LZF block `packed`, which expands to
/// `need` bytes, field-major (field f's values for all points start at n × the sum of the
/// earlier fields' widths, one value per field width). Decoded `window` bytes at a time
/// ([`crate::lzf::decompress_into`]), each stretch's values put into the cloud as it comes; a
/// value cut by a stretch's end waits in `carry` for the rest. Errors as the decoder's.
#[allow(clippy::too_many_arguments)]
fn read_compressed_columns(
    h: &Header,
    packed: &[u8],
    need: usize,
    xyz: [usize; 3],
    irgb: Option<usize>,
    ilabel: Option<usize>,
    window: usize,
    cloud: &mut Cloud,
) -> Result<(), (usize, String)> {
    let n = h.points;
    cloud.points.resize(n, [0.0; 3]);
    // Each decoded field: its role, where its column starts and each value's width.
    let columns: Vec<(&Field, Role, usize, usize)> = roles(xyz, irgb, ilabel)
        .into_iter()
        .map(|(fi, role)| {
            let f = &h.fields[fi];
            (f, role, f.offset * n, f.size * f.count)
        })
        .collect();
    let mut carry: Vec<u8> = Vec::new();
    crate::lzf::decompress_into(packed, need, window, |start, bytes| {
        let end = start + bytes.len();
        for &(f, role, c0, width) in &columns {
            let (s, e) = (start.max(c0), end.min(c0 + n * width));
            if s >= e {
                continue;
            }
            let mut seg = &bytes[s - start..e - start];
            let mut pos = s - c0;
            if pos % width != 0 {
                // The rest of a value the last stretch began.
                let take = (width - pos % width).min(seg.len());
                carry.extend_from_slice(&seg[..take]);
                seg = &seg[take..];
                pos += take;
                if carry.len() == width {
                    put_values(f, role, &carry, 0, width, pos / width - 1, cloud);
                    carry.clear();
                }
            }
            let whole = seg.len() / width * width;
            put_values(f, role, &seg[..whole], 0, width, pos / width, cloud);
            carry.extend_from_slice(&seg[whole..]);
        }
    })
}

/// A binary value of field `f` (its `f.size` bytes), as f64.
fn value(f: &Field, b: &[u8]) -> f64 {
    match (f.kind, f.size) {
        (Kind::F, 4) => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        (Kind::F, _) => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        (Kind::I, 1) => b[0] as i8 as f64,
        (Kind::I, 2) => i16::from_le_bytes([b[0], b[1]]) as f64,
        (Kind::I, 4) => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        (Kind::I, _) => i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f64,
        (Kind::U, 1) => b[0] as f64,
        (Kind::U, 2) => u16::from_le_bytes([b[0], b[1]]) as f64,
        (Kind::U, 4) => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        (Kind::U, _) => u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f64,
    }
}

fn read_ascii(
    bytes: &[u8],
    h: &Header,
    xyz: [usize; 3],
    irgb: Option<usize>,
    ilabel: Option<usize>,
    cloud: &mut Cloud,
) -> Result<(), ParseError> {
    // Token index of each field's first element.
    let mut tok_start = Vec::with_capacity(h.fields.len());
    let mut t = 0;
    for f in &h.fields {
        tok_start.push(t);
        t += f.count;
    }
    let ntok = t;
    let body = std::str::from_utf8(&bytes[h.data_start..]).map_err(|e| {
        ParseError::byte(
            h.data_start + e.valid_up_to(),
            "ascii data is not valid UTF-8",
        )
    })?;
    let mut lines = body
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let mut toks: Vec<&str> = Vec::with_capacity(ntok);
    for p in 0..h.points {
        let Some((li, line)) = lines.next() else {
            return Err(ParseError::line(
                h.data_line + 1 + p,
                format!("truncated ascii data: {p} of {} points present", h.points),
            ));
        };
        let lineno = h.data_line + 1 + li;
        toks.clear();
        toks.extend(line.split_ascii_whitespace());
        if toks.len() != ntok {
            return Err(ParseError::line(
                lineno,
                format!(
                    "{} values on the line, FIELDS/COUNT declare {ntok}",
                    toks.len()
                ),
            ));
        }
        let mut pt = [0f32; 3];
        for (k, &fi) in xyz.iter().enumerate() {
            let s = toks[tok_start[fi]];
            pt[k] = parse_float(s).ok_or_else(|| {
                ParseError::line(
                    lineno,
                    format!("field {}: {s:?} is not a number", h.fields[fi].name),
                )
            })?;
        }
        cloud.points.push(pt);
        if let (Some(fi), Some(v)) = (irgb, cloud.rgba.as_mut()) {
            let s = toks[tok_start[fi]];
            let c = if s.bytes().all(|b| b.is_ascii_digit()) {
                s.parse::<u32>().ok()
            } else if h.fields[fi].kind == Kind::F {
                parse_float(s).map(f32::to_bits)
            } else {
                None
            };
            v.push(c.ok_or_else(|| {
                ParseError::line(
                    lineno,
                    format!("field {}: {s:?} is not a packed colour", h.fields[fi].name),
                )
            })?);
        }
        if let (Some(fi), Some(v)) = (ilabel, cloud.label.as_mut()) {
            let s = toks[tok_start[fi]];
            let l = s
                .parse::<u32>()
                .ok()
                .or_else(|| parse_float(s).filter(|x| *x >= 0.0).map(|x| x as u32));
            v.push(l.ok_or_else(|| {
                ParseError::line(
                    lineno,
                    format!("field label: {s:?} is not an unsigned integer"),
                )
            })?);
        }
    }
    Ok(())
}

fn parse_float(s: &str) -> Option<f32> {
    match s {
        "nan" | "NaN" | "-nan" | "-NaN" | "NAN" => Some(f32::NAN),
        _ => s.parse::<f32>().ok(),
    }
}

fn parse_header(bytes: &[u8]) -> Result<Header, ParseError> {
    let mut pos = 0usize;
    let mut lineno = 0usize;
    let mut names: Option<(usize, Vec<String>)> = None;
    let mut sizes: Option<(usize, Vec<usize>)> = None;
    let mut kinds: Option<(usize, Vec<Kind>)> = None;
    let mut counts: Option<(usize, Vec<usize>)> = None;
    let mut width = None;
    let mut height = None;
    let mut points = None;
    let mut viewpoint = Viewpoint::default();
    loop {
        if pos >= bytes.len() {
            return Err(ParseError::line(
                lineno.max(1),
                "header ends before a DATA line",
            ));
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|e| pos + e + 1)
            .unwrap_or(bytes.len());
        lineno += 1;
        let raw = &bytes[pos..end];
        pos = end;
        let line = std::str::from_utf8(raw)
            .map_err(|_| ParseError::line(lineno, "header line is not valid text"))?
            .trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut it = line.split_ascii_whitespace();
        let key = it.next().unwrap_or_default().to_ascii_uppercase();
        let rest: Vec<&str> = it.collect();
        let one_usize = |what: &str| -> Result<usize, ParseError> {
            match rest.as_slice() {
                [v] => v.parse::<usize>().map_err(|_| {
                    ParseError::line(
                        lineno,
                        format!("{what} {v:?} is not a non-negative integer"),
                    )
                }),
                _ => Err(ParseError::line(lineno, format!("{what} takes one value"))),
            }
        };
        match key.as_str() {
            "VERSION" => {}
            "FIELDS" | "COLUMNS" => {
                names = Some((lineno, rest.iter().map(|s| s.to_string()).collect()))
            }
            "SIZE" => {
                let v = rest
                    .iter()
                    .map(|s| match s.parse::<usize>() {
                        Ok(n @ (1 | 2 | 4 | 8)) => Ok(n),
                        _ => Err(ParseError::line(
                            lineno,
                            format!("SIZE {s:?}: expected 1, 2, 4 or 8"),
                        )),
                    })
                    .collect::<Result<_, _>>()?;
                sizes = Some((lineno, v));
            }
            "TYPE" => {
                let v = rest
                    .iter()
                    .map(|s| match *s {
                        "F" | "f" => Ok(Kind::F),
                        "I" | "i" => Ok(Kind::I),
                        "U" | "u" => Ok(Kind::U),
                        other => Err(ParseError::line(
                            lineno,
                            format!("unknown TYPE {other:?}: expected F, I or U"),
                        )),
                    })
                    .collect::<Result<_, _>>()?;
                kinds = Some((lineno, v));
            }
            "COUNT" => {
                let v = rest
                    .iter()
                    .map(|s| match s.parse::<usize>() {
                        Ok(n) if (1..=1 << 20).contains(&n) => Ok(n),
                        _ => Err(ParseError::line(
                            lineno,
                            format!("COUNT {s:?}: expected a positive integer"),
                        )),
                    })
                    .collect::<Result<_, _>>()?;
                counts = Some((lineno, v));
            }
            "WIDTH" => width = Some(one_usize("WIDTH")?),
            "HEIGHT" => height = Some(one_usize("HEIGHT")?),
            "POINTS" => points = Some((lineno, one_usize("POINTS")?)),
            "VIEWPOINT" => {
                let v: Vec<f64> = rest
                    .iter()
                    .map(|s| s.parse::<f64>().ok().filter(|x| x.is_finite()))
                    .collect::<Option<_>>()
                    .filter(|v: &Vec<f64>| v.len() == 7)
                    .ok_or_else(|| {
                        ParseError::line(lineno, "VIEWPOINT takes 7 numbers: tx ty tz qw qx qy qz")
                    })?;
                viewpoint = Viewpoint {
                    translation: [v[0], v[1], v[2]],
                    rotation_wxyz: [v[3], v[4], v[5], v[6]],
                };
            }
            "DATA" => {
                let data = match rest.as_slice() {
                    ["ascii"] => DataFormat::Ascii,
                    ["binary"] => DataFormat::Binary,
                    ["binary_compressed"] => DataFormat::BinaryCompressed,
                    _ => {
                        return Err(ParseError::line(
                            lineno,
                            format!(
                                "DATA {:?}: expected ascii, binary or binary_compressed",
                                rest.join(" ")
                            ),
                        ))
                    }
                };
                let (nl, names) =
                    names.ok_or_else(|| ParseError::line(lineno, "no FIELDS line before DATA"))?;
                let (sl, sizes) =
                    sizes.ok_or_else(|| ParseError::line(lineno, "no SIZE line before DATA"))?;
                let (tl, kinds) =
                    kinds.ok_or_else(|| ParseError::line(lineno, "no TYPE line before DATA"))?;
                if sizes.len() != names.len() {
                    return Err(ParseError::line(
                        sl,
                        format!(
                            "SIZE has {} entries, FIELDS (line {nl}) has {}",
                            sizes.len(),
                            names.len()
                        ),
                    ));
                }
                if kinds.len() != names.len() {
                    return Err(ParseError::line(
                        tl,
                        format!(
                            "TYPE has {} entries, FIELDS (line {nl}) has {}",
                            kinds.len(),
                            names.len()
                        ),
                    ));
                }
                let counts = match counts {
                    Some((cl, c)) if c.len() != names.len() => {
                        return Err(ParseError::line(
                            cl,
                            format!(
                                "COUNT has {} entries, FIELDS (line {nl}) has {}",
                                c.len(),
                                names.len()
                            ),
                        ))
                    }
                    Some((_, c)) => c,
                    None => vec![1; names.len()],
                };
                let mut fields = Vec::with_capacity(names.len());
                let mut offset = 0usize;
                for i in 0..names.len() {
                    if kinds[i] == Kind::F && !matches!(sizes[i], 4 | 8) {
                        return Err(ParseError::line(
                            tl,
                            format!(
                                "field {}: TYPE F needs SIZE 4 or 8, not {}",
                                names[i], sizes[i]
                            ),
                        ));
                    }
                    fields.push(Field {
                        name: names[i].clone(),
                        size: sizes[i],
                        kind: kinds[i],
                        count: counts[i],
                        offset,
                    });
                    offset += sizes[i] * counts[i];
                }
                let width =
                    width.ok_or_else(|| ParseError::line(lineno, "no WIDTH line before DATA"))?;
                let height = height.unwrap_or(1);
                let wh = width
                    .checked_mul(height)
                    .ok_or_else(|| ParseError::line(lineno, "WIDTH × HEIGHT overflows"))?;
                let points = match points {
                    Some((pl, p)) if p != wh => {
                        return Err(ParseError::line(
                            pl,
                            format!("POINTS {p} ≠ WIDTH {width} × HEIGHT {height} = {wh}"),
                        ))
                    }
                    Some((_, p)) => p,
                    None => wh,
                };
                return Ok(Header {
                    fields,
                    width,
                    height,
                    points,
                    viewpoint,
                    data,
                    data_start: pos,
                    data_line: lineno,
                    record_size: offset,
                });
            }
            other => {
                return Err(ParseError::line(
                    lineno,
                    format!("unknown header keyword {other:?}"),
                ));
            }
        }
    }
}

/// Serialises a cloud as PCD v0.7 with fields `x y z`, plus `rgba` and `label` when present.
pub fn write_pcd_bytes(cloud: &Cloud, format: DataFormat) -> Vec<u8> {
    let n = cloud.points.len();
    let has_rgba = cloud.rgba.as_ref().is_some_and(|v| v.len() == n);
    let has_label = cloud.label.as_ref().is_some_and(|v| v.len() == n);
    let mut fields = String::from("x y z");
    let mut size = String::from("4 4 4");
    let mut kind = String::from("F F F");
    let mut count = String::from("1 1 1");
    for (on, name) in [(has_rgba, "rgba"), (has_label, "label")] {
        if on {
            fields += &format!(" {name}");
            size += " 4";
            kind += " U";
            count += " 1";
        }
    }
    let (w, h) = if cloud.width * cloud.height == n {
        (cloud.width, cloud.height)
    } else {
        (n, 1)
    };
    let vp = &cloud.viewpoint;
    let data = match format {
        DataFormat::Ascii => "ascii",
        DataFormat::Binary => "binary",
        DataFormat::BinaryCompressed => "binary_compressed",
    };
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {kind}\nCOUNT {count}\nWIDTH {w}\nHEIGHT {h}\nVIEWPOINT {} {} {} {} {} {} {}\nPOINTS {n}\nDATA {data}\n",
        vp.translation[0], vp.translation[1], vp.translation[2],
        vp.rotation_wxyz[0], vp.rotation_wxyz[1], vp.rotation_wxyz[2], vp.rotation_wxyz[3]
    )
    .into_bytes();
    let rgba = cloud.rgba.as_deref().filter(|_| has_rgba);
    let label = cloud.label.as_deref().filter(|_| has_label);
    match format {
        DataFormat::Ascii => {
            use std::fmt::Write;
            let mut s = String::with_capacity(n * 24);
            for i in 0..n {
                let p = cloud.points[i];
                for (k, c) in p.iter().enumerate() {
                    if k > 0 {
                        s.push(' ');
                    }
                    if c.is_nan() {
                        s.push_str("nan");
                    } else {
                        let _ = write!(s, "{c}");
                    }
                }
                if let Some(r) = rgba {
                    let _ = write!(s, " {}", r[i]);
                }
                if let Some(l) = label {
                    let _ = write!(s, " {}", l[i]);
                }
                s.push('\n');
            }
            out.extend_from_slice(s.as_bytes());
        }
        DataFormat::Binary => {
            for i in 0..n {
                for c in cloud.points[i] {
                    out.extend_from_slice(&c.to_le_bytes());
                }
                if let Some(r) = rgba {
                    out.extend_from_slice(&r[i].to_le_bytes());
                }
                if let Some(l) = label {
                    out.extend_from_slice(&l[i].to_le_bytes());
                }
            }
        }
        DataFormat::BinaryCompressed => {
            let mut raw = Vec::with_capacity(n * 20);
            for k in 0..3 {
                for p in &cloud.points {
                    raw.extend_from_slice(&p[k].to_le_bytes());
                }
            }
            for v in [rgba, label].into_iter().flatten() {
                for x in v {
                    raw.extend_from_slice(&x.to_le_bytes());
                }
            }
            let c = crate::lzf::compress(&raw);
            out.extend_from_slice(&(c.len() as u32).to_le_bytes());
            out.extend_from_slice(&(raw.len() as u32).to_le_bytes());
            out.extend_from_slice(&c);
        }
    }
    out
}

/// Writes a cloud to a PCD file atomically.
pub fn write_pcd(path: &Path, cloud: &Cloud, format: DataFormat) -> Result<(), CloudError> {
    io::write_atomic(path, &write_pcd_bytes(cloud, format))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Cloud {
        Cloud {
            width: 2,
            height: 2,
            points: vec![
                [0.0, 1.0, 2.0],
                [f32::NAN; 3],
                [-1.5, 0.25, 3.0],
                [1e-3, 2e3, -0.5],
            ],
            rgba: Some(vec![0xff102030, 0, 7, 0xffffffff]),
            label: Some(vec![1, 0, 20, 31]),
            viewpoint: Viewpoint {
                translation: [0.1, 0.2, 0.3],
                rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
            },
        }
    }

    fn same(a: &Cloud, b: &Cloud) {
        assert_eq!((a.width, a.height), (b.width, b.height));
        assert_eq!(a.rgba, b.rgba);
        assert_eq!(a.label, b.label);
        assert_eq!(a.viewpoint, b.viewpoint);
        for (p, q) in a.points.iter().zip(&b.points) {
            for k in 0..3 {
                assert!(
                    p[k] == q[k] || p[k].is_nan() && q[k].is_nan(),
                    "{p:?} vs {q:?}"
                );
            }
        }
    }

    #[test]
    fn round_trips_every_format() {
        let c = sample();
        for f in [
            DataFormat::Ascii,
            DataFormat::Binary,
            DataFormat::BinaryCompressed,
        ] {
            let back = read_pcd_bytes(&write_pcd_bytes(&c, f)).unwrap();
            same(&c, &back);
        }
    }

    #[test]
    fn fields_are_found_by_name_and_others_skipped() {
        let txt = "VERSION 0.7\nFIELDS label _ z normal_x y x rgb\nSIZE 4 1 8 4 2 4 4\nTYPE U U F F I F F\nCOUNT 1 3 1 1 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n";
        let mut b = txt.as_bytes().to_vec();
        b.extend_from_slice(&42u32.to_le_bytes());
        b.extend_from_slice(&[9, 9, 9]);
        b.extend_from_slice(&3.5f64.to_le_bytes());
        b.extend_from_slice(&0.0f32.to_le_bytes());
        b.extend_from_slice(&(-7i16).to_le_bytes());
        b.extend_from_slice(&1.25f32.to_le_bytes());
        b.extend_from_slice(&0x00ff8000u32.to_le_bytes());
        let c = read_pcd_bytes(&b).unwrap();
        assert_eq!(c.points, vec![[1.25, -7.0, 3.5]]);
        assert_eq!(c.label, Some(vec![42]));
        assert_eq!(c.rgba, Some(vec![0x00ff8000]));
    }

    #[test]
    fn mixed_types_and_counts_decode_point_by_point_in_both_binary_layouts() {
        // x F8, 3 padding bytes, y I2, z U4, label U2, rgb U4: strides differ per field.
        let hdr = |data: &str| {
            format!("VERSION 0.7\nFIELDS x _ y z label rgb\nSIZE 8 1 2 4 2 4\nTYPE F U I U U U\nCOUNT 1 3 1 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA {data}\n")
        };
        let xs = [0.5f64, -1.25, 2.0];
        let ys = [-3i16, 4, -5];
        let zs = [6u32, 7, 8];
        let labels = [10u16, 20, 65535];
        let rgbs = [0x00ff0000u32, 0x0000ff00, 0x000000ff];
        let field = |f: usize, i: usize| -> Vec<u8> {
            match f {
                0 => xs[i].to_le_bytes().to_vec(),
                1 => vec![i as u8; 3],
                2 => ys[i].to_le_bytes().to_vec(),
                3 => zs[i].to_le_bytes().to_vec(),
                4 => labels[i].to_le_bytes().to_vec(),
                _ => rgbs[i].to_le_bytes().to_vec(),
            }
        };
        let mut binary = hdr("binary").into_bytes();
        for i in 0..3 {
            for f in 0..6 {
                binary.extend(field(f, i));
            }
        }
        let raw: Vec<u8> = (0..6)
            .flat_map(|f| (0..3).flat_map(move |i| field(f, i)))
            .collect();
        let packed = crate::lzf::compress(&raw);
        let mut compressed = hdr("binary_compressed").into_bytes();
        compressed.extend((packed.len() as u32).to_le_bytes());
        compressed.extend((raw.len() as u32).to_le_bytes());
        compressed.extend(packed);
        for bytes in [binary, compressed] {
            let c = read_pcd_bytes(&bytes).unwrap();
            assert_eq!(
                c.points,
                vec![[0.5, -3.0, 6.0], [-1.25, 4.0, 7.0], [2.0, -5.0, 8.0]]
            );
            assert_eq!(c.label, Some(vec![10, 20, 65535]));
            assert_eq!(c.rgba, Some(rgbs.to_vec()));
        }
    }

    #[test]
    fn a_compressed_cloud_larger_than_the_decoding_window_reads_as_its_binary_twin() {
        // The layout above, 60 000 points (1.4 MB expanded, several LZF windows): values cut
        // by a window's end wait for their rest. Runs of repeated points give back references,
        // the others literal runs.
        let n = 60_000usize;
        let hdr = |data: &str| {
            format!("VERSION 0.7\nFIELDS x _ y z label rgb\nSIZE 8 1 2 4 2 4\nTYPE F U I U U U\nCOUNT 1 3 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA {data}\n")
        };
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        let mut rows: Vec<(f64, i16, u32, u16, u32)> = Vec::with_capacity(n);
        while rows.len() < n {
            let r = (
                f64::from(next() % 100_000) / 1000.0 - 50.0,
                (next() % 60_000) as i16,
                next(),
                next() as u16,
                next(),
            );
            let repeat = if next() % 4 == 0 {
                1 + next() as usize % 40
            } else {
                1
            };
            for _ in 0..repeat.min(n - rows.len()) {
                rows.push(r);
            }
        }
        let field = |f: usize, r: &(f64, i16, u32, u16, u32)| -> Vec<u8> {
            match f {
                0 => r.0.to_le_bytes().to_vec(),
                1 => vec![7; 3],
                2 => r.1.to_le_bytes().to_vec(),
                3 => r.2.to_le_bytes().to_vec(),
                4 => r.3.to_le_bytes().to_vec(),
                _ => r.4.to_le_bytes().to_vec(),
            }
        };
        let mut binary = hdr("binary").into_bytes();
        for r in &rows {
            for f in 0..6 {
                binary.extend(field(f, r));
            }
        }
        let raw: Vec<u8> = (0..6)
            .flat_map(|f| rows.iter().flat_map(move |r| field(f, r)))
            .collect();
        assert!(raw.len() > 4 * crate::lzf::WINDOW);
        let packed = crate::lzf::compress(&raw);
        let mut compressed = hdr("binary_compressed").into_bytes();
        compressed.extend((packed.len() as u32).to_le_bytes());
        compressed.extend((raw.len() as u32).to_le_bytes());
        compressed.extend(packed);
        let want_points: Vec<[f32; 3]> = rows
            .iter()
            .map(|r| [r.0 as f32, f32::from(r.1), r.2 as f32])
            .collect();
        let want_labels: Vec<u32> = rows.iter().map(|r| u32::from(r.3)).collect();
        let want_rgba: Vec<u32> = rows.iter().map(|r| r.4).collect();
        let check = |c: &Cloud| {
            assert!(c.points == want_points, "points differ");
            assert!(c.label.as_ref() == Some(&want_labels), "labels differ");
            assert!(c.rgba.as_ref() == Some(&want_rgba), "colours differ");
        };
        check(&read_pcd_bytes(&binary).unwrap());
        check(&read_pcd_bytes(&compressed).unwrap());
        // Smaller windows, of odd sizes, so that their ends cut values of every field (the
        // default window's happen to fall between values here).
        let h = parse_header(&compressed).unwrap();
        let body = &compressed[h.data_start + 8..];
        let mut cut = 0;
        for window in [16 << 10, (16 << 10) + 1, (16 << 10) + 3, (20 << 10) + 5] {
            let mut c = Cloud {
                width: n,
                height: 1,
                points: Vec::new(),
                rgba: Some(Vec::new()),
                label: Some(Vec::new()),
                viewpoint: h.viewpoint,
            };
            read_compressed_columns(
                &h,
                body,
                raw.len(),
                [0, 2, 3],
                Some(5),
                Some(4),
                window,
                &mut c,
            )
            .unwrap();
            check(&c);
            crate::lzf::decompress_into(body, raw.len(), window, |start, _| {
                cut += usize::from(start % 2 == 1);
            })
            .unwrap();
        }
        assert!(cut > 10, "window ends at odd offsets: {cut}");
    }

    #[test]
    fn ascii_rgb_float_and_integer() {
        let bits = 0x00102030u32;
        let txt = format!(
            "FIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3 {:e}\nnan nan nan {bits}\n",
            f32::from_bits(bits)
        );
        let c = read_pcd_bytes(txt.as_bytes()).unwrap();
        assert_eq!(c.rgba, Some(vec![bits, bits]));
        assert!(c.points[1][0].is_nan());
    }

    fn err(s: &str) -> ParseError {
        read_pcd_bytes(s.as_bytes()).unwrap_err()
    }

    #[test]
    fn errors_name_the_line_and_problem() {
        let e =
            err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 3\nDATA ascii\n");
        assert_eq!(e.location, crate::Location::Line(6));
        assert_eq!(e.message, "POINTS 3 ≠ WIDTH 2 × HEIGHT 2 = 4");
        let e = err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nWIDTH 1\nDATA ascii\n");
        assert_eq!(
            e.to_string(),
            "line 3: unknown TYPE \"Q\": expected F, I or U"
        );
        let e = err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA ascii\n1 2 3\n");
        assert!(e.message.starts_with("truncated ascii data: 1 of 2"), "{e}");
        let e = err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA binary\n12345678");
        assert!(e.message.starts_with("truncated binary data"), "{e}");
        let e = err("FIELDS a b\nSIZE 4 4\nTYPE F F\nWIDTH 1\nDATA ascii\n1 2\n");
        assert!(e.message.contains("no x, y and z"), "{e}");
    }

    #[test]
    fn bad_lzf_block_is_reported() {
        let c = sample();
        let mut b = write_pcd_bytes(&c, DataFormat::BinaryCompressed);
        let n = b.len();
        b[n - 3] = 0xff; // corrupt a control byte near the end
        b[n - 1] = 0xff;
        match read_pcd_bytes(&b) {
            Err(e) => assert!(e.message.contains("LZF"), "{e}"),
            Ok(back) => assert_ne!(back, c),
        }
    }
}

#[cfg(test)]
mod robustness {
    use super::*;
    use proptest::prelude::*;

    fn valid(format: DataFormat) -> Vec<u8> {
        let c = Cloud {
            width: 4,
            height: 3,
            points: (0..12)
                .map(|i| {
                    [
                        i as f32 * 0.1,
                        -(i as f32),
                        if i % 5 == 0 { f32::NAN } else { 1.0 },
                    ]
                })
                .collect(),
            rgba: Some((0..12).collect()),
            label: Some((0..12).map(|i| i * 10).collect()),
            ..Cloud::default()
        };
        write_pcd_bytes(&c, format)
    }

    proptest! {
        /// Truncated or corrupted files give an error or a cloud, never a panic, and a cloud's
        /// fields all have one entry per point.
        #[test]
        fn corrupted_files_never_panic(fmt in 0usize..3, cut in 0usize..400, flips in proptest::collection::vec((0usize..400, any::<u8>()), 0..6)) {
            let format = [DataFormat::Ascii, DataFormat::Binary, DataFormat::BinaryCompressed][fmt];
            let mut b = valid(format);
            for (at, v) in flips {
                if at < b.len() {
                    b[at] = v;
                }
            }
            b.truncate(cut.min(b.len()));
            if let Ok(c) = read_pcd_bytes(&b) {
                prop_assert_eq!(c.points.len(), c.width * c.height);
                if let Some(l) = &c.label {
                    prop_assert_eq!(l.len(), c.points.len());
                }
            }
        }
    }
}
