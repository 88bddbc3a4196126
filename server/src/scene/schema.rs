//! The scene schema. Every section is a plain parameter struct with
//! documented fields, SI units and defaults; unknown keys are rejected.

//! Each section's spec lives in its own module (`fluid.rs`, `walls.rs`,
//! `bodies.rs`, `effects.rs`, `output.rs`) or, for parameter structs the
//! solver reads as they are, beside the code that uses it.

pub use super::bodies::BodySpec;
pub use super::effects::EffectsSpec;
pub use super::fluid::{BlockSpec, DomainSpec, FluidSpec};
pub use super::output::{OutputSpec, ProfileSpec};
pub use super::walls::{BoxFace, WallError, WallModel, WallShape, WallSpec};
pub use crate::haptics::proxy::HapticsConfig;
pub use crate::sim::fluid::SphParameters;
pub use crate::sim::probe::ProbeSpec;
use serde::Deserialize;

/// A whole scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Scene name: names the output series (`<name>.pvd`).
    pub name: String,
    /// Free-text description.
    #[serde(default)]
    pub description: String,
    /// Spatial dimension: 2 or 3.
    pub dimension: usize,
    /// Simulation box and periodic axes; derived from the fluid and walls
    /// when absent.
    #[serde(default)]
    pub domain: Option<DomainSpec>,
    /// Solver parameters (`[solver]`).
    #[serde(default)]
    pub solver: SphParameters,
    /// The fluid (`[fluid]`); absent means no SPH at all.
    #[serde(default)]
    pub fluid: Option<FluidSpec>,
    /// Uniform body forces (`[effects]`).
    #[serde(default)]
    pub effects: EffectsSpec,
    /// Solid walls (`[[walls]]`): compliant polygons or boundary particles.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Deformable simplex-mesh bodies (`[[bodies]]`, 3D only).
    #[serde(default)]
    pub bodies: Vec<BodySpec>,
    /// Kinematic haptic probes (`[probe]`); absent means none.
    #[serde(default)]
    pub probe: Option<ProbeSpec>,
    /// Device profile, coupling and proxy settings (`[haptics]`).
    #[serde(default)]
    pub haptics: HapticsConfig,
    /// Offline-run settings (`[output]`).
    #[serde(default)]
    pub output: OutputSpec,
}
