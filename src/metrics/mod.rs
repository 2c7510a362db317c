//! The one implementation of the evaluation metrics (DESIGN.md "Metrics"), used by
//! `uvu eval` and by the tests: reconstruction errors on a skeleton ([`motion`]) and the
//! evaluator-space metrics ([`embedding`]), with the linear algebra they need
//! ([`linalg`]).

pub mod embedding;
#[cfg(feature = "dataset")]
pub mod eval;
pub mod linalg;
pub mod motion;
pub mod report;

pub use embedding::{Retrieval, Rng, diversity, fid, mean_ci95, retrieval};
pub use linalg::Matrix;
pub use motion::{MotionErrors, motion_errors, positions};
