//! Scene files (TOML): schema, loading with command-line overrides,
//! validation, building a [`crate::sim::world::World`], and the built-in
//! scenes.
//!
//! A bad file is reported with its path, line, column and key; unknown keys
//! are errors. Any field can be overridden with `--set key.path=value`
//! (array elements by index: `--set fluid.blocks.0.max=[0.1,0.2]`).

mod bodies;
mod build;
mod builtin;
mod effects_check;
mod load;
mod schema;

pub use build::{AnyWorld, build, build_world};
pub use builtin::{BUILTIN, builtin};
pub use load::{LoadedScene, SceneError, line_of_key, load_file, load_str};
pub use schema::*;
