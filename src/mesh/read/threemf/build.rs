//! Placing a 3MF's build: each build item's object, and through its components (nested at most
//! [`MAX_NESTING`] deep, cycles refused) the objects they place, each with its transforms
//! composed, in millimetres. Several items or components become several shells of one mesh (the
//! solid rule downstream unions what overlaps). A mirroring transform (negative determinant)
//! reverses the triangles' winding, so they still face outward. Objects of type `support`,
//! `solidsupport`, `surface` and `other` carry no solid and are skipped with a note.

use std::collections::BTreeMap;

use rustc_hash::FxHashMap;

use super::model::{Object, Part, Ref};
use crate::mesh::read::{
    Dedup, MAX_TEXT_TRIANGLES, RawMesh, Tris, key64, show, too_many_triangles,
};

/// Deepest nesting of components followed.
const MAX_NESTING: usize = 32;

/// A 3MF transform: `p' = p * M`, with M's rows the images of the x, y and z axes, then the
/// translation (the 12 numbers in the order the file writes them).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Affine([[f64; 3]; 4]);

impl Affine {
    /// The transform of a file's 12 numbers.
    fn of(t: &[f64; 12]) -> Affine {
        let r = |k: usize| [t[3 * k], t[3 * k + 1], t[3 * k + 2]];
        Affine([r(0), r(1), r(2), r(3)])
    }

    /// The image of the direction `v` (no translation).
    fn linear(&self, v: [f64; 3]) -> [f64; 3] {
        let m = &self.0;
        [0, 1, 2].map(|k| v[0] * m[0][k] + v[1] * m[1][k] + v[2] * m[2][k])
    }

    /// The image of the point `p`.
    fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let l = self.linear(p);
        [0, 1, 2].map(|k| l[k] + self.0[3][k])
    }

    /// This transform, then `outer`.
    fn then(&self, outer: &Affine) -> Affine {
        let m = &self.0;
        Affine([
            outer.linear(m[0]),
            outer.linear(m[1]),
            outer.linear(m[2]),
            outer.apply(m[3]),
        ])
    }

    /// The determinant of the linear part (negative for a mirror).
    fn det(&self) -> f64 {
        let [a, b, c, _] = self.0;
        a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0])
    }
}

/// The identity transform.
const IDENTITY: Affine = Affine([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0; 3]]);

/// The mesh of the root part's build (`parts[0]`), in millimetres.
pub(super) fn place(parts: &[Part]) -> std::result::Result<RawMesh, String> {
    let root = &parts[0];
    if root.items.is_empty() {
        return Err(
            "its <build> has no items, so it places nothing: export the 3MF again with \
                    the objects on the build plate"
                .into(),
        );
    }
    // Counted first: components placing components can multiply the triangles past any bound.
    let mut memo = FxHashMap::default();
    let mut total = 0u64;
    for item in &root.items {
        total = total.saturating_add(count(parts, item, &mut Vec::new(), &mut memo)?);
    }
    if total > MAX_TEXT_TRIANGLES as u64 {
        return Err(format!(
            "its build places {total} triangles: {}",
            too_many_triangles("a 3MF file")
        ));
    }
    let mut p = Placer {
        parts,
        mm: root.unit.mm,
        dedup: Dedup::with_capacity((total as usize / 2).min(1 << 21)),
        tris: Tris::default(),
        skipped: BTreeMap::new(),
        corners: Vec::new(),
    };
    for (k, item) in root.items.iter().enumerate() {
        p.place(item, &IDENTITY, &format!("build item {k}"))?;
    }
    let mut notes = Vec::new();
    if root.unit.name != "millimeter" {
        notes.push(format!(
            "3MF: the file's unit is {}, converted to millimetres (x {})",
            root.unit.name, root.unit.mm
        ));
    }
    let skipped: Vec<String> = (p.skipped.iter())
        .map(|(kind, (n, first))| format!("{n} of type {kind} (the first: {first})"))
        .collect();
    if !skipped.is_empty() {
        notes.push(format!(
            "3MF: object placements without a solid skipped: {}",
            skipped.join("; ")
        ));
    }
    if p.tris.read == 0 {
        return Err(if skipped.is_empty() {
            "its build places no triangles (its objects are empty)".into()
        } else {
            format!(
                "its build places no model object, only objects without a solid ({}): mark the \
                 part as a model (not a support) in the slicer and export again",
                skipped.join("; ")
            )
        });
    }
    let mut raw = p.tris.into_raw(p.dedup.positions, notes);
    raw.declared_unit = Some(root.unit);
    Ok(raw)
}

/// The object `r` places, or why there is none.
fn object<'a>(parts: &'a [Part], r: &Ref) -> std::result::Result<&'a Object, String> {
    let part = &parts[r.part];
    part.objects.get(&r.id).ok_or_else(|| {
        format!(
            "{}: refers to object {}, which the part {} does not define",
            r.at,
            r.id,
            show(part.name.as_bytes())
        )
    })
}

/// Whether objects of this type hold a solid buoyant reads.
fn is_solid(kind: &str) -> bool {
    kind == "model"
}

/// The triangles (degenerate ones included) placing `r` makes, following components; refuses
/// cycles and nesting past [`MAX_NESTING`]. `stack`: the objects being counted, outermost first.
fn count(
    parts: &[Part],
    r: &Ref,
    stack: &mut Vec<(usize, u64)>,
    memo: &mut FxHashMap<(usize, u64), u64>,
) -> std::result::Result<u64, String> {
    let key = (r.part, r.id);
    let o = object(parts, r)?;
    if !is_solid(&o.kind) {
        return Ok(0);
    }
    if let Some(&n) = memo.get(&key) {
        return Ok(n);
    }
    if let Some(i) = stack.iter().position(|&k| k == key) {
        let ids: Vec<String> = stack[i..].iter().map(|k| k.1.to_string()).collect();
        return Err(format!(
            "object {} contains itself through its components ({} -> {}): fix the model in the \
             program that wrote it",
            r.id,
            ids.join(" -> "),
            r.id
        ));
    }
    if stack.len() >= MAX_NESTING {
        return Err(format!(
            "{}: components nest more than {MAX_NESTING} deep",
            r.at
        ));
    }
    stack.push(key);
    let mut n = (o.triangles.len() + o.repeated) as u64;
    for c in &o.components {
        n = n.saturating_add(count(parts, c, stack, memo)?);
    }
    stack.pop();
    memo.insert(key, n);
    Ok(n)
}

/// The build being placed.
struct Placer<'a> {
    parts: &'a [Part],
    /// Millimetres per file unit.
    mm: f64,
    dedup: Dedup<[u64; 3]>,
    tris: Tris,
    /// Placements of objects without a solid, by type: how many, and the first one.
    skipped: BTreeMap<String, (usize, String)>,
    /// The current object's vertices, placed.
    corners: Vec<[f64; 3]>,
}

impl Placer<'_> {
    /// Place the object `r` refers to, inside the placement `outer`; `what` names the build item
    /// for messages.
    fn place(&mut self, r: &Ref, outer: &Affine, what: &str) -> std::result::Result<(), String> {
        let o = object(self.parts, r)?;
        let label = match &o.name {
            Some(n) => format!("object {} {}", r.id, show(n.as_bytes())),
            None => format!("object {}", r.id),
        };
        if !is_solid(&o.kind) {
            let e = self.skipped.entry(o.kind.clone()).or_insert((0, label));
            e.0 += 1;
            return Ok(());
        }
        let world = Affine::of(&r.transform).then(outer);
        if !o.triangles.is_empty() {
            let det = world.det();
            if !det.is_normal() {
                return Err(format!(
                    "{what} places {label} with a transform that flattens it (determinant \
                     {det:e}): fix the transform (scale) in the slicer and export again"
                ));
            }
            self.corners.clear();
            for &v in &o.vertices {
                let p = world.apply(v).map(|c| c * self.mm + 0.0);
                if p.iter().any(|c| !c.is_finite()) {
                    return Err(format!(
                        "{what} places {label} out of range: a placed coordinate is not finite"
                    ));
                }
                self.corners.push(p);
            }
            for &t in &o.triangles {
                // A mirror turns the winding inside out: reverse it back.
                let t = if det < 0.0 { [t[0], t[2], t[1]] } else { t };
                let p = t.map(|i| self.corners[i as usize]);
                self.tris.push(self.dedup.triangle(p.map(key64), p));
            }
        }
        self.tris.read += o.repeated;
        self.tris.degenerate += o.repeated;
        for c in &o.components {
            self.place(c, &world, what)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transforms_compose_inner_first_and_mirrors_have_negative_determinants() {
        let shift = Affine::of(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 10.0, 0.0, 0.0]);
        let turn = Affine::of(&[0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        // Shift along x, then turn a quarter about z: (1,0,0) -> (11,0,0) -> (0,11,0).
        assert_eq!(shift.then(&turn).apply([1.0, 0.0, 0.0]), [0.0, 11.0, 0.0]);
        assert_eq!(turn.then(&shift).apply([1.0, 0.0, 0.0]), [10.0, 1.0, 0.0]);
        assert_eq!(turn.det(), 1.0);
        let mirror = Affine::of(&[-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(mirror.then(&shift).det(), -1.0);
        assert_eq!(IDENTITY.then(&shift), shift);
    }
}
