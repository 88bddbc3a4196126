//! The haptic side: local contact model, proxy with virtual coupling, device
//! profiles and passivity observer. Knows nothing of threads or IPC.

pub mod contact;
pub mod device;
pub mod passivity;
pub mod proxy;
