//! The scene schema. Every section is a plain parameter struct with
//! documented fields, SI units and defaults; unknown keys are rejected.

pub use super::bodies::BodySpec;
use crate::haptics::proxy::HapticsConfig;
use crate::offline::profiles::ProfileSpec;
use crate::sim::boundary::walls::WallSpec;
use crate::sim::fluid::SphParameters;
use crate::sim::probe::ProbeSpec;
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

/// The simulation box.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Lower corner (m), `dimension` components.
    pub min: Vec<f64>,
    /// Upper corner (m), `dimension` components.
    pub max: Vec<f64>,
    /// Periodic axes by name (`"x"`, `"y"`, `"z"`); the period is `max − min`.
    #[serde(default)]
    pub periodic: Vec<String>,
}

/// The fluid: material, resolution and initial blocks.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Rest density `ρ0` (kg/m³). Default 1000 (water).
    #[serde(default = "default_density")]
    pub density: f64,
    /// Initial particle spacing `Δx` (m); the particle mass is `ρ0 Δx^D`.
    pub spacing: f64,
    /// Boxes filled with particles on a lattice of step `spacing`, at rest,
    /// with hydrostatic density below each block's top; lattice points
    /// behind a wall are left out and those within half a spacing in front
    /// of one are moved out to half a spacing.
    pub blocks: Vec<BlockSpec>,
    /// Uniform initial pressure `p0` (Pa) added to the hydrostatic one: the
    /// density starts at eq. (8)'s inverse of `p0 + ρ0 g d`. A fluid held by
    /// walls on all sides (a pressurised pipe) keeps it, so its walls carry a
    /// normal load and hence Coulomb friction (eq. 22). Default 0.
    #[serde(default)]
    pub pressure: f64,
}

fn default_density() -> f64 {
    1000.0
}

/// A box of fluid.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockSpec {
    /// Lower corner (m).
    pub min: Vec<f64>,
    /// Upper corner (m).
    pub max: Vec<f64>,
}

/// Uniform accelerations acting on every fluid particle (the external term
/// `f_i` of eq. 4).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EffectsSpec {
    /// Gravity (m/s²), e.g. `[0, -9.81]`; absent means none.
    #[serde(default)]
    pub gravity: Option<Vec<f64>>,
    /// Additional body force per unit mass (m/s²), e.g. the horizontal drive
    /// of the paper's tube flow; absent means none.
    #[serde(default)]
    pub body_force: Option<Vec<f64>>,
}

/// Offline-run settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Simulated seconds of `simulate` when `--end` is not given. Default 1.
    pub end_time: f64,
    /// Frames per simulated second written by `simulate`. Default 30.
    pub frame_rate: f64,
    /// Flow profiles written as CSV at every frame (`[output.profiles]`);
    /// absent means none.
    pub profiles: Option<ProfileSpec>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            end_time: 1.0,
            frame_rate: 30.0,
            profiles: None,
        }
    }
}
