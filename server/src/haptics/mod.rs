//! The haptic side: local contact model, proxy with virtual coupling and
//! device profiles; the passivity observer it runs is shared with the client
//! (`proto/src/passivity.rs`). Knows nothing of threads or IPC.

pub mod contact;
pub mod device;
pub mod proxy;
