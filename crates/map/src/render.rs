//! Draws a map to an image: occupancy, areas (shaded, labelled), people (targets ringed,
//! distractors plain, facing ticks), start poses, and optional trajectories.

use image::{Rgb, RgbImage};

use crate::{palette, AnnotatedMap, Cell};

/// A polyline in world metres and its colour.
pub type ColouredPath = (Vec<(f64, f64)>, [u8; 3]);

/// What to draw on top of the map.
#[derive(Debug, Clone, Default)]
pub struct Overlay {
    /// Polylines in world metres with their colours (robot trajectories, plans).
    pub paths: Vec<ColouredPath>,
    /// Extra markers: position and colour (waypoints, detections).
    pub markers: Vec<((f64, f64), [u8; 3])>,
    /// A title line at the top.
    pub title: Option<String>,
    /// Optional per-area shading weight in [0, 1] (the search prior), by label.
    pub area_weights: Vec<(String, f64)>,
}

const AREA_COLOURS: [[u8; 3]; 8] = [
    [102, 194, 165],
    [252, 141, 98],
    [141, 160, 203],
    [231, 138, 195],
    [166, 216, 84],
    [255, 217, 47],
    [229, 196, 148],
    [179, 179, 179],
];

/// A drawing surface in world coordinates.
struct Canvas {
    img: RgbImage,
    scale: f64,
    origin: (f64, f64),
    height_m: f64,
    top: u32,
}

impl Canvas {
    fn px(&self, x: f64, y: f64) -> (i64, i64) {
        (
            ((x - self.origin.0) * self.scale).round() as i64,
            ((self.height_m - (y - self.origin.1)) * self.scale).round() as i64 + i64::from(self.top),
        )
    }
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            self.img.put_pixel(x as u32, y as u32, Rgb(c));
        }
    }
    fn blend(&mut self, x: i64, y: i64, c: [u8; 3], alpha: f64) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            let p = self.img.get_pixel_mut(x as u32, y as u32);
            for (v, &c) in p.0.iter_mut().zip(&c) {
                *v = (f64::from(*v) * (1.0 - alpha) + f64::from(c) * alpha).round() as u8;
            }
        }
    }
    fn disc(&mut self, (x, y): (f64, f64), r_px: i64, c: [u8; 3]) {
        let (cx, cy) = self.px(x, y);
        for dy in -r_px..=r_px {
            for dx in -r_px..=r_px {
                if dx * dx + dy * dy <= r_px * r_px {
                    self.put(cx + dx, cy + dy, c);
                }
            }
        }
    }
    fn ring(&mut self, (x, y): (f64, f64), r_px: i64, c: [u8; 3]) {
        let (cx, cy) = self.px(x, y);
        for dy in -r_px - 1..=r_px + 1 {
            for dx in -r_px - 1..=r_px + 1 {
                let d2 = dx * dx + dy * dy;
                if d2 <= (r_px + 1) * (r_px + 1) && d2 >= (r_px - 1) * (r_px - 1) {
                    self.put(cx + dx, cy + dy, c);
                }
            }
        }
    }
    fn line_px(&mut self, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: [u8; 3], thick: i64) {
        let n = (x1 - x0).abs().max((y1 - y0).abs()).max(1);
        for k in 0..=n {
            let x = x0 + (x1 - x0) * k / n;
            let y = y0 + (y1 - y0) * k / n;
            for dy in 0..thick {
                for dx in 0..thick {
                    self.put(x + dx - thick / 2, y + dy - thick / 2, c);
                }
            }
        }
    }
    fn line(&mut self, a: (f64, f64), b: (f64, f64), c: [u8; 3], thick: i64) {
        let (pa, pb) = (self.px(a.0, a.1), self.px(b.0, b.1));
        self.line_px(pa, pb, c, thick);
    }
    fn text(&mut self, x: i64, y: i64, text: &str, c: [u8; 3], bg: Option<[u8; 3]>) {
        draw_text(&mut self.img, x, y, text, c, bg);
    }
}

/// Draws `text` with the 8x8 bitmap font at pixel `(x, y)` (top-left).
pub fn draw_text(img: &mut RgbImage, x: i64, y: i64, text: &str, c: [u8; 3], bg: Option<[u8; 3]>) {
    use font8x8::UnicodeFonts;
    for (i, ch) in text.chars().enumerate() {
        let glyph = font8x8::BASIC_FONTS.get(ch).or_else(|| font8x8::BASIC_FONTS.get('?')).unwrap_or([0; 8]);
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                let (px, py) = (x + i as i64 * 8 + col, y + row as i64);
                if px < 0 || py < 0 || px as u32 >= img.width() || py as u32 >= img.height() {
                    continue;
                }
                if bits & (1 << col) != 0 {
                    img.put_pixel(px as u32, py as u32, Rgb(c));
                } else if let Some(b) = bg {
                    img.put_pixel(px as u32, py as u32, Rgb(b));
                }
            }
        }
    }
}

/// Renders `map` with `overlay` at `scale` pixels per metre.
pub fn render(map: &AnnotatedMap, overlay: &Overlay, scale: f64) -> RgbImage {
    let grid = &map.grid;
    let (x0, y0, x1, y1) = grid.bounds();
    let top = if overlay.title.is_some() { 14 } else { 0 };
    let w = ((x1 - x0) * scale).ceil().max(1.0) as u32;
    let h = ((y1 - y0) * scale).ceil().max(1.0) as u32 + top;
    let mut cv = Canvas {
        img: RgbImage::from_pixel(w, h, Rgb([255, 255, 255])),
        scale,
        origin: (x0, y0),
        height_m: y1 - y0,
        top,
    };

    // Occupancy: sample the grid at each pixel centre.
    for py in top..h {
        for px in 0..w {
            let wx = x0 + (f64::from(px) + 0.5) / scale;
            let wy = y1 - (f64::from(py - top) + 0.5) / scale;
            let c = match grid.cell_of(wx, wy).map(|(cx, cy)| grid.cell(cx, cy)) {
                Some(Cell::Free) => [250, 250, 250],
                Some(Cell::Occupied) => [40, 40, 40],
                _ => [170, 170, 180],
            };
            cv.img.put_pixel(px, py, Rgb(c));
        }
    }
    // Areas: tinted (more strongly where the overlay weight is higher), outlined, labelled.
    for (k, area) in map.areas.iter().enumerate() {
        let colour = AREA_COLOURS[k % AREA_COLOURS.len()];
        let weight = overlay.area_weights.iter().find(|(l, _)| *l == area.label).map(|(_, v)| v.clamp(0.0, 1.0));
        let alpha = weight.map_or(0.28, |v| 0.08 + 0.5 * v);
        for py in top..h {
            for px in 0..w {
                let wx = x0 + (f64::from(px) + 0.5) / scale;
                let wy = y1 - (f64::from(py - top) + 0.5) / scale;
                if area.contains(wx, wy) && grid.is_free(wx, wy) {
                    cv.blend(i64::from(px), i64::from(py), colour, alpha);
                }
            }
        }
        for poly in area.polygons() {
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                cv.line((a[0], a[1]), (b[0], b[1]), colour, 2);
            }
        }
    }
    for (k, area) in map.areas.iter().enumerate() {
        let (ax, ay) = area.anchor();
        let (px, py) = cv.px(ax, ay);
        let label = match overlay.area_weights.iter().find(|(l, _)| *l == area.label) {
            Some((_, v)) => format!("{} {:.2}", area.label, v),
            None => area.label.clone(),
        };
        let dark = AREA_COLOURS[k % AREA_COLOURS.len()].map(|v| v / 3);
        cv.text(px - label.len() as i64 * 4, py - 4, &label, dark, Some([255, 255, 255]));
    }
    // People: body colour disc, hair-colour centre, facing tick; targets get a red ring.
    let r = (0.25 * scale).round().max(3.0) as i64;
    for (is_target, p) in
        map.scenario.people.iter().map(|p| (true, p)).chain(map.scenario.distractors.iter().map(|p| (false, p)))
    {
        let pose = p.pose();
        let body = palette::rgb(&p.attributes.upper_colour).unwrap_or([128, 128, 128]);
        let hair = palette::rgb(&p.attributes.hair_colour).unwrap_or([0, 0, 0]);
        cv.disc((pose.x, pose.y), r, body);
        cv.disc((pose.x, pose.y), (r / 2).max(1), hair);
        let tip = (pose.x + 0.5 * pose.theta.cos(), pose.y + 0.5 * pose.theta.sin());
        cv.line((pose.x, pose.y), tip, [0, 0, 0], 2);
        if is_target {
            cv.ring((pose.x, pose.y), r + 3, [220, 20, 20]);
            let (px, py) = cv.px(pose.x, pose.y);
            cv.text(px + r + 4, py - 4, &p.id, [160, 0, 0], None);
        } else {
            cv.ring((pose.x, pose.y), r + 1, [90, 90, 90]);
        }
        // Start poses of this person's episodes: small blue triangles-ish (disc + heading).
        for s in p.starts() {
            cv.disc((s.x, s.y), (r / 2).max(2), [30, 90, 220]);
            cv.line((s.x, s.y), (s.x + 0.4 * s.theta.cos(), s.y + 0.4 * s.theta.sin()), [30, 90, 220], 2);
        }
    }
    if let Some(s) = map.scenario.default_start() {
        cv.ring((s.x, s.y), r, [30, 90, 220]);
    }
    for (path, colour) in &overlay.paths {
        for seg in path.windows(2) {
            cv.line(seg[0], seg[1], *colour, 2);
        }
        if let Some(&end) = path.last() {
            cv.disc(end, (r / 2).max(2), *colour);
        }
    }
    for &(p, c) in &overlay.markers {
        cv.ring(p, (r / 2).max(2), c);
    }
    if let Some(title) = &overlay.title {
        cv.text(2, 3, title, [0, 0, 0], None);
    }
    cv.img
}
