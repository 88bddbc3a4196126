//! Threads, clock, iceoryx2 transport, telemetry and the daemon
//! (docs/architecture.md, "Processes and threads").
//!
//! - [`daemon`]: the [`Daemon`] value and [`serve`] / [`serve_until`], the
//!   entry point of the CLI; [`workers`]: its threads, joined on drop.
//! - [`haptic`]: the 1 kHz haptic thread and its IPC-free core.
//! - [`solver`]: the [`Simulation`] trait and the real-time solver loop.
//! - [`handoff`], [`shared`]: lock-free state between the threads.
//! - [`requests`]: answers to hello and control requests; [`status`]: the
//!   published status and the status line.
//! - [`clock`]: [`Clock`] with a monotonic and a mock implementation.
//! - [`validate`]: pose validation; [`priority`]: SCHED_FIFO; [`pool`]:
//!   the thread a solver's rayon loops start on.
//! - [`view`]: the view thread (snapshots on the `view` services, and the
//!   recording of `serve --record`).

pub mod clock;
pub mod daemon;
pub mod handoff;
pub mod haptic;
pub mod pool;
pub mod priority;
pub mod requests;
pub mod scene_sim;
pub mod shared;
pub mod solver;
pub mod status;
pub mod validate;
pub mod view;
pub mod workers;

pub use clock::{Clock, MockClock, MonotonicClock};
pub use daemon::{Daemon, DaemonError, Recording, ServeOptions, ServeSummary, serve, serve_until};
pub use scene_sim::SceneSimulation;
pub use solver::{Simulation, SolverConfig};
pub use validate::Workspace;
