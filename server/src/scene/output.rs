//! The `[output]` section: offline-run settings and the flow profiles
//! (`[output.profiles]`, paper Fig. 2) that `simulate` samples; the
//! sampler is `offline::profiles::ProfileSampler`.
//!
//! ```toml
//! [output]
//! end_time = 1.0
//! frame_rate = 30.0
//! [output.profiles]
//! axis = "x"                   # flow direction
//! centre = [0.05, 0.0, 0.0]    # a point on the tube axis / channel mid-line
//! radius = 0.02                # tube radius / channel half-width (m)
//! length = 0.1                 # sampled length along the axis (m)
//! across_bins = 10
//! along_bins = 10
//! ```

use serde::Deserialize;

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

/// The `[output.profiles]` section: where to sample and how finely.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProfileSpec {
    /// Flow axis, `"x"`, `"y"` or `"z"`. Default `"x"`.
    pub axis: String,
    /// A point on the tube axis or the channel's mid-line (m), one
    /// component per dimension; it is also the middle of the sampled length.
    /// Default the origin.
    pub centre: Vec<f64>,
    /// Tube radius or channel half-width (m): particles further from the
    /// axis are not sampled. Default 0.1.
    pub radius: f64,
    /// Sampled length along the axis (m), centred on `centre`. Default 1.
    pub length: f64,
    /// Number of bins across the section (radial in 3D, across the full
    /// height in 2D). Default 10.
    pub across_bins: usize,
    /// Number of bins along the axis. Default 10.
    pub along_bins: usize,
}

impl Default for ProfileSpec {
    fn default() -> Self {
        Self {
            axis: "x".into(),
            centre: Vec::new(),
            radius: 0.1,
            length: 1.0,
            across_bins: 10,
            along_bins: 10,
        }
    }
}
