//! Reading raw motion files.

pub mod amass;
pub mod bvh;
pub mod humanml3d;
