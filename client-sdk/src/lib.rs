//! sphaptic-client: connect a haptic device or a scripted probe to a
//! sphaptic server over iceoryx2.
//!
//! - [`Client`], built as `Client::builder().instance("lab").probe_id(0).connect()?`,
//!   then [`Client::exchange`] a pose for a force within a deadline (or,
//!   without blocking, [`Client::send_pose`] and [`Client::latest_force`]),
//!   [`Client::status`], [`Client::control`]; [`Client::render`] is the
//!   exchange that always has a force: a late answer's tick is rendered from
//!   the newest answer's model ([`model`]), and every tick's force passes the
//!   device-side passivity observer and controller ([`passivity`]). From C
//!   and C++: the
//!   `sphaptic-client-c` crate (`client-c/include/sphaptic.h`).
//! - [`HapticDevice`]: the calls a device driver implements (pose in;
//!   force, and torque for a 6-DOF device, out).
//! - [`DeviceLoop`]: runs a device at a fixed rate through a [`Watchdog`],
//!   measuring period jitter and round trip, for a duration or until a stop
//!   flag ([`DeviceLoop::run_until`]); zero force at the end. Or one tick
//!   per call from the caller's own scheduler ([`DeviceLoop::step`]).
//! - [`WorkspaceMap`]: the device's axes and units to the scene's and back.
//! - [`DeviceLimits`]: the device's own limits, stated in every pose
//!   ([`ClientBuilder::device_limits`]); the server renders within the
//!   stricter of them and the scene's profile.
//!   [`cli::DeviceLimitArgs`] are the `--max-force` ... flags stating them.
//! - [`signals`]: a SIGINT/SIGTERM handler that sets that stop flag.
//! - [`SimulatedHand`]: an operator's hand for closed-loop tests.
//! - [`script`]: probe scripts (waypoints, strokes, holds) for `sphaptic-probe`.
//!
//! # Wrapping a real device
//!
//! ```ignore
//! struct Falcon(nifalcon::Device);           // any vendor SDK handle
//! impl sphaptic_client::HapticDevice for Falcon {
//!     fn read_pose(&mut self, _t: f64) -> sphaptic_client::ProbePose {
//!         let p = self.0.position();           // vendor call, metres
//!         sphaptic_client::ProbePose { position: p, ..Default::default() }
//!     }
//!     fn write_force(&mut self, f: [f64; 3], _t: f64) {
//!         self.0.set_force(f);                 // vendor call, newtons
//!     }
//!     // A 6-DOF device also overrides `write_wrench(&mut self, w: Wrench, t)`
//!     // to send `w.torque` (N·m); the default sends `w.force` alone.
//! }
//! ```
//! OpenHaptics (`hdGetDoublev(HD_CURRENT_POSITION)` / `hdSetDoublev(HD_CURRENT_FORCE)`,
//! y up in millimetres: `DeviceLoop::map(WorkspaceMap::y_up_millimetres())`)
//! and Force Dimension (`dhdGetPosition` / `dhdSetForce`) wrap the same way;
//! run the loop with
//! `DeviceLoop::new(1000.0).run(&mut client, &mut device, duration, |_| {})`,
//! or until Ctrl-C:
//! `DeviceLoop::new(1000.0).run_until(&mut client, &mut device, None, signals::stop_on_termination_signals()?, |_| {})`,
//! or one tick per call of your own scheduler:
//! `device_loop.step(&mut client, &mut device, t)?`.
//! The wire protocol itself, for clients in other languages, is
//! `docs/protocol.md`.

pub mod cli;
pub mod client;
pub mod device;
pub mod device_loop;
pub mod hand;
pub mod model;
pub mod passivity;
pub mod script;
pub mod signals;
pub mod time;
pub mod watchdog;
pub mod workspace_map;

pub use client::{
    Client, ClientBuilder, ConnectError, ControlError, ExchangeError, StatusError, WaitMode,
};
pub use device::{HapticDevice, Wrench};
pub use device_loop::{DeviceLoop, LoopError, LoopStats, Tick};
pub use hand::SimulatedHand;
pub use model::{ForceSource, LateAnswers, LatestModel, TickCounts, TickForce};
pub use sphaptic_proto::{
    ContactForce, ControlCommand, ControlReply, ControlRequest, DeviceLimits, PROTOCOL_VERSION,
    ProbePose, ServerStatus, force_flags, pose_flags,
};
pub use watchdog::Watchdog;
pub use workspace_map::{WorkspaceMap, WorkspaceMapError};
