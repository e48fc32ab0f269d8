//! The Human Search Socratic Model (paper section III): a language prior over the map's areas,
//! global search by distance plus prior cost, indirect local search (any person first, a good
//! viewpoint, the appearance check, the operator's answer), frontier exploration, and the
//! paper's simulation benchmark.
//!
//! - [`embed`]: sentence embeddings (MPNet or MiniLM) through ONNX Runtime;
//! - [`llm`]: an OpenAI-compatible chat client with retries and an on-disk answer cache;
//! - [`prior`]: the paper's prompt and p(a_i | t2), and the embedding prior used without an LLM;
//! - [`prior_eval`]: how good a prior is on clue cases (top-1, top-3, p of the truth);
//! - [`mission`]: the search itself, written against the [`platform::Platform`] trait;
//! - [`platform`]: the robot, camera, perception and operator as the mission sees them, over
//!   Zenoh ([`platform::ZenohPlatform`]) or fast-forward in the simulator ([`platform::FastSim`]);
//! - [`operator`]: the simulated operator that answers from the scenario's ground truth;
//! - [`service`]: the `search` service (mission queryable, status and events);
//! - [`eval`]: the benchmark (SR, SPL, SPF, #FD).

pub mod embed;
pub mod eval;
pub mod explore;
pub mod handoff;
pub mod llm;
pub mod mission;
pub mod operator;
pub mod platform;
pub mod prior;
pub mod prior_eval;
pub mod service;

pub use mission::{MissionOutcome, SearchConfig};
