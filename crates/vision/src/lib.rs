//! Vision and embedding building blocks the services share, with no service logic:
//! - [`onnx`]: ONNX Runtime (loaded from `ORT_DYLIB_PATH`), one environment per process, model
//!   sessions with timing;
//! - [`image_io`]: wire images to pixels with size limits and typed errors, boxes clipped to
//!   an image, a candidate cut out of a camera frame;
//! - [`embed`]: sentence embeddings (MPNet or MiniLM) for the search prior.
//!
//! The perception service builds its models on these; the search links only what its prior
//! needs (the embeddings), not the perception service.

pub mod embed;
pub mod image_io;
pub mod onnx;
