//! A CLIP-style backend: ONNX image and text towers (exported where the weights can be
//! downloaded: `services/perception/clip/export_clip.py`), a Hugging Face tokenizer, and a
//! patch-similarity relevance map for localisation, as the paper localises with un-normalised
//! Grad-CAM of text-image similarity.
//!
//! A model folder holds `image_encoder.onnx` (`pixel_values` [1,3,S,S] → `image_embeds` [1,D],
//! `patch_embeds` [1,N,D]), `text_encoder.onnx` (`input_ids`, `attention_mask` [1,L] int64 →
//! `text_embeds` [1,D]), `tokenizer.json` and `clip.json` (image size, mean, std, context
//! length, logit scale, patch grid side).
//!
//! "Is a person [appearance]?" is answered by zero-shot comparison: the prompt "a photo of a
//! person [appearance]" against the same prompt with each checked colour word swapped for the
//! other palette colours; the score is the smallest pairwise softmax probability of the true
//! prompt (it must beat every alternative). Detection and gaze come from the offline models.

use std::path::Path;
use std::sync::Arc;

use image::RgbImage;
use ndarray::{Array, IxDyn};
use serde::Deserialize;
use socrates_proto::{
    AppearanceAnswer, BoundingBox, Evidence, Gaze, PerceptionError, PerceptionErrorKind, PerceptionInput,
    PersonDetection,
};

use crate::appearance::T_C;
use crate::backend::PerceptionBackend;
use crate::offline::OfflineBackend;
use crate::onnx::{Model, ModelError};

/// `clip.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct ClipConfig {
    pub image_size: u32,
    pub mean: [f32; 3],
    pub std: [f32; 3],
    pub context_length: usize,
    pub logit_scale: f32,
    /// Patches per side of the patch grid (N = patch_grid²).
    pub patch_grid: usize,
}

/// The CLIP-style backend.
#[derive(Debug)]
pub struct ClipBackend {
    image: Model,
    text: Model,
    tokenizer: tokenizers::Tokenizer,
    config: ClipConfig,
    offline: Option<Arc<OfflineBackend>>,
}

fn perr(kind: PerceptionErrorKind, message: impl Into<String>) -> PerceptionError {
    PerceptionError { kind, message: message.into() }
}

fn backend_err(e: impl std::fmt::Display) -> PerceptionError {
    perr(PerceptionErrorKind::Backend, e.to_string())
}

fn normalise(v: &[f32]) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
    v.iter().map(|x| x / n).collect()
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl ClipBackend {
    /// Loads a model folder; every file must exist (the error names a missing one).
    pub fn load(dir: &Path, offline: Option<Arc<OfflineBackend>>, threads: usize) -> Result<Self, ModelError> {
        for f in ["image_encoder.onnx", "text_encoder.onnx", "tokenizer.json", "clip.json"] {
            if !dir.join(f).exists() {
                return Err(ModelError::MissingModel(dir.join(f)));
            }
        }
        let load_err = |path: &Path, message: String| ModelError::Load { path: path.to_owned(), message };
        let cfg_path = dir.join("clip.json");
        let text = std::fs::read_to_string(&cfg_path).map_err(|e| load_err(&cfg_path, e.to_string()))?;
        let config: ClipConfig = serde_json::from_str(&text).map_err(|e| load_err(&cfg_path, e.to_string()))?;
        let tok_path = dir.join("tokenizer.json");
        let tokenizer = tokenizers::Tokenizer::from_file(&tok_path).map_err(|e| load_err(&tok_path, e.to_string()))?;
        Ok(Self {
            image: Model::load(dir, "image_encoder.onnx", "clip_image", threads)?,
            text: Model::load(dir, "text_encoder.onnx", "clip_text", threads)?,
            tokenizer,
            config,
            offline,
        })
    }

    /// Unit image embedding and unit patch embeddings of `img`.
    pub fn embed_image(&self, img: &RgbImage) -> Result<(Vec<f32>, Vec<Vec<f32>>), PerceptionError> {
        let s = self.config.image_size;
        let resized = image::imageops::resize(img, s, s, image::imageops::FilterType::Triangle);
        let side = s as usize;
        let mut input = vec![0.0f32; 3 * side * side];
        for (x, y, p) in resized.enumerate_pixels() {
            for c in 0..3 {
                input[c * side * side + y as usize * side + x as usize] =
                    (f32::from(p.0[c]) / 255.0 - self.config.mean[c]) / self.config.std[c];
            }
        }
        let input = Array::from_shape_vec(IxDyn(&[1, 3, side, side]), input).map_err(backend_err)?;
        let out = self.image.run("pixel_values", input, &["image_embeds", "patch_embeds"]).map_err(backend_err)?;
        let d = out[0].len();
        if d == 0 || out[1].len() % d != 0 {
            return Err(backend_err("image encoder outputs have inconsistent sizes"));
        }
        Ok((normalise(&out[0]), out[1].chunks(d).map(normalise).collect()))
    }

    /// Unit text embedding of `text`.
    pub fn embed_text(&self, text: &str) -> Result<Vec<f32>, PerceptionError> {
        let enc = self.tokenizer.encode(text, true).map_err(backend_err)?;
        let mut ids: Vec<i64> = enc.get_ids().iter().map(|&i| i64::from(i)).collect();
        ids.truncate(self.config.context_length);
        let n = ids.len().max(1);
        if ids.is_empty() {
            ids.push(0);
        }
        let mask = vec![1i64; n];
        let ids = Array::from_shape_vec(IxDyn(&[1, n]), ids).map_err(backend_err)?;
        let mask = Array::from_shape_vec(IxDyn(&[1, n]), mask).map_err(backend_err)?;
        let out = self
            .text
            .run_i64_pair([("input_ids", ids), ("attention_mask", mask)], &["text_embeds"])
            .map_err(backend_err)?;
        Ok(normalise(&out[0]))
    }
}

/// The description with one colour word replaced by each other colour, for contrast prompts.
fn alternatives(appearance: &str) -> Vec<String> {
    let colours =
        ["white", "black", "gray", "red", "pink", "orange", "brown", "yellow", "green", "blue", "purple", "blonde"];
    let words: Vec<&str> = appearance.split_whitespace().collect();
    let mut out = Vec::new();
    for (i, w) in words.iter().enumerate() {
        let lw = w.to_lowercase();
        if colours.contains(&lw.as_str()) {
            for c in colours.iter().filter(|c| **c != lw && **c != "blonde") {
                let mut v = words.clone();
                v[i] = c;
                out.push(v.join(" "));
            }
        }
    }
    out
}

impl PerceptionBackend for ClipBackend {
    fn name(&self) -> &'static str {
        "clip"
    }

    fn detect(&self, input: &PerceptionInput) -> Result<Vec<PersonDetection>, PerceptionError> {
        crate::backend::borrowed_offline(self.offline.as_deref(), "CLIP", "detects people")?.detect(input)
    }

    fn appearance(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        appearance: &str,
    ) -> Result<AppearanceAnswer, PerceptionError> {
        let text = crate::backend::checked_text(appearance)?;
        let (crop, bbox) = crate::backend::person_crop(input, person, self.offline.as_deref())?;
        let (img_emb, patches) = self.embed_image(&crop)?;
        let prompt = format!("a photo of a person {text}");
        let t = self.embed_text(&prompt)?;
        let scale = self.config.logit_scale;
        let pos = dot(&img_emb, &t);
        let mut score = 1.0f32;
        let mut weakest = String::from("no colour word to contrast");
        for alt in alternatives(&prompt) {
            let a = dot(&img_emb, &self.embed_text(&alt)?);
            let p = 1.0 / (1.0 + (scale * (a - pos)).exp());
            if p < score {
                score = p;
                weakest = format!("vs \"{alt}\": {p:.2}");
            }
        }
        // Relevance map: where the patches agree with the description; its box (the paper's
        // Grad-CAM box) in the crop's pixels, moved into the image.
        let sims: Vec<f32> = patches.iter().map(|p| dot(p, &t)).collect();
        let g = self.config.patch_grid.max(1);
        let mean = sims.iter().sum::<f32>() / sims.len().max(1) as f32;
        let hot: Vec<usize> = (0..sims.len()).filter(|&i| sims[i] >= mean).collect();
        let located = if hot.is_empty() || sims.len() != g * g {
            bbox
        } else {
            let (cw, ch) = (crop.width() as f32 / g as f32, crop.height() as f32 / g as f32);
            let (ox, oy) = bbox.map_or((0.0, 0.0), |b| (b.x1, b.y1));
            let xs = hot.iter().map(|i| (i % g) as f32);
            let ys = hot.iter().map(|i| (i / g) as f32);
            let (x1, x2) = (xs.clone().fold(f32::MAX, f32::min), xs.fold(f32::MIN, f32::max) + 1.0);
            let (y1, y2) = (ys.clone().fold(f32::MAX, f32::min), ys.fold(f32::MIN, f32::max) + 1.0);
            Some(BoundingBox { x1: ox + x1 * cw, y1: oy + y1 * ch, x2: ox + x2 * cw, y2: oy + y2 * ch })
        };
        Ok(AppearanceAnswer {
            matches: score >= T_C,
            score,
            bbox: located,
            evidence: vec![Evidence {
                attribute: "clip".into(),
                wanted: prompt,
                measured: format!("similarity {pos:.3}; weakest contrast {weakest}"),
                region: if bbox.is_some() { "person crop" } else { "whole image" }.into(),
                score,
                verifiable: true,
            }],
            signature: None,
        })
    }

    fn caption(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        area: Option<&str>,
    ) -> Result<String, PerceptionError> {
        // Choose the best colour word for the upper body by zero-shot comparison.
        let (crop, _) = crate::backend::person_crop(input, person, self.offline.as_deref())?;
        let (img_emb, _) = self.embed_image(&crop)?;
        let mut best = ("", f32::MIN);
        for c in ["white", "black", "gray", "red", "pink", "orange", "brown", "yellow", "green", "blue", "purple"] {
            let s = dot(&img_emb, &self.embed_text(&format!("a photo of a person wearing a {c} shirt"))?);
            if s > best.1 {
                best = (c, s);
            }
        }
        Ok(crate::backend::compose_caption(Some(best.0), None, false, None, false, None, area))
    }

    fn gaze(&self, input: &PerceptionInput, person: Option<&BoundingBox>) -> Result<Option<Gaze>, PerceptionError> {
        crate::backend::borrowed_offline(self.offline.as_deref(), "CLIP", "reads gaze")?.gaze(input, person)
    }
}
