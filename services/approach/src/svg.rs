//! A small SVG plotter for the approach figures: axes in metres, polylines, arrows, labels.
//! Hand-written because the figures need nothing more and SVG text needs no font files.

use std::fmt::Write;

/// One plot panel mapping metres to pixels (y up).
#[derive(Debug, Clone)]
pub struct Panel {
    pub x: (f64, f64),
    pub y: (f64, f64),
    /// Pixel origin and size of the panel.
    pub origin: (f64, f64),
    pub size: (f64, f64),
}

impl Panel {
    pub fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let u = self.origin.0 + (x - self.x.0) / (self.x.1 - self.x.0) * self.size.0;
        let v = self.origin.1 + (self.y.1 - y) / (self.y.1 - self.y.0) * self.size.1;
        (u, v)
    }
}

/// An SVG document being drawn.
#[derive(Debug, Default)]
pub struct Svg {
    width: f64,
    height: f64,
    body: String,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

impl Svg {
    pub fn new(width: f64, height: f64) -> Self {
        Self { width, height, body: String::new() }
    }

    pub fn text(&mut self, x: f64, y: f64, size: f64, anchor: &str, text: &str) {
        let _ = writeln!(
            self.body,
            r#"<text x="{x:.1}" y="{y:.1}" font-family="sans-serif" font-size="{size}" text-anchor="{anchor}">{}</text>"#,
            esc(text)
        );
    }

    /// Frame, metre ticks every `tick` and a title.
    pub fn axes(&mut self, p: &Panel, tick: f64, title: &str) {
        let (x0, y0) = p.origin;
        let (w, h) = p.size;
        let _ = writeln!(
            self.body,
            r##"<rect x="{x0:.1}" y="{y0:.1}" width="{w:.1}" height="{h:.1}" fill="#fafafa" stroke="#444"/>"##
        );
        let mut t = (p.x.0 / tick).ceil() * tick;
        while t <= p.x.1 + 1e-9 {
            let (u, v) = p.px(t, p.y.0);
            let _ =
                writeln!(self.body, r##"<line x1="{u:.1}" y1="{y0:.1}" x2="{u:.1}" y2="{v:.1}" stroke="#e0e0e0"/>"##);
            self.text(u, v + 14.0, 10.0, "middle", &format!("{t}"));
            t += tick;
        }
        let mut t = (p.y.0 / tick).ceil() * tick;
        while t <= p.y.1 + 1e-9 {
            let (u, v) = p.px(p.x.0, t);
            let _ = writeln!(
                self.body,
                r##"<line x1="{u:.1}" y1="{v:.1}" x2="{:.1}" y2="{v:.1}" stroke="#e0e0e0"/>"##,
                x0 + w
            );
            self.text(u - 4.0, v + 3.0, 10.0, "end", &format!("{t}"));
            t += tick;
        }
        self.text(x0 + w / 2.0, y0 - 6.0, 13.0, "middle", title);
    }

    pub fn polyline(&mut self, p: &Panel, points: &[(f64, f64)], colour: &str, width: f64) {
        let pts: Vec<String> = points
            .iter()
            .map(|&(x, y)| {
                let (u, v) = p.px(x, y);
                format!("{u:.1},{v:.1}")
            })
            .collect();
        let _ = writeln!(
            self.body,
            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="{width}" stroke-linejoin="round"/>"#,
            pts.join(" ")
        );
    }

    pub fn circle(&mut self, p: &Panel, x: f64, y: f64, r_px: f64, fill: &str, stroke: &str) {
        let (u, v) = p.px(x, y);
        let _ =
            writeln!(self.body, r#"<circle cx="{u:.1}" cy="{v:.1}" r="{r_px:.1}" fill="{fill}" stroke="{stroke}"/>"#);
    }

    /// A filled disc of radius `r` metres (an obstacle), drawn to the panel's x scale.
    pub fn disc(&mut self, p: &Panel, x: f64, y: f64, r: f64, fill: &str) {
        let r_px = r / (p.x.1 - p.x.0) * p.size.0;
        self.circle(p, x, y, r_px, fill, "none");
    }

    /// An arrow from (x, y) of `length` metres along `theta`.
    #[allow(clippy::too_many_arguments)]
    pub fn arrow(&mut self, p: &Panel, x: f64, y: f64, theta: f64, length: f64, colour: &str, width: f64) {
        let (x1, y1) = (x + length * theta.cos(), y + length * theta.sin());
        let (u0, v0) = p.px(x, y);
        let (u1, v1) = p.px(x1, y1);
        let (du, dv) = (u1 - u0, v1 - v0);
        let len = du.hypot(dv).max(1e-9);
        let head = (len * 0.35).clamp(3.0, 7.0);
        let (ux, uy) = (du / len, dv / len);
        let (l, r) = (
            (u1 - head * (ux + 0.5 * uy), v1 - head * (uy - 0.5 * ux)),
            (u1 - head * (ux - 0.5 * uy), v1 - head * (uy + 0.5 * ux)),
        );
        let _ = writeln!(
            self.body,
            r#"<path d="M{u0:.1},{v0:.1} L{u1:.1},{v1:.1} M{:.1},{:.1} L{u1:.1},{v1:.1} L{:.1},{:.1}" fill="none" stroke="{colour}" stroke-width="{width}"/>"#,
            l.0, l.1, r.0, r.1
        );
    }

    pub fn finish(self) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{}</svg>\n",
            self.body,
            w = self.width,
            h = self.height
        )
    }
}

/// A colour for a value in [0, 1] (dark blue → yellow, viridis-like).
pub fn ramp(t: f64) -> String {
    let stops =
        [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let t = t.clamp(0.0, 1.0) * (stops.len() - 1) as f64;
    let i = (t.floor() as usize).min(stops.len() - 2);
    let f = t - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let mix = |x: f64, y: f64| (x + f * (y - x)).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_map_metres_to_pixels_with_y_up() {
        let p = Panel { x: (-1.0, 1.0), y: (0.0, 2.0), origin: (10.0, 20.0), size: (200.0, 100.0) };
        assert_eq!(p.px(-1.0, 2.0), (10.0, 20.0));
        assert_eq!(p.px(1.0, 0.0), (210.0, 120.0));
        let mut s = Svg::new(300.0, 200.0);
        s.axes(&p, 1.0, "a <title>");
        s.arrow(&p, 0.0, 1.0, 0.0, 0.5, "red", 1.0);
        let doc = s.finish();
        assert!(doc.starts_with("<svg") && doc.contains("a &lt;title&gt;") && doc.trim_end().ends_with("</svg>"));
        assert_eq!(ramp(0.0), "#440154");
        assert_eq!(ramp(1.0), "#fde725");
    }
}
