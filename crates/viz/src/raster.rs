//! A small deterministic software rasteriser: an RGB canvas with one depth buffer per view
//! panel, point splats, flat-shaded triangles, depth-aware overlay lines and an 8×8 bitmap font.
//!
//! Solids (points, triangles) are z-buffered. Overlay lines (wireframes, grasp glyphs, paths)
//! are drawn after the solids, far to near; where a solid is in front of them they are drawn
//! faded instead of hidden, so a grasp behind an object is still seen, and seen to be behind.

/// An sRGB colour.
pub type Rgb = [u8; 3];

/// Screen-space point: pixel x (right), pixel y (down), depth (larger = farther).
pub type Screen = [f64; 3];

/// The image and a depth buffer for the panel being drawn.
pub struct Canvas {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Row-major RGB.
    pub rgb: Vec<u8>,
    depth: Vec<f32>,
    /// The panel's clip rectangle: x0, y0, x1, y1 (exclusive).
    clip: [i64; 4],
}

/// How much of a hidden overlay line still shows.
const HIDDEN_ALPHA: f64 = 0.3;

impl Canvas {
    /// A canvas filled with `background`.
    pub fn new(width: usize, height: usize, background: Rgb) -> Self {
        let mut rgb = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            rgb.extend_from_slice(&background);
        }
        Canvas {
            width,
            height,
            rgb,
            depth: vec![f32::INFINITY; width * height],
            clip: [0, 0, width as i64, height as i64],
        }
    }

    /// Starts a panel: drawing is clipped to the rectangle and its depth buffer is cleared.
    pub fn begin_panel(&mut self, x0: usize, y0: usize, x1: usize, y1: usize) {
        let x1 = x1.min(self.width);
        let y1 = y1.min(self.height);
        self.clip = [x0 as i64, y0 as i64, x1 as i64, y1 as i64];
        for y in y0..y1 {
            self.depth[y * self.width + x0..y * self.width + x1].fill(f32::INFINITY);
        }
    }

    /// Drawing anywhere on the canvas again (for labels and the legend).
    pub fn end_panel(&mut self) {
        self.clip = [0, 0, self.width as i64, self.height as i64];
    }

    #[inline]
    fn index(&self, x: i64, y: i64) -> Option<usize> {
        let [x0, y0, x1, y1] = self.clip;
        (x >= x0 && x < x1 && y >= y0 && y < y1).then(|| y as usize * self.width + x as usize)
    }

    #[inline]
    fn put(&mut self, i: usize, c: Rgb) {
        self.rgb[i * 3..i * 3 + 3].copy_from_slice(&c);
    }

    #[inline]
    fn blend(&mut self, i: usize, c: Rgb, alpha: f64) {
        for (dst, src) in self.rgb[i * 3..i * 3 + 3].iter_mut().zip(c) {
            let old = f64::from(*dst);
            *dst = (old + (f64::from(src) - old) * alpha).round() as u8;
        }
    }

    /// The colour at pixel (x, y).
    pub fn pixel(&self, x: usize, y: usize) -> Rgb {
        let i = (y * self.width + x) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// A z-buffered square splat of `size` px centred on `p`.
    pub fn point(&mut self, p: Screen, size: i64, c: Rgb) {
        if !p[2].is_finite() {
            return;
        }
        let x0 = (p[0] - size as f64 / 2.0).round() as i64;
        let y0 = (p[1] - size as f64 / 2.0).round() as i64;
        let z = p[2] as f32;
        for y in y0..y0 + size {
            for x in x0..x0 + size {
                if let Some(i) = self.index(x, y) {
                    if z < self.depth[i] {
                        self.depth[i] = z;
                        self.put(i, c);
                    }
                }
            }
        }
    }

    /// A z-buffered filled triangle.
    pub fn triangle(&mut self, t: [Screen; 3], c: Rgb) {
        let [a, b, d] = t;
        let area = (b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0]);
        if area.abs() < 1e-12 || !area.is_finite() {
            return;
        }
        let [cx0, cy0, cx1, cy1] = self.clip;
        let xmin = (a[0].min(b[0]).min(d[0]).floor() as i64).max(cx0);
        let xmax = (a[0].max(b[0]).max(d[0]).ceil() as i64).min(cx1 - 1);
        let ymin = (a[1].min(b[1]).min(d[1]).floor() as i64).max(cy0);
        let ymax = (a[1].max(b[1]).max(d[1]).ceil() as i64).min(cy1 - 1);
        for y in ymin..=ymax {
            let py = y as f64 + 0.5;
            for x in xmin..=xmax {
                let px = x as f64 + 0.5;
                let w0 = ((b[0] - px) * (d[1] - py) - (b[1] - py) * (d[0] - px)) / area;
                let w1 = ((d[0] - px) * (a[1] - py) - (d[1] - py) * (a[0] - px)) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = (w0 * a[2] + w1 * b[2] + w2 * d[2]) as f32;
                let i = y as usize * self.width + x as usize;
                if z < self.depth[i] {
                    self.depth[i] = z;
                    self.put(i, c);
                }
            }
        }
    }

    /// An overlay line `width` px wide: full colour where nothing solid is in front of it
    /// (within `bias` of depth), faded where something is.
    pub fn line(&mut self, a: Screen, b: Screen, width: i64, c: Rgb, bias: f64) {
        if !(a.iter().chain(&b).all(|v| v.is_finite())) {
            return;
        }
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let n = dx.abs().max(dy.abs()).ceil().max(1.0) as usize;
        // Lines far outside the panel (a projection of a point behind the view) are skipped.
        if n > 20_000 {
            return;
        }
        let half = (width - 1) / 2;
        for s in 0..=n {
            let t = s as f64 / n as f64;
            let x = (a[0] + dx * t).floor() as i64;
            let y = (a[1] + dy * t).floor() as i64;
            let z = a[2] + (b[2] - a[2]) * t;
            for oy in -half..width - half {
                for ox in -half..width - half {
                    if let Some(i) = self.index(x + ox, y + oy) {
                        if z <= f64::from(self.depth[i]) + bias {
                            self.put(i, c);
                        } else {
                            self.blend(i, c, HIDDEN_ALPHA);
                        }
                    }
                }
            }
        }
    }

    /// A filled rectangle, no depth.
    pub fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb, alpha: f64) {
        for yy in y..y + h {
            for xx in x..x + w {
                if let Some(i) = self.index(xx, yy) {
                    if alpha >= 1.0 {
                        self.put(i, c);
                    } else {
                        self.blend(i, c, alpha);
                    }
                }
            }
        }
    }

    /// A rectangle's outline, no depth.
    pub fn frame(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        self.rect(x, y, w, 1, c, 1.0);
        self.rect(x, y + h - 1, w, 1, c, 1.0);
        self.rect(x, y, 1, h, c, 1.0);
        self.rect(x + w - 1, y, 1, h, c, 1.0);
    }

    /// Text in the 8×8 font with its top-left corner at (x, y), `scale` px per font pixel.
    /// Characters outside ASCII are drawn as `?`.
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: i64, c: Rgb) {
        for (k, ch) in s.chars().enumerate() {
            let code = if ch.is_ascii() {
                ch as usize
            } else {
                b'?' as usize
            };
            let glyph = font8x8::legacy::BASIC_LEGACY[code];
            let gx = x + k as i64 * 8 * scale;
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits >> col & 1 == 1 {
                        self.rect(
                            gx + col * scale,
                            y + row as i64 * scale,
                            scale,
                            scale,
                            c,
                            1.0,
                        );
                    }
                }
            }
        }
    }

    /// Text on a pale box, for labels over the scene.
    pub fn label(&mut self, x: i64, y: i64, s: &str, c: Rgb) {
        let w = text_width(s, 1);
        self.rect(x - 2, y - 2, w + 4, 12, [255, 255, 255], 0.8);
        self.text(x, y, s, 1, c);
    }
}

/// Width of `s` in the 8×8 font, px.
pub fn text_width(s: &str, scale: i64) -> i64 {
    s.chars().count() as i64 * 8 * scale
}

/// `c` scaled toward black by `f` in [0, 1].
pub fn shade(c: Rgb, f: f64) -> Rgb {
    let f = f.clamp(0.0, 1.0);
    [
        (f64::from(c[0]) * f).round() as u8,
        (f64::from(c[1]) * f).round() as u8,
        (f64::from(c[2]) * f).round() as u8,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearer_triangle_wins_either_order() {
        for order in [false, true] {
            let mut c = Canvas::new(20, 20, [255; 3]);
            let near = [[0.0, 0.0, 1.0], [20.0, 0.0, 1.0], [0.0, 20.0, 1.0]];
            let far = [[0.0, 0.0, 2.0], [20.0, 0.0, 2.0], [0.0, 20.0, 2.0]];
            if order {
                c.triangle(near, [255, 0, 0]);
                c.triangle(far, [0, 0, 255]);
            } else {
                c.triangle(far, [0, 0, 255]);
                c.triangle(near, [255, 0, 0]);
            }
            assert_eq!(c.pixel(3, 3), [255, 0, 0]);
            // Outside the triangle: background.
            assert_eq!(c.pixel(19, 19), [255; 3]);
        }
    }

    #[test]
    fn hidden_line_is_faded_visible_line_is_solid() {
        let mut c = Canvas::new(20, 20, [255; 3]);
        c.triangle(
            [[0.0, 0.0, 1.0], [20.0, 0.0, 1.0], [0.0, 20.0, 1.0]],
            [255, 255, 255],
        );
        c.line([0.0, 2.5, 5.0], [19.0, 2.5, 5.0], 1, [0, 0, 0], 0.0);
        let hidden = c.pixel(3, 2);
        assert!(hidden[0] > 100 && hidden[0] < 255, "{hidden:?}");
        c.line([0.0, 5.5, 0.5], [19.0, 5.5, 0.5], 1, [0, 0, 0], 0.0);
        assert_eq!(c.pixel(3, 5), [0, 0, 0]);
    }

    #[test]
    fn clip_keeps_panels_apart() {
        let mut c = Canvas::new(20, 10, [255; 3]);
        c.begin_panel(0, 0, 10, 10);
        c.point([12.0, 5.0, 1.0], 3, [0, 0, 0]);
        c.line([0.0, 5.0, 1.0], [19.0, 5.0, 1.0], 1, [0, 0, 0], 0.0);
        assert_eq!(c.pixel(12, 5), [255; 3]);
        assert_eq!(c.pixel(5, 5), [0, 0, 0]);
    }

    #[test]
    fn text_draws_ink_inside_its_box() {
        let mut c = Canvas::new(40, 10, [255; 3]);
        c.text(0, 0, "Hi", 1, [0, 0, 0]);
        let ink = (0..16)
            .flat_map(|x| (0..8).map(move |y| (x, y)))
            .filter(|&(x, y)| c.pixel(x, y) == [0, 0, 0])
            .count();
        assert!(ink > 10);
        assert!((16..40).all(|x| (0..10).all(|y| c.pixel(x, y) == [255; 3])));
    }
}
