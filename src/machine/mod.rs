//! The machine wing: from the job to the laser.
//!
//! In: a [`crate::layout::job::Job`] and a [`Machine`] profile. Out: G-code per sheet ([`gcode`],
//! its running time from the planner model in [`motion`], its wire load checked by [`budget`]) and
//! the bytes streamed to a controller ([`stream`]) over a [`port::Port`]: a real serial port or the
//! simulated GRBL ([`grbl_sim`]) that dry runs and the tests share.
//!
//! This file owns the machine profiles (`machines/*.yaml`, one per laser cutter): bed, origin,
//! power scale, feeds, kerf and air assist. The shipped profiles are compiled into the binary; a
//! folder named by `BUOYANT_MACHINES` (or `--machines`) is searched first, so users can add or
//! override machines by name ([`MachineCatalog`]).

pub mod budget;
pub mod gcode;
pub mod grbl_sim;
pub mod motion;
pub mod port;
pub mod stream;
pub mod wire;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::catalog::Entry;
use crate::layout::job::{Operation, Sheet};
use crate::profiles::{LaserSettings, SheetMaterial};
use crate::{Error, Result};

/// The machine profiles shipped in `machines/`, as (file name, text).
const BUILTIN: &[(&str, &str)] = &[
    (
        "generic-grbl-diode.yaml",
        include_str!("../../machines/generic-grbl-diode.yaml"),
    ),
    (
        "k40-grbl.yaml",
        include_str!("../../machines/k40-grbl.yaml"),
    ),
    (
        "ortur-lm2.yaml",
        include_str!("../../machines/ortur-lm2.yaml"),
    ),
    (
        "sculpfun-s30-ultra.yaml",
        include_str!("../../machines/sculpfun-s30-ultra.yaml"),
    ),
];

/// The only controller firmware buoyant drives.
pub const CONTROLLER_GRBL_1_1: &str = "grbl-1.1";

/// Laser source type; selects the material's `laser.<class>` settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MachineClass {
    /// Blue diode laser module.
    Diode,
    /// CO2 tube laser.
    Co2,
}

impl MachineClass {
    /// The key used in material profiles (`diode`, `co2`).
    pub fn key(self) -> &'static str {
        match self {
            MachineClass::Diode => "diode",
            MachineClass::Co2 => "co2",
        }
    }
}

/// The bed corner where the machine's X0 Y0 lies (seen from above, y away from the operator).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OriginCorner {
    /// Front left: the bed spans x in [0, w], y in [0, h].
    LowerLeft,
    /// Back left: x in [0, w], y in [-h, 0].
    UpperLeft,
    /// Front right: x in [-w, 0], y in [0, h].
    LowerRight,
    /// Back right: x in [-w, 0], y in [-h, 0].
    UpperRight,
}

/// Laser power mode of GRBL's laser mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PowerMode {
    /// Dynamic power (scaled with speed, off when stopped): the safe default.
    #[default]
    M4,
    /// Constant power: stays on when motion stops.
    M3,
}

impl PowerMode {
    /// The M word that selects this mode.
    pub fn word(self) -> &'static str {
        match self {
            PowerMode::M4 => "M4",
            PowerMode::M3 => "M3",
        }
    }
}

/// Usable bed area (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bed {
    /// Travel along X (mm).
    pub width_mm: f64,
    /// Travel along Y (mm).
    pub height_mm: f64,
}

/// Commands that switch air assist on and off (e.g. `M8` / `M9`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirAssist {
    /// Command switching air on.
    pub on: String,
    /// Command switching air off.
    pub off: String,
}

/// One laser cutter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Machine {
    /// Name used with `--machine`.
    pub name: String,
    /// One-line human description.
    #[serde(default)]
    pub description: String,
    /// Controller firmware; only `grbl-1.1` is supported.
    pub controller: String,
    /// Laser class, selecting the material settings.
    pub class: MachineClass,
    /// Usable bed (mm).
    pub bed: Bed,
    /// Where X0 Y0 is.
    pub origin: OriginCorner,
    /// Serial speed (baud).
    pub baud: u32,
    /// GRBL's serial receive buffer (bytes), used when the board does not report it in `[OPT:...]`.
    pub rx_buffer_bytes: usize,
    /// Spindle/laser maximum S value, GRBL's `$30`.
    pub s_max: f64,
    /// Whether GRBL's laser mode (`$32=1`) must be on before cutting.
    pub laser_mode_required: bool,
    /// Power mode used for cutting (M4 dynamic by default).
    #[serde(default)]
    pub power_mode: PowerMode,
    /// Maximum feed (mm/min), GRBL's `$110`/`$111`.
    pub max_feed_mm_min: f64,
    /// Acceleration (mm/s2), GRBL's `$120`/`$121`.
    pub acceleration_mm_s2: f64,
    /// Air assist commands, if the machine has air assist.
    #[serde(default)]
    pub air_assist: Option<AirAssist>,
    /// Width of the cut (mm); the layout stage offsets paths by half of it.
    pub kerf_mm: f64,
    /// Whether the controller applies kerf compensation itself (then the layout must not).
    #[serde(default)]
    pub compensates_kerf: bool,
    /// Feed of G0 travel (mm/min): GRBL runs G0 at its maximum rate, so this should match `$110`.
    pub travel_feed_mm_min: f64,
}

impl Machine {
    /// Bounding box `[min_x, min_y, max_x, max_y]` (mm, machine coordinates) of every path of a
    /// job sheet as placed on this bed; `None` when the sheet has no paths.
    pub fn sheet_bbox_mm(&self, sheet: &Sheet) -> Option<[f64; 4]> {
        let off = self.sheet_offset_mm(sheet.width_mm, sheet.height_mm);
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for part in &sheet.parts {
            for op in Operation::ORDER {
                for pl in part.paths(op) {
                    for p in &pl.points {
                        let q = [p[0] + off[0], p[1] + off[1]];
                        b = [
                            b[0].min(q[0]),
                            b[1].min(q[1]),
                            b[2].max(q[0]),
                            b[3].max(q[1]),
                        ];
                    }
                }
            }
        }
        b[0].is_finite().then_some(b)
    }

    /// Bed bounds in machine coordinates `[min_x, min_y, max_x, max_y]` (mm), from the origin corner.
    pub fn bed_bounds_mm(&self) -> [f64; 4] {
        let (w, h) = (self.bed.width_mm, self.bed.height_mm);
        match self.origin {
            OriginCorner::LowerLeft => [0.0, 0.0, w, h],
            OriginCorner::UpperLeft => [0.0, -h, w, 0.0],
            OriginCorner::LowerRight => [-w, 0.0, 0.0, h],
            OriginCorner::UpperRight => [-w, -h, 0.0, 0.0],
        }
    }

    /// Offset (mm) added to sheet-frame points to get machine coordinates: the sheet's corner is
    /// placed in the bed's origin corner.
    pub fn sheet_offset_mm(&self, sheet_width_mm: f64, sheet_height_mm: f64) -> [f64; 2] {
        match self.origin {
            OriginCorner::LowerLeft => [0.0, 0.0],
            OriginCorner::UpperLeft => [0.0, -sheet_height_mm],
            OriginCorner::LowerRight => [-sheet_width_mm, 0.0],
            OriginCorner::UpperRight => [-sheet_width_mm, -sheet_height_mm],
        }
    }

    /// The material's laser settings for this machine's class, or an error naming what is missing.
    pub fn laser_settings(&self, material: &SheetMaterial) -> Result<LaserSettings> {
        material
            .laser
            .get(self.class.key())
            .copied()
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "material '{}' has no laser settings for class '{}' (machine '{}'); add \
                     `laser.{}` to its profile",
                    material.name,
                    self.class.key(),
                    self.name,
                    self.class.key()
                ))
            })
    }

    /// Check every value; errors name `path` and the key.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad = |key: &str, why: &str| {
            Err(Error::Invalid(format!(
                "{}: key '{key}' {why}",
                path.display()
            )))
        };
        let pos = |v: f64| v > 0.0 && v.is_finite();
        if self.name.trim().is_empty() {
            return bad("name", "must not be empty");
        }
        if self.controller != CONTROLLER_GRBL_1_1 {
            return bad(
                "controller",
                "must be 'grbl-1.1' (the only controller supported)",
            );
        }
        if !pos(self.bed.width_mm) {
            return bad("bed.width_mm", "must be a positive number of millimetres");
        }
        if !pos(self.bed.height_mm) {
            return bad("bed.height_mm", "must be a positive number of millimetres");
        }
        if self.baud == 0 {
            return bad("baud", "must be a positive baud rate such as 115200");
        }
        if !(16..=65536).contains(&self.rx_buffer_bytes) {
            return bad(
                "rx_buffer_bytes",
                "must be 16..65536 (GRBL on an Uno has 128)",
            );
        }
        if !pos(self.s_max) {
            return bad(
                "s_max",
                "must be a positive S value (GRBL's $30, often 1000)",
            );
        }
        if !pos(self.max_feed_mm_min) {
            return bad("max_feed_mm_min", "must be a positive feed in mm/min");
        }
        if !pos(self.acceleration_mm_s2) {
            return bad(
                "acceleration_mm_s2",
                "must be a positive acceleration in mm/s2",
            );
        }
        if !pos(self.travel_feed_mm_min) || self.travel_feed_mm_min > self.max_feed_mm_min {
            return bad(
                "travel_feed_mm_min",
                "must be positive and at most max_feed_mm_min",
            );
        }
        if !(self.kerf_mm >= 0.0 && self.kerf_mm < 5.0) {
            return bad("kerf_mm", "must be 0 <= kerf < 5 mm");
        }
        if let Some(a) = &self.air_assist {
            for (key, cmd) in [("air_assist.on", &a.on), ("air_assist.off", &a.off)] {
                let c = cmd.trim();
                if c.is_empty() || c.starts_with('$') || c.contains('\n') || c.len() > 40 {
                    return bad(
                        key,
                        "must be one short G-code line such as M8 (no $ settings)",
                    );
                }
            }
        }
        Ok(())
    }
}

/// The machine profiles: the built-in set plus `--machines DIR` or `BUOYANT_MACHINES`.
pub type MachineCatalog = crate::catalog::Catalog<Machine>;

impl Entry for Machine {
    const WHAT: &'static str = "machine profile";
    const ENV_DIR: &'static str = "BUOYANT_MACHINES";
    const BUILTIN: &'static [(&'static str, &'static str)] = BUILTIN;

    fn name(&self) -> &str {
        &self.name
    }

    fn validate(&self, path: &Path) -> Result<()> {
        Machine::validate(self, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profiles::Catalog;

    #[test]
    fn builtins_parse_and_have_material_settings() {
        let all = MachineCatalog::builtin().all().unwrap();
        let names: Vec<&str> = all.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "generic-grbl-diode",
                "k40-grbl",
                "ortur-lm2",
                "sculpfun-s30-ultra"
            ]
        );
        let ply = Catalog::new(None).sheet("plywood-3mm").unwrap();
        for m in &all {
            let l = m.laser_settings(&ply).unwrap();
            assert!(l.cut.passes >= 1, "{}", m.name);
        }
        let k40 = MachineCatalog::builtin().get("k40-grbl").unwrap();
        assert_eq!(k40.class, MachineClass::Co2);
        assert_eq!(k40.bed_bounds_mm(), [0.0, -200.0, 300.0, 0.0]);
        assert_eq!(k40.sheet_offset_mm(100.0, 50.0), [0.0, -50.0]);
    }

    #[test]
    fn unknown_key_names_file_and_key() {
        let text =
            include_str!("../../machines/generic-grbl-diode.yaml").to_string() + "turbo: 1\n";
        let e = crate::catalog::parse::<Machine>(Path::new("m.yaml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.yaml") && e.contains("turbo"), "{e}");
    }

    #[test]
    fn bad_value_names_key() {
        let text = include_str!("../../machines/generic-grbl-diode.yaml")
            .replace("s_max: 1000", "s_max: -5");
        let e = crate::catalog::parse::<Machine>(Path::new("m.yaml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.yaml") && e.contains("'s_max'"), "{e}");
        let text = include_str!("../../machines/generic-grbl-diode.yaml")
            .replace("controller: grbl-1.1", "controller: marlin");
        let e = crate::catalog::parse::<Machine>(Path::new("m.yaml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("'controller'"), "{e}");
    }

    #[test]
    fn user_folder_overrides_and_missing_name_lists_known() {
        let d = tempfile::tempdir().unwrap();
        let text =
            include_str!("../../machines/k40-grbl.yaml").replace("s_max: 1000", "s_max: 255");
        std::fs::write(d.path().join("mine.yaml"), text).unwrap();
        let c = MachineCatalog::new(Some(d.path().to_path_buf()));
        assert_eq!(c.get("k40-grbl").unwrap().s_max, 255.0);
        let e = c.get("nope").unwrap_err().to_string();
        assert!(e.contains("ortur-lm2"), "{e}");
    }
}
