//! test helpers
pub mod stability;
