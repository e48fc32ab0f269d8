//! The offline backend (the embedded default): YOLOX-Nano finds people, BlazeFace and the face
//! mesh find their faces and head yaw, and [`crate::appearance`] measures and judges clothing,
//! hair and headwear. Models talk through language only at the end: the evidence and the caption.

use std::path::Path;

use image::RgbImage;
use socrates_proto::{AppearanceAnswer, BoundingBox, Gaze};

use crate::appearance::{self, FaceGeometry, Measurement};
use crate::models::{iou, Detection, OfflineModels};
use crate::onnx::ModelError;
use crate::text::Constraints;

/// The paper's gaze rule: the person looks at the robot when |yaw| < 40°.
pub const GAZE_LIMIT_DEG: f32 = 40.0;

/// Face mesh landmark indices used here.
mod lm {
    pub const FOREHEAD: usize = 10;
    pub const CHIN: usize = 152;
    pub const RIGHT_EYE: usize = 33;
    pub const LEFT_EYE: usize = 263;
    pub const RIGHT_CHEEK: usize = 50;
    pub const LEFT_CHEEK: usize = 280;
}

/// Offline perception.
#[derive(Debug)]
pub struct OfflineBackend {
    models: OfflineModels,
}

/// A person with what was found of their face.
#[derive(Debug, Clone)]
pub struct PersonView {
    pub detection: Detection,
    pub face: Option<FaceGeometry>,
}

impl OfflineBackend {
    pub fn load(model_dir: &Path, threads: usize) -> Result<Self, ModelError> {
        Self::load_pool(model_dir, threads, 1)
    }

    /// With `sessions` sessions of each model (see [`OfflineModels::load_pool`]).
    pub fn load_pool(model_dir: &Path, threads: usize, sessions: usize) -> Result<Self, ModelError> {
        Ok(Self { models: OfflineModels::load_pool(model_dir, threads, sessions)? })
    }

    pub fn models(&self) -> &OfflineModels {
        &self.models
    }

    /// People in the image. A detector box holding two or more faces side by side (people
    /// standing close in a group photo) is split between the faces.
    pub fn people(&self, img: &RgbImage) -> Result<Vec<PersonView>, ModelError> {
        let mut out = Vec::new();
        for det in self.models.detect_people(img)? {
            let faces = self.faces_in(img, &det.bbox)?;
            if faces.len() >= 2 {
                let mut centres: Vec<f32> = faces.iter().map(|f| (f.face.x1 + f.face.x2) / 2.0).collect();
                centres.sort_by(f32::total_cmp);
                let mut faces = faces;
                faces.sort_by(|a, b| (a.face.x1 + a.face.x2).total_cmp(&(b.face.x1 + b.face.x2)));
                for (k, f) in faces.into_iter().enumerate() {
                    let left = if k == 0 { det.bbox.x1 } else { (centres[k - 1] + centres[k]) / 2.0 };
                    let right = if k + 1 == centres.len() { det.bbox.x2 } else { (centres[k] + centres[k + 1]) / 2.0 };
                    let bbox = BoundingBox { x1: left, x2: right, ..det.bbox };
                    out.push(PersonView { detection: Detection { bbox, score: det.score }, face: Some(f) });
                }
            } else {
                out.push(PersonView { detection: det, face: faces.into_iter().next() });
            }
        }
        // Splitting can duplicate a person that also had a box of their own: keep the first.
        let mut kept: Vec<PersonView> = Vec::new();
        for p in out {
            if kept.iter().all(|k| iou(&k.detection.bbox, &p.detection.bbox) < 0.6) {
                kept.push(p);
            }
        }
        Ok(kept)
    }

    /// Faces in the head area of a person box, with their mesh geometry; widely separated faces
    /// only (several detections of one face are merged by the detector's suppression).
    fn faces_in(&self, img: &RgbImage, b: &BoundingBox) -> Result<Vec<FaceGeometry>, ModelError> {
        let bw = b.x2 - b.x1;
        let head = BoundingBox { x1: b.x1, y1: b.y1, x2: b.x2, y2: (b.y1 + bw.max((b.y2 - b.y1) * 0.3)).min(b.y2) };
        let mut out: Vec<FaceGeometry> = Vec::new();
        for f in self.models.detect_faces(img, &head)? {
            let fw = f.bbox.x2 - f.bbox.x1;
            // Faces must be plausible for this person: not tiny, and not a face in the background.
            if fw < bw * 0.08 {
                continue;
            }
            let mesh = self.models.face_mesh(img, &f.bbox)?;
            if mesh.presence < 0.5 {
                continue;
            }
            let pt = |i: usize| mesh.points.get(i).copied().unwrap_or_default();
            let skin = cheek_colour(img, &[pt(lm::RIGHT_CHEEK), pt(lm::LEFT_CHEEK)], fw * 0.08);
            out.push(FaceGeometry {
                face: f.bbox,
                forehead_y: pt(lm::FOREHEAD).1,
                chin_y: pt(lm::CHIN).1,
                eye_y: (pt(lm::RIGHT_EYE).1 + pt(lm::LEFT_EYE).1) / 2.0,
                yaw_deg: mesh.yaw_deg,
                skin,
            });
        }
        Ok(out)
    }

    /// The person an appearance question is about: the one in `hint` (best overlap) or, without
    /// a hint, the largest detected person.
    pub fn main_person(&self, img: &RgbImage, hint: Option<&BoundingBox>) -> Result<Option<PersonView>, ModelError> {
        let people = self.people(img)?;
        Ok(match hint {
            Some(h) => {
                let best =
                    people.into_iter().max_by(|a, b| iou(&a.detection.bbox, h).total_cmp(&iou(&b.detection.bbox, h)));
                match best {
                    Some(p) if iou(&p.detection.bbox, h) > 0.3 => Some(p),
                    // The caller's box does not match a detection: measure inside it anyway.
                    _ => {
                        let face = self.faces_in(img, h)?.into_iter().next();
                        Some(PersonView { detection: Detection { bbox: *h, score: 0.0 }, face })
                    }
                }
            }
            None => people.into_iter().max_by(|a, b| {
                let area = |p: &PersonView| p.detection.bbox.width() * p.detection.bbox.height();
                area(a).total_cmp(&area(b))
            }),
        })
    }

    /// Measures a person.
    pub fn measure(&self, img: &RgbImage, person: &PersonView) -> Measurement {
        appearance::measure(img, person.detection.bbox, person.face)
    }

    /// "Is a person [appearance]?" for one image.
    pub fn appearance(
        &self,
        img: &RgbImage,
        hint: Option<&BoundingBox>,
        constraints: &Constraints,
    ) -> Result<Option<(AppearanceAnswer, Measurement)>, ModelError> {
        let Some(person) = self.main_person(img, hint)? else { return Ok(None) };
        let m = self.measure(img, &person);
        Ok(Some((appearance::judge(constraints, &m), m)))
    }

    /// Gaze of a person view.
    pub fn gaze(person: &PersonView) -> Option<Gaze> {
        person.face.map(|f| Gaze {
            face: f.face,
            yaw_deg: f.yaw_deg,
            looking_at_robot: f.yaw_deg.abs() < GAZE_LIMIT_DEG,
        })
    }
}

/// Median L*a*b* of small patches around the cheek landmarks.
fn cheek_colour(img: &RgbImage, points: &[(f32, f32, f32)], radius: f32) -> [f32; 3] {
    let (w, h) = img.dimensions();
    let r = radius.max(2.0) as i64;
    let mut labs = Vec::new();
    for &(x, y, _) in points {
        for dy in -r..=r {
            for dx in -r..=r {
                let (px, py) = (x as i64 + dx, y as i64 + dy);
                if px >= 0 && py >= 0 && (px as u32) < w && (py as u32) < h {
                    labs.push(crate::colour::lab(img.get_pixel(px as u32, py as u32).0));
                }
            }
        }
    }
    let mut m = [60.0, 15.0, 20.0];
    for (k, v) in m.iter_mut().enumerate() {
        let mut c: Vec<f32> = labs.iter().map(|l| l[k]).collect();
        if c.is_empty() {
            break;
        }
        *v = crate::appearance::median_of(&mut c);
    }
    m
}
