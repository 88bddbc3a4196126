//! sphaptic-server: weakly compressible SPH with compliant polygon walls and
//! simplex-mesh deformable bodies (de la Fraga et al., ICINCO 2009), served to
//! haptic devices at 1 kHz over iceoryx2.
//!
//! Layers, in dependency order: [`sim`] (physics only, no threads or IPC),
//! [`haptics`] (proxy and contact model), [`scene`] (TOML schema),
//! [`output`] (VTK/CSV), [`recording`] (world snapshots as ParaView
//! series), [`runtime`] (threads, clock, iceoryx2 transport).

pub mod haptics;
pub mod offline;
pub mod output;
pub mod recording;
pub mod runtime;
pub mod scene;
pub mod sim;
pub mod validation;
