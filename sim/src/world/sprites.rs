//! Photo cut-outs of real people for the simulator, so that real perception models can run on
//! simulated frames. A sprite folder holds RGBA PNGs (alpha = person) and a `sprites.csv`:
//! `sprite,upper_colour,upper_garment,hair_colour,hat,source_photo` (hat is `yes`/`no`).
//!
//! A scenario person gets the sprite its `sprite:` field names, or else one whose labels match
//! its upper colour, hair colour and hat (chosen by a hash of the person's id, so the choice is
//! stable); a person with no match is painted.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use image::RgbaImage;
use socrates_map::palette;
use socrates_proto::PersonAttributes;

use socrates_robot::BackendError;

/// A loaded cut-out, cropped to its opaque pixels.
pub struct Sprite {
    pub name: String,
    pub image: RgbaImage,
}

impl std::fmt::Debug for Sprite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Sprite({}, {}x{})", self.name, self.image.width(), self.image.height())
    }
}

#[derive(Debug, Clone)]
struct Entry {
    file: String,
    upper: Option<&'static str>,
    hair: Option<&'static str>,
    hat: bool,
}

/// The sprites of one folder.
#[derive(Debug)]
pub struct SpriteLibrary {
    dir: PathBuf,
    entries: Vec<Entry>,
}

impl SpriteLibrary {
    /// Reads `dir/sprites.csv`.
    pub fn load(dir: &Path) -> Result<Self, BackendError> {
        let csv = dir.join("sprites.csv");
        let text =
            std::fs::read_to_string(&csv).map_err(|e| BackendError::Sprites(format!("{}: {e}", csv.display())))?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').map(str::trim).collect();
        let col = |name: &str| {
            header
                .iter()
                .position(|h| *h == name)
                .ok_or_else(|| BackendError::Sprites(format!("{} has no {name} column", csv.display())))
        };
        let (c_file, c_upper, c_hair, c_hat) = (col("sprite")?, col("upper_colour")?, col("hair_colour")?, col("hat")?);
        let entries = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let f: Vec<&str> = l.split(',').map(str::trim).collect();
                let get = |i: usize| f.get(i).copied().unwrap_or("");
                Entry {
                    file: get(c_file).to_owned(),
                    upper: palette::canonical(get(c_upper)),
                    hair: palette::canonical(get(c_hair)),
                    hat: get(c_hat).eq_ignore_ascii_case("yes"),
                }
            })
            .collect();
        Ok(Self { dir: dir.to_owned(), entries })
    }

    /// Number of sprites listed.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Loads one sprite by file name.
    pub fn get(&self, file: &str) -> Result<Arc<Sprite>, BackendError> {
        let path = self.dir.join(file);
        let img = image::open(&path).map_err(|e| BackendError::Sprites(format!("{}: {e}", path.display())))?.to_rgba8();
        Ok(Arc::new(Sprite { name: file.to_owned(), image: crop_to_alpha(img) }))
    }

    /// The sprite for a scenario person (see the module documentation).
    pub fn for_person(&self, explicit: Option<&str>, id: &str, attrs: &PersonAttributes) -> Option<Arc<Sprite>> {
        if let Some(file) = explicit {
            return match self.get(file) {
                Ok(s) => Some(s),
                Err(e) => {
                    tracing::warn!(person = id, "{e}; drawing a painted figure instead");
                    None
                }
            };
        }
        let upper = palette::canonical(&attrs.upper_colour);
        let hair = palette::canonical(&attrs.hair_colour);
        let hat = attrs.hat.is_some();
        let candidates: Vec<&Entry> = self
            .entries
            .iter()
            .filter(|e| e.upper == upper && e.hat == hat && (e.hair == hair || (hat && e.hair.is_none())))
            .collect();
        if candidates.is_empty() || attrs.pattern != "plain" {
            return None;
        }
        let hash = id.bytes().fold(1469598103934665603u64, |h, b| (h ^ u64::from(b)).wrapping_mul(1099511628211));
        let entry = candidates[(hash % candidates.len() as u64) as usize];
        self.get(&entry.file).ok()
    }
}

fn crop_to_alpha(img: RgbaImage) -> RgbaImage {
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, p) in img.enumerate_pixels() {
        if p.0[3] > 16 {
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 || y0 > y1 {
        return img;
    }
    image::imageops::crop_imm(&img, x0, y0, x1 - x0 + 1, y1 - y0 + 1).to_image()
}
