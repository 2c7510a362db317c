//! Reading raw motion files.

pub mod bvh;
