//! UvU: the Unified BVH Universe. Reads raw motion, cleans it, augments it, writes
//! Parquet datasets and evaluates motion tokenizers on them.
//!
//! The modules are layers (ARCHITECTURE.md); each imports only from those above it in
//! this list, and `scripts/check_layers.py` fails on an import that goes up:
//! 1. core types: [`skeleton`], [`motion`], [`rotation`], [`kinematics`], [`features`],
//!    [`progress`], [`fsio`] (reading inputs and writing outputs safely);
//! 2. [`ingest`]: BVH, FBX, glTF/GLB and AMASS files to a [`Motion`];
//! 3. [`clean`]: the pipeline file and the staged passes;
//! 4. [`augment`]: rest-pose randomization, mirroring, topology variants of one clip;
//! 5. `model` (feature `model`): ONNX Runtime sessions, the text encoder, the tokenizers;
//! 6. `dataset` (feature `dataset`): shards, the build driver, merge, stats, export;
//! 7. [`metrics`]: the metric math, and with feature `cli` the `uvu eval` driver;
//! 8. `tokenize` (feature `dataset`): files through a tokenizer (tokenize, decode,
//!    transfer, reconstruct);
//! 9. `search` (feature `dataset`): text -> motion and motion -> motion retrieval in the
//!    evaluator's space, its index in the dataset folder;
//! 10. `look` (feature `look`): stick figures, `uvu render` (PNG, GIF) and `uvu view`
//!     (a local web page);
//! 11. the command line (`src/main.rs`, `src/cli/`).
//!
//! `--no-default-features` builds layers 1-4 (and the metric math) without polars, ort or
//! tokenizers.

// Shards hold values as their memory (Parquet's plain encoding, the content hash): the
// little-endian bytes only on a little-endian target.
#[cfg(target_endian = "big")]
compile_error!("uvu writes shard values as their memory: little-endian targets only");

pub mod augment;
pub mod clean;
#[cfg(feature = "dataset")]
pub mod dataset;
pub mod features;
pub mod fsio;
#[cfg(feature = "dataset")]
pub mod generate;
pub mod ingest;
pub mod kinematics;
#[cfg(feature = "look")]
pub mod look;
pub mod metrics;
#[cfg(feature = "model")]
pub mod model;
pub mod motion;
pub mod progress;
pub mod rotation;
#[cfg(feature = "dataset")]
pub mod search;
pub mod skeleton;
#[cfg(feature = "dataset")]
pub mod tokenize;

pub use motion::Motion;
pub use skeleton::{Channel, EndSite, Skeleton};
