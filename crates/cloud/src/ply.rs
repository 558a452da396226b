//! PLY (Stanford polygon format), read: `ascii`, `binary_little_endian` and `binary_big_endian`.
//! The `vertex` element's `x y z` become the points; every other property and element (faces,
//! with their list properties, included) is skipped correctly.

use crate::{io, Cloud, CloudError, ParseError};
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Fmt {
    Ascii,
    Le,
    Be,
}

#[derive(Debug, Clone, Copy)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
    fn read(self, b: &[u8], fmt: Fmt) -> f64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if fmt == Fmt::Be {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => rd!(i16, 2),
            Self::U16 => rd!(u16, 2),
            Self::I32 => rd!(i32, 4),
            Self::U32 => rd!(u32, 4),
            Self::F32 => rd!(f32, 4),
            Self::F64 => rd!(f64, 8),
        }
    }
}

#[derive(Debug)]
enum Prop {
    Scalar(String, Scalar),
    List(Scalar, Scalar),
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Prop>,
}

/// Reads a PLY file.
pub fn read_ply(path: &Path) -> Result<Cloud, CloudError> {
    let bytes = io::read_bytes(path)?;
    read_ply_bytes(&bytes).map_err(|source| CloudError::Parse {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses PLY bytes (the whole file).
pub fn read_ply_bytes(bytes: &[u8]) -> Result<Cloud, ParseError> {
    let mut pos = 0;
    let mut lineno = 0;
    let mut fmt = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        if pos >= bytes.len() {
            return Err(ParseError::line(
                lineno.max(1),
                "header ends before end_header",
            ));
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|e| pos + e + 1)
            .unwrap_or(bytes.len());
        lineno += 1;
        let line = std::str::from_utf8(&bytes[pos..end])
            .map_err(|_| ParseError::line(lineno, "header line is not valid text"))?
            .trim()
            .to_string();
        pos = end;
        let t: Vec<&str> = line.split_ascii_whitespace().collect();
        if lineno == 1 {
            if t.as_slice() != ["ply"] {
                return Err(ParseError::line(
                    1,
                    "not a PLY file: the first line must be \"ply\"",
                ));
            }
            continue;
        }
        match t.as_slice() {
            [] => {}
            ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _v] => {
                fmt = Some(match *f {
                    "ascii" => Fmt::Ascii,
                    "binary_little_endian" => Fmt::Le,
                    "binary_big_endian" => Fmt::Be,
                    other => {
                        return Err(ParseError::line(
                            lineno,
                            format!("unknown PLY format {other:?}"),
                        ))
                    }
                })
            }
            ["element", name, count] => {
                let count = count.parse().map_err(|_| {
                    ParseError::line(
                        lineno,
                        format!("element {name}: count {count:?} is not an integer"),
                    )
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            ["property", "list", ct, it, _name] => {
                let (Some(c), Some(i)) = (Scalar::parse(ct), Scalar::parse(it)) else {
                    return Err(ParseError::line(
                        lineno,
                        format!("unknown property type in {line:?}"),
                    ));
                };
                elements
                    .last_mut()
                    .ok_or_else(|| ParseError::line(lineno, "property before any element"))?
                    .props
                    .push(Prop::List(c, i));
            }
            ["property", ty, name] => {
                let s = Scalar::parse(ty).ok_or_else(|| {
                    ParseError::line(lineno, format!("unknown property type {ty:?}"))
                })?;
                elements
                    .last_mut()
                    .ok_or_else(|| ParseError::line(lineno, "property before any element"))?
                    .props
                    .push(Prop::Scalar(name.to_string(), s));
            }
            ["end_header"] => break,
            _ => {
                return Err(ParseError::line(
                    lineno,
                    format!("unexpected header line {line:?}"),
                ))
            }
        }
    }
    let fmt = fmt.ok_or_else(|| ParseError::line(lineno, "no format line in the header"))?;
    let vi = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| ParseError::line(lineno, "no vertex element"))?;
    let xyz_idx: Vec<Option<usize>> = ["x", "y", "z"]
        .iter()
        .map(|n| {
            elements[vi]
                .props
                .iter()
                .position(|p| matches!(p, Prop::Scalar(m, _) if m == n))
        })
        .collect();
    let [Some(ix), Some(iy), Some(iz)] = [xyz_idx[0], xyz_idx[1], xyz_idx[2]] else {
        return Err(ParseError::line(lineno, "vertex element lacks x, y or z"));
    };
    let mut points = Vec::with_capacity(elements[vi].count.min(bytes.len() / 3));
    if fmt == Fmt::Ascii {
        let body = std::str::from_utf8(&bytes[pos..]).map_err(|e| {
            ParseError::byte(pos + e.valid_up_to(), "ascii body is not valid UTF-8")
        })?;
        let mut lines = body
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        for (ei, e) in elements.iter().enumerate() {
            for r in 0..e.count {
                let Some((li, l)) = lines.next() else {
                    return Err(ParseError::line(
                        lineno + 1 + r,
                        format!("truncated: element {} has {r} of {} rows", e.name, e.count),
                    ));
                };
                let ln = lineno + 1 + li;
                let toks: Vec<&str> = l.split_ascii_whitespace().collect();
                let mut k = 0;
                let mut vals = [0f64; 3];
                for (pi, p) in e.props.iter().enumerate() {
                    let tok = |k: usize| -> Result<f64, ParseError> {
                        toks.get(k)
                            .and_then(|s| s.parse::<f64>().ok())
                            .ok_or_else(|| {
                                ParseError::line(
                                    ln,
                                    format!(
                                        "element {}: value {} missing or not a number",
                                        e.name,
                                        k + 1
                                    ),
                                )
                            })
                    };
                    match p {
                        Prop::Scalar(..) => {
                            let v = tok(k)?;
                            if ei == vi {
                                for (j, &want) in [ix, iy, iz].iter().enumerate() {
                                    if pi == want {
                                        vals[j] = v;
                                    }
                                }
                            }
                            k += 1;
                        }
                        Prop::List(..) => {
                            let n = tok(k)?;
                            if !(0.0..=1e6).contains(&n) {
                                return Err(ParseError::line(
                                    ln,
                                    format!("list length {n} out of range"),
                                ));
                            }
                            k += 1 + n as usize;
                        }
                    }
                }
                if ei == vi {
                    points.push([vals[0] as f32, vals[1] as f32, vals[2] as f32]);
                }
            }
        }
    } else {
        let mut off = pos;
        for (ei, e) in elements.iter().enumerate() {
            for r in 0..e.count {
                let mut vals = [0f64; 3];
                for (pi, p) in e.props.iter().enumerate() {
                    let trunc = || {
                        ParseError::byte(
                            bytes.len(),
                            format!(
                                "truncated binary data in element {} row {r} of {}",
                                e.name, e.count
                            ),
                        )
                    };
                    match p {
                        Prop::Scalar(_, s) => {
                            let b = bytes.get(off..off + s.size()).ok_or_else(trunc)?;
                            if ei == vi {
                                for (j, &want) in [ix, iy, iz].iter().enumerate() {
                                    if pi == want {
                                        vals[j] = s.read(b, fmt);
                                    }
                                }
                            }
                            off += s.size();
                        }
                        Prop::List(c, i) => {
                            let b = bytes.get(off..off + c.size()).ok_or_else(trunc)?;
                            let n = c.read(b, fmt);
                            if !(0.0..=1e6).contains(&n) {
                                return Err(ParseError::byte(
                                    off,
                                    format!("list length {n} out of range"),
                                ));
                            }
                            off += c.size() + n as usize * i.size();
                        }
                    }
                }
                if ei == vi {
                    points.push([vals[0] as f32, vals[1] as f32, vals[2] as f32]);
                }
            }
            if ei == vi {
                break;
            }
        }
    }
    Ok(Cloud::from_points(points))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_with_faces() {
        let s = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty uchar red\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n1 2 255 3\n4 5 0 6\n3 0 1 1\n";
        let c = read_ply_bytes(s.as_bytes()).unwrap();
        assert_eq!(c.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    }

    #[test]
    fn binary_both_endians() {
        for (name, be) in [("binary_little_endian", false), ("binary_big_endian", true)] {
            let mut b = format!("ply\nformat {name} 1.0\nelement vertex 1\nproperty double x\nproperty float y\nproperty float z\nend_header\n").into_bytes();
            let f = |x: f32| if be { x.to_be_bytes() } else { x.to_le_bytes() };
            b.extend_from_slice(&if be {
                0.5f64.to_be_bytes()
            } else {
                0.5f64.to_le_bytes()
            });
            b.extend_from_slice(&f(-1.0));
            b.extend_from_slice(&f(2.0));
            assert_eq!(read_ply_bytes(&b).unwrap().points, vec![[0.5, -1.0, 2.0]]);
        }
    }

    #[test]
    fn truncated_binary_is_an_error() {
        let b = b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0";
        let e = read_ply_bytes(b).unwrap_err();
        assert!(e.message.contains("truncated"), "{e}");
    }
}

#[cfg(test)]
mod robustness {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn corrupted_files_never_panic(cut in 0usize..300, flips in proptest::collection::vec((0usize..300, any::<u8>()), 0..6), binary in any::<bool>()) {
            let mut b = if binary {
                let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
                for i in 0..9 {
                    b.extend_from_slice(&(i as f32).to_le_bytes());
                }
                b.push(3);
                for i in 0..3i32 {
                    b.extend_from_slice(&i.to_le_bytes());
                }
                b
            } else {
                b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 1 1\n3 0 1 1\n".to_vec()
            };
            for (at, v) in flips {
                if at < b.len() {
                    b[at] = v;
                }
            }
            b.truncate(cut.min(b.len()));
            let _ = read_ply_bytes(&b);
        }
    }
}
