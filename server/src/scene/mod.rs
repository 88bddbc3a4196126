//! Scene files (TOML): schema, validation, built-in scenes.
