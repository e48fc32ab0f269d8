//! The offline models: YOLOX-Nano (people), BlazeFace short range (faces) and the MediaPipe
//! face mesh (468 landmarks, for head yaw and the face outline). Pre- and post-processing follow
//! the models' reference implementations (see `docs/perception.md`).

use std::path::Path;

use image::{imageops::FilterType, RgbImage};
use ndarray::{Array, IxDyn};
use socrates_proto::BoundingBox;

use crate::onnx::{Model, ModelError};

/// File names in the model folder.
pub const YOLOX_FILE: &str = "yolox_nano.onnx";
pub const BLAZEFACE_FILE: &str = "face_detection_short_range.onnx";
pub const FACE_MESH_FILE: &str = "face_landmark.onnx";

/// A person found by the detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    pub bbox: BoundingBox,
    pub score: f32,
}

/// A face: box and six BlazeFace key points (right eye, left eye, nose, mouth, right ear,
/// left ear), in image pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    pub bbox: BoundingBox,
    pub score: f32,
    pub keypoints: [(f32, f32); 6],
}

/// Face mesh result: 468 landmarks in image pixels (x, y) plus relative depth z, and yaw.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub points: Vec<(f32, f32, f32)>,
    pub presence: f32,
    /// Head yaw, degrees; 0 faces the camera.
    pub yaw_deg: f32,
}

/// All offline models, loaded once.
#[derive(Debug)]
pub struct OfflineModels {
    yolox: Model,
    blazeface: Model,
    mesh: Model,
    anchors: Vec<(f32, f32)>,
}

const YOLOX_SIDE: u32 = 416;
/// Minimum person score (objectness x class), as recommended for YOLOX.
pub const PERSON_THRESHOLD: f32 = 0.3;
const NMS_IOU: f32 = 0.45;
const FACE_THRESHOLD: f32 = 0.5;

impl OfflineModels {
    /// Loads the three models from `dir` (every file must exist; the error names the missing one).
    pub fn load(dir: &Path, threads: usize) -> Result<Self, ModelError> {
        Self::load_pool(dir, threads, 1)
    }

    /// Loads `sessions` sessions of each model (frames a pipelined batch runs through a model
    /// at once), each with `threads` intra-op threads.
    pub fn load_pool(dir: &Path, threads: usize, sessions: usize) -> Result<Self, ModelError> {
        for f in [YOLOX_FILE, BLAZEFACE_FILE, FACE_MESH_FILE] {
            if !dir.join(f).exists() {
                return Err(ModelError::MissingModel(dir.join(f)));
            }
        }
        Ok(Self {
            yolox: Model::load_pool(dir, YOLOX_FILE, "yolox_nano", threads, sessions)?,
            blazeface: Model::load_pool(dir, BLAZEFACE_FILE, "blazeface", threads, sessions)?,
            mesh: Model::load_pool(dir, FACE_MESH_FILE, "face_mesh", threads, sessions)?,
            anchors: blazeface_anchors(),
        })
    }

    /// Sessions of each model (frames that can run one model at once).
    pub fn sessions(&self) -> usize {
        self.yolox.sessions().min(self.blazeface.sessions()).min(self.mesh.sessions())
    }

    /// Time spent inside ONNX Runtime by all three models so far.
    pub fn ort_time(&self) -> std::time::Duration {
        self.yolox.ort_time() + self.blazeface.ort_time() + self.mesh.ort_time()
    }

    /// People in `img`, best first.
    pub fn detect_people(&self, img: &RgbImage) -> Result<Vec<Detection>, ModelError> {
        let (w, h) = img.dimensions();
        let r = (YOLOX_SIDE as f32 / h as f32).min(YOLOX_SIDE as f32 / w as f32);
        let (nw, nh) = (((w as f32 * r).round() as u32).max(1), ((h as f32 * r).round() as u32).max(1));
        let resized = resize_rgb(img, nw, nh);
        let side = YOLOX_SIDE as usize;
        let mut input = vec![114.0f32; 3 * side * side];
        for (x, y, p) in resized.enumerate_pixels() {
            let (x, y) = (x as usize, y as usize);
            // BGR planes.
            input[y * side + x] = f32::from(p.0[2]);
            input[side * side + y * side + x] = f32::from(p.0[1]);
            input[2 * side * side + y * side + x] = f32::from(p.0[0]);
        }
        let input = Array::from_shape_vec(IxDyn(&[1, 3, side, side]), input)
            .map_err(|e| ModelError::Inference { model: "yolox_nano", message: e.to_string() })?;
        let out = self.yolox.run("images", input, &["output"])?;
        let out = &out[0];
        let mut dets = Vec::new();
        let mut row = 0usize;
        for stride in [8usize, 16, 32] {
            let g = side / stride;
            for gy in 0..g {
                for gx in 0..g {
                    let o = &out[row * 85..row * 85 + 85];
                    row += 1;
                    let score = o[4] * o[5];
                    if score < PERSON_THRESHOLD {
                        continue;
                    }
                    let cx = (o[0] + gx as f32) * stride as f32 / r;
                    let cy = (o[1] + gy as f32) * stride as f32 / r;
                    let bw = o[2].exp() * stride as f32 / r;
                    let bh = o[3].exp() * stride as f32 / r;
                    let bbox = BoundingBox {
                        x1: (cx - bw / 2.0).max(0.0),
                        y1: (cy - bh / 2.0).max(0.0),
                        x2: (cx + bw / 2.0).min(w as f32),
                        y2: (cy + bh / 2.0).min(h as f32),
                    };
                    dets.push(Detection { bbox, score });
                }
            }
        }
        Ok(nms(dets, NMS_IOU, |d| (d.bbox, d.score)))
    }

    /// Faces inside `region` of `img` (the head area of a person box), best first.
    pub fn detect_faces(&self, img: &RgbImage, region: &BoundingBox) -> Result<Vec<Face>, ModelError> {
        // Square crop (padded with black where it leaves the image) so the model sees no stretch.
        let side = (region.x2 - region.x1).max(region.y2 - region.y1).max(2.0);
        let (x0, y0) = (region.x1, region.y1);
        let crop = square_crop(img, x0, y0, side, 128);
        let mut input = vec![0.0f32; 3 * 128 * 128];
        for (x, y, p) in crop.enumerate_pixels() {
            for c in 0..3 {
                input[c * 128 * 128 + y as usize * 128 + x as usize] = f32::from(p.0[c]) / 127.5 - 1.0;
            }
        }
        let input = Array::from_shape_vec(IxDyn(&[1, 3, 128, 128]), input)
            .map_err(|e| ModelError::Inference { model: "blazeface", message: e.to_string() })?;
        let out = self.blazeface.run("input", input, &["regressors", "classificators"])?;
        let (reg, cls) = (&out[0], &out[1]);
        let mut faces = Vec::new();
        for (i, &(ax, ay)) in self.anchors.iter().enumerate() {
            let score = 1.0 / (1.0 + (-cls[i].clamp(-80.0, 80.0)).exp());
            if score < FACE_THRESHOLD {
                continue;
            }
            let r = &reg[i * 16..i * 16 + 16];
            let to_img = |u: f32, v: f32| (x0 + u * side, y0 + v * side);
            let (cx, cy) = (r[0] / 128.0 + ax, r[1] / 128.0 + ay);
            let (fw, fh) = (r[2] / 128.0, r[3] / 128.0);
            let (x1, y1) = to_img(cx - fw / 2.0, cy - fh / 2.0);
            let (x2, y2) = to_img(cx + fw / 2.0, cy + fh / 2.0);
            let mut keypoints = [(0.0, 0.0); 6];
            for (k, kp) in keypoints.iter_mut().enumerate() {
                *kp = to_img(r[4 + 2 * k] / 128.0 + ax, r[5 + 2 * k] / 128.0 + ay);
            }
            faces.push(Face { bbox: BoundingBox { x1, y1, x2, y2 }, score, keypoints });
        }
        Ok(nms(faces, 0.3, |f| (f.bbox, f.score)))
    }

    /// The face mesh on a face box: landmarks and head yaw.
    pub fn face_mesh(&self, img: &RgbImage, face: &BoundingBox) -> Result<Mesh, ModelError> {
        let (cx, cy) = ((face.x1 + face.x2) / 2.0, (face.y1 + face.y2) / 2.0);
        let side = (face.x2 - face.x1).max(face.y2 - face.y1) * 1.5;
        let (x0, y0) = (cx - side / 2.0, cy - side / 2.0);
        let crop = square_crop(img, x0, y0, side, 192);
        let mut input = vec![0.0f32; 3 * 192 * 192];
        for (x, y, p) in crop.enumerate_pixels() {
            for c in 0..3 {
                input[c * 192 * 192 + y as usize * 192 + x as usize] = f32::from(p.0[c]) / 255.0;
            }
        }
        let input = Array::from_shape_vec(IxDyn(&[1, 3, 192, 192]), input)
            .map_err(|e| ModelError::Inference { model: "face_mesh", message: e.to_string() })?;
        let out = self.mesh.run("input_1", input, &["conv2d_20", "conv2d_30"])?;
        let scale = side / 192.0;
        let points: Vec<(f32, f32, f32)> =
            out[0].chunks_exact(3).map(|p| (x0 + p[0] * scale, y0 + p[1] * scale, p[2] * scale)).collect();
        let presence = 1.0 / (1.0 + (-out[1].first().copied().unwrap_or(-10.0)).exp());
        // Cheek edges (234 = right, 454 = left): their depth difference over their spread.
        let (r, l) = (points.get(234).copied().unwrap_or_default(), points.get(454).copied().unwrap_or_default());
        let yaw_deg = (l.2 - r.2).atan2(l.0 - r.0).to_degrees();
        Ok(Mesh { points, presence, yaw_deg })
    }
}

/// Bilinear downscaling with SIMD (`fast_image_resize`); the `image` crate's generic resize took
/// twice as long as YOLOX itself on 1920-pixel photos.
fn resize_rgb(img: &RgbImage, w: u32, h: u32) -> RgbImage {
    use fast_image_resize::{images::Image, FilterType as F, PixelType, ResizeAlg, ResizeOptions, Resizer};
    let mut dst = Image::new(w, h, PixelType::U8x3);
    let options = ResizeOptions::new().resize_alg(ResizeAlg::Convolution(F::Bilinear));
    match Resizer::new().resize(img, &mut dst, &options) {
        Ok(()) => RgbImage::from_raw(w, h, dst.into_vec())
            .unwrap_or_else(|| image::imageops::resize(img, w, h, FilterType::Triangle)),
        Err(_) => image::imageops::resize(img, w, h, FilterType::Triangle),
    }
}

/// Crops the square `[x0, x0+side) x [y0, y0+side)` (black outside the image), resized to `out`:
/// each output pixel is the mean of 2x2 taps over its source footprint, a tap outside the image
/// counting as black.
fn square_crop(img: &RgbImage, x0: f32, y0: f32, side: f32, out: u32) -> RgbImage {
    let (w, h) = img.dimensions();
    let step = side / out as f32;
    // The source column (or row) of each tap, None outside the image; computed once per
    // column and row instead of per pixel.
    let taps = |origin: f32, d: f32, limit: u32| -> Vec<Option<usize>> {
        (0..out)
            .map(|i| {
                let s = origin + (i as f32 + d) * step;
                (s >= 0.0 && (s as u32) < limit).then_some(s as usize)
            })
            .collect()
    };
    let (xs, ys) = ([taps(x0, 0.25, w), taps(x0, 0.75, w)], [taps(y0, 0.25, h), taps(y0, 0.75, h)]);
    let (raw, stride) = (img.as_raw(), w as usize * 3);
    let mut dst = vec![0u8; out as usize * out as usize * 3];
    for (y, row) in dst.chunks_exact_mut(out as usize * 3).enumerate() {
        for (x, p) in row.chunks_exact_mut(3).enumerate() {
            let mut acc = [0u32; 3];
            // Tap order (0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75).
            for sy in [ys[0][y], ys[1][y]] {
                for sx in [xs[0][x], xs[1][x]] {
                    if let (Some(sx), Some(sy)) = (sx, sy) {
                        let q = &raw[sy * stride + sx * 3..sy * stride + sx * 3 + 3];
                        for c in 0..3 {
                            acc[c] += u32::from(q[c]);
                        }
                    }
                }
            }
            for c in 0..3 {
                p[c] = (acc[c] / 4) as u8;
            }
        }
    }
    RgbImage::from_raw(out, out, dst).unwrap_or_else(|| RgbImage::new(out, out))
}

/// BlazeFace short-range anchors: a 16x16 grid with 2 anchors per cell (stride 8), then an 8x8
/// grid with 6 (strides 16, 16, 16 merged), centres offset by half a cell.
fn blazeface_anchors() -> Vec<(f32, f32)> {
    let mut a = Vec::with_capacity(896);
    for (grid, per) in [(16usize, 2usize), (8, 6)] {
        for y in 0..grid {
            for x in 0..grid {
                for _ in 0..per {
                    a.push(((x as f32 + 0.5) / grid as f32, (y as f32 + 0.5) / grid as f32));
                }
            }
        }
    }
    a
}

/// Intersection over union.
pub fn iou(a: &BoundingBox, b: &BoundingBox) -> f32 {
    let ix = (a.x2.min(b.x2) - a.x1.max(b.x1)).max(0.0);
    let iy = (a.y2.min(b.y2) - a.y1.max(b.y1)).max(0.0);
    let inter = ix * iy;
    let union = a.width() * a.height() + b.width() * b.height() - inter;
    if union <= 0.0 {
        0.0
    } else {
        inter / union
    }
}

/// Greedy non-maximum suppression, best score first.
fn nms<T: Clone>(mut items: Vec<T>, threshold: f32, key: impl Fn(&T) -> (BoundingBox, f32)) -> Vec<T> {
    items.sort_by(|a, b| key(b).1.total_cmp(&key(a).1));
    let mut kept: Vec<T> = Vec::new();
    for it in items {
        let (b, _) = key(&it);
        if kept.iter().all(|k| iou(&key(k).0, &b) < threshold) {
            kept.push(it);
        }
    }
    kept
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn anchors_cover_the_896_outputs() {
        let a = blazeface_anchors();
        assert_eq!(a.len(), 896);
        assert_eq!(a[0], (0.5 / 16.0, 0.5 / 16.0));
        assert_eq!(a[512], (0.5 / 8.0, 0.5 / 8.0));
    }

    #[test]
    fn nms_keeps_the_best_of_overlapping_boxes() {
        let b = |x: f32, s: f32| (BoundingBox { x1: x, y1: 0.0, x2: x + 10.0, y2: 10.0 }, s);
        let kept = nms(vec![b(0.0, 0.5), b(1.0, 0.9), b(30.0, 0.4)], 0.45, |d| *d);
        assert_eq!(kept.len(), 2);
        assert_eq!(kept[0].1, 0.9);
    }

    #[test]
    fn a_square_crop_averages_its_taps_and_is_black_outside_the_image() {
        let img = RgbImage::from_pixel(40, 40, image::Rgb([200, 100, 40]));
        // Half of the 40 px square hangs off the left edge; 2 source pixels per output pixel.
        let crop = square_crop(&img, -20.0, 0.0, 40.0, 20);
        assert_eq!(crop.dimensions(), (20, 20));
        assert_eq!(crop.get_pixel(15, 5).0, [200, 100, 40], "inside the image: the image's colour");
        assert_eq!(crop.get_pixel(2, 5).0, [0, 0, 0], "wholly outside: black");
        // Output column 9 has its taps at x = -1.5 (outside) and x = -0.5 (outside), column 10
        // at 0.5 and 1.5 (inside); a crop whose taps straddle the edge averages with black.
        assert_eq!(crop.get_pixel(9, 5).0, [0, 0, 0]);
        assert_eq!(crop.get_pixel(10, 5).0, [200, 100, 40]);
        let straddling = square_crop(&img, -1.0, 0.0, 4.0, 2);
        assert_eq!(straddling.get_pixel(0, 0).0, [100, 50, 20], "two of four taps outside");
        // Fully off the image: all black, no panic.
        let off = square_crop(&img, 100.0, 100.0, 10.0, 8);
        assert!(off.pixels().all(|p| p.0 == [0, 0, 0]));
    }
}
