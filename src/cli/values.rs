//! The values of numeric flags (and of text flags that hold numbers), parsed so that a negative
//! or malformed value gets buoyant's message naming the flag instead of clap's.
//!
//! clap's `allow_negative_numbers` knows `-1` and `-1.5` but not `-1e-3`, `-2E+1` or `-1K`, and
//! calls those an unexpected argument. So every such flag sets `allow_hyphen_values` (clap then
//! takes the next word whatever it starts with) and one of the parsers here, which refuse
//! non-finite floats and whole numbers out of range; the range of a float is checked where the
//! value is used (the library, or `cli` for the CLI-only flags). `main` exits 1 on these errors,
//! as on every other refused value, and first asks [`missing_value`] whether such a flag was
//! given another flag as its value.

use std::ffi::{OsStr, OsString};
use std::fmt::Display;
use std::ops::RangeInclusive;
use std::str::FromStr;
use std::sync::Arc;

use clap::builder::TypedValueParser;
use clap::error::ErrorKind;
use clap::{Arg, Command};

/// What turns the text of a flag's value (after the flag name) into its value, or says why not.
type Parse<T> = dyn Fn(&str, &str) -> Result<T, String> + Send + Sync;

/// A clap value parser for a flag that sets `allow_hyphen_values`.
#[derive(Clone)]
pub(crate) struct FlagValue<T>(Arc<Parse<T>>);

impl<T: Clone + Send + Sync + 'static> TypedValueParser for FlagValue<T> {
    type Value = T;
    fn parse_ref(&self, cmd: &Command, arg: Option<&Arg>, value: &OsStr) -> Result<T, clap::Error> {
        let flag = arg
            .and_then(Arg::get_long)
            .map_or_else(|| "the flag".to_string(), |l| format!("--{l}"));
        (self.0)(&flag, &value.to_string_lossy())
            .map_err(|why| clap::Error::raw(ErrorKind::ValueValidation, why + "\n").with_cmd(cmd))
    }
}

/// The error for a flag that takes hyphen values followed by another flag (`--scale --height 5`):
/// clap would take `--height` as the value and then stumble on `5`. `args` is the whole command
/// line, program name first.
pub(crate) fn missing_value(cmd: &Command, args: &[OsString]) -> Option<String> {
    let words: Vec<_> = args.iter().map(|a| a.to_string_lossy()).collect();
    let sub = cmd.find_subcommand(words.get(1)?.as_ref())?;
    let hyphen_valued = |w: &str| {
        w.strip_prefix("--").is_some_and(|long| {
            sub.get_arguments()
                .any(|a| a.get_long() == Some(long) && a.is_allow_hyphen_values_set())
        })
    };
    let is_flag = |w: &str| {
        w.strip_prefix("--")
            .is_some_and(|r| r.starts_with(|c: char| c.is_ascii_alphabetic()))
    };
    // Nothing after `--` is a flag.
    let end = words.iter().position(|w| w == "--").unwrap_or(words.len());
    words[..end].windows(2).find_map(|w| {
        (hyphen_valued(&w[0]) && is_flag(&w[1])).then(|| {
            format!(
                "{} needs a value, but the next word is the flag {}",
                w[0], w[1]
            )
        })
    })
}

/// A float flag: any finite number, signs and exponents included (`-0` reads as 0).
pub(crate) fn real() -> FlagValue<f64> {
    FlagValue(Arc::new(|flag, text| match text.trim().parse::<f64>() {
        // -0 means 0 to every flag; adding 0 makes it print as 0 in later messages.
        Ok(v) if v.is_finite() => Ok(v + 0.0),
        _ => Err(format!(
            "{flag} '{text}' must be a finite number (such as 2, 0.5 or 1e-3)"
        )),
    }))
}

/// A whole-number flag whose values are `allowed`.
pub(crate) fn whole<T>(allowed: RangeInclusive<T>) -> FlagValue<T>
where
    T: FromStr + PartialOrd + Display + Send + Sync + 'static,
{
    FlagValue(Arc::new(move |flag, text| match text.trim().parse::<T>() {
        Ok(v) if allowed.contains(&v) => Ok(v),
        _ => Err(format!(
            "{flag} '{text}' must be a whole number from {} to {}",
            allowed.start(),
            allowed.end()
        )),
    }))
}

/// A text flag that holds numbers (`--waterline -5%`, `--rotate -90,0,0`), checked where used.
pub(crate) fn text() -> FlagValue<String> {
    FlagValue(Arc::new(|_, text| Ok(text.to_string())))
}

/// `--max-file-size`: bytes, or with a K, M or G suffix.
pub(crate) fn file_size() -> FlagValue<u64> {
    FlagValue(Arc::new(|_, text| {
        buoyant::mesh::parse_file_size(text).map_err(|e| e.to_string())
    }))
}
