//! Scene files (TOML): schema, loading with command-line overrides,
//! validation, building a [`crate::sim::world::World`], and the built-in
//! scenes.
//!
//! One module per section owns its spec, validation, build, stability
//! rule and inert-effect rule: `solver`, `fluid` (with `[domain]`),
//! `effects`, `walls`, `bodies`, `probe`, `haptics`, `output`. `error`
//! holds the shared error helpers, `rules` the rule types and `registry`
//! the list of every rule; `build` puts the sections together; `memory`
//! estimates what the world will need and refuses a scene that would not
//! fit.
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
pub mod memory;
mod output;
mod probe;
mod registry;
mod rules;
mod schema;
mod solver;
mod walls;

pub use build::{AnyWorld, build, build_world};
pub use walls::WallGeometry;

use crate::sim::body::BodyStages;

/// What a scene needs of its dimension `D`: the world's body stages
/// ([`BodyStages`], none in 2D) and the wall geometry ([`WallGeometry`]).
/// `Dim<2>` and `Dim<3>` are the only dimensions; the compiler picks each
/// one's stages and geometry, so no run-time switch can pick the wrong one.
pub trait Dimension<const D: usize>: BodyStages<D> + WallGeometry<D> {}

impl<const D: usize, T: BodyStages<D> + WallGeometry<D>> Dimension<D> for T {}
pub use builtin::{BUILTIN, builtin};
pub use error::{KeyPlaces, Place, SceneError};
pub use load::{LoadedScene, load_file, load_str};
pub use schema::*;
pub use solver::wcsph_largest_cfl;
