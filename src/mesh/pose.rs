//! The floating pose: orientation, size and waterline of a mesh, giving the posed frame.
//!
//! The posed frame is the world frame every later stage works in: z up (against gravity), the
//! model rotated into the requested orientation, then translated so its lowest point is at z = 0
//! (x and y are kept), in millimetres. The waterline is the plane z = h of that frame.

use std::path::Path;
use std::str::FromStr;

use crate::mesh::{Mesh, bounds_of};
use crate::{Error, Result};

/// How to turn the model before floating it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Orientation {
    /// As in the file (its +z points up).
    #[default]
    AsIs,
    /// This model-frame direction must point up (the smallest rotation that does it).
    Up([f64; 3]),
    /// Rotations in degrees about x, then y, then z (fixed axes).
    RotateDeg([f64; 3]),
}

/// Size and orientation requested for the model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoseSpec {
    /// Orientation.
    pub orientation: Orientation,
    /// Uniform scale applied to the model (after unit conversion); `None` = 1.
    pub scale: Option<f64>,
    /// Scale the posed model so its height is this (mm); overrides `scale`.
    pub height_mm: Option<f64>,
}

/// A mesh in the posed frame (see the module doc), with the transform that put it there.
#[derive(Debug, Clone)]
pub struct PosedMesh {
    mesh: Mesh,
    rotation: [[f64; 3]; 3],
    scale: f64,
    height_mm: f64,
}

impl PosedMesh {
    /// The posed mesh (mm, lowest point at z = 0).
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }
    /// Rotation from the model frame to the posed frame (row-major).
    pub fn rotation(&self) -> [[f64; 3]; 3] {
        self.rotation
    }
    /// Uniform scale applied after unit conversion.
    pub fn scale(&self) -> f64 {
        self.scale
    }
    /// Height of the posed model (mm).
    pub fn height_mm(&self) -> f64 {
        self.height_mm
    }
    /// Consume into the mesh.
    pub fn into_mesh(self) -> Mesh {
        self.mesh
    }
}

/// Rotate, scale and place `mesh` as `spec` asks.
pub fn pose(mesh: &Mesh, spec: &PoseSpec) -> Result<PosedMesh> {
    pose_from(mesh, spec, None)
}

/// [`pose`] for a mesh read from `path`: errors caused by the model's own geometry (flat, or too
/// big or small as given) name the file.
pub fn pose_file(mesh: &Mesh, spec: &PoseSpec, path: &Path) -> Result<PosedMesh> {
    pose_from(mesh, spec, Some(path))
}

fn pose_from(mesh: &Mesh, spec: &PoseSpec, path: Option<&Path>) -> Result<PosedMesh> {
    let geometry_error = |m: String| match path {
        Some(p) => Error::mesh(p, m),
        None => Error::Invalid(m),
    };
    let rot = match spec.orientation {
        Orientation::AsIs => IDENTITY,
        Orientation::Up(u) => rotation_to_up(u)?,
        Orientation::RotateDeg(r) => {
            if r.iter().any(|x| !x.is_finite()) {
                return Err(Error::Invalid(
                    "--rotate needs three finite angles in degrees".into(),
                ));
            }
            let [rx, ry, rz] = r.map(f64::to_radians);
            mat_mul(rot_z(rz), mat_mul(rot_y(ry), rot_x(rx)))
        }
    };
    let mut scale = spec.scale.unwrap_or(1.0);
    if !(scale > 0.0 && scale.is_finite()) {
        return Err(Error::Invalid(format!(
            "--scale {scale} must be a positive number"
        )));
    }
    let rotated: Vec<[f64; 3]> = mesh.vertices().iter().map(|&p| apply(rot, p)).collect();
    let (lo, hi) = bounds_of(&rotated);
    let raw_height = hi[2] - lo[2];
    if !(raw_height > 0.0) {
        return Err(geometry_error(
            "the model is flat in the posed orientation (zero height)".into(),
        ));
    }
    if let Some(h) = spec.height_mm {
        if !(h > 0.0 && h.is_finite()) {
            return Err(Error::Invalid(format!(
                "--height {h} must be a positive length in mm"
            )));
        }
        scale = h / raw_height;
    }
    check_size(
        spec,
        (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max) * scale,
    )
    .map_err(|e| match (spec.height_mm, spec.scale) {
        (None, None) => geometry_error(e.to_string()),
        _ => e,
    })?;
    let posed = mesh.map_vertices(|p| {
        let q = apply(rot, p);
        [q[0] * scale, q[1] * scale, (q[2] - lo[2]) * scale]
    });
    Ok(PosedMesh {
        mesh: posed,
        rotation: rot,
        scale,
        height_mm: raw_height * scale,
    })
}

/// Smallest posed model size handled (mm): below it areas and fourth moments underflow into noise.
pub const MIN_SIZE_MM: f64 = 1e-3;

/// Largest posed model size handled (mm), 1 km: beyond it the moments lose every useful digit.
pub const MAX_SIZE_MM: f64 = 1e6;

/// Refuse a posed model whose largest extent (mm) is outside what the physics handles.
fn check_size(spec: &PoseSpec, extent_mm: f64) -> Result<()> {
    if (MIN_SIZE_MM..=MAX_SIZE_MM).contains(&extent_mm) {
        return Ok(());
    }
    let cause = match (spec.height_mm, spec.scale) {
        (Some(h), _) => format!("--height {h:?}"),
        (None, Some(s)) => format!("--scale {s:?}"),
        (None, None) => "the file's size in --units".to_string(),
    };
    Err(Error::Invalid(format!(
        "{cause} makes the posed model {extent_mm:?} mm across; buoyant handles models from \
         {MIN_SIZE_MM} mm to {MAX_SIZE_MM:e} mm (1 km): give --height in mm, --scale or --units for a size in that range"
    )))
}

/// A waterline as the user gives it: a height above the lowest point, or a fraction of the
/// posed height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Waterline {
    /// Height above the lowest point (mm).
    Mm(f64),
    /// Fraction (0..) of the posed height.
    Fraction(f64),
}

impl Waterline {
    /// The waterline height above the lowest point (mm) for a model of `height_mm`.
    pub fn resolve_mm(self, height_mm: f64) -> f64 {
        match self {
            Waterline::Mm(h) => h,
            Waterline::Fraction(f) => f * height_mm,
        }
    }
}

impl FromStr for Waterline {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        let bad = || {
            Error::Invalid(format!(
                "--waterline '{s}' is not a height: give millimetres above the lowest point ('35' or \
                 '35mm') or a percentage of the posed height ('40%')"
            ))
        };
        let (num, pct) = if let Some(n) = t.strip_suffix('%') {
            (n, true)
        } else if let Some(n) = t.strip_suffix("mm") {
            (n, false)
        } else {
            (t, false)
        };
        let v: f64 = num.trim().parse().map_err(|_| bad())?;
        if !(v > 0.0 && v.is_finite()) {
            return Err(Error::Invalid(format!(
                "--waterline '{s}' must be above the lowest point (greater than zero)"
            )));
        }
        Ok(if pct {
            Waterline::Fraction(v / 100.0)
        } else {
            Waterline::Mm(v)
        })
    }
}

/// Parse "X,Y,Z" into three finite numbers; `what` names the flag in the error.
pub fn parse_vec3(s: &str, what: &str) -> Result<[f64; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let bad = || {
        Error::Invalid(format!(
            "{what} '{s}' needs three comma-separated numbers, e.g. 0,0,1"
        ))
    };
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut v = [0.0f64; 3];
    for (k, p) in parts.iter().enumerate() {
        v[k] = p.parse().map_err(|_| bad())?;
        if !v[k].is_finite() {
            return Err(bad());
        }
    }
    Ok(v)
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The smallest rotation taking direction `u` to +z.
fn rotation_to_up(u: [f64; 3]) -> Result<[[f64; 3]; 3]> {
    let l = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    if !(l > 0.0 && l.is_finite()) {
        return Err(Error::Invalid(
            "--up needs a non-zero direction, e.g. 0,1,0".into(),
        ));
    }
    let a = [u[0] / l, u[1] / l, u[2] / l];
    let c = a[2]; // cos of the angle to +z
    if c > 1.0 - 1e-15 {
        return Ok(IDENTITY);
    }
    if c < -1.0 + 1e-15 {
        // Upside down: half a turn about x.
        return Ok([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]);
    }
    // Rodrigues about k = a x z.
    let k = [a[1], -a[0], 0.0];
    let s = (k[0] * k[0] + k[1] * k[1]).sqrt();
    let k = [k[0] / s, k[1] / s, 0.0];
    let kx = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
    let kx2 = mat_mul(kx, kx);
    let mut r = IDENTITY;
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] += s * kx[i][j] + (1.0 - c) * kx2[i][j];
        }
    }
    Ok(r)
}

fn rot_x(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}
fn rot_y(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}
fn rot_z(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

pub(crate) fn mat_mul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

pub(crate) fn apply(m: [[f64; 3]; 3], p: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2],
        m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2],
        m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12)
    }

    #[test]
    fn up_maps_direction_to_z() {
        for u in [
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 2.0, -3.0],
            [0.0, 0.0, -1.0],
            [0.0, 0.0, 2.0],
        ] {
            let r = rotation_to_up(u).unwrap();
            let l = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            assert!(
                close(apply(r, [u[0] / l, u[1] / l, u[2] / l]), [0.0, 0.0, 1.0]),
                "{u:?}"
            );
        }
        assert!(rotation_to_up([0.0; 3]).is_err());
    }

    #[test]
    fn rotate_applies_x_then_y_then_z() {
        // 90 about x takes +y to +z; then 90 about z leaves +z.
        let r = mat_mul(
            rot_z(90f64.to_radians()),
            mat_mul(rot_y(0.0), rot_x(90f64.to_radians())),
        );
        assert!(close(apply(r, [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]));
        // +x goes to +y under the z turn.
        assert!(close(apply(r, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
    }

    #[test]
    fn waterline_forms() {
        assert_eq!("35".parse::<Waterline>().unwrap(), Waterline::Mm(35.0));
        assert_eq!("35mm".parse::<Waterline>().unwrap(), Waterline::Mm(35.0));
        assert_eq!(
            "40%".parse::<Waterline>().unwrap(),
            Waterline::Fraction(0.4)
        );
        assert_eq!(Waterline::Fraction(0.4).resolve_mm(50.0), 20.0);
        assert!("abc".parse::<Waterline>().is_err());
        assert!("-3".parse::<Waterline>().is_err());
        assert!("0%".parse::<Waterline>().is_err());
    }

    #[test]
    fn vec3_parse() {
        assert_eq!(parse_vec3("0, 1,0", "--up").unwrap(), [0.0, 1.0, 0.0]);
        assert!(
            parse_vec3("0,1", "--up")
                .unwrap_err()
                .to_string()
                .contains("--up")
        );
        assert!(parse_vec3("a,b,c", "--up").is_err());
    }
}
