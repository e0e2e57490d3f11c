//! Engine shapes kept between nesting runs: importing a part or a hole into jagua-rs (offset,
//! validity checks, fail-fast poles) costs far more than the placement queries, and the strip
//! variants, the final packing and every pass of its improvement loop meet the same shapes again.
//!
//! Keys are the exact inputs of the import (the `f64` bits of the ring, the spacing, the angles),
//! so a cached shape is the one a fresh import would build: results do not depend on what was
//! cached, nor on which thread cached it first.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};

use jagua_rs::entities::{Item, Layout};

use crate::util::geom2d::Ring;

/// A hole prepared as a container: the empty engine layout of the hole with its host rotated
/// about the host frame's origin but not moved (a bin adds the host's translation).
pub(super) struct HoleTemplate {
    /// The empty layout (the hole's container, deflated by the engine's half gap).
    pub layout: Layout,
    /// Bounding box of the rotated hole (mm, host frame turned).
    pub bbox_mm: [f64; 4],
    /// Area of the hole (mm2).
    pub area_mm2: f64,
    /// Radius of the container's largest inscribed circle (mm).
    pub inscribed_mm: f64,
}

/// Engine items and hole containers shared by nesting runs with the same parts (thread-safe).
#[derive(Default)]
pub struct NestCache {
    items: Mutex<HashMap<Vec<u64>, Arc<Item>>>,
    holes: Mutex<HashMap<Vec<u64>, Option<Arc<HoleTemplate>>>>,
}

/// The exact key of an import: the numbers that configure it, then the ring's coordinates.
pub(super) fn key(head: &[f64], ring: &Ring) -> Vec<u64> {
    head.iter()
        .map(|x| x.to_bits())
        .chain(ring.iter().flat_map(|p| [p[0].to_bits(), p[1].to_bits()]))
        .collect()
}

impl NestCache {
    /// The item of `key`, built by `make` on a miss (errors are not kept).
    pub(super) fn item(
        &self,
        key: Vec<u64>,
        make: impl FnOnce() -> anyhow::Result<Arc<Item>>,
    ) -> anyhow::Result<Arc<Item>> {
        get_or_build(&self.items, key, make)
    }

    /// The hole template of `key` (`None`: the hole holds nothing), built by `make` on a miss.
    pub(super) fn hole(
        &self,
        key: Vec<u64>,
        make: impl FnOnce() -> Option<HoleTemplate>,
    ) -> Option<Arc<HoleTemplate>> {
        let built = get_or_build(&self.holes, key, || {
            Ok::<_, std::convert::Infallible>(make().map(Arc::new))
        });
        built.unwrap_or_else(|never| match never {})
    }
}

/// The value of `key` in `m`, built by `make` on a miss and kept unless it failed.
fn get_or_build<V: Clone, E>(
    m: &Mutex<HashMap<Vec<u64>, V>>,
    key: Vec<u64>,
    make: impl FnOnce() -> Result<V, E>,
) -> Result<V, E> {
    if let Some(v) = lock(m).get(&key) {
        return Ok(v.clone());
    }
    // Built outside the lock: another thread may build the same value meanwhile; both are equal.
    let v = make()?;
    lock(m).insert(key, v.clone());
    Ok(v)
}

/// The map behind `m`; a panic elsewhere cannot leave a half-written entry (inserts are whole).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}
