//! Scene errors and the helpers every section module uses to report them:
//! each error names the file, the line and the dotted key.

use crate::sim::{Real, VecD};
use std::collections::BTreeMap;
use toml::de::DeValue;

/// A scene's origin and where its keys are written, which locate its errors.
#[derive(Clone, Copy, Debug)]
pub struct SceneText<'a> {
    /// A file path or `builtin:<name>`.
    pub origin: &'a str,
    /// Where each key is written.
    pub places: &'a KeyPlaces,
}

/// Where a scene key's value comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Place {
    /// Written in the file at this 1-based line and column.
    Written {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
    },
    /// Given by this `--set KEY=VALUE` override.
    Set(String),
    /// Written nowhere: the key takes its default (or is missing).
    Default,
}

/// Where every key of a scene is written, taken from the TOML parser's
/// spans, and which keys `--set` overrides replace. Keys are dotted paths
/// with list entries indexed (`walls.1.max`, `probe.material.k_s`); a
/// table's own key is where it opens (`[[walls]]`, `material = {`).
#[derive(Clone, Debug, Default)]
pub struct KeyPlaces {
    written: BTreeMap<String, (usize, usize)>,
    /// `(key, argument)` of each override, in order.
    set: Vec<(String, String)>,
}

impl KeyPlaces {
    /// No key written anywhere, none overridden.
    pub const NONE: Self = Self {
        written: BTreeMap::new(),
        set: Vec::new(),
    };

    /// Indexes the keys of a scene's source text.
    pub fn parse(source: &str) -> Result<Self, toml::de::Error> {
        let root = toml::de::DeTable::parse(source)?;
        let mut places = Self::default();
        places.index_table(source, "", root.get_ref());
        Ok(places)
    }

    /// Records that the override `arg` (`KEY=VALUE`) replaces `KEY`.
    pub fn add_override(&mut self, arg: &str) {
        let key = arg.split_once('=').map_or(arg, |(k, _)| k).trim();
        self.set.push((key.to_string(), arg.to_string()));
    }

    /// Where the dotted `key` comes from: the last override that sets it
    /// or a table holding it, else its place in the file, else an override
    /// inside it (an error on `walls.1` after `--set walls.1.max=...`).
    pub fn place(&self, key: &str) -> Place {
        let within = |inner: &str, outer: &str| {
            inner == outer
                || inner
                    .strip_prefix(outer)
                    .is_some_and(|rest| rest.starts_with('.'))
        };
        let set_by = |pred: &dyn Fn(&str) -> bool| {
            self.set
                .iter()
                .rev()
                .find(|(k, _)| pred(k))
                .map(|(_, arg)| Place::Set(arg.clone()))
        };
        set_by(&|k| within(key, k))
            .or_else(|| {
                self.written
                    .get(key)
                    .map(|&(line, column)| Place::Written { line, column })
            })
            .or_else(|| set_by(&|k| within(k, key)))
            .unwrap_or(Place::Default)
    }

    fn index_table(&mut self, source: &str, prefix: &str, table: &toml::de::DeTable<'_>) {
        for (key, value) in table {
            let path = format!("{prefix}{}", key.get_ref());
            self.written
                .insert(path.clone(), line_col(source, key.span().start));
            self.index_value(source, &path, value);
        }
    }

    fn index_value(&mut self, source: &str, path: &str, value: &toml::Spanned<DeValue<'_>>) {
        match value.get_ref() {
            DeValue::Table(t) => self.index_table(source, &format!("{path}."), t),
            DeValue::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    let entry = format!("{path}.{i}");
                    self.written
                        .insert(entry.clone(), line_col(source, item.span().start));
                    self.index_value(source, &entry, item);
                }
            }
            _ => {}
        }
    }
}

/// 1-based line and column of a byte offset in `source`.
pub(super) fn line_col(source: &str, offset: usize) -> (usize, usize) {
    let before = &source[..offset.min(source.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map_or(before.len(), |i| before.len() - i - 1)
        + 1;
    (line, column)
}

/// `origin:line:column: `key`: message`, `origin (from --set ARG): ...`
/// when an override gave the key, `origin: ...` when it is not written: the
/// one way every error and warning about a scene key reads.
pub fn located(origin: &str, place: &Place, key: &str, message: &str) -> String {
    match place {
        Place::Written { line, column } => format!("{origin}:{line}:{column}: `{key}`: {message}"),
        Place::Set(arg) => format!("{origin} (from --set {arg}): `{key}`: {message}"),
        Place::Default => format!("{origin}: `{key}`: {message}"),
    }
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
    #[error("{}", located(.file, .place, .key, .message))]
    Invalid {
        /// The path.
        file: String,
        /// Where the key is written.
        place: Place,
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
        place: at.places.place(key),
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

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "name = \"t\"\ndimension = 2\n[fluid]\nspacing = 0.01\n[[fluid.blocks]]\nmin = [0, 0]\nmax = [0.1, 0.1]\n[probe]\nmaterial = { b_s = 1,  k_s = 5 }\n[[walls]]\nname = \"a\"\n[[walls]]\nname = \"b\"\nmax = [1, 1]\n";

    fn written(line: usize, column: usize) -> Place {
        Place::Written { line, column }
    }

    #[test]
    fn places_come_from_the_parser_for_tables_arrays_and_inline_tables() {
        let p = KeyPlaces::parse(GOOD).unwrap();
        assert_eq!(p.place("fluid.spacing"), written(4, 1));
        assert_eq!(p.place("fluid.blocks.0"), written(5, 1));
        assert_eq!(p.place("fluid.blocks.0.max"), written(7, 1));
        assert_eq!(p.place("probe.material.k_s"), written(9, 24));
        assert_eq!(p.place("walls.1"), written(12, 1));
        assert_eq!(p.place("walls.1.max"), written(14, 1));
        assert_eq!(p.place("solver.cfl"), Place::Default);
    }

    #[test]
    fn an_override_replaces_the_place_of_its_key_and_everything_below() {
        let mut p = KeyPlaces::parse(GOOD).unwrap();
        p.add_override("probe.material={ k_s = 9 }");
        p.add_override("walls.1.max=[2, 2]");
        let set = |arg: &str| Place::Set(arg.into());
        assert_eq!(
            p.place("probe.material.k_s"),
            set("probe.material={ k_s = 9 }")
        );
        assert_eq!(p.place("walls.1.max"), set("walls.1.max=[2, 2]"));
        assert_eq!(p.place("walls.1"), written(12, 1));
        assert_eq!(p.place("walls.1.name"), written(13, 1));
        assert_eq!(p.place("solver"), Place::Default);
    }
}
