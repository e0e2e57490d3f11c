//! Small helpers every stage may use; none of them knows about floating or cutting.
//!
//! Owns: plane polygons and their offsets and booleans ([`geom2d`], on i_overlay), union-find
//! ([`dsu`]), atomic file writes ([`fsutil`]), polyline simplification to a tolerance
//! ([`simplify`]) and stage timings with peak memory ([`timings`]).

pub mod dsu;
pub mod fsutil;
pub mod geom2d;
pub mod simplify;
pub mod timings;
