//! The perception service: find people, check their appearance, caption them, read their gaze.
//! See `docs/perception.md`.

pub mod appearance;
pub mod backend;
pub mod clip;
pub mod colour;
pub mod eval;
pub mod image_io;
pub mod models;
pub mod offline;
pub mod onnx;
pub mod service;
pub mod text;
pub mod vlm;

pub use backend::{OracleNoise, PerceptionBackend, SimOracle};
pub use offline::OfflineBackend;
