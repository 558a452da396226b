//! Writes the convex hulls of Kinova's MICO link meshes (binary STL, metres, link frames) as
//! OBJ files, for the physics simulation's robot: `robots/mico/hulls/`.
//!
//! cargo run --release -p primgrasp-synth --example mico_hulls -- ../shared/robots/mico_meshes robots/mico/hulls

use primgrasp_synth::mesh::Mesh;
use primgrasp_world::convert::{point_to_parry, vec_from_parry};
use std::fmt::Write as _;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (src, dst) = match args.as_slice() {
        [s, d] => (PathBuf::from(s), PathBuf::from(d)),
        _ => return Err("usage: mico_hulls MESH_DIR OUT_DIR".into()),
    };
    std::fs::create_dir_all(&dst)?;
    let mut names: Vec<_> = std::fs::read_dir(&src)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "STL"))
        .collect();
    names.sort();
    for path in names {
        let mesh = Mesh::read(&path)?;
        let pts: Vec<_> = mesh.vertices.iter().map(point_to_parry).collect();
        // The support points in 400 directions spread over the sphere (a Fibonacci lattice):
        // an inner approximation of the full hull within a fraction of a millimetre on these
        // rounded links, with a few hundred vertices instead of a thousand or more (every
        // physics step bounds and queries each hull).
        let mut keep: Vec<usize> = (0..400)
            .map(|i| {
                let z = 1.0 - (2.0 * i as f64 + 1.0) / 400.0;
                let r = (1.0 - z * z).sqrt();
                let a = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
                let d = parry3d_f64::math::Vector::new(r * a.cos(), r * a.sin(), z);
                (0..pts.len())
                    .max_by(|&p, &q| pts[p].dot(d).total_cmp(&pts[q].dot(d)))
                    .unwrap_or(0)
            })
            .collect();
        keep.sort_unstable();
        keep.dedup();
        let support: Vec<_> = keep.iter().map(|&i| pts[i]).collect();
        let (v, f) = parry3d_f64::transformation::convex_hull(&support);
        let (full, _) = parry3d_f64::transformation::convex_hull(&pts);
        // How far inside the full hull the simplified one stays: the largest distance from a
        // full-hull vertex to the simplified hull.
        let simple =
            parry3d_f64::shape::ConvexPolyhedron::from_convex_hull(&v).ok_or("degenerate hull")?;
        let gap = full
            .iter()
            .map(|p| {
                use parry3d_f64::query::PointQuery;
                simple.distance_to_local_point(*p, true)
            })
            .fold(0.0, f64::max);
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("mesh");
        let mut out = String::new();
        writeln!(
            out,
            "# Convex hull of Kinova's {stem}.STL (kinova-ros 924781d, kinova_description/meshes),\n\
             # {} vertices (the support points in 400 directions; the full hull's {} vertices lie within\n\
             # {:.2} mm of it) of its {} triangles' vertices; metres, link frame. BSD-3-Clause, (c) 2017 Kinova\n\
             # Robotics inc.: see LICENSE beside this file. Made by crates/synth/examples/mico_hulls.rs.",
            v.len(),
            full.len(),
            gap * 1e3,
            mesh.triangles.len()
        )?;
        for p in &v {
            let p = vec_from_parry(p);
            writeln!(out, "v {:.6} {:.6} {:.6}", p.x, p.y, p.z)?;
        }
        for t in &f {
            writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
        }
        let file = dst.join(format!("{stem}.obj"));
        std::fs::write(&file, out)?;
        println!(
            "{}: {} vertices ({} in the full hull, within {:.2} mm), {} faces",
            file.display(),
            v.len(),
            full.len(),
            gap * 1e3,
            f.len()
        );
    }
    Ok(())
}
