//! buoyant: turn a 3D model into an object that floats the way its designer asked, then cut it.
//!
//! Data flows one way, one typed value per stage:
//! [`mesh::Mesh`] -> [`pose::PosedMesh`] -> [`hydrostatics::Hydrostatics`] -> slices -> regions ->
//! fill plan -> parts -> sheet layouts -> job -> SVG / DXF / PNG / G-code -> streamer -> port.
//!
//! Units inside the library: millimetres, grams, newtons. Every public name or doc that carries a
//! unit says which.

// Numeric kernels index several parallel arrays by one counter, and `!(x > 0.0)` is how we
// reject NaN along with non-positive values: both lints fight the clearer form here.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod analyze;
pub mod bolts;
pub mod cast;
pub mod design;
pub mod dsu;
pub mod dxf_out;
pub mod error;
pub mod fsutil;
pub mod gcode;
pub mod geom2d;
pub mod grbl_sim;
pub mod hydrostatics;
pub mod job;
pub mod labels;
pub mod load;
pub mod lp;
pub mod machine;
pub mod make;
pub mod mctet;
pub mod mesh;
pub mod nest;
pub mod parts;
pub mod pixels;
pub mod png_out;
pub mod port;
pub mod pose;
pub mod print3d;
pub mod profiles;
pub mod regions;
pub mod report;
pub mod shapes;
pub mod slice;
pub mod stability;
pub mod stream;
pub mod svg_out;
pub mod timings;
pub mod verify;
pub mod voxel;

pub use error::{Error, Result};
