//! Threads, clock, iceoryx2 transport, telemetry and the daemon
//! (DESIGN.md, "Threads").
//!
//! - [`daemon`]: [`serve`] / [`serve_until`], the entry point of the CLI.
//! - [`haptic`]: the 1 kHz haptic thread and its IPC-free core.
//! - [`solver`]: the [`Simulation`] trait and the real-time solver loop.
//! - [`handoff`], [`shared`]: lock-free state between the threads.
//! - [`clock`]: [`Clock`] with a monotonic and a mock implementation.
//! - [`validate`]: pose validation; [`priority`]: SCHED_FIFO.

pub mod clock;
pub mod daemon;
pub mod handoff;
pub mod haptic;
pub mod priority;
pub mod scene_sim;
pub mod shared;
pub mod solver;
pub mod validate;

pub use clock::{Clock, MockClock, MonotonicClock};
pub use daemon::{ServeError, ServeOptions, ServeSummary, serve, serve_until};
pub use scene_sim::SceneSimulation;
pub use solver::{Simulation, SolverConfig};
pub use validate::Workspace;
