//! buoyant: turn a 3D model into an object that floats the way its designer asked, then cut it.
//!
//! The modules read as the pipeline, bottom to top; each stage hands the next one typed value:
//!
//! 1. [`mesh`]: a file -> [`mesh::Mesh`] (closed, oriented, mm) -> [`mesh::pose::PosedMesh`].
//! 2. [`physics`]: a posed mesh at a waterline -> [`physics::hydrostatics::Hydrostatics`]; the
//!    buoyancy LP shared by both fabrication paths, equilibrium and stability.
//! 3. [`design`] (plywood): posed mesh -> slices -> watertight regions -> fill plan (LP, loading) ->
//!    [`design::DesignFile`]. [`mod@print`] is the 3D-printing path beside it: posed mesh -> voxels ->
//!    hollowed STL.
//! 4. [`layout`]: design -> parts (struts, strips, labels, kerf) -> sheet layouts (nesting) ->
//!    [`layout::job::Job`], the ordered cuts.
//! 5. [`output`]: job -> SVG / DXF / PNG files; [`machine`]: job -> G-code -> streamer -> port
//!    (a real serial port or the simulated GRBL).
//! 6. On top, reading the values of several stages: [`verify`] (how the design as built floats),
//!    [`explore`] (where a model can float) and [`make`] (design to every file in the job folder).
//! 7. Over all of them, [`ui`]: the local web page and its HTTP server (`buoyant ui`).
//!
//! Below everything: [`profiles`] (material profiles), [`catalog`] (built-in plus user YAML
//! profiles, for materials and machines), [`error`] and [`util`] (plane geometry, union-find,
//! atomic writes, timings).
//!
//! Units inside the library: millimetres, grams, newtons. Every public name or doc that carries a
//! unit says which.

// Numeric kernels index several parallel arrays by one counter, and `!(x > 0.0)` is how we
// reject NaN along with non-positive values: both lints fight the clearer form here.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
// Every public item says what it is (and its unit); CI turns this warning into an error.
#![warn(missing_docs)]

pub mod catalog;
pub mod error;
pub mod profiles;
pub mod util;

pub mod design;
pub mod layout;
pub mod machine;
pub mod mesh;
pub mod output;
pub mod physics;
pub mod print;

pub mod explore;
pub mod make;
pub mod verify;

pub mod ui;

pub use error::{Error, Result};
