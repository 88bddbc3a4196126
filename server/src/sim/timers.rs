//! Per-stage wall-clock counters of the solver step: every named stage
//! carries a timer that telemetry reports.

use std::time::Instant;

/// The named stages of [`crate::sim::world::World::step`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Kinematic inputs: probes moved to their targets.
    Inputs,
    /// Leapfrog half kick and drift.
    Integrate,
    /// Counting sort into the grid and reordering.
    Neighbours,
    /// Density rate and pressure/viscosity accelerations, eqs. (4), (5), (7), (8).
    FluidForces,
    /// Boundary-particle repulsion.
    BoundaryParticles,
    /// Compliant polygon walls, eqs. (10)-(22).
    CompliantWalls,
    /// Deformable simplex-mesh bodies: coupling and mesh update.
    Bodies,
    /// The probe surface.
    Probe,
    /// An implicit method's own step (DFSPH: neighbour lists, viscosity,
    /// both pressure solves), its external forces excluded.
    PressureSolve,
}

impl Stage {
    /// Every stage, in step order.
    pub const ALL: [Stage; 9] = [
        Stage::Inputs,
        Stage::Integrate,
        Stage::Neighbours,
        Stage::FluidForces,
        Stage::BoundaryParticles,
        Stage::CompliantWalls,
        Stage::Bodies,
        Stage::Probe,
        Stage::PressureSolve,
    ];

    /// Stable snake_case name used in logs, status and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Inputs => "inputs",
            Stage::Integrate => "integrate",
            Stage::Neighbours => "neighbours",
            Stage::FluidForces => "fluid_forces",
            Stage::BoundaryParticles => "boundary_particles",
            Stage::CompliantWalls => "compliant_walls",
            Stage::Bodies => "bodies",
            Stage::Probe => "probe",
            Stage::PressureSolve => "pressure_solve",
        }
    }
}

/// Accumulated seconds per stage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimers {
    seconds: [f64; 9],
}

impl StageTimers {
    /// Runs `f`, adding its wall-clock time to `stage`.
    #[inline]
    pub fn time<T>(&mut self, stage: Stage, f: impl FnOnce() -> T) -> T {
        let t = Instant::now();
        let out = f();
        self.seconds[stage as usize] += t.elapsed().as_secs_f64();
        out
    }

    /// Adds `seconds` (s) measured elsewhere to `stage`.
    pub fn record(&mut self, stage: Stage, seconds: f64) {
        self.seconds[stage as usize] += seconds;
    }

    /// Adds the seconds of every stage of `other`.
    pub fn add(&mut self, other: &StageTimers) {
        for (s, o) in self.seconds.iter_mut().zip(other.seconds) {
            *s += o;
        }
    }

    /// Seconds spent in `stage` so far.
    pub fn seconds(&self, stage: Stage) -> f64 {
        self.seconds[stage as usize]
    }

    /// `(name, seconds)` of every stage that has run.
    pub fn report(&self) -> Vec<(&'static str, f64)> {
        Stage::ALL
            .iter()
            .filter(|s| self.seconds(**s) > 0.0)
            .map(|s| (s.name(), self.seconds(*s)))
            .collect()
    }
}
