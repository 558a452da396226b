//! Segments a cloud file and prints the plane (camera frame), the objects and the stage times.
//!
//! `cargo run --release -p primgrasp-segment --example segment_file -- FILE.pcd`
fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: segment_file FILE.pcd");
        std::process::exit(2);
    };
    let cloud = match primgrasp_cloud::io::read_cloud(std::path::Path::new(&path)) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    match primgrasp_segment::segment(&cloud, None, &primgrasp_segment::SegmentParams::default()) {
        Ok(s) => {
            let p = s.plane_camera;
            println!(
                "{path}: plane (camera) n = ({:.4}, {:.4}, {:.4}) d = {:.4}, {} inliers",
                p.normal.x,
                p.normal.y,
                p.normal.z,
                p.d,
                s.plane_inliers.len()
            );
            for o in &s.objects {
                println!("  object {}: {} points ({} smoothed), centroid ({:.3}, {:.3}, {:.3}), height {:.3}", o.id, o.indices.len(), o.points.len(), o.centroid.x, o.centroid.y, o.centroid.z, 2.0 * o.bounds.half_extents.z);
            }
            println!("  timings ms: {:?}", s.timings);
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
