//! The offline appearance model: measure a person's clothing, hair and headwear in regions found
//! from the person box and the face, then check a parsed description against the measurements.
//!
//! Regions (face box F of width fw and height fh, from BlazeFace; forehead and chin from the
//! face mesh):
//! - **torso**: from half a face below the chin to 2.6 faces below it, centred on the face,
//!   1.8 fw wide (the central part of the shoulders, so little background);
//! - **hair**: a band above the forehead (0.05-0.45 fh up, 0.9 fw wide) plus the strips beside
//!   the face from the eyes to the chin where long hair falls; pixels close to the skin colour
//!   (measured on the cheeks) are dropped;
//! - **head top**: the longest straight horizontal edge across the head above the forehead, in
//!   face widths (a hat's brim or band; hair draws an arc), plus, for the evidence, how far the
//!   person's box reaches above the forehead and how the band above the forehead differs from
//!   the hair beside the face.
//!
//! Without a face (seen from behind, too small) the regions come from fixed fractions of the
//! person box and the evidence says so.

use image::RgbImage;
use socrates_proto::{AppearanceAnswer, BoundingBox, Evidence};

use crate::colour::{self, Lch};
use crate::text::Constraints;

/// The paper's detection threshold t_c.
pub const T_C: f32 = 0.5;

/// A colour distribution over names, with the region's median colour.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ColourStats {
    /// `(name, fraction of pixels)`, largest first.
    pub fractions: Vec<(&'static str, f32)>,
    pub median: Option<Lch>,
    pub median_name: Option<&'static str>,
    pub pixels: usize,
}

impl ColourStats {
    pub fn fraction(&self, name: &str) -> f32 {
        self.fractions.iter().find(|(n, _)| *n == name).map_or(0.0, |(_, f)| *f)
    }
    fn top(&self) -> f32 {
        self.fractions.first().map_or(0.0, |(_, f)| *f)
    }
}

/// Everything measured about one person.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Measurement {
    pub bbox: BoundingBox,
    pub face: Option<BoundingBox>,
    pub yaw_deg: Option<f32>,
    pub torso: ColourStats,
    /// Below the torso, to the hips: where a dress or long coat shows when a jacket or a bag
    /// covers the chest.
    pub lower: ColourStats,
    pub hair: ColourStats,
    /// Person-box top to forehead, in face heights (larger with a hat).
    pub head_top_gap: Option<f32>,
    /// Colour difference (ΔE) between the band above the forehead and the hair beside the face.
    pub crown_contrast: Option<f32>,
    /// Longest horizontal edge above the forehead, in face widths (a hat's brim or band).
    pub brim_span: Option<f32>,
    /// Periodicity of the torso's brightness (0 = none, 1 = strong stripes).
    pub stripes: f32,
    /// Where the regions came from (`face` or `box fractions`).
    pub regions_from: &'static str,
}

/// Inputs for measuring one person.
#[derive(Debug, Clone, Copy)]
pub struct FaceGeometry {
    pub face: BoundingBox,
    pub forehead_y: f32,
    pub chin_y: f32,
    pub eye_y: f32,
    pub yaw_deg: f32,
    /// Cheek skin colour.
    pub skin: [f32; 3],
}

/// Most pixels sampled from one region. A colour share from 1000 pixels is within about 1.6
/// points (one standard error); the dev-set answers are the same from 600 to 4000 samples, and
/// measuring a person costs a quarter of what 4000 did.
pub const REGION_SAMPLES: f64 = 1000.0;

/// The sampled pixels of a region, at most about [`REGION_SAMPLES`] on a regular grid, each
/// passed to `f` in row order.
fn for_region_samples(img: &RgbImage, x1: f32, y1: f32, x2: f32, y2: f32, mut f: impl FnMut([u8; 3])) {
    let (w, h) = img.dimensions();
    let xa = x1.max(0.0) as u32;
    let ya = y1.max(0.0) as u32;
    let xb = (x2.max(0.0) as u32).min(w);
    let yb = (y2.max(0.0) as u32).min(h);
    let area = u64::from(xb.saturating_sub(xa)) * u64::from(yb.saturating_sub(ya));
    let step = ((area as f64 / REGION_SAMPLES).sqrt().floor() as u32).max(1) as usize;
    let raw = img.as_raw();
    let w = w as usize;
    for y in (ya as usize..yb as usize).step_by(step) {
        let Some(row) = raw.get((y * w + xa as usize) * 3..(y * w + xb as usize) * 3) else { continue };
        for p in row.chunks_exact(3).step_by(step) {
            f([p[0], p[1], p[2]]);
        }
    }
}

/// The L*a*b* colours of the sampled pixels of a region (each pixel converted once: the cube
/// root in the conversion is most of what measuring costs).
fn region_labs(img: &RgbImage, x1: f32, y1: f32, x2: f32, y2: f32) -> Vec<[f32; 3]> {
    let mut out = Vec::new();
    for_region_samples(img, x1, y1, x2, y2, |p| out.push(colour::lab(p)));
    out
}

fn stats(labs: &[[f32; 3]], namer: fn(Lch) -> &'static str, names: &[&'static str]) -> ColourStats {
    if labs.is_empty() {
        return ColourStats::default();
    }
    let mut counts = vec![0usize; names.len()];
    for &l in labs {
        let n = namer(colour::lch_of_lab(l));
        if let Some(i) = names.iter().position(|x| *x == n) {
            counts[i] += 1;
        }
    }
    let total = labs.len() as f32;
    let mut fractions: Vec<(&'static str, f32)> =
        names.iter().zip(&counts).filter(|(_, &c)| c > 0).map(|(n, &c)| (*n, c as f32 / total)).collect();
    fractions.sort_by(|a, b| b.1.total_cmp(&a.1));
    let median = median_lab(labs).map(colour::lch_of_lab);
    ColourStats { fractions, median, median_name: median.map(namer), pixels: labs.len() }
}

/// The element at `len / 2` of `values` sorted (by `total_cmp`), without sorting them all.
/// `values` must not be empty.
pub(crate) fn median_of(values: &mut [f32]) -> f32 {
    let mid = values.len() / 2;
    *values.select_nth_unstable_by(mid, f32::total_cmp).1
}

fn median_lab(labs: &[[f32; 3]]) -> Option<[f32; 3]> {
    if labs.is_empty() {
        return None;
    }
    let mut m = [0.0; 3];
    let mut c = vec![0.0f32; labs.len()];
    for (k, v) in m.iter_mut().enumerate() {
        c.iter_mut().zip(labs).for_each(|(c, l)| *c = l[k]);
        *v = median_of(&mut c);
    }
    Some(m)
}

/// The colours of a region, bucketed in a dense grid of 9-unit L*a*b* cells (up to 8 samples per
/// cell), so that "is this pixel within ΔE 9 of some background pixel?" looks at 27 cells
/// instead of every background pixel.
struct ColourSet {
    /// Samples of cell `i` are `samples[start[i]..start[i + 1]]`.
    start: Vec<u32>,
    samples: Vec<[f32; 3]>,
    /// Whether cell `i` or one of its 26 neighbours holds a sample: most hair pixels are far from
    /// every background colour, and this answers them with one lookup.
    reachable: Vec<bool>,
}

impl ColourSet {
    const RADIUS: f32 = 9.0;
    /// Cells per axis: L in [0, 100], a and b in [-135, 135].
    const NL: i32 = 13;
    const NAB: i32 = 31;

    fn cell(l: [f32; 3]) -> (i32, i32, i32) {
        let k = |v: f32, off: f32, n: i32| (((v + off) / Self::RADIUS).floor() as i32).clamp(0, n - 1);
        (k(l[0], 0.0, Self::NL), k(l[1], 135.0, Self::NAB), k(l[2], 135.0, Self::NAB))
    }

    fn index(c: (i32, i32, i32)) -> Option<usize> {
        let inside = |v: i32, n: i32| (0..n).contains(&v);
        (inside(c.0, Self::NL) && inside(c.1, Self::NAB) && inside(c.2, Self::NAB))
            .then(|| ((c.0 * Self::NAB + c.1) * Self::NAB + c.2) as usize)
    }

    fn from_labs(labs: &[[f32; 3]]) -> Self {
        const CAP: u32 = 8;
        let n = (Self::NL * Self::NAB * Self::NAB) as usize;
        // The first CAP samples of each cell, in pixel order, stored cell by cell.
        let mut kept: Vec<(usize, [f32; 3])> = Vec::with_capacity(labs.len());
        let mut count = vec![0u32; n];
        for &l in labs {
            if let Some(i) = Self::index(Self::cell(l)).filter(|&i| i < n) {
                if count[i] < CAP {
                    count[i] += 1;
                    kept.push((i, l));
                }
            }
        }
        let mut start = vec![0u32; n + 1];
        for i in 0..n {
            start[i + 1] = start[i] + count[i];
        }
        let mut fill = start.clone();
        let mut samples = vec![[0.0f32; 3]; kept.len()];
        let mut reachable = vec![false; n];
        for (i, l) in kept {
            samples[fill[i] as usize] = l;
            fill[i] += 1;
            let (a, b, c) = Self::cell(l);
            for (di, dj, dk) in Self::NEIGHBOURS {
                if let Some(x) = Self::index((a + di, b + dj, c + dk)) {
                    reachable[x] = true;
                }
            }
        }
        Self { start, samples, reachable }
    }

    /// The cell itself first (where a match is likeliest), then its 26 neighbours.
    const NEIGHBOURS: [(i32, i32, i32); 27] = {
        let mut out = [(0, 0, 0); 27];
        let mut n = 1;
        let mut i = -1;
        while i <= 1 {
            let mut j = -1;
            while j <= 1 {
                let mut k = -1;
                while k <= 1 {
                    if !(i == 0 && j == 0 && k == 0) {
                        out[n] = (i, j, k);
                        n += 1;
                    }
                    k += 1;
                }
                j += 1;
            }
            i += 1;
        }
        out
    };

    fn cell_samples(&self, i: usize) -> &[[f32; 3]] {
        match (self.start.get(i), self.start.get(i + 1)) {
            (Some(&a), Some(&b)) => self.samples.get(a as usize..b as usize).unwrap_or(&[]),
            _ => &[],
        }
    }

    fn near(&self, l: [f32; 3]) -> bool {
        let (a, b, c) = Self::cell(l);
        if !Self::index((a, b, c)).and_then(|x| self.reachable.get(x).copied()).unwrap_or(false) {
            return false;
        }
        Self::NEIGHBOURS.iter().any(|&(i, j, k)| {
            Self::index((a + i, b + j, c + k))
                .is_some_and(|x| self.cell_samples(x).iter().any(|s| delta_e(*s, l) < Self::RADIUS))
        })
    }
}

fn delta_e(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Brightness periodicity of a region: the strongest normalised autocorrelation peak of the row
/// (horizontal stripes) or column (vertical stripes) mean-luminance profile, at lags of 3 px to a
/// third of the region.
fn stripe_strength(img: &RgbImage, x1: f32, y1: f32, x2: f32, y2: f32) -> f32 {
    let (w, h) = img.dimensions();
    let (xa, ya) = (x1.max(0.0) as u32, y1.max(0.0) as u32);
    let (xb, yb) = ((x2.max(0.0) as u32).min(w), (y2.max(0.0) as u32).min(h));
    if xb <= xa + 8 || yb <= ya + 8 {
        return 0.0;
    }
    let (rw, rh) = ((xb - xa) as usize, (yb - ya) as usize);
    // Row and column mean luma in one pass, each sum in the order a pixel-by-pixel loop adds it.
    let (w, raw) = (w as usize, img.as_raw());
    let mut rows = Vec::with_capacity(rh);
    let mut cols = vec![0.0f32; rw];
    for y in ya as usize..yb as usize {
        let Some(row) = raw.get((y * w + xa as usize) * 3..(y * w + xb as usize) * 3) else { continue };
        let mut sum = 0.0f32;
        for (p, c) in row.chunks_exact(3).zip(cols.iter_mut()) {
            let l = luma(p);
            sum += l;
            *c += l;
        }
        rows.push(sum / rw as f32);
    }
    cols.iter_mut().for_each(|c| *c /= rh as f32);
    periodicity(&rows).max(periodicity(&cols))
}

/// Luma (Rec. 601) of the pixels of `[xa, xb) x [ya, yb)`, row by row; the range must lie inside
/// the image.
fn luma_block(img: &RgbImage, xa: u32, ya: u32, xb: u32, yb: u32) -> Vec<f32> {
    let w = img.width() as usize;
    let raw = img.as_raw();
    let mut out = Vec::with_capacity((xb - xa) as usize * (yb - ya) as usize);
    for y in ya as usize..yb as usize {
        let row = &raw[(y * w + xa as usize) * 3..(y * w + xb as usize) * 3];
        out.extend(row.chunks_exact(3).map(luma));
    }
    out
}

/// Rec. 601 luma of one RGB pixel.
fn luma(p: &[u8]) -> f32 {
    0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2])
}

fn periodicity(profile: &[f32]) -> f32 {
    let n = profile.len();
    if n < 12 {
        return 0.0;
    }
    // Remove the slow trend (shading) with a wide moving average.
    let win = (n / 6).max(3);
    let detrended: Vec<f32> = (0..n)
        .map(|i| {
            let a = i.saturating_sub(win);
            let b = (i + win + 1).min(n);
            profile[i] - profile[a..b].iter().sum::<f32>() / (b - a) as f32
        })
        .collect();
    let var: f32 = detrended.iter().map(|v| v * v).sum::<f32>() / n as f32;
    if var < 4.0 {
        return 0.0; // flat: no visible stripes
    }
    let mut best = 0.0f32;
    for lag in 3..n / 3 {
        let r: f32 = (0..n - lag).map(|i| detrended[i] * detrended[i + lag]).sum::<f32>() / ((n - lag) as f32 * var);
        best = best.max(r);
    }
    best.clamp(0.0, 1.0)
}

/// Length (pixels) of the longest run of strong vertical-gradient pixels along one row of the
/// region: a hat's brim or band draws a long straight edge across the head, hair an arc.
fn longest_horizontal_edge(img: &RgbImage, x1: f32, y1: f32, x2: f32, y2: f32) -> f32 {
    let (w, h) = img.dimensions();
    let (xa, ya) = (x1.max(0.0) as u32, (y1.max(1.0)) as u32);
    let (xb, yb) = ((x2.max(0.0) as u32).min(w), (y2.max(0.0) as u32).min(h.saturating_sub(1)));
    if xb <= xa || yb <= ya {
        return 0.0;
    }
    // Rows ya-1 ..= yb, each pixel's luma computed once.
    let rw = (xb - xa) as usize;
    let luma = luma_block(img, xa, ya - 1, xb, yb + 1);
    let at = |x: u32, y: u32| luma[(y - (ya - 1)) as usize * rw + (x - xa) as usize];
    let mut best = 0u32;
    for y in ya..yb {
        let (mut run, mut gap) = (0u32, 0u32);
        for x in xa..xb {
            if (at(x, y + 1) - at(x, y - 1)).abs() > 24.0 {
                run += 1 + gap;
                gap = 0;
                best = best.max(run);
            } else if run > 0 && gap < 2 {
                gap += 1;
            } else {
                run = 0;
                gap = 0;
            }
        }
    }
    best as f32
}

/// Measures the person in `bbox`, with face geometry when a face was found.
pub fn measure(img: &RgbImage, bbox: BoundingBox, face: Option<FaceGeometry>) -> Measurement {
    let mut m = Measurement { bbox, ..Default::default() };
    let bw = bbox.x2 - bbox.x1;
    let bh = bbox.y2 - bbox.y1;
    match face {
        Some(f) => {
            let fw = f.face.x2 - f.face.x1;
            let fh = (f.chin_y - f.forehead_y).max(f.face.y2 - f.face.y1);
            let cx = (f.face.x1 + f.face.x2) / 2.0;
            m.face = Some(f.face);
            m.yaw_deg = Some(f.yaw_deg);
            m.regions_from = "face";
            // Torso.
            let (tx1, tx2) = ((cx - 0.9 * fw).max(bbox.x1), (cx + 0.9 * fw).min(bbox.x2));
            let (ty1, ty2) = (f.chin_y + 0.5 * fh, (f.chin_y + 2.6 * fh).min(bbox.y2));
            m.torso = stats(&region_labs(img, tx1, ty1, tx2, ty2), colour::garment_name, &colour::GARMENT_COLOURS);
            let (lx1, lx2) = ((cx - 0.7 * fw).max(bbox.x1), (cx + 0.7 * fw).min(bbox.x2));
            m.lower = stats(
                &region_labs(img, lx1, f.chin_y + 2.8 * fh, lx2, (f.chin_y + 4.2 * fh).min(bbox.y2)),
                colour::garment_name,
                &colour::GARMENT_COLOURS,
            );
            m.stripes = stripe_strength(img, tx1, ty1, tx2, ty2);
            // Hair: a band on top of the head and strips beside the face. Pixels like the skin
            // (cheeks) or like the background beside the head are dropped.
            let skin = f.skin;
            let background = ColourSet::from_labs(
                &[
                    region_labs(img, f.face.x1 - 1.3 * fw, f.forehead_y - 0.6 * fh, f.face.x1 - 0.8 * fw, f.eye_y),
                    region_labs(img, f.face.x2 + 0.8 * fw, f.forehead_y - 0.6 * fh, f.face.x2 + 1.3 * fw, f.eye_y),
                    region_labs(img, cx - 0.5 * fw, f.forehead_y - 1.6 * fh, cx + 0.5 * fw, f.forehead_y - 1.2 * fh),
                ]
                .concat(),
            );
            let keep = |l: &[f32; 3]| delta_e(*l, skin) > 14.0 && !background.near(*l);
            let crown: Vec<[f32; 3]> =
                region_labs(img, cx - 0.4 * fw, f.forehead_y - 0.35 * fh, cx + 0.4 * fw, f.forehead_y - 0.02 * fh)
                    .into_iter()
                    .filter(keep)
                    .collect();
            let mut sides: Vec<[f32; 3]> =
                region_labs(img, f.face.x1 - 0.25 * fw, f.eye_y - 0.2 * fh, f.face.x1 + 0.02 * fw, f.eye_y + 0.3 * fh);
            sides.extend(region_labs(
                img,
                f.face.x2 - 0.02 * fw,
                f.eye_y - 0.2 * fh,
                f.face.x2 + 0.25 * fw,
                f.eye_y + 0.3 * fh,
            ));
            let sides: Vec<[f32; 3]> = sides.into_iter().filter(keep).collect();
            let mut hair = crown.clone();
            hair.extend_from_slice(&sides);
            m.hair = stats(&hair, colour::hair_name, &colour::HAIR_COLOURS);
            m.head_top_gap = Some((f.forehead_y - bbox.y1) / fh);
            m.brim_span = Some(
                longest_horizontal_edge(img, cx - 0.9 * fw, f.forehead_y - 0.9 * fh, cx + 0.9 * fw, f.forehead_y) / fw,
            );
            let crown_lab = median_lab(&crown);
            let side_lab = median_lab(&sides);
            m.crown_contrast = match (crown_lab, side_lab) {
                (Some(a), Some(b)) => Some(delta_e(a, b)),
                _ => None,
            };
        }
        None => {
            m.regions_from = "box fractions";
            let (tx1, tx2) = (bbox.x1 + 0.25 * bw, bbox.x2 - 0.25 * bw);
            let (ty1, ty2) = (bbox.y1 + 0.2 * bh, bbox.y1 + 0.45 * bh);
            m.torso = stats(&region_labs(img, tx1, ty1, tx2, ty2), colour::garment_name, &colour::GARMENT_COLOURS);
            m.stripes = stripe_strength(img, tx1, ty1, tx2, ty2);
            let hair = region_labs(img, bbox.x1 + 0.35 * bw, bbox.y1, bbox.x2 - 0.35 * bw, bbox.y1 + 0.06 * bh);
            m.hair = stats(&hair, colour::hair_name, &colour::HAIR_COLOURS);
        }
    }
    m
}

fn logistic(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Every number [`judge`]'s rules compare a measurement against. The model ships with
/// [`JudgeParams::HAND_SET`]: `socrates appearance-eval --folds K` fits them again by k-fold
/// cross-validation on labelled photos, and the fitted values did no better on held-out folds
/// (docs/perception.md, "Cross-validated").
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JudgeParams {
    /// A garment colour agrees at 0.5 when its share is this fraction of the dominant colour's.
    pub colour_dominance: f32,
    /// Steepness of that logistic.
    pub colour_slope: f32,
    /// The score when the region's median colour has the wanted name.
    pub median_floor: f32,
    /// How much a related colour's share counts (navy for blue).
    pub related_weight: f32,
    /// How much the region below the torso counts for a long garment.
    pub lower_weight: f32,
    /// Hair lightness L* below which hair is black.
    pub hair_black_l: f32,
    /// Hair lightness below which hair is brown.
    pub hair_brown_l: f32,
    /// Warm (sunlit) brown hair: lighter than `hair_brown_l` up to this L*...
    pub hair_sunlit_brown_l: f32,
    /// ... with at least this chroma.
    pub hair_brown_chroma: f32,
    /// Blonde hair: lighter than this L* ...
    pub hair_blonde_l: f32,
    /// ... with a warm tint of at least this chroma.
    pub hair_blonde_chroma: f32,
    /// Gray hair: lighter than this L* ...
    pub hair_gray_l: f32,
    /// ... and greyer than this chroma (white hair too).
    pub hair_grey_chroma: f32,
    /// White hair: lighter than this L*.
    pub hair_white_l: f32,
    /// Headwear at 0.5 when a straight edge spans this many face widths across the head.
    pub hat_span: f32,
    /// Stripes at 0.5 at this periodicity of the torso's brightness.
    pub stripes: f32,
}

impl JudgeParams {
    /// The values set by hand on the dev photos: what the model ships with.
    pub const HAND_SET: JudgeParams = JudgeParams {
        colour_dominance: 0.45,
        colour_slope: 8.0,
        median_floor: 0.8,
        related_weight: 0.5,
        lower_weight: 0.9,
        hair_black_l: 38.0,
        hair_brown_l: 56.0,
        hair_sunlit_brown_l: 80.0,
        hair_brown_chroma: 8.0,
        hair_blonde_l: 30.0,
        hair_blonde_chroma: 5.0,
        hair_gray_l: 40.0,
        hair_grey_chroma: 6.0,
        hair_white_l: 72.0,
        hat_span: 0.82,
        stripes: 0.35,
    };
}

impl Default for JudgeParams {
    fn default() -> Self {
        Self::HAND_SET
    }
}

/// Agreement of a colour distribution with a wanted colour name, in [0, 1]: the wanted colour's
/// share (related colours count `related_weight`) relative to the dominant colour's share, mapped
/// through a logistic centred where the wanted colour holds `colour_dominance` of the dominant
/// share; at least `median_floor` when the median colour is the wanted one.
fn colour_agreement(p: &JudgeParams, stats: &ColourStats, wanted: &str) -> f32 {
    if stats.pixels == 0 {
        return 0.5;
    }
    let related: f32 =
        stats.fractions.iter().filter(|(n, _)| colour::related(n, wanted)).map(|(_, f)| p.related_weight * f).sum();
    let share = stats.fraction(wanted) + related;
    let dominance = (share / stats.top().max(1e-6)).min(1.0);
    let mut s = logistic(p.colour_slope * (dominance - p.colour_dominance));
    if stats.median_name == Some(wanted) {
        s = s.max(p.median_floor);
    }
    s
}

/// Agreement of the hair sample with a hair colour, from its median lightness L and chroma C
/// (hair colours differ mostly in lightness and in how grey they are): dark for black and brown
/// (or lighter with a warm tint: sunlit brown), lighter with a warm tint for blonde, light and
/// nearly colourless for gray and white, coloured and warm for red. Each is a product of
/// logistic ramps, so the score is 0.5 on the boundary; the boundaries are [`JudgeParams`]'s.
/// Hair in photos is darker than people call it.
fn hair_agreement(p: &JudgeParams, stats: &ColourStats, wanted: &str) -> f32 {
    let Some(m) = stats.median else { return 0.5 };
    let dark = |limit: f32| logistic((limit - m.l) / 5.0);
    let light = |limit: f32| logistic((m.l - limit) / 5.0);
    let greyish = logistic((p.hair_grey_chroma - m.c) / 2.5);
    let warm = (15.0..100.0).contains(&m.h);
    match wanted {
        "black" => dark(p.hair_black_l),
        // Brown hair spans dark to sunlit light brown; what it is not is grey.
        "brown" => dark(p.hair_brown_l).max(if warm {
            logistic((m.c - p.hair_brown_chroma) / 2.5) * dark(p.hair_sunlit_brown_l)
        } else {
            0.0
        }),
        "blonde" => light(p.hair_blonde_l) * if warm { logistic((m.c - p.hair_blonde_chroma) / 2.5) } else { 0.3 },
        "gray" => light(p.hair_gray_l) * greyish,
        "white" => light(p.hair_white_l) * greyish,
        "red" => logistic((m.c - 24.0) / 3.0) * if m.h < 50.0 || m.h > 350.0 { 1.0 } else { 0.2 },
        _ => colour_agreement(p, stats, wanted),
    }
}

fn fmt_top(stats: &ColourStats) -> String {
    stats.fractions.iter().take(2).map(|(n, f)| format!("{n} {f:.2}")).collect::<Vec<_>>().join(", ")
}

/// Garments long enough to be seen below the torso.
const LONG_GARMENTS: &[&str] = &["dress", "coat", "overcoat", "trench", "cape", "parka", "jumpsuit"];

/// The upper colour's score and whether it came from below the torso.
fn upper_colour_score(p: &JudgeParams, c: &Constraints, m: &Measurement, want: &str) -> (f32, bool) {
    let torso = colour_agreement(p, &m.torso, want);
    // Garments that reach the hips may show there when the chest is covered.
    let long = c.garment.as_deref().is_some_and(|g| LONG_GARMENTS.contains(&g));
    let lower = if long && m.lower.pixels > 0 { p.lower_weight * colour_agreement(p, &m.lower, want) } else { 0.0 };
    if lower > torso {
        (lower, true)
    } else {
        (torso, false)
    }
}

fn stripes_score(p: &JudgeParams, m: &Measurement) -> f32 {
    logistic(10.0 * (m.stripes - p.stripes))
}

/// The hat's score, `None` when it cannot be verified (no face).
fn hat_score(p: &JudgeParams, m: &Measurement, want_hat: bool) -> Option<f32> {
    hat_probability_with(p, m).map(|h| if want_hat { h } else { 1.0 - h })
}

/// The score of [`judge_with`]'s answer without its evidence: what cross-validation evaluates
/// thousands of times.
pub fn score_with(p: &JudgeParams, c: &Constraints, m: &Measurement) -> f32 {
    let mut score = 1.0f32;
    if let Some(want) = c.upper_colour {
        score = score.min(upper_colour_score(p, c, m, want).0);
    }
    if let Some(want) = c.hair_colour {
        score = score.min(hair_agreement(p, &m.hair, want));
    }
    if c.pattern.is_some() {
        score = score.min(stripes_score(p, m));
    }
    if let Some(s) = c.hat.and_then(|want| hat_score(p, m, want)) {
        score = score.min(s);
    }
    score
}

/// Checks `c` against `m` with the shipped parameters ([`JudgeParams::HAND_SET`]).
pub fn judge(c: &Constraints, m: &Measurement) -> AppearanceAnswer {
    judge_with(&JudgeParams::HAND_SET, c, m)
}

/// Checks `c` against `m`: each verifiable constraint gets a score in [0, 1]; the answer's score
/// is the smallest (a description is true only if all of it is), and it matches at `T_C`.
pub fn judge_with(p: &JudgeParams, c: &Constraints, m: &Measurement) -> AppearanceAnswer {
    let mut evidence = Vec::new();
    if let Some(want) = c.upper_colour {
        let (s, below) = upper_colour_score(p, c, m, want);
        let (measured, region) = if below {
            (fmt_top(&m.lower), format!("below the torso ({})", m.regions_from))
        } else {
            (fmt_top(&m.torso), format!("torso ({})", m.regions_from))
        };
        evidence.push(Evidence {
            attribute: "upper_colour".into(),
            wanted: want.into(),
            measured,
            region,
            score: s,
            verifiable: true,
        });
    }
    if let Some(want) = c.hair_colour {
        let s = hair_agreement(p, &m.hair, want);
        evidence.push(Evidence {
            attribute: "hair_colour".into(),
            wanted: want.into(),
            measured: fmt_top(&m.hair),
            region: format!("hair ({})", m.regions_from),
            score: s,
            verifiable: true,
        });
    }
    if let Some(pattern) = c.pattern {
        evidence.push(Evidence {
            attribute: "pattern".into(),
            wanted: pattern.into(),
            measured: format!("periodicity {:.2}", m.stripes),
            region: "torso".into(),
            score: stripes_score(p, m),
            verifiable: true,
        });
    }
    if let Some(want_hat) = c.hat {
        let (s, verifiable) = match hat_score(p, m, want_hat) {
            Some(s) => (s, true),
            None => (0.5, false),
        };
        evidence.push(Evidence {
            attribute: "hat".into(),
            wanted: if want_hat { "yes" } else { "no" }.into(),
            measured: match m.brim_span {
                Some(b) => format!("straight edge across the head {b:.2} face widths"),
                None => "no face found".into(),
            },
            region: "head top".into(),
            score: s,
            verifiable,
        });
    }
    if let Some(g) = &c.garment {
        evidence.push(Evidence {
            attribute: "garment".into(),
            wanted: g.clone(),
            measured: "not measured (garment type)".into(),
            region: "torso".into(),
            score: 1.0,
            verifiable: false,
        });
    }
    for w in &c.unverifiable {
        evidence.push(Evidence {
            attribute: "unknown".into(),
            wanted: w.clone(),
            measured: "not measurable by this model".into(),
            region: String::new(),
            score: 1.0,
            verifiable: false,
        });
    }
    let score = evidence.iter().filter(|e| e.verifiable).map(|e| e.score).fold(1.0f32, f32::min);
    AppearanceAnswer { matches: score >= T_C, score, bbox: Some(m.bbox), evidence, signature: Some(signature(m)) }
}

/// Colour names with at least this share of a region make its signature.
const SIGNATURE_MIN_SHARE: f32 = 0.05;

/// The measured regions' colour shares (torso, below the torso, hair), for re-identification.
pub fn signature(m: &Measurement) -> socrates_proto::ColourSignature {
    let region = |name: &str, stats: &ColourStats| {
        (stats.pixels > 0).then(|| socrates_proto::RegionColours {
            region: name.into(),
            shares: stats
                .fractions
                .iter()
                .filter(|(_, f)| *f >= SIGNATURE_MIN_SHARE)
                .map(|(n, f)| ((*n).to_owned(), *f))
                .collect(),
        })
    };
    socrates_proto::ColourSignature {
        regions: [region("torso", &m.torso), region("below torso", &m.lower), region("hair", &m.hair)]
            .into_iter()
            .flatten()
            .filter(|r| !r.shares.is_empty())
            .collect(),
    }
}

/// Probability that the person wears headwear (None without a face), with the shipped parameters.
pub fn hat_probability(m: &Measurement) -> Option<f32> {
    hat_probability_with(&JudgeParams::HAND_SET, m)
}

/// Probability of headwear from the longest straight edge across the head above the forehead
/// (a brim or band), 0.5 at `hat_span` face widths.
fn hat_probability_with(p: &JudgeParams, m: &Measurement) -> Option<f32> {
    let span = m.brim_span?;
    Some(logistic(12.0 * (span - p.hat_span)))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn a_region_yields_about_region_samples_pixels_from_inside_it() {
        let img = RgbImage::from_fn(1200, 900, |x, y| image::Rgb([(x % 256) as u8, (y % 256) as u8, 7]));
        let mut n = 0usize;
        for_region_samples(&img, 100.0, 50.0, 1100.0, 850.0, |p| {
            assert_eq!(p[2], 7);
            n += 1;
        });
        assert!(n as f64 <= 1.2 * REGION_SAMPLES && n as f64 >= 0.8 * REGION_SAMPLES, "{n} samples");
        // A small region is read whole; one outside the image yields nothing.
        let mut small = 0;
        for_region_samples(&img, 0.0, 0.0, 20.0, 10.0, |_| small += 1);
        assert_eq!(small, 200);
        let mut none = 0;
        for_region_samples(&img, 2000.0, 2000.0, 2100.0, 2100.0, |_| none += 1);
        assert_eq!(none, 0);
    }

    #[test]
    fn colour_set_nearness_matches_a_search_over_every_sample() {
        // A deterministic spread of L*a*b* colours, some clustered, some far apart.
        let mut state = 12345u32;
        let mut next = move || {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (state >> 8) as f32 / (1u32 << 24) as f32
        };
        let mut colour = || [100.0 * next(), 120.0 * next() - 60.0, 120.0 * next() - 60.0];
        let background: Vec<[f32; 3]> = (0..300).map(|_| colour()).collect();
        let set = ColourSet::from_labs(&background);
        // Only the first 8 samples of a cell are kept: compare against those.
        let kept: Vec<[f32; 3]> = set.samples.clone();
        let mut near = 0;
        for _ in 0..3000 {
            let l = colour();
            let brute = kept.iter().any(|s| delta_e(*s, l) < ColourSet::RADIUS);
            assert_eq!(set.near(l), brute, "{l:?}");
            near += usize::from(brute);
        }
        assert!(near > 100 && near < 2900, "the test colours should be both near and far: {near}");
    }

    #[test]
    fn the_fast_score_is_the_judged_answers_score_for_every_kind_of_constraint() {
        let torso = ColourStats {
            fractions: vec![("navy", 0.5), ("blue", 0.3), ("white", 0.2)],
            median: Some(Lch { l: 30.0, c: 20.0, h: 260.0 }),
            median_name: Some("navy"),
            pixels: 900,
        };
        let hair = ColourStats { median: Some(Lch { l: 44.0, c: 9.0, h: 60.0 }), pixels: 300, ..Default::default() };
        let with_face = Measurement {
            torso: torso.clone(),
            lower: torso,
            hair,
            brim_span: Some(0.9),
            stripes: 0.3,
            regions_from: "face",
            ..Default::default()
        };
        let no_face = Measurement { brim_span: None, ..with_face.clone() };
        let texts = [
            "wearing a blue coat",
            "wearing a navy shirt with brown hair",
            "with blonde hair and a hat",
            "wearing a white striped shirt without a hat",
            "with gray hair",
            "wearing a red dress with black hair and a hat",
        ];
        let tuned = JudgeParams { hair_brown_l: 40.0, hat_span: 1.0, colour_dominance: 0.6, ..JudgeParams::HAND_SET };
        for p in [JudgeParams::HAND_SET, tuned] {
            for m in [&with_face, &no_face] {
                for t in texts {
                    let c = crate::text::parse(t).unwrap();
                    let a = judge_with(&p, &c, m);
                    assert_eq!(score_with(&p, &c, m), a.score, "{t}");
                    assert_eq!(a.matches, a.score >= T_C);
                }
            }
        }
        // The parameters change answers: brown hair at L 44 scores 0.92 with the hand-set limit
        // (L 56) and 0.6 with a limit at L 40 (then only the sunlit-brown rule holds it).
        let c = crate::text::parse("with brown hair").unwrap();
        assert!(score_with(&JudgeParams::HAND_SET, &c, &with_face) > score_with(&tuned, &c, &with_face));
    }
}
