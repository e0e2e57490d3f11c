//! Named YAML profiles: the built-in set compiled into the binary, overridden by a user folder.
//!
//! One generic [`Catalog`] serves both kinds of profile, material profiles
//! ([`crate::profiles::Profile`], `profiles/`, `BUOYANT_PROFILES`) and machine profiles
//! ([`crate::machine::Machine`], `machines/`, `BUOYANT_MACHINES`). A profile file is parsed with
//! serde (unknown keys rejected) and validated; every error names the file and the key or line.

use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

use crate::{Error, Result};

/// One kind of profile a [`Catalog`] holds.
pub trait Entry: DeserializeOwned + Clone {
    /// What one is called in messages ("profile", "machine profile").
    const WHAT: &'static str;
    /// The environment variable naming the user folder when none is given.
    const ENV_DIR: &'static str;
    /// The built-in profiles: file name and text.
    const BUILTIN: &'static [(&'static str, &'static str)];
    /// The name the profile is looked up by.
    fn name(&self) -> &str;
    /// Check the values; errors name `path` and the key.
    fn validate(&self, path: &Path) -> Result<()>;
}

/// Where profiles of one kind are looked up: a user folder first, then the built-in set.
#[derive(Debug, Clone)]
pub struct Catalog<T> {
    dir: Option<PathBuf>,
    kind: PhantomData<fn() -> T>,
}

impl<T: Entry> Default for Catalog<T> {
    fn default() -> Self {
        Catalog {
            dir: None,
            kind: PhantomData,
        }
    }
}

impl<T: Entry> Catalog<T> {
    /// A catalog searching `dir` (if any) before the built-in profiles. With `None`, the folder
    /// named by the kind's environment variable ([`Entry::ENV_DIR`]) is used when set.
    pub fn new(dir: Option<PathBuf>) -> Self {
        let dir = dir.or_else(|| std::env::var_os(T::ENV_DIR).map(PathBuf::from));
        Catalog {
            dir,
            kind: PhantomData,
        }
    }

    /// The built-in profiles only, whatever the environment says.
    pub fn builtin() -> Self {
        Self::default()
    }

    /// Every profile, user ones overriding built-ins of the same name, sorted by name.
    pub fn all(&self) -> Result<Vec<T>> {
        let mut by_name: BTreeMap<String, T> = BTreeMap::new();
        for (file, text) in T::BUILTIN {
            let p = parse::<T>(Path::new(file), text)?;
            by_name.insert(p.name().to_string(), p);
        }
        if let Some(dir) = &self.dir {
            let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
            let mut files: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
                .collect();
            files.sort();
            for f in files {
                let text = std::fs::read_to_string(&f).map_err(|e| Error::io(&f, e))?;
                let p = parse::<T>(&f, &text)?;
                by_name.insert(p.name().to_string(), p);
            }
        }
        Ok(by_name.into_values().collect())
    }

    /// The profile called `name`, or an error listing the names that exist.
    pub fn get(&self, name: &str) -> Result<T> {
        let all = self.all()?;
        if let Some(p) = all.iter().find(|p| p.name() == name) {
            return Ok(p.clone());
        }
        let names: Vec<&str> = all.iter().map(|p| p.name()).collect();
        Err(Error::Invalid(format!(
            "no {} named '{name}'; known: {}",
            T::WHAT,
            names.join(", ")
        )))
    }
}

/// Parse and validate one profile file's text; errors name the file and the key.
pub fn parse<T: Entry>(path: &Path, text: &str) -> Result<T> {
    let p: T = serde_yaml::from_str(text).map_err(|e| {
        let place = e
            .location()
            .map(|l| format!(" (line {}, column {})", l.line(), l.column()))
            .unwrap_or_default();
        Error::Invalid(format!("{}{place}: {e}", path.display()))
    })?;
    p.validate(path)?;
    Ok(p)
}
