//! Material profiles (`profiles/*.yaml`): sheet goods, fluids and, later, bolts, casting and print materials.
//!
//! The shipped profiles are compiled into the binary, so it works from any folder; a folder named by
//! `BUOYANT_PROFILES` (or `--profiles`) is searched first, so users can add or override profiles by name.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::catalog::Entry;
use crate::{Error, Result};

/// The profiles shipped in `profiles/`, as (file name, text).
const BUILTIN: &[(&str, &str)] = &[
    (
        "plywood-3mm.yaml",
        include_str!("../profiles/plywood-3mm.yaml"),
    ),
    ("water.yaml", include_str!("../profiles/water.yaml")),
    ("seawater.yaml", include_str!("../profiles/seawater.yaml")),
    (
        "photopolymer.yaml",
        include_str!("../profiles/photopolymer.yaml"),
    ),
    ("pla.yaml", include_str!("../profiles/pla.yaml")),
    ("petg.yaml", include_str!("../profiles/petg.yaml")),
    ("m8x40.yaml", include_str!("../profiles/m8x40.yaml")),
    ("m10x50.yaml", include_str!("../profiles/m10x50.yaml")),
    ("cement.yaml", include_str!("../profiles/cement.yaml")),
    ("lead-shot.yaml", include_str!("../profiles/lead-shot.yaml")),
];

/// One profile file: the `kind` key says which.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Profile {
    /// Sheet material for laser-cut layers.
    Sheet(SheetMaterial),
    /// A fluid the object floats in.
    Fluid(Fluid),
    /// A 3D-printing material.
    Print(PrintMaterial),
    /// A standard bolt used as embedded ballast.
    Bolt(BoltType),
    /// A material poured into an integrated mold.
    Cast(CastMaterial),
}

impl Profile {
    /// The profile's name (what `--material` / `--fluid` take).
    pub fn name(&self) -> &str {
        match self {
            Profile::Sheet(s) => &s.name,
            Profile::Fluid(f) => &f.name,
            Profile::Print(p) => &p.name,
            Profile::Bolt(b) => &b.name,
            Profile::Cast(c) => &c.name,
        }
    }
}

/// A sheet material such as plywood.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SheetMaterial {
    /// Name used on the command line.
    pub name: String,
    /// One-line human description.
    #[serde(default)]
    pub description: String,
    /// Measured sheet thickness (mm).
    pub thickness_mm: f64,
    /// Mean density (g/cm3).
    pub density_g_cm3: f64,
    /// Standard deviation of the density between sheets (g/cm3).
    #[serde(default)]
    pub density_std_g_cm3: f64,
    /// Default stock sheet.
    pub sheet: SheetSize,
    /// Laser settings per machine class (e.g. `diode`, `co2`).
    #[serde(default)]
    pub laser: BTreeMap<String, LaserSettings>,
}

/// Stock sheet size and the unusable margin along its edges.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SheetSize {
    /// Sheet width (mm).
    pub width_mm: f64,
    /// Sheet height (mm).
    pub height_mm: f64,
    /// Margin kept free along every edge and between parts (mm).
    pub margin_mm: f64,
}

/// Cut, score and engrave settings of one material on one class of machine.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LaserSettings {
    /// Through cuts.
    pub cut: LaserPass,
    /// Light score lines (strut marks, glue guides).
    pub score: LaserPass,
    /// Engraved labels.
    pub engrave: LaserPass,
}

/// One laser operation's speed, power and pass count.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LaserPass {
    /// Feed while the laser is on (mm/min).
    pub speed_mm_min: f64,
    /// Laser power as a percentage of the machine's maximum S.
    pub power_pct: f64,
    /// Number of passes.
    pub passes: u32,
}

/// A fluid.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    /// Name used on the command line.
    pub name: String,
    /// One-line human description.
    #[serde(default)]
    pub description: String,
    /// Density (g/cm3).
    pub density_g_cm3: f64,
}

/// A 3D-printing material, printed solid.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PrintMaterial {
    /// Name used on the command line.
    pub name: String,
    /// One-line human description.
    #[serde(default)]
    pub description: String,
    /// Density of the printed solid (g/cm3).
    pub density_g_cm3: f64,
}

/// A hex bolt embedded upright in the layers as ballast (paper Sec. 8.1).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoltType {
    /// Name used on the command line (`--bolt`).
    pub name: String,
    /// One-line human description.
    #[serde(default)]
    pub description: String,
    /// Nominal shank diameter (mm).
    pub shank_diameter_mm: f64,
    /// Shank length under the head (mm).
    pub length_mm: f64,
    /// Head width across the corners (mm): its hole must clear this.
    pub head_across_corners_mm: f64,
    /// Head height (mm).
    pub head_height_mm: f64,
    /// Mass of one bolt (g).
    pub mass_g: f64,
    /// Added to each hole's diameter so the bolt drops in (mm).
    pub hole_clearance_mm: f64,
    /// Wood kept between neighbouring holes and around each hole (mm).
    pub rib_mm: f64,
}

impl BoltType {
    /// Overall length, head included (mm): the d_z of paper Sec. 8.1.
    pub fn overall_length_mm(&self) -> f64 {
        self.length_mm + self.head_height_mm
    }
    /// Diameter of the hole for the head (mm).
    pub fn head_hole_mm(&self) -> f64 {
        self.head_across_corners_mm + self.hole_clearance_mm
    }
    /// Diameter of the hole for the shank (mm).
    pub fn shank_hole_mm(&self) -> f64 {
        self.shank_diameter_mm + self.hole_clearance_mm
    }
    /// Grid pitch of bolt positions (mm): the head hole plus a rib on each side.
    pub fn pitch_mm(&self) -> f64 {
        self.head_hole_mm() + 2.0 * self.rib_mm
    }
}

/// A material cast into a pocket inside the object (paper Sec. 8.2).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CastMaterial {
    /// Name used on the command line (`--cast`).
    pub name: String,
    /// One-line human description.
    #[serde(default)]
    pub description: String,
    /// Density as poured and set (g/cm3).
    pub density_g_cm3: f64,
}

/// The material profiles: the built-in set plus `--profiles DIR` or `BUOYANT_PROFILES`.
pub type Catalog = crate::catalog::Catalog<Profile>;

impl Entry for Profile {
    const WHAT: &'static str = "profile";
    const ENV_DIR: &'static str = "BUOYANT_PROFILES";
    const BUILTIN: &'static [(&'static str, &'static str)] = BUILTIN;

    fn name(&self) -> &str {
        Profile::name(self)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        validate(path, self)
    }
}

impl Catalog {
    /// The profile called `name` when `pick` accepts its kind, else an error saying it is a
    /// profile of another kind than `what`.
    fn of_kind<T>(
        &self,
        name: &str,
        what: &str,
        pick: impl FnOnce(Profile) -> std::result::Result<T, Profile>,
    ) -> Result<T> {
        pick(self.get(name)?).map_err(|other| {
            Error::Invalid(format!(
                "profile '{name}' is a {} profile, not {what}",
                kind_name(&other)
            ))
        })
    }

    /// The sheet material called `name`.
    pub fn sheet(&self, name: &str) -> Result<SheetMaterial> {
        self.of_kind(name, "a sheet material", |p| match p {
            Profile::Sheet(s) => Ok(s),
            other => Err(other),
        })
    }

    /// The printing material called `name`.
    pub fn print(&self, name: &str) -> Result<PrintMaterial> {
        self.of_kind(name, "a printing material", |p| match p {
            Profile::Print(p) => Ok(p),
            other => Err(other),
        })
    }

    /// The bolt type called `name`.
    pub fn bolt(&self, name: &str) -> Result<BoltType> {
        self.of_kind(name, "a bolt type", |p| match p {
            Profile::Bolt(b) => Ok(b),
            other => Err(other),
        })
    }

    /// The casting material called `name`.
    pub fn cast(&self, name: &str) -> Result<CastMaterial> {
        self.of_kind(name, "a casting material", |p| match p {
            Profile::Cast(c) => Ok(c),
            other => Err(other),
        })
    }

    /// The fluid called `name`.
    pub fn fluid(&self, name: &str) -> Result<Fluid> {
        self.of_kind(name, "a fluid", |p| match p {
            Profile::Fluid(f) => Ok(f),
            other => Err(other),
        })
    }
}

fn kind_name(p: &Profile) -> &'static str {
    match p {
        Profile::Sheet(_) => "sheet",
        Profile::Fluid(_) => "fluid",
        Profile::Print(_) => "print",
        Profile::Bolt(_) => "bolt",
        Profile::Cast(_) => "cast",
    }
}

fn validate(path: &Path, p: &Profile) -> Result<()> {
    let bad = |key: &str, why: &str| {
        Err(Error::Invalid(format!(
            "{}: key '{key}' {why}",
            path.display()
        )))
    };
    match p {
        Profile::Sheet(s) => {
            if !(s.thickness_mm > 0.0 && s.thickness_mm.is_finite()) {
                return bad("thickness_mm", "must be a positive number of millimetres");
            }
            if !(s.density_g_cm3 > 0.0 && s.density_g_cm3.is_finite()) {
                return bad("density_g_cm3", "must be a positive density in g/cm3");
            }
            if !(s.density_std_g_cm3 >= 0.0) {
                return bad("density_std_g_cm3", "must be zero or positive");
            }
            if !(s.sheet.width_mm > 0.0 && s.sheet.height_mm > 0.0) {
                return bad("sheet", "needs positive width_mm and height_mm");
            }
            if !(s.sheet.margin_mm >= 0.0)
                || 2.0 * s.sheet.margin_mm >= s.sheet.width_mm.min(s.sheet.height_mm)
            {
                return bad(
                    "sheet.margin_mm",
                    "must be >= 0 and leave room on the sheet",
                );
            }
            for (class, l) in &s.laser {
                for (op, pass) in [("cut", l.cut), ("score", l.score), ("engrave", l.engrave)] {
                    if !(pass.speed_mm_min > 0.0) {
                        return bad(&format!("laser.{class}.{op}.speed_mm_min"), "must be > 0");
                    }
                    if !(0.0..=100.0).contains(&pass.power_pct) {
                        return bad(&format!("laser.{class}.{op}.power_pct"), "must be 0..100");
                    }
                    if pass.passes == 0 {
                        return bad(&format!("laser.{class}.{op}.passes"), "must be >= 1");
                    }
                }
            }
        }
        Profile::Fluid(f) => {
            if !(f.density_g_cm3 > 0.0 && f.density_g_cm3.is_finite()) {
                return bad("density_g_cm3", "must be a positive density in g/cm3");
            }
        }
        Profile::Print(p) => {
            if !(p.density_g_cm3 > 0.0 && p.density_g_cm3.is_finite()) {
                return bad("density_g_cm3", "must be a positive density in g/cm3");
            }
        }
        Profile::Cast(c) => {
            if !(c.density_g_cm3 > 0.0 && c.density_g_cm3.is_finite()) {
                return bad("density_g_cm3", "must be a positive density in g/cm3");
            }
        }
        Profile::Bolt(b) => {
            for (key, v) in [
                ("shank_diameter_mm", b.shank_diameter_mm),
                ("length_mm", b.length_mm),
                ("head_across_corners_mm", b.head_across_corners_mm),
                ("head_height_mm", b.head_height_mm),
                ("mass_g", b.mass_g),
            ] {
                if !(v > 0.0 && v.is_finite()) {
                    return bad(key, "must be a positive number");
                }
            }
            for (key, v) in [
                ("hole_clearance_mm", b.hole_clearance_mm),
                ("rib_mm", b.rib_mm),
            ] {
                if !(v >= 0.0 && v.is_finite()) {
                    return bad(key, "must be zero or a positive number of millimetres");
                }
            }
            if b.head_across_corners_mm < b.shank_diameter_mm {
                return bad(
                    "head_across_corners_mm",
                    "must be at least the shank diameter",
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_parse() {
        let c = Catalog::builtin();
        let ply = c.sheet("plywood-3mm").unwrap();
        assert_eq!(ply.thickness_mm, 3.175);
        assert_eq!(ply.density_g_cm3, 0.63);
        assert_eq!(ply.density_std_g_cm3, 0.0089);
        assert_eq!(c.fluid("water").unwrap().density_g_cm3, 1.0);
        assert_eq!(c.fluid("seawater").unwrap().density_g_cm3, 1.025);
        assert_eq!(c.print("photopolymer").unwrap().density_g_cm3, 1.185);
        assert_eq!(c.print("pla").unwrap().density_g_cm3, 1.24);
        assert_eq!(c.print("petg").unwrap().density_g_cm3, 1.27);
    }

    #[test]
    fn unknown_key_is_rejected_with_file_name() {
        let text = "name: x\nkind: fluid\ndensity_g_cm3: 1\ncolour: blue\n";
        let e = crate::catalog::parse::<Profile>(Path::new("x.yaml"), text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.yaml") && e.contains("colour"), "{e}");
    }

    #[test]
    fn bad_value_names_the_key() {
        let text = "name: x\nkind: fluid\ndensity_g_cm3: -1\n";
        let e = crate::catalog::parse::<Profile>(Path::new("x.yaml"), text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("density_g_cm3"), "{e}");
    }

    #[test]
    fn wrong_kind_and_missing_name() {
        let c = Catalog::builtin();
        assert!(
            c.sheet("water")
                .unwrap_err()
                .to_string()
                .contains("not a sheet")
        );
        assert!(
            c.get("nope")
                .unwrap_err()
                .to_string()
                .contains("plywood-3mm")
        );
    }
}
