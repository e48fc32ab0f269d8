//! The Human Search Socratic Model (paper section III): a language prior over the map's areas,
//! global search by distance plus prior cost, indirect local search (any person first, a good
//! viewpoint, the appearance check, the operator's answer), frontier exploration, and the
//! paper's simulation benchmark.
//!
//! - sentence embeddings (MPNet or MiniLM) through ONNX Runtime come from
//!   `socrates_vision::embed`, the OpenAI-compatible chat client with retries and an on-disk
//!   answer cache from `socrates_llm`;
//! - [`prior`]: the paper's prompt and p(a_i | t2), and the embedding prior used without an LLM;
//! - [`prior_eval`]: how good a prior is on clue cases (top-1, top-3, p of the truth);
//! - [`mission`]: the search itself, written against the [`platform::Platform`] trait;
//! - [`platform`]: the robot, camera, perception and operator as the mission sees them, over
//!   Zenoh ([`platform::ZenohPlatform`]); the fast-forward one is `socrates_sim::FastSim`;
//! - [`operator`]: the simulated operator that answers from the scenario's ground truth;
//! - [`service`]: the `search` service (mission queryable, status and events).
//!
//! The paper's benchmark (SR, SPL, SPF, #FD) is `socrates_sim::eval`: the search links no
//! simulator.

pub mod explore;
pub mod handoff;
pub mod mission;
pub mod operator;
pub mod platform;
pub mod prior;
pub mod prior_eval;
pub mod reid;
pub mod service;

pub use mission::{MissionOutcome, SearchConfig};
// The crate's own paths to its two libraries.
use socrates_llm as llm;
use socrates_vision::embed;
