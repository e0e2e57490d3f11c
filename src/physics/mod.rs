//! The physics of floating, shared by the plywood and the 3D-printing paths.
//!
//! In: a [`crate::mesh::Mesh`] in its pose (mm) and a waterline. Out:
//! [`hydrostatics::Hydrostatics`] (displaced volume with the cavity rule of Eq. 9, centre of
//! buoyancy, waterplane, metacentre). Owns: the buoyancy LP over fill elements ([`lp`], paper
//! Eqs. 4-8) and its report and infeasibility explanations ([`report`]); equilibrium and
//! righting-arm curves of a body with a known mass distribution ([`stability`]); and the
//! `analyze` command's report ([`analyze`]).

pub mod analyze;
pub mod hydrostatics;
pub mod lp;
pub mod report;
pub mod stability;
