//! The JSON bodies the page sends, checked into the library's option types.
//!
//! One body type serves every endpoint (each reads the keys it needs); unknown keys are refused,
//! so a request cannot slip in a path (`{"mesh": "/etc/passwd"}`) that some later version might
//! open. Every check says which key is wrong and what a good value looks like.

use serde::Deserialize;

use crate::design::load::LoadKind;
use crate::mesh::pose::{Orientation, PoseSpec, Waterline};
use crate::{Error, Result};

/// Default nesting time budget of the page's Make (s): shorter than the CLI's 20 s, for a quick
/// look; `time_budget_s` asks for more.
pub const DEFAULT_TIME_BUDGET_S: f64 = 5.0;

/// A request body: pose, waterline, fluid, and for design, make and send their own keys.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Model-frame direction that must point up (`--up`).
    pub up: Option<[f64; 3]>,
    /// Rotation in degrees about x, then y, then z (`--rotate`).
    pub rotate: Option<[f64; 3]>,
    /// Posed height (mm) (`--height`).
    pub height_mm: Option<f64>,
    /// Uniform scale (`--scale`).
    pub scale: Option<f64>,
    /// Waterline as a percentage of the posed height (`--waterline P%`).
    pub waterline_pct: Option<f64>,
    /// Waterline above the lowest point (mm) (`--waterline N`).
    pub waterline_mm: Option<f64>,
    /// Fluid density (g/cm3) (`--fluid-density`); fresh water when absent.
    pub fluid_density_g_cm3: Option<f64>,
    /// Uniform solid density (g/cm3) for analyze (`--density`).
    pub density_g_cm3: Option<f64>,
    /// Dense loading of a design: none, bolts, cast or auto (`--load`).
    pub load: Option<LoadKind>,
    /// Sheet material profile (`--material`).
    pub material: Option<String>,
    /// Machine profile of make and send (`--machine`).
    pub machine: Option<String>,
    /// Nesting time budget of make (s) (`--time-budget`).
    pub time_budget_s: Option<f64>,
    /// Sheet to send, from 1 (send).
    pub sheet: Option<usize>,
    /// Simulator speed-up of send (wall clock x this).
    pub speedup: Option<f64>,
    /// Waterlines of an explore sweep (% of the height); explore's default when absent.
    pub waterlines_pct: Option<Vec<f64>>,
    /// Up-directions to rank (`explore --orientations N`).
    pub orientations: Option<usize>,
}

/// An HTTP error: status and the message shown on the page.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ApiError {
    /// HTTP status (4xx for the client's mistakes, 5xx for ours).
    pub status: u16,
    /// What was wrong and how to fix it.
    pub message: String,
}

impl ApiError {
    /// A 400 Bad Request with `message`.
    pub fn bad(message: impl Into<String>) -> Self {
        ApiError {
            status: 400,
            message: message.into(),
        }
    }
    /// An error of status `status`.
    pub fn new(status: u16, message: impl Into<String>) -> Self {
        ApiError {
            status,
            message: message.into(),
        }
    }
}

impl From<Error> for ApiError {
    /// The library's errors are about the request's values or the mesh: 422 for a request that
    /// is well formed but cannot be met, 400 for a bad value, 500 for a file the server wrote.
    fn from(e: Error) -> Self {
        let status = match &e {
            Error::Infeasible(_) => 422,
            Error::Invalid(_) | Error::Mesh { .. } => 400,
            Error::Io { .. } | Error::Port { .. } | Error::Stream(_) | Error::Internal { .. } => {
                500
            }
            Error::Cancelled(_) => 409,
        };
        ApiError::new(status, e.to_string())
    }
}

/// A value as JSON (a failure is the server's bug: 500).
pub fn to_json<T: serde::Serialize>(v: &T) -> std::result::Result<serde_json::Value, ApiError> {
    serde_json::to_value(v).map_err(|e| ApiError::new(500, e.to_string()))
}

/// Parse a request body; an empty body is an empty object.
pub fn parse(bytes: &[u8]) -> std::result::Result<Body, ApiError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Ok(Body::default());
    }
    serde_json::from_slice(bytes).map_err(|e| {
        ApiError::bad(format!(
            "the request body is not the JSON this endpoint takes: {e}; send an object such as \
             {{\"up\": [0, 0, 1], \"height_mm\": 100, \"waterline_pct\": 40}} (numbers as JSON \
             numbers, no NaN)"
        ))
    })
}

/// A positive finite number under `key`, or an error naming it and its unit.
fn positive(v: f64, key: &str, unit: &str) -> Result<f64> {
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(Error::Invalid(format!(
            "{key} {v} must be a positive number ({unit})"
        )))
    }
}

impl Body {
    /// Orientation and size, as `--up` / `--rotate` and `--height` / `--scale` give them.
    pub fn pose(&self) -> Result<PoseSpec> {
        let orientation = match (self.up, self.rotate) {
            (Some(_), Some(_)) => {
                return Err(Error::Invalid(
                    "give up or rotate, not both (like --up and --rotate)".into(),
                ));
            }
            (Some(u), None) => {
                if u.iter().all(|x| *x == 0.0) {
                    return Err(Error::Invalid(
                        "up [0, 0, 0] has no direction: give the model-frame direction that \
                         must point up, e.g. [0, 0, 1]"
                            .into(),
                    ));
                }
                Orientation::Up(u)
            }
            (None, Some(r)) => Orientation::RotateDeg(r),
            (None, None) => Orientation::AsIs,
        };
        if self.height_mm.is_some() && self.scale.is_some() {
            return Err(Error::Invalid(
                "give height_mm or scale, not both (like --height and --scale)".into(),
            ));
        }
        Ok(PoseSpec {
            orientation,
            scale: self
                .scale
                .map(|s| positive(s, "scale", "a factor"))
                .transpose()?,
            height_mm: self
                .height_mm
                .map(|h| positive(h, "height_mm", "mm"))
                .transpose()?,
        })
    }

    /// The waterline, if one is given: a percentage in (0, 100] or a height in mm.
    pub fn waterline(&self) -> Result<Option<Waterline>> {
        match (self.waterline_pct, self.waterline_mm) {
            (Some(_), Some(_)) => Err(Error::Invalid(
                "give waterline_pct or waterline_mm, not both".into(),
            )),
            (Some(p), None) => {
                if !(p > 0.0 && p <= 100.0) {
                    return Err(Error::Invalid(format!(
                        "waterline_pct {p} must be a percentage of the posed height above 0 and \
                         at most 100"
                    )));
                }
                Ok(Some(Waterline::Fraction(p / 100.0)))
            }
            (None, Some(h)) => Ok(Some(Waterline::Mm(positive(
                h,
                "waterline_mm",
                "mm above the lowest point",
            )?))),
            (None, None) => Ok(None),
        }
    }

    /// The waterline, which this endpoint needs.
    pub fn required_waterline(&self) -> Result<Waterline> {
        self.waterline()?.ok_or_else(|| {
            Error::Invalid("give waterline_pct (e.g. 40) or waterline_mm (e.g. 35)".into())
        })
    }

    /// The fluid density (g/cm3): fresh water unless given.
    pub fn fluid_density(&self) -> Result<f64> {
        positive(
            self.fluid_density_g_cm3.unwrap_or(1.0),
            "fluid_density_g_cm3",
            "g/cm3; fresh water is 1.0",
        )
    }

    /// The solid density for analyze (g/cm3), if given.
    pub fn density(&self) -> Result<Option<f64>> {
        self.density_g_cm3
            .map(|d| positive(d, "density_g_cm3", "g/cm3; plywood is about 0.63"))
            .transpose()
    }

    /// The nesting time budget (s): `default_s` unless given; at most 10 minutes.
    pub fn time_budget_s(&self, default_s: f64) -> Result<f64> {
        let t = self.time_budget_s.unwrap_or(default_s);
        if !(0.0..=600.0).contains(&t) {
            return Err(Error::Invalid(format!(
                "time_budget_s {t} must be a number of seconds from 0 to 600"
            )));
        }
        Ok(t)
    }

    /// The simulator speed-up of send: `default` unless given; from 1 to 1000.
    pub fn speedup(&self, default: f64) -> Result<f64> {
        let s = self.speedup.unwrap_or(default);
        if !(1.0..=1000.0).contains(&s) {
            return Err(Error::Invalid(format!(
                "speedup {s} must be from 1 (real time) to 1000"
            )));
        }
        Ok(s)
    }

    /// How many up-directions to rank: `default` unless given; from 1 to 50 (each is a new
    /// slicing, about half a second on Spot).
    pub fn orientations(&self, default: usize) -> Result<usize> {
        if self.up.is_some() || self.rotate.is_some() {
            return Err(Error::Invalid(
                "the ranking tries its own up-directions: leave out up and rotate (like \
                 --orientations with --up)"
                    .into(),
            ));
        }
        let n = self.orientations.unwrap_or(default);
        if !(1..=50).contains(&n) {
            return Err(Error::Invalid(format!(
                "orientations {n} must be from 1 to 50"
            )));
        }
        Ok(n)
    }

    /// The waterlines of an explore sweep (%), each in (0, 100), if given.
    pub fn waterlines_pct(&self) -> Result<Option<Vec<f64>>> {
        let Some(w) = &self.waterlines_pct else {
            return Ok(None);
        };
        if w.is_empty() || w.len() > 200 {
            return Err(Error::Invalid(
                "waterlines_pct must list 1 to 200 percentages".into(),
            ));
        }
        if let Some(bad) = w.iter().find(|p| !(**p > 0.0 && **p < 100.0)) {
            return Err(Error::Invalid(format!(
                "waterlines_pct holds {bad}: each must be a percentage above 0 and below 100"
            )));
        }
        Ok(Some(w.clone()))
    }

    /// The flags of the CLI that reproduce this pose and waterline (`--up 1,0,0 --height 100
    /// --waterline 40%`), for the command line the page shows.
    pub fn pose_flags(&self) -> Vec<String> {
        let v3 = |v: [f64; 3]| format!("{},{},{}", num(v[0]), num(v[1]), num(v[2]));
        let mut f = Vec::new();
        if let Some(u) = self.up {
            f.push(format!("--up {}", v3(u)));
        }
        if let Some(r) = self.rotate {
            f.push(format!("--rotate {}", v3(r)));
        }
        if let Some(h) = self.height_mm {
            f.push(format!("--height {}", num(h)));
        }
        if let Some(s) = self.scale {
            f.push(format!("--scale {}", num(s)));
        }
        if let Some(p) = self.waterline_pct {
            f.push(format!("--waterline {}%", num(p)));
        }
        if let Some(h) = self.waterline_mm {
            f.push(format!("--waterline {}mm", num(h)));
        }
        if let Some(d) = self.fluid_density_g_cm3 {
            f.push(format!("--fluid-density {}", num(d)));
        }
        f
    }
}

/// A number as the shortest text that reads back to it (`40`, not `40.0`; `0.1` stays `0.1`).
pub fn num(v: f64) -> String {
    if v == v.trunc() && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

/// Quote `s` for a POSIX shell when it holds anything but safe characters.
pub fn shell_quote(s: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "-_./,:%=+@".contains(c);
    if !s.is_empty() && s.chars().all(safe) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_body_becomes_the_cli_options() {
        let b = parse(br#"{"up":[1,0,0],"height_mm":100,"waterline_pct":40}"#).unwrap();
        let p = b.pose().unwrap();
        assert_eq!(p.orientation, Orientation::Up([1.0, 0.0, 0.0]));
        assert_eq!(p.height_mm, Some(100.0));
        assert_eq!(b.waterline().unwrap(), Some(Waterline::Fraction(0.4)));
        assert_eq!(b.fluid_density().unwrap(), 1.0);
        assert_eq!(
            b.pose_flags().join(" "),
            "--up 1,0,0 --height 100 --waterline 40%"
        );
    }

    #[test]
    fn empty_body_is_the_model_as_is() {
        let b = parse(b"  ").unwrap();
        assert_eq!(b, Body::default());
        assert_eq!(b.pose().unwrap().orientation, Orientation::AsIs);
        assert!(b.waterline().unwrap().is_none());
        assert!(b.required_waterline().is_err());
    }

    #[test]
    fn unknown_keys_and_paths_are_refused() {
        let e = parse(br#"{"mesh":"/etc/passwd"}"#).unwrap_err();
        assert_eq!(e.status, 400);
        assert!(e.message.contains("unknown field `mesh`"), "{}", e.message);
    }

    #[test]
    fn bad_numbers_say_which_key() {
        for (body, want) in [
            (r#"{"height_mm": NaN}"#, "not the JSON"),
            (r#"{"height_mm": "abc"}"#, "invalid type"),
            (r#"{"up": [1, 0]}"#, "invalid length"),
        ] {
            let e = parse(body.as_bytes()).unwrap_err();
            assert!(e.message.contains(want), "{body}: {}", e.message);
        }
        let cases = [
            (r#"{"height_mm": -5}"#, "height_mm -5"),
            (r#"{"scale": 0}"#, "scale 0"),
            (r#"{"up": [0, 0, 0]}"#, "no direction"),
            (r#"{"up": [0, 0, 1], "rotate": [0, 0, 0]}"#, "not both"),
            (r#"{"height_mm": 1, "scale": 1}"#, "not both"),
        ];
        for (body, want) in cases {
            let e = parse(body.as_bytes()).unwrap().pose().unwrap_err();
            assert!(e.to_string().contains(want), "{body}: {e}");
        }
        for (body, want) in [
            (r#"{"waterline_pct": 150}"#, "at most 100"),
            (r#"{"waterline_pct": 0}"#, "above 0"),
            (r#"{"waterline_mm": -1}"#, "waterline_mm -1"),
            (r#"{"waterline_mm": 1, "waterline_pct": 1}"#, "not both"),
        ] {
            let e = parse(body.as_bytes()).unwrap().waterline().unwrap_err();
            assert!(e.to_string().contains(want), "{body}: {e}");
        }
        let b = parse(br#"{"fluid_density_g_cm3": 0, "speedup": 0.5, "time_budget_s": -1}"#);
        let b = b.unwrap();
        assert!(b.fluid_density().is_err());
        assert!(b.speedup(10.0).is_err());
        assert!(b.time_budget_s(5.0).is_err());
        let o = parse(br#"{"orientations": 0}"#).unwrap();
        assert!(
            o.orientations(8)
                .unwrap_err()
                .to_string()
                .contains("from 1 to 50")
        );
        let o = parse(br#"{"orientations": 4, "up": [1, 0, 0]}"#).unwrap();
        assert!(
            o.orientations(8)
                .unwrap_err()
                .to_string()
                .contains("leave out up")
        );
        let w = parse(br#"{"waterlines_pct": [10, 100]}"#).unwrap();
        assert!(w.waterlines_pct().unwrap_err().to_string().contains("100"));
    }

    #[test]
    fn library_errors_map_to_statuses() {
        let e: ApiError = Error::Infeasible("spot.stl: no design: too heavy".into()).into();
        assert_eq!(e.status, 422);
        // The status comes from the variant, never the text: a bad value naming "no design"
        // (a profile of that name) is still the client's mistake.
        let e: ApiError = Error::Invalid("no profile named 'no design'; known: x".into()).into();
        assert_eq!(e.status, 400);
        let e: ApiError = Error::mesh("x.stl", "not closed").into();
        assert_eq!(e.status, 400);
    }

    #[test]
    fn numbers_and_quotes_for_the_command_line() {
        assert_eq!(num(40.0), "40");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(-1.0), "-1");
        assert_eq!(shell_quote("tests/data/spot.stl"), "tests/data/spot.stl");
        assert_eq!(shell_quote("my file's.stl"), "'my file'\\''s.stl'");
    }
}
