//! Scene errors and the helpers every section module uses to report them:
//! each error names the file, the line and the dotted key.

use crate::sim::{Real, VecD};

/// A scene's origin and source text, which locate its errors.
#[derive(Clone, Copy, Debug)]
pub struct SceneText<'a> {
    /// A file path or `builtin:<name>`.
    pub origin: &'a str,
    /// The source text, before overrides.
    pub source: &'a str,
}

/// Why a scene could not be loaded or built.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{file}: cannot read scene: {source}")]
    Io {
        /// The path.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Syntax or schema error (unknown key, wrong type, missing field).
    #[error("{file}:{line}:{column}: {message}\n    {text}")]
    Parse {
        /// The path.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong, naming the key.
        message: String,
        /// The offending line.
        text: String,
    },
    /// A value that parses but is not acceptable.
    #[error("{file}:{line}: `{key}`: {message}")]
    Invalid {
        /// The path.
        file: String,
        /// 1-based line of the key (0 when the key is absent from the file).
        line: usize,
        /// Dotted key path.
        key: String,
        /// What is wrong and what would hold.
        message: String,
    },
    /// A malformed or inapplicable `--set KEY=VALUE`.
    #[error("--set {arg}: {message}")]
    Override {
        /// The argument as given.
        arg: String,
        /// What is wrong.
        message: String,
    },
}

/// A [`SceneError::Invalid`] for `key`, located in the scene's source.
pub(super) fn invalid(at: SceneText<'_>, key: &str, message: String) -> SceneError {
    SceneError::Invalid {
        file: at.origin.to_string(),
        line: line_of_key(at.source, key),
        key: key.to_string(),
        message,
    }
}

/// A `D`-vector from a scene list, checking its length and finiteness.
pub(super) fn vec_d<const D: usize>(
    at: SceneText<'_>,
    key: &str,
    v: &[f64],
) -> Result<VecD<D>, SceneError> {
    if v.len() != D {
        return Err(invalid(
            at,
            key,
            format!("expected {D} components for a {D}D scene, got {}", v.len()),
        ));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(invalid(at, key, "components must be finite".into()));
    }
    Ok(VecD::<D>::from_fn(|k, _| v[k] as Real))
}

/// Why `x` is not a positive finite number, if it is not.
pub(super) fn not_positive(x: f64) -> Option<String> {
    (!(x.is_finite() && x > 0.0)).then(|| format!("must be positive and finite, got {x}"))
}

/// Checks that the value of `key` is positive and finite.
pub(super) fn positive(at: SceneText<'_>, key: &str, x: f64) -> Result<(), SceneError> {
    match not_positive(x) {
        None => Ok(()),
        Some(message) => Err(invalid(at, key, message)),
    }
}

/// 1-based line where the dotted `key` is written in `source`, or 0 when it
/// is not written there (a default or an override). Understands
/// `[section]`, `[[array]]` (indexed as `array.N`) and `key = ` lines.
pub fn line_of_key(source: &str, key: &str) -> usize {
    let parts: Vec<&str> = key.split('.').collect();
    let mut section: Vec<String> = Vec::new();
    let mut counters: std::collections::HashMap<String, usize> = Default::default();
    for (n, raw) in source.lines().enumerate() {
        let line = raw.trim();
        if let Some(name) = line.strip_prefix("[[").and_then(|l| l.split("]]").next()) {
            let name = name.trim().to_string();
            let c = counters.entry(name.clone()).or_insert(0);
            section = name.split('.').map(String::from).collect();
            section.push(c.to_string());
            *c += 1;
            if section.join(".") == key {
                return n + 1;
            }
        } else if let Some(name) = line.strip_prefix('[').and_then(|l| l.split(']').next()) {
            section = name.trim().split('.').map(String::from).collect();
            if section.join(".") == key {
                return n + 1;
            }
        } else if let Some((k, _)) = line.split_once('=') {
            let mut full = section.clone();
            full.extend(k.trim().split('.').map(String::from));
            if full.len() == parts.len() && full.iter().zip(&parts).all(|(a, b)| a == b) {
                return n + 1;
            }
        }
    }
    0
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "name = \"t\"\ndimension = 2\n[fluid]\nspacing = 0.01\n[[fluid.blocks]]\nmin = [0, 0]\nmax = [0.1, 0.1]\n";

    #[test]
    fn line_of_key_finds_sections_arrays_and_keys() {
        assert_eq!(line_of_key(GOOD, "fluid.spacing"), 4);
        assert_eq!(line_of_key(GOOD, "fluid.blocks.0.max"), 7);
        assert_eq!(line_of_key(GOOD, "fluid.blocks.0"), 5);
        assert_eq!(line_of_key(GOOD, "solver.cfl"), 0);
    }
}
