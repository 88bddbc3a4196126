//! Loading a scene file with `--set` overrides, with errors that name the
//! file, line and key.

use super::error::{KeyPlaces, SceneError, SceneText, line_col};
use super::schema::Scene;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// A parsed scene with the text it came from (for error locations).
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The scene.
    pub scene: Scene,
    /// Where it came from: a file path or `builtin:<name>`.
    pub origin: String,
    /// The source text, before overrides.
    pub source: String,
    /// Where each key is written in the source or set by an override.
    pub places: KeyPlaces,
}

impl LoadedScene {
    /// The origin and source text, for locating errors.
    pub fn text(&self) -> SceneText<'_> {
        SceneText {
            origin: &self.origin,
            places: &self.places,
        }
    }

    /// Directory that relative paths in the scene (mesh files) resolve
    /// against: the file's own, or the working directory for a built-in.
    pub fn base_dir(&self) -> PathBuf {
        Path::new(&self.origin)
            .parent()
            .filter(|_| !self.origin.starts_with("builtin:"))
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
    }
}

/// Reads and parses a scene file, then applies `overrides` (`key.path=value`).
pub fn load_file(path: &Path, overrides: &[String]) -> Result<LoadedScene, SceneError> {
    let file = path.display().to_string();
    let source = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        file: file.clone(),
        source,
    })?;
    load_str(&source, &file, overrides)
}

/// Parses scene text; `origin` names it in errors.
pub fn load_str(
    source: &str,
    origin: &str,
    overrides: &[String],
) -> Result<LoadedScene, SceneError> {
    let parse_error = |e: toml::de::Error| {
        let (line, column) = e
            .span()
            .map(|s| line_col(source, s.start))
            .unwrap_or((0, 0));
        SceneError::Parse {
            file: origin.to_string(),
            line,
            column,
            message: e.message().trim().to_string(),
            text: source
                .lines()
                .nth(line.saturating_sub(1))
                .unwrap_or("")
                .trim()
                .to_string(),
        }
    };
    // Parse strictly first so errors in the file point into the file.
    let mut places = KeyPlaces::parse(source).map_err(parse_error)?;
    let mut scene: Scene = toml::from_str(source).map_err(parse_error)?;
    if !overrides.is_empty() {
        let mut table: Table = toml::from_str(source).map_err(parse_error)?;
        for arg in overrides {
            apply_override(&mut table, arg)?;
            places.add_override(arg);
        }
        scene = Scene::deserialize(Value::Table(table)).map_err(|e| SceneError::Override {
            arg: overrides.join(" --set "),
            message: e.message().trim().to_string(),
        })?;
    }
    Ok(LoadedScene {
        scene,
        origin: origin.to_string(),
        source: source.to_string(),
        places,
    })
}

use serde::Deserialize;

/// Sets `key.path=value` in `table`. The value is parsed as a TOML value
/// (`0.004`, `[0, 1]`, `true`, `"text"`); bare words are taken as strings.
fn apply_override(table: &mut Table, arg: &str) -> Result<(), SceneError> {
    let err = |message: String| SceneError::Override {
        arg: arg.to_string(),
        message,
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected KEY=VALUE".into()))?;
    let value: Value = toml::from_str::<Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(raw.to_string()));
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err(format!("malformed key `{key}`")));
    }
    let mut cursor = table;
    for (depth, part) in parts[..parts.len() - 1].iter().enumerate() {
        let next = parts[depth + 1];
        let entry = cursor
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        cursor = match entry {
            Value::Table(t) => t,
            Value::Array(items) => {
                let idx: usize = next
                    .parse()
                    .map_err(|_| err(format!("`{part}` is a list: index it, e.g. `{part}.0`")))?;
                let len = items.len();
                let item = items
                    .get_mut(idx)
                    .ok_or_else(|| err(format!("`{part}` has {len} entries, no index {idx}")))?;
                // Skip the index segment.
                return set_in(item, &parts[depth + 2..], value, &err);
            }
            _ => return Err(err(format!("`{part}` is not a table"))),
        };
    }
    cursor.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Continues [`apply_override`] below an array element.
fn set_in(
    target: &mut Value,
    parts: &[&str],
    value: Value,
    err: &dyn Fn(String) -> SceneError,
) -> Result<(), SceneError> {
    let Some((first, rest)) = parts.split_first() else {
        *target = value;
        return Ok(());
    };
    match target {
        Value::Table(t) => {
            if rest.is_empty() {
                t.insert(first.to_string(), value);
                Ok(())
            } else {
                let entry = t
                    .entry(first.to_string())
                    .or_insert_with(|| Value::Table(Table::new()));
                set_in(entry, rest, value, err)
            }
        }
        Value::Array(items) => {
            let idx: usize = first
                .parse()
                .map_err(|_| err(format!("expected a list index, found `{first}`")))?;
            let len = items.len();
            let item = items
                .get_mut(idx)
                .ok_or_else(|| err(format!("list has {len} entries, no index {idx}")))?;
            set_in(item, rest, value, err)
        }
        _ => Err(err(format!("cannot set `{first}` inside a plain value"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "name = \"t\"\ndimension = 2\n[fluid]\nspacing = 0.01\n[[fluid.blocks]]\nmin = [0, 0]\nmax = [0.1, 0.1]\n";

    #[test]
    fn unknown_key_names_file_line_and_key() {
        let bad = GOOD.replace("spacing = 0.01", "spacing = 0.01\nspaceing = 2");
        let e = load_str(&bad, "bad.toml", &[]).unwrap_err().to_string();
        assert!(e.starts_with("bad.toml:5:"), "{e}");
        assert!(e.contains("spaceing"), "{e}");
    }

    #[test]
    fn wrong_type_names_line() {
        let bad = GOOD.replace("spacing = 0.01", "spacing = \"fine\"");
        let e = load_str(&bad, "bad.toml", &[]).unwrap_err().to_string();
        assert!(e.starts_with("bad.toml:4:"), "{e}");
    }

    #[test]
    fn overrides_set_nested_and_indexed_fields() {
        let s = load_str(
            GOOD,
            "t",
            &[
                "fluid.spacing=0.004".into(),
                "fluid.blocks.0.max=[0.2, 0.3]".into(),
                "solver.alpha=0.05".into(),
            ],
        )
        .unwrap()
        .scene;
        let f = s.fluid.unwrap();
        assert_eq!(f.spacing, 0.004);
        assert_eq!(f.blocks[0].max, vec![0.2, 0.3]);
        assert_eq!(s.solver.alpha, 0.05);
        let e = load_str(GOOD, "t", &["fluid.spaceing=1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("spaceing"), "{e}");
        assert!(load_str(GOOD, "t", &["novalue".into()]).is_err());
    }
}
