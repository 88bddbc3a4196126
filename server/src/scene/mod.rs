//! Scene files (TOML): schema, loading with command-line overrides,
//! validation, building a [`crate::sim::world::World`], and the built-in
//! scenes.
//!
//! One module per section owns its spec, validation, build, stability
//! rule and inert-effect rule: `solver`, `fluid` (with `[domain]`),
//! `effects`, `walls`, `bodies`, `probe`, `haptics`, `output`. `error`
//! holds the shared error helpers, `rules` the rule types and `registry`
//! the list of every rule; `build` puts the sections together.
//!
//! A bad file is reported with its path, line, column and key; unknown keys
//! are errors. Any field can be overridden with `--set key.path=value`
//! (array elements by index: `--set fluid.blocks.0.max=[0.1,0.2]`).

mod bodies;
mod build;
mod builtin;
mod effects;
mod error;
mod fluid;
mod haptics;
mod load;
mod output;
mod probe;
mod registry;
mod rules;
mod schema;
mod solver;
mod walls;

pub use build::{AnyWorld, build, build_world};
pub use builtin::{BUILTIN, builtin};
pub use error::{SceneError, line_of_key};
pub use load::{LoadedScene, load_file, load_str};
pub use schema::*;
