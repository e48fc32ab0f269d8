//! Demonstrations: the file format, validation and the training samples KDMRL learns from.
//!
//! A demonstration file is JSON (see `docs/approach.md`):
//!
//! ```json
//! { "format": 1, "synthetic": true, "source": "scripted expert, seed 7",
//!   "demonstrations": [ { "id": "d00", "demonstrator": "a", "gaze": 1, "dt_s": 0.3,
//!       "states": [ { "x": 4.1, "y": 1.2, "theta": -2.9, "v": 0.6 }, ... ] } ] }
//! ```
//!
//! States are the robot's pose in the person's frame (person at the origin facing +x), in
//! metres and radians, and its speed in m/s, in time order. `gaze` is 1 when the person looked
//! at the robot during the demonstration and 0 when not.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::grid::{State, StateGrid};

/// The demonstration file format this build reads and writes.
pub const DEMO_FORMAT: u32 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Demonstration {
    pub id: String,
    /// Who drove (a person's initials, or the scripted expert's style).
    pub demonstrator: String,
    /// 1: the person looked at the robot; 0: not.
    pub gaze: u8,
    /// Sampling period, seconds.
    pub dt_s: f64,
    pub states: Vec<State>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemoSet {
    pub format: u32,
    /// True when no person drove these (the shipped set is scripted).
    pub synthetic: bool,
    /// Where the demonstrations came from.
    pub source: String,
    pub demonstrations: Vec<Demonstration>,
}

#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    #[error("cannot read demonstrations {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("demonstrations {path} are not valid JSON for format {DEMO_FORMAT}: {source}")]
    Parse { path: String, source: serde_json::Error },
    #[error("demonstration file format {found}, this build reads format {DEMO_FORMAT}")]
    WrongFormat { found: u32 },
    #[error("the demonstration set is empty")]
    NoDemonstrations,
    #[error("demonstration {id} has no states")]
    Empty { id: String },
    #[error("demonstration {id} has gaze {value}; gaze is 0 (not looking) or 1 (looking)")]
    UnknownGaze { id: String, value: u8 },
    #[error("demonstration {id}, state {index}: {field} is not finite")]
    NotFinite { id: String, index: usize, field: &'static str },
    #[error("demonstration {id}: dt_s {dt} is not a positive number of seconds")]
    BadPeriod { id: String, dt: f64 },
    #[error("demonstration {id}: speed {v} m/s at state {index} is negative")]
    NegativeSpeed { id: String, index: usize, v: f64 },
    #[error("no demonstration with gaze {gaze} has a state on the grid")]
    NothingOnGrid { gaze: u8 },
}

impl DemoSet {
    pub fn new(source: impl Into<String>, synthetic: bool, demonstrations: Vec<Demonstration>) -> Self {
        Self { format: DEMO_FORMAT, synthetic, source: source.into(), demonstrations }
    }

    /// Reads and validates a demonstration file.
    pub fn load(path: &Path) -> Result<Self, DemoError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| DemoError::Io { path: path.display().to_string(), source })?;
        // Check the version before the shape so that a newer file says so instead of failing
        // on a field it renamed.
        if let Ok(head) = serde_json::from_str::<serde_json::Value>(&text) {
            if let Some(found) = head.get("format").and_then(|f| f.as_u64()) {
                if found != u64::from(DEMO_FORMAT) {
                    return Err(DemoError::WrongFormat { found: found as u32 });
                }
            }
        }
        let set: DemoSet = serde_json::from_str(&text)
            .map_err(|source| DemoError::Parse { path: path.display().to_string(), source })?;
        set.validate()?;
        Ok(set)
    }

    pub fn save(&self, path: &Path) -> Result<(), DemoError> {
        let io = |source| DemoError::Io { path: path.display().to_string(), source };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let text = serde_json::to_string_pretty(self).map_err(|e| io(std::io::Error::other(e)))?;
        std::fs::write(path, text).map_err(io)
    }

    pub fn validate(&self) -> Result<(), DemoError> {
        if self.format != DEMO_FORMAT {
            return Err(DemoError::WrongFormat { found: self.format });
        }
        if self.demonstrations.is_empty() {
            return Err(DemoError::NoDemonstrations);
        }
        for d in &self.demonstrations {
            d.validate()?;
        }
        Ok(())
    }
}

impl Demonstration {
    pub fn validate(&self) -> Result<(), DemoError> {
        let id = || self.id.clone();
        if self.gaze > 1 {
            return Err(DemoError::UnknownGaze { id: id(), value: self.gaze });
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return Err(DemoError::BadPeriod { id: id(), dt: self.dt_s });
        }
        if self.states.is_empty() {
            return Err(DemoError::Empty { id: id() });
        }
        for (index, s) in self.states.iter().enumerate() {
            for (field, value) in [("x", s.x), ("y", s.y), ("theta", s.theta), ("v", s.v)] {
                if !value.is_finite() {
                    return Err(DemoError::NotFinite { id: id(), index, field });
                }
            }
            if s.v < 0.0 {
                return Err(DemoError::NegativeSpeed { id: id(), index, v: s.v });
            }
        }
        Ok(())
    }
}

/// What KDMRL learns from for one gaze value: the states and their leverage weights.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSamples {
    pub states: Vec<State>,
    /// g_k = cos(π/2 (1 − γ_k)), γ_k = δ^(T − t).
    pub weights: Vec<f64>,
    /// States left out because their position lies off the grid.
    pub off_grid: usize,
}

/// The samples of every demonstration with `gaze`. A state whose position lies off the grid
/// is left out (and counted), keeping the leverage of the others: t and T count every state.
pub fn training_samples(set: &DemoSet, grid: &StateGrid, gaze: u8, delta: f64) -> Result<TrainingSamples, DemoError> {
    let mut out = TrainingSamples { states: Vec::new(), weights: Vec::new(), off_grid: 0 };
    for d in set.demonstrations.iter().filter(|d| d.gaze == gaze) {
        let last = d.states.len() - 1;
        for (t, s) in d.states.iter().enumerate() {
            if !grid.covers(s.x, s.y) {
                out.off_grid += 1;
                continue;
            }
            let gamma = delta.powi((last - t) as i32);
            out.states.push(*s);
            out.weights.push((std::f64::consts::FRAC_PI_2 * (1.0 - gamma)).cos());
        }
    }
    if out.states.is_empty() {
        return Err(DemoError::NothingOnGrid { gaze });
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn demo(states: Vec<State>) -> Demonstration {
        Demonstration { id: "t".into(), demonstrator: "x".into(), gaze: 1, dt_s: 0.3, states }
    }

    fn s(x: f64, y: f64) -> State {
        State { x, y, theta: 0.0, v: 0.4 }
    }

    #[test]
    fn leverage_weights_grow_to_one_at_the_end_of_a_demonstration() {
        let set = DemoSet::new("test", true, vec![demo(vec![s(3.0, 0.0), s(2.0, 0.0), s(1.0, 0.0)])]);
        let t = training_samples(&set, &StateGrid::paper(), 1, 0.8).unwrap();
        assert_eq!(t.weights.len(), 3);
        assert!((t.weights[2] - 1.0).abs() < 1e-12);
        assert!((t.weights[1] - (std::f64::consts::FRAC_PI_2 * 0.2).cos()).abs() < 1e-12);
        assert!(t.weights[0] < t.weights[1]);
    }

    #[test]
    fn off_grid_states_are_dropped_and_counted_and_all_off_grid_is_an_error() {
        let set = DemoSet::new("test", true, vec![demo(vec![s(30.0, 0.0), s(1.0, 0.0)])]);
        let t = training_samples(&set, &StateGrid::paper(), 1, 0.8).unwrap();
        assert_eq!((t.states.len(), t.off_grid), (1, 1));
        assert!((t.weights[0] - 1.0).abs() < 1e-12, "leverage counts the dropped state");
        let far = DemoSet::new("test", true, vec![demo(vec![s(30.0, 0.0)])]);
        assert!(matches!(
            training_samples(&far, &StateGrid::paper(), 1, 0.8),
            Err(DemoError::NothingOnGrid { gaze: 1 })
        ));
        assert!(matches!(
            training_samples(&far, &StateGrid::paper(), 0, 0.8),
            Err(DemoError::NothingOnGrid { gaze: 0 })
        ));
    }

    #[test]
    fn bad_demonstrations_are_refused_with_the_reason() {
        let mut nan = demo(vec![s(1.0, f64::NAN)]);
        assert!(matches!(nan.validate(), Err(DemoError::NotFinite { field: "y", index: 0, .. })));
        nan.states.clear();
        assert!(matches!(nan.validate(), Err(DemoError::Empty { .. })));
        let mut gaze = demo(vec![s(1.0, 0.0)]);
        gaze.gaze = 2;
        assert!(matches!(gaze.validate(), Err(DemoError::UnknownGaze { value: 2, .. })));
        assert!(matches!(DemoSet::new("x", true, vec![]).validate(), Err(DemoError::NoDemonstrations)));
    }

    #[test]
    fn files_round_trip_and_other_formats_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.json");
        let set = DemoSet::new("test", true, vec![demo(vec![s(1.0, 0.0)])]);
        set.save(&path).unwrap();
        assert_eq!(DemoSet::load(&path).unwrap(), set);
        std::fs::write(&path, r#"{"format": 9, "whatever": []}"#).unwrap();
        assert!(matches!(DemoSet::load(&path), Err(DemoError::WrongFormat { found: 9 })));
        std::fs::write(&path, r#"{"format": 1, "synthetic": true, "source": "x", "demonstrations": [{"id": "a"}]}"#)
            .unwrap();
        assert!(matches!(DemoSet::load(&path), Err(DemoError::Parse { .. })));
        std::fs::write(&path, "[1, 2").unwrap();
        assert!(matches!(DemoSet::load(&path), Err(DemoError::Parse { .. })));
    }
}
