//! Re-identification: is a person seen now one already judged? The search remembers each person
//! the operator rejected by what they look like (a [`ColourSignature`] from perception) and where
//! and when, not by position alone, so a rejected stranger who walks on is not asked about again.
//!
//! The matcher is a trait: [`ColourShares`] compares colour-name shares region by region (no
//! weights, no download); an ONNX re-ID model (an operator-supplied file) can implement the same
//! trait later.

use socrates_proto::ColourSignature;

/// How alike two people's signatures are.
pub trait ReIdentifier: Send + Sync + std::fmt::Debug {
    /// Similarity in [0, 1], or `None` when the signatures share nothing to compare.
    fn similarity(&self, a: &ColourSignature, b: &ColourSignature) -> Option<f64>;
}

/// Histogram intersection of the colour-name shares, region by region, averaged over the
/// regions both signatures have (each region's shares normalised to sum 1).
#[derive(Debug, Clone, Copy, Default)]
pub struct ColourShares;

impl ReIdentifier for ColourShares {
    fn similarity(&self, a: &ColourSignature, b: &ColourSignature) -> Option<f64> {
        let mut total = 0.0;
        let mut regions = 0usize;
        for ra in &a.regions {
            let Some(rb) = b.regions.iter().find(|r| r.region == ra.region) else { continue };
            let sum = |shares: &[(String, f32)]| shares.iter().map(|(_, s)| f64::from(*s).max(0.0)).sum::<f64>();
            let (sa, sb) = (sum(&ra.shares), sum(&rb.shares));
            if sa <= 0.0 || sb <= 0.0 {
                continue;
            }
            let overlap: f64 = ra
                .shares
                .iter()
                .filter_map(|(name, s)| {
                    let t = rb.shares.iter().find(|(n, _)| n == name)?.1;
                    Some((f64::from(*s).max(0.0) / sa).min(f64::from(t).max(0.0) / sb))
                })
                .sum();
            total += overlap;
            regions += 1;
        }
        (regions > 0).then(|| total / regions as f64)
    }
}

/// Someone the operator rejected: how they looked, where and when.
#[derive(Debug, Clone)]
pub struct Judged {
    pub signature: ColourSignature,
    pub at: (f64, f64),
    pub stamp_ns: u64,
}

/// Who was rejected, and the rule that says a new sighting is one of them.
#[derive(Debug)]
pub struct Memory {
    matcher: Box<dyn ReIdentifier>,
    rejected: Vec<Judged>,
    /// Signatures at least this alike are the same person.
    pub min_similarity: f64,
    /// Nobody walks faster than this (m/s): a match farther than they could have walked since
    /// is someone else.
    pub walk_speed_mps: f64,
    /// Position noise of a sighting, metres.
    pub slack_m: f64,
}

impl Memory {
    pub fn new(matcher: Box<dyn ReIdentifier>, min_similarity: f64, walk_speed_mps: f64, slack_m: f64) -> Self {
        Self { matcher, rejected: Vec::new(), min_similarity, walk_speed_mps, slack_m }
    }

    /// Remembers a rejected person.
    pub fn reject(&mut self, judged: Judged) {
        self.rejected.push(judged);
    }

    /// The rejected person a sighting at `at` (time `stamp_ns`) with `signature` is, with the
    /// similarity, if any: the most alike of those alike enough and near enough to have walked
    /// there.
    pub fn recognise(&self, signature: &ColourSignature, at: (f64, f64), stamp_ns: u64) -> Option<(&Judged, f64)> {
        self.rejected
            .iter()
            .filter(|j| {
                let dt = stamp_ns.saturating_sub(j.stamp_ns) as f64 / 1e9;
                (j.at.0 - at.0).hypot(j.at.1 - at.1) <= self.walk_speed_mps * dt + self.slack_m
            })
            .filter_map(|j| self.matcher.similarity(&j.signature, signature).map(|s| (j, s)))
            .filter(|(_, s)| *s >= self.min_similarity)
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use socrates_proto::RegionColours;

    use super::*;

    fn sig(regions: &[(&str, &[(&str, f32)])]) -> ColourSignature {
        ColourSignature {
            regions: regions
                .iter()
                .map(|(r, s)| RegionColours {
                    region: (*r).into(),
                    shares: s.iter().map(|(n, f)| ((*n).into(), *f)).collect(),
                })
                .collect(),
        }
    }

    #[test]
    fn shares_compare_region_by_region() {
        let m = ColourShares;
        let a = sig(&[("torso", &[("blue", 0.7), ("gray", 0.3)]), ("hair", &[("black", 1.0)])]);
        assert!((m.similarity(&a, &a).unwrap() - 1.0).abs() < 1e-9);
        // Another hair colour: half the regions disagree.
        let b = sig(&[("torso", &[("blue", 0.7), ("gray", 0.3)]), ("hair", &[("blonde", 1.0)])]);
        assert!((m.similarity(&a, &b).unwrap() - 0.5).abs() < 1e-9);
        // Shares are normalised: 0.35/0.15 is the same histogram as 0.7/0.3.
        let c = sig(&[("torso", &[("blue", 0.35), ("gray", 0.15)])]);
        assert!((m.similarity(&a, &c).unwrap() - 1.0).abs() < 1e-9);
        // Nothing in common to compare.
        assert_eq!(m.similarity(&a, &sig(&[("hat", &[("none", 1.0)])])), None);
    }

    #[test]
    fn a_rejected_person_is_recognised_only_where_they_could_have_walked() {
        let mut memory = Memory::new(Box::new(ColourShares), 0.85, 1.5, 1.0);
        let look = sig(&[("torso", &[("red", 1.0)]), ("hair", &[("black", 1.0)])]);
        memory.reject(Judged { signature: look.clone(), at: (0.0, 0.0), stamp_ns: 0 });
        // 10 s later, 8 m away: walkable (1.5 m/s * 10 s + 1 m).
        assert!(memory.recognise(&look, (8.0, 0.0), 10_000_000_000).is_some());
        // 1 s later, 8 m away: someone else who looks the same.
        assert!(memory.recognise(&look, (8.0, 0.0), 1_000_000_000).is_none());
        // Alike in one region of two: not the same person.
        let other = sig(&[("torso", &[("red", 1.0)]), ("hair", &[("brown", 1.0)])]);
        assert!(memory.recognise(&other, (1.0, 0.0), 10_000_000_000).is_none());
    }
}
