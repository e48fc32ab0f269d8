//! One trait for every way of perceiving, chosen by configuration:
//! - [`OfflineBackend`](crate::offline::OfflineBackend) (`offline`, the embedded default): ONNX
//!   models + measured colours;
//! - the simulator oracle (`sim`, in `socrates-sim`): reads the simulator's ground truth through
//!   a documented noise model, for benchmarks of hundreds of episodes.

use socrates_proto::{
    AppearanceAnswer, BoundingBox, Evidence, Gaze, PerceptionError, PerceptionErrorKind, PerceptionInput,
    PersonDetection,
};

use crate::appearance::T_C;
use crate::offline::OfflineBackend;
use crate::text;

/// A way of perceiving. Calls block (models, HTTP): the service runs them off the async workers.
pub trait PerceptionBackend: Send + Sync + std::fmt::Debug {
    fn name(&self) -> &'static str;
    /// Every person in the image.
    fn detect(&self, input: &PerceptionInput) -> Result<Vec<PersonDetection>, PerceptionError>;
    /// "Is a person [appearance]?" about `person` (or the most prominent person).
    fn appearance(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        appearance: &str,
    ) -> Result<AppearanceAnswer, PerceptionError>;
    /// One sentence about the person, mentioning `area` when given.
    fn caption(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        area: Option<&str>,
    ) -> Result<String, PerceptionError>;
    /// Head yaw of the person, if a face is visible.
    fn gaze(&self, input: &PerceptionInput, person: Option<&BoundingBox>) -> Result<Option<Gaze>, PerceptionError>;
}

/// A perception error of `kind` (the backends' one constructor).
pub fn perr(kind: PerceptionErrorKind, message: impl Into<String>) -> PerceptionError {
    PerceptionError { kind, message: message.into() }
}

/// A description that cannot be read, as the perception error every backend returns.
pub fn text_error(e: text::TextError) -> PerceptionError {
    perr(PerceptionErrorKind::BadText, e.to_string())
}

fn backend_error(e: impl std::fmt::Display) -> PerceptionError {
    perr(PerceptionErrorKind::Backend, e.to_string())
}

/// Composes a caption from the same measurements the appearance answer uses.
pub fn compose_caption(
    upper: Option<&str>,
    garment: Option<&str>,
    striped: bool,
    hair: Option<&str>,
    hat: bool,
    looking: Option<bool>,
    area: Option<&str>,
) -> String {
    let mut s = String::from("a person");
    if let Some(h) = hair {
        s += &format!(" with {h} hair");
    }
    let garment = garment.unwrap_or("top");
    match (upper, striped) {
        (Some(c), true) => s += &format!(" in a {c} striped {garment}"),
        (Some(c), false) => s += &format!(" in a {c} {garment}"),
        (None, true) => s += &format!(" in a striped {garment}"),
        (None, false) => {}
    }
    if hat {
        s += " wearing a hat";
    }
    if let Some(a) = area {
        s += &format!(", in the {a}");
    }
    match looking {
        Some(true) => s += ", looking at the robot",
        Some(false) => s += ", not looking at the robot",
        None => {}
    }
    s
}

/// Decodes the image and checks the optional person box against it.
fn decode_with_hint(
    input: &PerceptionInput,
    person: Option<&BoundingBox>,
) -> Result<(image::RgbImage, Option<BoundingBox>), PerceptionError> {
    let img = crate::image_io::decode(&input.image)?;
    let hint = person.map(|b| crate::image_io::clip_box(b, img.width(), img.height())).transpose()?;
    Ok((img, hint))
}

/// What a chat or CLIP model is asked about: the given person box (checked against the image),
/// else the largest person the offline detector finds, else the whole image.
pub(crate) fn person_crop(
    input: &PerceptionInput,
    person: Option<&BoundingBox>,
    offline: Option<&OfflineBackend>,
) -> Result<(image::RgbImage, Option<BoundingBox>), PerceptionError> {
    let (img, hint) = decode_with_hint(input, person)?;
    let bbox = match (hint, offline) {
        (Some(b), _) => Some(b),
        (None, Some(o)) => o.main_person(&img, None).map_err(backend_error)?.map(|p| p.detection.bbox),
        (None, None) => None,
    };
    Ok(match bbox {
        Some(b) => {
            // Decoding refused empty images, so width and height are at least 1.
            let x = (b.x1.max(0.0) as u32).min(img.width() - 1);
            let y = (b.y1.max(0.0) as u32).min(img.height() - 1);
            let w = ((b.x2 - b.x1).max(1.0) as u32).clamp(1, img.width() - x);
            let h = ((b.y2 - b.y1).max(1.0) as u32).clamp(1, img.height() - y);
            (image::imageops::crop_imm(&img, x, y, w, h).to_image(), Some(b))
        }
        None => (img, None),
    })
}

/// The appearance text a model-only backend sends on (VLM, CLIP): trimmed, 1-2048 bytes.
pub(crate) fn checked_text(appearance: &str) -> Result<&str, PerceptionError> {
    let text = appearance.trim();
    if text.is_empty() || text.len() > socrates_proto::MAX_TEXT_BYTES {
        return Err(perr(PerceptionErrorKind::BadText, "appearance text must be 1-2048 bytes"));
    }
    Ok(text)
}

/// The offline models a model-only backend borrows for detection and gaze, or an error that
/// says they are missing.
pub(crate) fn borrowed_offline<'a>(
    offline: Option<&'a OfflineBackend>,
    backend: &str,
    task: &str,
) -> Result<&'a OfflineBackend, PerceptionError> {
    offline.ok_or_else(|| {
        perr(
            PerceptionErrorKind::Backend,
            format!("the {backend} backend {task} with the offline models, which are not loaded"),
        )
    })
}

impl PerceptionBackend for OfflineBackend {
    fn name(&self) -> &'static str {
        "offline"
    }

    fn detect(&self, input: &PerceptionInput) -> Result<Vec<PersonDetection>, PerceptionError> {
        let img = crate::image_io::decode(&input.image)?;
        let people = self.people(&img).map_err(backend_error)?;
        Ok(people.into_iter().map(|p| PersonDetection { bbox: p.detection.bbox, score: p.detection.score }).collect())
    }

    fn appearance(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        appearance: &str,
    ) -> Result<AppearanceAnswer, PerceptionError> {
        let constraints = text::parse(appearance).map_err(text_error)?;
        let (img, hint) = decode_with_hint(input, person)?;
        match OfflineBackend::appearance(self, &img, hint.as_ref(), &constraints).map_err(backend_error)? {
            Some((answer, _)) => Ok(answer),
            None => Ok(AppearanceAnswer {
                matches: false,
                score: 0.0,
                bbox: None,
                evidence: vec![Evidence {
                    attribute: "person".into(),
                    wanted: "a person".into(),
                    measured: "no person detected".into(),
                    region: "image".into(),
                    score: 0.0,
                    verifiable: true,
                }],
                signature: None,
            }),
        }
    }

    fn caption(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        area: Option<&str>,
    ) -> Result<String, PerceptionError> {
        let (img, hint) = decode_with_hint(input, person)?;
        let Some(p) = self.main_person(&img, hint.as_ref()).map_err(backend_error)? else {
            return Ok(match area {
                Some(a) => format!("nobody, in the {a}"),
                None => "nobody".into(),
            });
        };
        let m = self.measure(&img, &p);
        let hat = crate::appearance::hat_probability(&m).is_some_and(|h| h >= T_C);
        let looking = OfflineBackend::gaze(&p).map(|g| g.looking_at_robot);
        Ok(compose_caption(
            m.torso.median_name,
            None,
            m.stripes > 0.35,
            m.hair.median.map(crate::colour::hair_name),
            hat,
            looking,
            area,
        ))
    }

    fn gaze(&self, input: &PerceptionInput, person: Option<&BoundingBox>) -> Result<Option<Gaze>, PerceptionError> {
        let (img, hint) = decode_with_hint(input, person)?;
        let p = self.main_person(&img, hint.as_ref()).map_err(backend_error)?;
        Ok(p.as_ref().and_then(OfflineBackend::gaze))
    }
}
