//! Developer tool: draw the measurement regions on photos side by side.
//! `cargo run --release -p socrates-perception --example regions -- OUT.png PHOTO...`
#![allow(clippy::unwrap_used, clippy::expect_used)]
use image::Rgb;
use socrates_perception::{image_io, offline::OfflineBackend, onnx};
fn rect(img: &mut image::RgbImage, x1: f32, y1: f32, x2: f32, y2: f32, c: [u8; 3]) {
    let (w, h) = img.dimensions();
    for t in 0..3 {
        for x in (x1.max(0.0) as u32)..(x2.max(0.0) as u32).min(w) {
            for y in [y1 as i64 + t, y2 as i64 - t] {
                if y >= 0 && (y as u32) < h {
                    img.put_pixel(x, y as u32, Rgb(c));
                }
            }
        }
        for y in (y1.max(0.0) as u32)..(y2.max(0.0) as u32).min(h) {
            for x in [x1 as i64 + t, x2 as i64 - t] {
                if x >= 0 && (x as u32) < w {
                    img.put_pixel(x as u32, y, Rgb(c));
                }
            }
        }
    }
}
fn main() {
    let backend = OfflineBackend::load(&onnx::model_dir_from_env().unwrap(), 2).unwrap();
    let mut tiles = Vec::new();
    let out_path = std::env::args().nth(1).expect("usage: regions OUT.png PHOTO...");
    for path in std::env::args().skip(2) {
        let mut img = image_io::decode_file_bytes(&std::fs::read(&path).unwrap()).unwrap();
        let p = backend.main_person(&img, None).unwrap().unwrap();
        let b = p.detection.bbox;
        rect(&mut img, b.x1, b.y1, b.x2, b.y2, [0, 255, 0]);
        if let Some(f) = p.face {
            let fw = f.face.x2 - f.face.x1;
            let fh = (f.chin_y - f.forehead_y).max(f.face.y2 - f.face.y1);
            let cx = (f.face.x1 + f.face.x2) / 2.0;
            rect(&mut img, f.face.x1, f.face.y1, f.face.x2, f.face.y2, [255, 0, 0]);
            rect(
                &mut img,
                cx - 0.4 * fw,
                f.forehead_y - 0.35 * fh,
                cx + 0.4 * fw,
                f.forehead_y - 0.02 * fh,
                [255, 255, 0],
            );
            rect(
                &mut img,
                f.face.x1 - 0.25 * fw,
                f.eye_y - 0.2 * fh,
                f.face.x1 + 0.02 * fw,
                f.eye_y + 0.3 * fh,
                [255, 0, 255],
            );
            rect(&mut img, cx - 0.9 * fw, f.chin_y + 0.5 * fh, cx + 0.9 * fw, f.chin_y + 2.6 * fh, [0, 128, 255]);
        }
        tiles.push(image::imageops::resize(&img, 275, 412, image::imageops::FilterType::Triangle));
    }
    let mut out = image::RgbImage::new(275 * tiles.len() as u32, 412);
    for (i, t) in tiles.iter().enumerate() {
        image::imageops::replace(&mut out, t, 275 * i as i64, 0);
    }
    out.save(out_path).unwrap();
}
