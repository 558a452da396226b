//! Triangle meshes: OBJ and STL readers, and built-in procedural meshes (a mug with a handle).

use nalgebra::Point3;
use std::path::Path;

/// An indexed triangle mesh, metres.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// A mesh file error: the file, the line (OBJ) or byte (STL), and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {location}: {message}")]
pub struct MeshError {
    /// The file.
    pub path: String,
    /// "line N" or "byte N".
    pub location: String,
    /// What is wrong.
    pub message: String,
}

impl Mesh {
    /// Axis-aligned bounds (min, max).
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for v in &self.vertices {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        (lo, hi)
    }

    /// Reads `.obj` or `.stl`.
    pub fn read(path: &Path) -> Result<Mesh, MeshError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| MeshError {
            path: name.clone(),
            location: "open".into(),
            message: e.to_string(),
        })?;
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        let r = match ext.as_deref() {
            Some("obj") => parse_obj(&bytes),
            Some("stl") => parse_stl(&bytes),
            _ => Err((
                "file".into(),
                "unknown mesh format (expected .obj or .stl)".into(),
            )),
        };
        r.map_err(|(location, message)| MeshError {
            path: name,
            location,
            message,
        })
    }
}

/// Parses Wavefront OBJ text: `v` and `f` lines (faces fan-triangulated, `v/vt/vn` and negative
/// indices accepted); everything else is ignored.
pub fn parse_obj(bytes: &[u8]) -> Result<Mesh, (String, String)> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        (
            format!("byte {}", e.valid_up_to()),
            "not UTF-8 text".to_string(),
        )
    })?;
    let mut m = Mesh::default();
    for (ln, line) in text.lines().enumerate() {
        let mut t = line.split_ascii_whitespace();
        match t.next() {
            Some("v") => {
                let v: Vec<f64> = t
                    .take(3)
                    .map(|s| s.parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| {
                        (
                            format!("line {}", ln + 1),
                            "vertex coordinate is not a number".to_string(),
                        )
                    })?;
                if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                    return Err((
                        format!("line {}", ln + 1),
                        "vertex needs three finite coordinates".into(),
                    ));
                }
                m.vertices.push(Point3::new(v[0], v[1], v[2]));
            }
            Some("f") => {
                let n = m.vertices.len() as i64;
                let idx: Vec<u32> = t
                    .map(|s| {
                        let i: i64 = s.split('/').next().unwrap_or("").parse().map_err(|_| {
                            (
                                format!("line {}", ln + 1),
                                format!("face index {s:?} is not an integer"),
                            )
                        })?;
                        let i = if i < 0 { n + i } else { i - 1 };
                        if i < 0 || i >= n {
                            return Err((
                                format!("line {}", ln + 1),
                                format!("face index {s} out of range (1..={n})"),
                            ));
                        }
                        Ok(i as u32)
                    })
                    .collect::<Result<_, _>>()?;
                if idx.len() < 3 {
                    return Err((
                        format!("line {}", ln + 1),
                        "face needs at least 3 vertices".into(),
                    ));
                }
                for k in 1..idx.len() - 1 {
                    m.triangles.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    if m.triangles.is_empty() {
        return Err(("file".into(), "no faces".into()));
    }
    Ok(m)
}

/// Parses STL, binary or ascii.
pub fn parse_stl(bytes: &[u8]) -> Result<Mesh, (String, String)> {
    let mut m = Mesh::default();
    let mut push = |tri: [[f64; 3]; 3]| {
        let base = m.vertices.len() as u32;
        for v in tri {
            m.vertices.push(Point3::new(v[0], v[1], v[2]));
        }
        m.triangles.push([base, base + 1, base + 2]);
    };
    let binary_len = (bytes.len() >= 84)
        .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize);
    if let Some(n) = binary_len
        .filter(|n| n.checked_mul(50).and_then(|x| x.checked_add(84)) == Some(bytes.len()))
    {
        for i in 0..n {
            let o = 84 + i * 50 + 12;
            let f = |k: usize| {
                f32::from_le_bytes([
                    bytes[o + 4 * k],
                    bytes[o + 4 * k + 1],
                    bytes[o + 4 * k + 2],
                    bytes[o + 4 * k + 3],
                ]) as f64
            };
            push([[f(0), f(1), f(2)], [f(3), f(4), f(5)], [f(6), f(7), f(8)]]);
        }
    } else {
        let text = std::str::from_utf8(bytes).map_err(|_| {
            (
                "byte 84".to_string(),
                "binary STL size does not match its triangle count, and it is not ascii"
                    .to_string(),
            )
        })?;
        let mut cur = Vec::new();
        for (ln, line) in text.lines().enumerate() {
            let mut t = line.split_ascii_whitespace();
            if t.next() == Some("vertex") {
                let v: Vec<f64> = t
                    .map(|s| s.parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| {
                        (
                            format!("line {}", ln + 1),
                            "vertex coordinate is not a number".to_string(),
                        )
                    })?;
                if v.len() != 3 {
                    return Err((
                        format!("line {}", ln + 1),
                        "vertex needs three coordinates".into(),
                    ));
                }
                cur.push([v[0], v[1], v[2]]);
                if cur.len() == 3 {
                    push([cur[0], cur[1], cur[2]]);
                    cur.clear();
                }
            }
        }
    }
    if m.triangles.is_empty() {
        return Err(("file".into(), "no triangles".into()));
    }
    Ok(m)
}

/// A mug: a closed cylindrical shell (outer radius `r`, wall `wall`, height `h`, closed bottom),
/// standing on z = 0 around the z axis, with an optional half-torus handle on the +x side.
pub fn mug(r: f64, h: f64, wall: f64, handle: bool) -> Mesh {
    let seg = 48;
    let mut m = Mesh::default();
    let ring = |m: &mut Mesh, rad: f64, z: f64| -> u32 {
        let base = m.vertices.len() as u32;
        for i in 0..seg {
            let a = i as f64 / seg as f64 * std::f64::consts::TAU;
            m.vertices
                .push(Point3::new(rad * a.cos(), rad * a.sin(), z));
        }
        base
    };
    let bottom = wall.min(h / 4.0);
    let o0 = ring(&mut m, r, 0.0);
    let o1 = ring(&mut m, r, h);
    let i1 = ring(&mut m, r - wall, h);
    let i0 = ring(&mut m, r - wall, bottom);
    let quad = |m: &mut Mesh, a: u32, b: u32| {
        for i in 0..seg as u32 {
            let j = (i + 1) % seg as u32;
            m.triangles.push([a + i, a + j, b + j]);
            m.triangles.push([a + i, b + j, b + i]);
        }
    };
    quad(&mut m, o0, o1); // outer wall
    quad(&mut m, o1, i1); // rim
    quad(&mut m, i1, i0); // inner wall
    let c0 = m.vertices.len() as u32;
    m.vertices.push(Point3::new(0.0, 0.0, 0.0));
    m.vertices.push(Point3::new(0.0, 0.0, bottom));
    for i in 0..seg as u32 {
        let j = (i + 1) % seg as u32;
        m.triangles.push([c0, o0 + j, o0 + i]); // base
        m.triangles.push([c0 + 1, i0 + i, i0 + j]); // inside floor
    }
    if handle {
        // Half torus in the x–z plane, centre (r, 0, h/2), major radius 0.3 h, tube radius 0.2 wall-ish.
        let (big, small) = (0.3 * h, (0.09 * h).max(0.006));
        let (nu, nv) = (24, 12);
        let base = m.vertices.len() as u32;
        for i in 0..=nu {
            let u = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / nu as f64;
            for j in 0..nv {
                let v = j as f64 / nv as f64 * std::f64::consts::TAU;
                let rr = big + small * v.cos();
                m.vertices.push(Point3::new(
                    r - small + rr * u.cos(),
                    small * v.sin(),
                    h / 2.0 + rr * u.sin(),
                ));
            }
        }
        for i in 0..nu as u32 {
            for j in 0..nv as u32 {
                let a = base + i * nv as u32 + j;
                let b = base + i * nv as u32 + (j + 1) % nv as u32;
                let c = a + nv as u32;
                let d = b + nv as u32;
                m.triangles.push([a, c, d]);
                m.triangles.push([a, d, b]);
            }
        }
    }
    m
}

/// A bowl: a spherical-cap shell of rim radius `r` and height `h` with wall `wall`, standing on
/// z = 0 on a flat foot, open at the top.
pub fn bowl(r: f64, h: f64, wall: f64) -> Mesh {
    // Sphere through the rim (r, h) and the bottom (0, 0): centre (0, R) with R = (r² + h²) / 2h.
    let big = (r * r + h * h) / (2.0 * h);
    let (seg, rings) = (48, 16);
    let start = (1.0 - h / big).clamp(-1.0, 1.0).acos(); // angle of the rim from straight down
    let mut m = Mesh::default();
    let ring_of = |m: &mut Mesh, radius: f64| -> Vec<u32> {
        (0..=rings)
            .map(|k| {
                let a = start * k as f64 / rings as f64;
                let (rr, z) = (radius * a.sin(), big - radius * a.cos());
                let base = m.vertices.len() as u32;
                for i in 0..seg {
                    let t = i as f64 / seg as f64 * std::f64::consts::TAU;
                    m.vertices
                        .push(Point3::new(rr * t.cos(), rr * t.sin(), z.max(0.0)));
                }
                base
            })
            .collect()
    };
    let outer = ring_of(&mut m, big);
    let inner = ring_of(&mut m, big - wall);
    let band = |m: &mut Mesh, a: u32, b: u32| {
        for i in 0..seg as u32 {
            let j = (i + 1) % seg as u32;
            m.triangles.push([a + i, a + j, b + j]);
            m.triangles.push([a + i, b + j, b + i]);
        }
    };
    for k in 0..rings {
        band(&mut m, outer[k], outer[k + 1]);
        band(&mut m, inner[k + 1], inner[k]);
    }
    band(&mut m, outer[rings], inner[rings]); // rim
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_with_slashes_and_quads() {
        let m = parse_obj(b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\n")
            .unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        let e = parse_obj(b"v 0 0 0\nf 1 2 3\n").unwrap_err();
        assert_eq!(e.0, "line 2");
    }

    #[test]
    fn mug_bounds() {
        let m = mug(0.04, 0.1, 0.004, true);
        let (lo, hi) = m.bounds();
        assert!((lo.z).abs() < 1e-12 && (hi.z - 0.1).abs() < 1e-9);
        assert!(hi.x > 0.06, "handle sticks out: {}", hi.x);
    }
}
