//! The perception service: find people, check their appearance, caption them, read their gaze.
//! See `docs/perception.md`.

pub mod appearance;
pub mod backend;
pub mod clip;
pub mod colour;
pub mod eval;
pub mod models;
pub mod offline;
pub mod service;
pub mod text;
pub mod vlm;

// ONNX sessions and image decoding are shared with the search (crates/vision).
pub use socrates_vision::{image_io, onnx};

pub use backend::PerceptionBackend;
pub use offline::OfflineBackend;
