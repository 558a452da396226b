//! Reads a PCD or PLY file and prints its size, finite points and fields.
//!
//! `cargo run -p primgrasp-cloud --example read_cloud -- FILE.pcd`
fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: read_cloud FILE.pcd|FILE.ply");
        std::process::exit(2);
    };
    let t = std::time::Instant::now();
    match primgrasp_cloud::io::read_cloud(std::path::Path::new(&path)) {
        Ok(c) => println!(
            "{path}: {}x{} = {} points, {} finite, rgba {}, label {}, read in {:.1} ms",
            c.width,
            c.height,
            c.len(),
            c.finite_count(),
            c.rgba.is_some(),
            c.label.is_some(),
            t.elapsed().as_secs_f64() * 1e3
        ),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
