//! Pictures of what primgrasp detected and planned.
//!
//! A [`Drawing`] holds what to show, in the robot base frame (REP-103; metres). [`render`]
//! draws it into one deterministic RGB image with two orthographic views side by side (an
//! oblique one from the camera's side and a top view), a title and a legend; [`write_png`]
//! writes it atomically. [`html::write_html`] writes the same drawing as a self-contained,
//! orbitable HTML page with the trajectory animated.
//!
//! The projection, the z-buffer and the bitmap text are this crate's own ([`raster`]): the
//! same drawing gives the same bytes on every machine.
#![deny(missing_docs)]

pub mod drawing;
pub mod html;
pub mod raster;

pub use drawing::{Animation, Drawing, Label, Line, Triangle};
use nalgebra::{Point3, Vector3};
use raster::{shade, text_width, Canvas, Rgb, Screen};
use std::path::{Path, PathBuf};

/// The colours, shared by the PNG, the HTML view and the tests.
pub mod palette {
    use super::Rgb;
    use primgrasp_grasp::GraspKind;

    /// Background.
    pub const BACKGROUND: Rgb = [250, 250, 250];
    /// Table inliers.
    pub const TABLE: Rgb = [168, 168, 168];
    /// Points that are neither table nor object.
    pub const OTHER: Rgb = [222, 222, 222];
    /// Points removed by radius outlier removal.
    pub const OUTLIER: Rgb = [200, 0, 200];
    /// Feasible grasps.
    pub const FEASIBLE: Rgb = [0, 158, 115];
    /// Rejected grasps.
    pub const REJECTED: Rgb = [213, 94, 0];
    /// The picked grasp.
    pub const PICKED: Rgb = [0, 0, 0];
    /// Grasps of objects a pick did not target.
    pub const NOT_TARGET: Rgb = [150, 150, 150];
    /// Robot at the start.
    pub const ROBOT_START: Rgb = [205, 208, 222];
    /// Robot at the pre-grasp.
    pub const ROBOT_PREGRASP: Rgb = [150, 160, 196];
    /// Robot at the grasp.
    pub const ROBOT_GRASP: Rgb = [84, 96, 150];
    /// Tool path.
    pub const PATH: Rgb = [30, 30, 30];

    const OBJECTS: [Rgb; 8] = [
        [128, 177, 211],
        [253, 180, 98],
        [179, 222, 105],
        [252, 165, 205],
        [190, 186, 218],
        [141, 211, 199],
        [230, 215, 90],
        [188, 128, 189],
    ];

    /// Object `k`'s colour (cycling).
    pub fn object(k: usize) -> Rgb {
        OBJECTS[k % OBJECTS.len()]
    }

    /// A darker version for wireframes and text.
    pub fn shade_dark(c: Rgb) -> Rgb {
        super::shade(c, 0.55)
    }

    /// Grasp colours by kind (Okabe–Ito: blue, orange, reddish purple).
    pub fn grasp(kind: GraspKind) -> Rgb {
        match kind {
            GraspKind::Top => [0, 114, 178],
            GraspKind::Side => [230, 159, 0],
            GraspKind::Pinch => [204, 121, 167],
        }
    }
}

/// Errors of rendering and writing pictures.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VizError {
    /// A size that cannot be drawn.
    #[error("image size {0}×{1}: need a width of 320 to 8192 px and a height of 240 to 8192 px")]
    Size(usize, usize),
    /// Nothing to frame.
    #[error("nothing to draw: the drawing has no table, object or robot")]
    Empty,
    /// PNG encoding.
    #[error("{path}: PNG encoding: {msg}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        msg: String,
    },
    /// Writing the file.
    #[error(transparent)]
    Write(#[from] primgrasp_cloud::CloudError),
}

/// An orthographic view: right, up and forward (into the screen) unit vectors, and the map to
/// pixels of its panel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Name drawn in the panel.
    pub name: &'static str,
    /// Screen right, base frame.
    pub right: Vector3<f64>,
    /// Screen up.
    pub up: Vector3<f64>,
    /// Into the screen.
    pub forward: Vector3<f64>,
    /// World point at the panel centre.
    pub center: Point3<f64>,
    /// Pixels per metre.
    pub scale: f64,
    /// Panel rectangle: x0, y0, x1, y1 (exclusive), px.
    pub rect: [usize; 4],
}

impl View {
    /// Pixel x, pixel y and depth (m along `forward`) of `p`.
    pub fn project(&self, p: &Point3<f64>) -> Screen {
        let d = p - self.center;
        let cx = (self.rect[0] + self.rect[2]) as f64 / 2.0;
        let cy = (self.rect[1] + self.rect[3]) as f64 / 2.0;
        [
            cx + self.scale * d.dot(&self.right),
            cy - self.scale * d.dot(&self.up),
            d.dot(&self.forward),
        ]
    }

    /// The pixel `p` falls in, if inside the panel.
    pub fn pixel(&self, p: &Point3<f64>) -> Option<(usize, usize)> {
        let [x, y, _] = self.project(p);
        let (xi, yi) = (x.floor(), y.floor());
        (xi >= self.rect[0] as f64
            && yi >= self.rect[1] as f64
            && xi < self.rect[2] as f64
            && yi < self.rect[3] as f64)
            .then_some((xi as usize, yi as usize))
    }
}

/// Where everything goes in an image of a given size.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// The oblique view and the top view.
    pub views: [View; 2],
    /// Top of the legend strip, px.
    pub legend_y: usize,
}

const TITLE_H: usize = 16;
const ROW_H: usize = 14;

fn legend_rows(d: &Drawing, width: usize) -> usize {
    let mut rows = 1;
    let mut x = 6usize;
    for (_, t) in &d.legend {
        let w = 16 + text_width(t, 1) as usize + 14;
        if x + w > width && x > 6 {
            rows += 1;
            x = 6;
        }
        x += w;
    }
    rows
}

impl Layout {
    /// The views of `d` in a `width` × `height` image.
    pub fn new(d: &Drawing, width: usize, height: usize) -> Result<Self, VizError> {
        if !(320..=8192).contains(&width) || !(240..=8192).contains(&height) {
            return Err(VizError::Size(width, height));
        }
        let (lo, hi) = d.focus.ok_or(VizError::Empty)?;
        let legend_h = legend_rows(d, width) * ROW_H + 6;
        let legend_y = height.saturating_sub(legend_h).max(TITLE_H + 40);
        let half = width / 2;
        let center = Point3::from((lo.coords + hi.coords) / 2.0);
        // Oblique: from the camera's side toward the scene, z up on screen.
        let mut f = match d.camera {
            Some(c) if (center - c).norm() > 1e-6 => (center - c).normalize(),
            _ => Vector3::new(1.0, 0.0, -0.8).normalize(),
        };
        if f.z.abs() > 0.95 {
            f = Vector3::new(f.x + 0.3, f.y, f.z).normalize();
        }
        let right = f.cross(&Vector3::z()).normalize();
        let up = right.cross(&f);
        let oblique = View {
            name: "oblique, from the camera",
            right,
            up,
            forward: f,
            center,
            scale: 1.0,
            rect: [0, TITLE_H, half, legend_y],
        };
        // Top: looking down, base x up the screen and y to the left (the robot's view of it).
        let top = View {
            name: "top view (x up, y left)",
            right: -Vector3::y(),
            up: Vector3::x(),
            forward: -Vector3::z(),
            center,
            scale: 1.0,
            rect: [half, TITLE_H, width, legend_y],
        };
        let fit = |mut v: View| {
            let (mut ex, mut ey) = (1e-3f64, 1e-3f64);
            for i in 0..8usize {
                let c = Point3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                );
                let r = c - center;
                ex = ex.max(r.dot(&v.right).abs());
                ey = ey.max(r.dot(&v.up).abs());
            }
            let pw = (v.rect[2] - v.rect[0]) as f64;
            let ph = (v.rect[3] - v.rect[1]) as f64;
            v.scale = (0.45 * pw / ex).min(0.45 * ph / ey);
            v
        };
        Ok(Layout {
            width,
            height,
            views: [fit(oblique), fit(top)],
            legend_y,
        })
    }
}

/// Depth allowance of overlay lines against solids, m.
const LINE_BIAS: f64 = 0.004;

/// Draws `d` at `width` × `height`; returns the canvas and the layout (for tests and tools
/// that want to know where a point landed).
pub fn render(d: &Drawing, width: usize, height: usize) -> Result<(Canvas, Layout), VizError> {
    let layout = Layout::new(d, width, height)?;
    let mut c = Canvas::new(width, height, palette::BACKGROUND);
    for (vi, v) in layout.views.iter().enumerate() {
        let [x0, y0, x1, y1] = v.rect;
        c.begin_panel(x0, y0, x1, y1);
        // Point size from how densely the points cover the panel.
        let area = ((x1 - x0) * (y1 - y0)) as f64;
        let inside = |s: &Screen| {
            s[0] >= x0 as f64 && s[0] < x1 as f64 && s[1] >= y0 as f64 && s[1] < y1 as f64
        };
        // Projecting twice (count, then draw) is cheaper than keeping 300k projections.
        let n = d
            .points
            .iter()
            .filter(|(p, _)| inside(&v.project(p)))
            .count() as f64;
        let size = if n > area * 0.8 {
            1
        } else if n > area * 0.08 {
            2
        } else {
            3
        };
        for (p, col) in &d.points {
            let s = v.project(p);
            if inside(&s) {
                c.point(s, size, *col);
            }
        }
        for t in &d.triangles {
            let nrm = (t.p[1] - t.p[0]).cross(&(t.p[2] - t.p[0]));
            let lambert = if nrm.norm() > 0.0 {
                nrm.normalize().dot(&v.forward).abs()
            } else {
                1.0
            };
            let col = shade(t.color, 0.45 + 0.55 * lambert);
            c.triangle(t.p.map(|p| v.project(&p)), col);
        }
        let mut lines: Vec<(f64, Screen, Screen, &Line)> = d
            .lines
            .iter()
            .map(|l| {
                let (a, b) = (v.project(&l.a), v.project(&l.b));
                ((a[2] + b[2]) / 2.0, a, b, l)
            })
            .collect();
        // Far to near; ties keep the drawing's order (stable sort).
        lines.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (_, a, b, l) in &lines {
            c.line(*a, *b, l.width, l.color, LINE_BIAS);
        }
        // Labels, nudged down until they overlap nothing placed before.
        let mut placed: Vec<[i64; 4]> = Vec::new();
        for l in d.labels.iter().filter(|l| l.both_views || vi == 1) {
            // Clamped, so an anchor far outside the panel cannot overflow the pixel arithmetic.
            let [x, y, _] = v.project(&l.at).map(|c| c.clamp(-1e6, 1e6));
            let w = text_width(&l.text, 1) + 4;
            let mut r = [x as i64 + 4, y as i64 - 10, w, 12];
            for _ in 0..8 {
                if !placed.iter().any(|p| overlaps(p, &r)) {
                    break;
                }
                r[1] += 12;
            }
            placed.push(r);
            c.label(r[0] + 2, r[1] + 2, &l.text, l.color);
        }
        // Name and a 10 cm scale bar.
        c.text(x0 as i64 + 6, y0 as i64 + 4, v.name, 1, [60, 60, 60]);
        let bar = (0.1 * v.scale).round() as i64;
        let by = y1 as i64 - 10;
        c.rect(x0 as i64 + 6, by, bar, 2, [60, 60, 60], 1.0);
        c.text(x0 as i64 + 10 + bar, by - 4, "10 cm", 1, [60, 60, 60]);
        c.end_panel();
        c.frame(
            x0 as i64,
            y0 as i64,
            (x1 - x0) as i64,
            (y1 - y0) as i64,
            [200, 200, 200],
        );
    }
    c.text(6, 4, &d.title, 1, [20, 20, 20]);
    let mut x = 6i64;
    let mut y = layout.legend_y as i64 + 4;
    for (col, t) in &d.legend {
        let w = 16 + text_width(t, 1) + 14;
        if x + w > width as i64 && x > 6 {
            x = 6;
            y += ROW_H as i64;
        }
        c.rect(x, y, 10, 10, *col, 1.0);
        c.text(x + 14, y + 1, t, 1, [30, 30, 30]);
        x += w;
    }
    Ok((c, layout))
}

fn overlaps(a: &[i64; 4], b: &[i64; 4]) -> bool {
    a[0] < b[0] + b[2] && b[0] < a[0] + a[2] && a[1] < b[1] + b[3] && b[1] < a[1] + a[3]
}

/// PNG bytes of a canvas.
pub fn png_bytes(c: &Canvas, path: &Path) -> Result<Vec<u8>, VizError> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(
            &c.rgb,
            c.width as u32,
            c.height as u32,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| VizError::Encode {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })?;
    Ok(out)
}

/// Renders `d` and writes it to `path` as PNG (through a temporary file and a rename).
pub fn write_png(d: &Drawing, path: &Path, width: usize, height: usize) -> Result<(), VizError> {
    let (c, _) = render(d, width, height)?;
    let bytes = png_bytes(&c, path)?;
    primgrasp_cloud::io::write_atomic(path, &bytes)?;
    Ok(())
}

/// Parses `WxH`.
pub fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| {
        format!("--viz-size {s:?}: expected WIDTHxHEIGHT in pixels, e.g. 1280x720")
    })?;
    let p = |v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("--viz-size {s:?}: {v:?} is not a whole number of pixels"))
    };
    Ok((p(w)?, p(h)?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Whatever the focus box and the camera, the box's corners land inside both panels,
        /// and the views' axes are orthonormal and right-handed (right × up = −forward).
        #[test]
        fn focus_box_fits_both_panels(
            lo in prop::array::uniform3(-1.0f64..1.0),
            size in prop::array::uniform3(0.0f64..1.5),
            cam in prop::array::uniform3(-2.0f64..2.0),
            w in 320usize..2000,
            h in 240usize..1500,
        ) {
            let lo = Point3::from(lo);
            let hi = lo + Vector3::from(size);
            let d = Drawing {
                focus: Some((lo, hi)),
                camera: Some(Point3::from(cam)),
                ..Default::default()
            };
            let l = Layout::new(&d, w, h).unwrap();
            for v in &l.views {
                prop_assert!((v.right.norm() - 1.0).abs() < 1e-9);
                prop_assert!((v.up.norm() - 1.0).abs() < 1e-9);
                prop_assert!(v.right.dot(&v.up).abs() < 1e-9);
                prop_assert!((v.right.cross(&v.up) + v.forward).norm() < 1e-9);
                for i in 0..8usize {
                    let c = Point3::new(
                        if i & 1 == 0 { lo.x } else { hi.x },
                        if i & 2 == 0 { lo.y } else { hi.y },
                        if i & 4 == 0 { lo.z } else { hi.z },
                    );
                    prop_assert!(v.pixel(&c).is_some(), "{:?} outside {:?}", v.project(&c), v.rect);
                }
            }
        }
    }

    #[test]
    fn same_drawing_same_bytes_and_sizes_refused() {
        let mut d = Drawing::new("t");
        for i in 0..1000 {
            let x = f64::from(i % 40) * 0.01;
            let y = f64::from(i / 40) * 0.01;
            d.points.push((Point3::new(x, y, 0.0), palette::TABLE));
            d.focus_on(&Point3::new(x, y, 0.0));
        }
        d.line(
            Point3::new(0.0, 0.0, 0.1),
            Point3::new(0.3, 0.2, 0.1),
            [0, 0, 255],
            3,
        );
        let (a, _) = render(&d, 640, 480).unwrap();
        let (b, _) = render(&d, 640, 480).unwrap();
        assert_eq!(
            png_bytes(&a, Path::new("a")).unwrap(),
            png_bytes(&b, Path::new("b")).unwrap()
        );
        assert!(matches!(
            render(&d, 100, 480),
            Err(VizError::Size(100, 480))
        ));
        assert!(matches!(
            render(&Drawing::new("empty"), 640, 480),
            Err(VizError::Empty)
        ));
        assert_eq!(parse_size("640x480"), Ok((640, 480)));
        assert!(parse_size("640").is_err());
    }
}
