//! The simulator oracle: a [`PerceptionBackend`] that reads the simulator's ground truth through
//! a documented noise model, for benchmarks of hundreds of episodes. It refuses frames without
//! ground truth, so it can never answer about a real camera.

use socrates_perception::appearance::T_C;
use socrates_perception::backend::{compose_caption, perr, text_error};
use socrates_perception::offline::GAZE_LIMIT_DEG;
use socrates_perception::{text, PerceptionBackend};
use socrates_proto::{
    AppearanceAnswer, BoundingBox, ColourSignature, Evidence, Gaze, PerceptionError, PerceptionErrorKind,
    PerceptionInput, PersonDetection, RegionColours, SimPersonInView,
};

/// Noise model of the simulator oracle. Detection probability of a person in view:
/// `visible_fraction x distance term x off-centre term`, where the distance term is 1 up to
/// `full_range_m` and falls linearly to `floor` at `max_range_m`, and the off-centre term falls
/// linearly to `edge_factor` at the image edge. Each attribute is reported wrong with
/// probability `confusion x (0.5 + distance / max_range_m) x (1 + off-centre)` (off-centre:
/// |bearing| / half field of view, so a centred person is read best); a wrong colour is a
/// similar one ([`socrates_map::palette`] neighbours), as a real model errs.
///
/// An appearance question without a person box is whole-frame grounding (the paper's direct
/// search: a VLM and Grad-CAM on the raw frame). The paper's case for indirect search is that
/// this is less reliable and viewpoint-dependent (section III-E; failure cases with several
/// people in view), so here it grounds on a person drawn with probability proportional to box
/// area (not always the one that matters) and its confusion is multiplied by
/// `whole_frame_factor`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OracleNoise {
    pub full_range_m: f64,
    pub max_range_m: f64,
    pub floor: f64,
    pub edge_factor: f64,
    pub confusion: f64,
    pub whole_frame_factor: f64,
    /// Seed for the deterministic pseudo-random draws (with the person id and frame time).
    pub seed: u64,
}

impl Default for OracleNoise {
    fn default() -> Self {
        Self {
            full_range_m: 4.0,
            max_range_m: 8.0,
            floor: 0.2,
            edge_factor: 0.6,
            confusion: 0.12,
            whole_frame_factor: 2.0,
            seed: 0,
        }
    }
}

impl OracleNoise {
    /// No noise: every person in view is detected (the visible fraction still counts, so people
    /// mostly hidden behind furniture can be missed) and every colour is read right.
    pub fn exact() -> Self {
        Self { floor: 1.0, edge_factor: 1.0, confusion: 0.0, ..Self::default() }
    }
}

/// Half the simulator camera's horizontal field of view (90°), for the off-centre term.
pub const SIM_HALF_FOV_RAD: f64 = std::f64::consts::FRAC_PI_4;

/// The simulator oracle backend.
#[derive(Debug, Clone, Default)]
pub struct SimOracle {
    pub noise: OracleNoise,
}

/// Similar colours a confused model may report instead.
fn confusable(colour: &str) -> &'static [&'static str] {
    match colour {
        "white" => &["gray", "beige"],
        "black" => &["gray", "navy", "brown"],
        "gray" => &["white", "black", "blue"],
        "red" => &["orange", "pink", "brown"],
        "orange" => &["red", "yellow"],
        "yellow" => &["orange", "beige"],
        "green" => &["blue", "yellow"],
        "blue" => &["purple", "gray", "green"],
        "purple" => &["blue", "pink"],
        "pink" => &["red", "purple"],
        "brown" => &["black", "orange"],
        "blonde" => &["brown", "white"],
        _ => &["gray"],
    }
}

/// SplitMix64: a deterministic draw in [0, 1) from a key.
fn draw(key: u64) -> f64 {
    let mut z = key.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn key(seed: u64, id: &str, salt: &str, frame: u64) -> u64 {
    let mut h = 1469598103934665603u64 ^ seed ^ frame.wrapping_mul(0x100000001b3);
    for b in id.bytes().chain(salt.bytes()) {
        h = (h ^ u64::from(b)).wrapping_mul(1099511628211);
    }
    h
}

impl SimOracle {
    fn truth(input: &PerceptionInput) -> Result<&[SimPersonInView], PerceptionError> {
        input.sim_truth.as_deref().ok_or_else(|| {
            perr(PerceptionErrorKind::UnsupportedFormat, "the sim oracle answers only about simulator frames")
        })
    }

    fn frame_key(input: &PerceptionInput) -> u64 {
        // Frames differ in content: hash a sample of the pixels and where each person stands in
        // view (truth-only frames carry a placeholder image) as the frame's identity.
        let pixels =
            input.image.data.iter().step_by(997).fold(0u64, |h, &b| h.wrapping_mul(31).wrapping_add(u64::from(b)));
        input.sim_truth.iter().flatten().fold(pixels, |h, p| {
            (h ^ p.distance_m.to_bits()).wrapping_mul(0x100000001b3) ^ p.bearing_rad.to_bits().rotate_left(17)
        })
    }

    /// Detection probability of a person in view.
    pub fn detection_probability(&self, p: &SimPersonInView, half_fov_rad: f64) -> f64 {
        let n = &self.noise;
        let d = p.distance_m;
        let dist = if d <= n.full_range_m {
            1.0
        } else {
            (1.0 - (1.0 - n.floor) * (d - n.full_range_m) / (n.max_range_m - n.full_range_m)).max(0.0)
        };
        let off = (p.bearing_rad.abs() / half_fov_rad).min(1.0);
        let edge = 1.0 - (1.0 - n.edge_factor) * off;
        (f64::from(p.visible_fraction) * dist * edge).clamp(0.0, 1.0)
    }

    fn seen<'a>(&self, input: &'a PerceptionInput) -> Result<Vec<&'a SimPersonInView>, PerceptionError> {
        let frame = Self::frame_key(input);
        Ok(Self::truth(input)?
            .iter()
            .filter(|p| {
                draw(key(self.noise.seed, &p.person_id, "detect", frame))
                    < self.detection_probability(p, SIM_HALF_FOV_RAD)
            })
            .collect())
    }

    /// The attribute the oracle "perceives", possibly confused.
    /// Probability that an attribute of `p` is misread (see [`OracleNoise`]).
    pub fn confusion_probability(&self, p: &SimPersonInView, whole_frame: bool) -> f64 {
        let n = &self.noise;
        let off = (p.bearing_rad.abs() / SIM_HALF_FOV_RAD).min(1.0);
        let whole = if whole_frame { n.whole_frame_factor } else { 1.0 };
        (n.confusion * (0.5 + p.distance_m / n.max_range_m) * (1.0 + off) * whole).min(1.0)
    }

    fn perceived(&self, p: &SimPersonInView, attribute: &str, value: &str, frame: u64, whole_frame: bool) -> String {
        let q = self.confusion_probability(p, whole_frame);
        let k = key(self.noise.seed, &p.person_id, attribute, frame);
        if draw(k) < q {
            // A confused pattern is the other pattern, not a colour.
            if attribute == "pattern" {
                return if value == "striped" { "plain" } else { "striped" }.to_owned();
            }
            let alts = confusable(value);
            alts[(draw(k ^ 0xABCD) * alts.len() as f64) as usize % alts.len()].to_owned()
        } else {
            value.to_owned()
        }
    }

    /// What the oracle "measures" of a person's colours, whatever was asked: the perceived
    /// upper colour, garment, pattern, hair colour and hat, each under the same noise as the
    /// evidence (so a misread colour reads the same in both).
    fn signature(&self, p: &SimPersonInView, frame: u64, whole: bool) -> ColourSignature {
        let a = &p.attributes;
        let region = |name: &str, value: String| RegionColours { region: name.into(), shares: vec![(value, 1.0)] };
        let q = self.confusion_probability(p, whole);
        let has = a.hat.is_some();
        let hat = if draw(key(self.noise.seed, &p.person_id, "hat", frame)) < q { !has } else { has };
        ColourSignature {
            regions: vec![
                region("torso", self.perceived(p, "upper_colour", &a.upper_colour, frame, whole)),
                region("garment", a.upper_garment.clone()),
                region("pattern", self.perceived(p, "pattern", &a.pattern, frame, whole)),
                region("hair", self.perceived(p, "hair_colour", &a.hair_colour, frame, whole)),
                region("hat", if hat { "hat" } else { "none" }.to_owned()),
            ],
        }
    }

    fn person<'a>(
        &self,
        input: &'a PerceptionInput,
        hint: Option<&BoundingBox>,
    ) -> Result<Option<&'a SimPersonInView>, PerceptionError> {
        let seen = self.seen(input)?;
        Ok(match hint {
            Some(h) => seen.into_iter().max_by(|a, b| {
                socrates_perception::models::iou(&a.bbox, h).total_cmp(&socrates_perception::models::iou(&b.bbox, h))
            }),
            None => seen
                .into_iter()
                .max_by(|a, b| (a.bbox.width() * a.bbox.height()).total_cmp(&(b.bbox.width() * b.bbox.height()))),
        })
    }

    /// Whole-frame grounding: a person drawn with probability proportional to box area.
    fn grounded<'a>(&self, input: &'a PerceptionInput) -> Result<Option<&'a SimPersonInView>, PerceptionError> {
        let seen = self.seen(input)?;
        let total: f64 = seen.iter().map(|p| f64::from(p.bbox.width() * p.bbox.height())).sum();
        let mut u = draw(key(self.noise.seed, "", "grounding", Self::frame_key(input))) * total;
        for p in &seen {
            u -= f64::from(p.bbox.width() * p.bbox.height());
            if u <= 0.0 {
                return Ok(Some(p));
            }
        }
        Ok(seen.last().copied())
    }
}

impl PerceptionBackend for SimOracle {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn detect(&self, input: &PerceptionInput) -> Result<Vec<PersonDetection>, PerceptionError> {
        Ok(self
            .seen(input)?
            .into_iter()
            .map(|p| PersonDetection { bbox: p.bbox, score: self.detection_probability(p, SIM_HALF_FOV_RAD) as f32 })
            .collect())
    }

    fn appearance(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        appearance: &str,
    ) -> Result<AppearanceAnswer, PerceptionError> {
        let c = text::parse(appearance).map_err(text_error)?;
        let whole = person.is_none();
        let found = if whole { self.grounded(input)? } else { self.person(input, person)? };
        let Some(p) = found else {
            return Ok(AppearanceAnswer {
                matches: false,
                score: 0.0,
                bbox: None,
                evidence: Vec::new(),
                signature: None,
            });
        };
        let frame = Self::frame_key(input);
        let a = &p.attributes;
        let mut evidence = Vec::new();
        let mut check = |attribute: &str, wanted: Option<&str>, truth: &str| {
            if let Some(w) = wanted {
                let seen = self.perceived(p, attribute, truth, frame, whole);
                // Compared as the description's words are read: a navy shirt is what "navy" (and
                // "blue") asks for, since the text reads both as blue.
                let canonical = socrates_map::palette::canonical(&seen).unwrap_or(&seen);
                let ok = canonical == w || seen == w || text::colour_word(canonical) == Some(w);
                evidence.push(Evidence {
                    attribute: attribute.into(),
                    wanted: w.into(),
                    measured: seen,
                    region: format!("sim truth at {:.1} m", p.distance_m),
                    score: if ok { 0.9 } else { 0.1 },
                    verifiable: true,
                });
            }
        };
        check("upper_colour", c.upper_colour, &a.upper_colour);
        check("hair_colour", c.hair_colour, &a.hair_colour);
        check("pattern", c.pattern, &a.pattern);
        if let Some(want_hat) = c.hat {
            let has = a.hat.is_some();
            let q = self.confusion_probability(p, whole);
            let seen = if draw(key(self.noise.seed, &p.person_id, "hat", frame)) < q { !has } else { has };
            evidence.push(Evidence {
                attribute: "hat".into(),
                wanted: if want_hat { "yes" } else { "no" }.into(),
                measured: if seen { "yes" } else { "no" }.into(),
                region: "sim truth".into(),
                score: if seen == want_hat { 0.9 } else { 0.1 },
                verifiable: true,
            });
        }
        let score = evidence.iter().map(|e| e.score).fold(1.0f32, f32::min);
        let signature = Some(self.signature(p, frame, whole));
        Ok(AppearanceAnswer { matches: score >= T_C, score, bbox: Some(p.bbox), evidence, signature })
    }

    fn caption(
        &self,
        input: &PerceptionInput,
        person: Option<&BoundingBox>,
        area: Option<&str>,
    ) -> Result<String, PerceptionError> {
        let Some(p) = self.person(input, person)? else { return Ok("nobody".into()) };
        let a = &p.attributes;
        Ok(compose_caption(
            Some(&a.upper_colour),
            Some(&a.upper_garment),
            a.pattern == "striped",
            Some(&a.hair_colour),
            a.hat.is_some(),
            Some(p.facing_rad.abs().to_degrees() < 40.0),
            area,
        ))
    }

    fn gaze(&self, input: &PerceptionInput, person: Option<&BoundingBox>) -> Result<Option<Gaze>, PerceptionError> {
        Ok(self.person(input, person)?.map(|p| {
            let yaw = p.facing_rad.to_degrees() as f32;
            let (bw, bh) = (p.bbox.width(), p.bbox.height());
            Gaze {
                face: BoundingBox {
                    x1: p.bbox.x1 + 0.3 * bw,
                    y1: p.bbox.y1,
                    x2: p.bbox.x2 - 0.3 * bw,
                    y2: p.bbox.y1 + 0.14 * bh,
                },
                yaw_deg: yaw,
                looking_at_robot: yaw.abs() < GAZE_LIMIT_DEG,
            }
        }))
    }
}
