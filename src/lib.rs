//! UvU: the Unified BVH Universe. Reads raw motion, cleans it, and computes the
//! NECromancer paper's features and metrics.
//!
//! Layout follows the stages: [`ingest`] reads files into a [`Motion`] (a [`Skeleton`]
//! and its channel values); [`rotation`] and [`kinematics`] hold the geometry;
//! [`features`] turns a motion into the paper's Theta and back.

pub mod augment;
pub mod build;
pub mod clean;
pub mod dataset;
pub mod eval;
pub mod features;
pub mod ingest;
pub mod kinematics;
pub mod metrics;
pub mod model;
pub mod motion;
pub mod pipeline;
pub mod rotation;
pub mod shards;
pub mod skeleton;
pub mod tokenize;

pub use motion::Motion;
pub use skeleton::{Channel, EndSite, Skeleton};
