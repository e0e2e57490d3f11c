//! buoyant: turn a 3D model into an object that floats the way its designer asked, then cut it.
//!
//! Data flows one way, one typed value per stage:
//! [`mesh::Mesh`] -> [`pose::PosedMesh`] -> [`hydrostatics::Hydrostatics`] -> slices -> regions ->
//! fill plan -> parts -> sheet layouts -> job -> SVG / DXF / PNG / G-code -> streamer -> port.
//!
//! Units inside the library: millimetres, grams, newtons. Every public name or doc that carries a
//! unit says which.

pub mod dxf_out;
pub mod error;
pub mod fsutil;
pub mod geom2d;
pub mod job;
pub mod labels;
pub mod mesh;
pub mod nest;
pub mod png_out;
pub mod profiles;
pub mod svg_out;

pub use error::{Error, Result};
