//! Flow profiles of a channel or tube (paper Fig. 2): the mean axial
//! velocity in bins across the section and the mean pressure in bins along
//! the axis, sampled from the fluid particles and written as CSV time
//! series next to the VTK series.
//!
//! ```toml
//! [output.profiles]
//! axis = "x"                   # flow direction
//! centre = [0.05, 0.0, 0.0]    # a point on the tube axis / channel mid-line
//! radius = 0.02                # tube radius / channel half-width (m)
//! length = 0.1                 # sampled length along the axis (m)
//! across_bins = 10
//! along_bins = 10
//! ```
//!
//! In 3D the section bins are radial, `r = |offset ⊥ axis|` in `[0, R)`; in
//! 2D they span the whole channel height, the signed transverse offset in
//! `[−R, R)`, so the profile shows both walls.

use crate::output::csv::{CsvError, CsvWriter};
pub use crate::scene::ProfileSpec;
use crate::sim::world::World;
use crate::sim::{Real, VecD};
use std::path::Path;

/// A [`ProfileSpec`] that cannot be used in the scene.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ProfileError {
    /// `axis` is not an axis of the scene.
    #[error("output.profiles.axis: `{0}` is not an axis of the scene (x, y or, in 3D, z)")]
    Axis(String),
    /// `centre` has the wrong number of components.
    #[error("output.profiles.centre: {found} components, the scene is {expected}D")]
    Centre {
        /// Components given.
        found: usize,
        /// Scene dimension.
        expected: usize,
    },
    /// `radius` or `length` is not positive, or a bin count is zero.
    #[error("output.profiles: radius and length must be positive and bin counts at least 1")]
    Size,
}

/// A resolved profile sampler for a `D`-dimensional world.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileSampler<const D: usize> {
    axis: usize,
    centre: VecD<D>,
    radius: Real,
    length: Real,
    across_bins: usize,
    along_bins: usize,
}

/// One sample of the profiles.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    /// Mean axial velocity per section bin (m/s); NaN for an empty bin.
    pub velocity: Vec<f64>,
    /// Particles per section bin.
    pub velocity_counts: Vec<usize>,
    /// Mean pressure per axial bin (Pa); NaN for an empty bin.
    pub pressure: Vec<f64>,
}

impl ProfileSpec {
    /// The sampler for a `D`-dimensional scene, checking the section.
    pub fn sampler<const D: usize>(&self) -> Result<ProfileSampler<D>, ProfileError> {
        let axis = match self.axis.as_str() {
            "x" => 0,
            "y" => 1,
            "z" if D == 3 => 2,
            other => return Err(ProfileError::Axis(other.to_string())),
        };
        let centre = match self.centre.len() {
            0 => VecD::<D>::zeros(),
            n if n == D => VecD::<D>::from_fn(|k, _| self.centre[k] as Real),
            found => return Err(ProfileError::Centre { found, expected: D }),
        };
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !positive(self.radius)
            || !positive(self.length)
            || self.across_bins == 0
            || self.along_bins == 0
        {
            return Err(ProfileError::Size);
        }
        Ok(ProfileSampler {
            axis,
            centre,
            radius: self.radius as Real,
            length: self.length as Real,
            across_bins: self.across_bins,
            along_bins: self.along_bins,
        })
    }
}

impl<const D: usize> ProfileSampler<D> {
    /// Lower edge and width of the section coordinate's range (m).
    fn across_range(&self) -> (Real, Real) {
        if D == 2 {
            (-self.radius, 2.0 * self.radius)
        } else {
            (0.0, self.radius)
        }
    }

    /// Section coordinate of an offset from the centre: the signed
    /// transverse offset in 2D, the distance from the axis in 3D.
    fn across(&self, offset: &VecD<D>) -> Real {
        let mut transverse = *offset;
        transverse[self.axis] = 0.0;
        if D == 2 {
            transverse[1 - self.axis]
        } else {
            transverse.norm()
        }
    }

    /// Centres of the section bins (m), in the section coordinate.
    pub fn across_centres(&self) -> Vec<f64> {
        let (lo, width) = self.across_range();
        let step = width / self.across_bins as Real;
        (0..self.across_bins)
            .map(|b| (lo + (b as Real + 0.5) * step) as f64)
            .collect()
    }

    /// Centres of the axial bins (m), as coordinates along the axis.
    pub fn along_centres(&self) -> Vec<f64> {
        let start = self.centre[self.axis] - 0.5 * self.length;
        let step = self.length / self.along_bins as Real;
        (0..self.along_bins)
            .map(|b| (start + (b as Real + 0.5) * step) as f64)
            .collect()
    }

    /// Bin index of `value` in `[lo, lo + width)` split into `bins`.
    fn bin(value: Real, lo: Real, width: Real, bins: usize) -> Option<usize> {
        let f = (value - lo) / width;
        (0.0..1.0)
            .contains(&f)
            .then(|| ((f * bins as Real) as usize).min(bins - 1))
    }

    /// Samples the fluid of `world`: every particle within the sampled
    /// length and radius counts once in its section bin (mean of the axial
    /// velocity component) and once in its axial bin (mean pressure, eq. 8).
    pub fn sample(&self, world: &World<D>) -> Profile {
        let mut v_sum = vec![0.0f64; self.across_bins];
        let mut v_count = vec![0usize; self.across_bins];
        let mut p_sum = vec![0.0f64; self.along_bins];
        let mut p_count = vec![0usize; self.along_bins];
        if let Some(sph) = &world.fluid {
            let p = &sph.particles;
            let (lo, width) = self.across_range();
            let start = -0.5 * self.length;
            let pressures = sph.pressures();
            for ((x, v), pressure) in p.positions.iter().zip(&p.velocities).zip(pressures) {
                let offset = x - self.centre;
                let Some(along) = Self::bin(offset[self.axis], start, self.length, self.along_bins)
                else {
                    continue;
                };
                let across = self.across(&offset);
                if across.abs() >= self.radius {
                    continue;
                }
                if let Some(b) = Self::bin(across, lo, width, self.across_bins) {
                    v_sum[b] += v[self.axis] as f64;
                    v_count[b] += 1;
                }
                p_sum[along] += pressure as f64;
                p_count[along] += 1;
            }
        }
        let mean = |sum: &[f64], count: &[usize]| {
            sum.iter()
                .zip(count)
                .map(|(s, &n)| if n > 0 { s / n as f64 } else { f64::NAN })
                .collect::<Vec<_>>()
        };
        Profile {
            velocity: mean(&v_sum, &v_count),
            pressure: mean(&p_sum, &p_count),
            velocity_counts: v_count,
        }
    }
}

/// Writes `DIR/profile_velocity.csv` and `DIR/profile_pressure.csv`: a
/// `time` column, then one column per bin named after its centre
/// (`u@r=0.0025`, `u@y=-0.0475` in 2D, `p@x=0.005`).
pub struct ProfileWriter<const D: usize> {
    sampler: ProfileSampler<D>,
    velocity: CsvWriter,
    pressure: CsvWriter,
}

impl<const D: usize> ProfileWriter<D> {
    /// Creates both files in `out_dir` with their headers.
    pub fn create(out_dir: &Path, sampler: ProfileSampler<D>) -> Result<Self, CsvError> {
        let across_name = if D == 2 {
            ['y', 'x'][sampler.axis]
        } else {
            'r'
        };
        let along_name = ['x', 'y', 'z'][sampler.axis];
        let header = |prefix: String, centres: Vec<f64>| {
            std::iter::once("time".to_string())
                .chain(centres.iter().map(|c| format!("{prefix}={c:.6}")))
                .collect::<Vec<_>>()
        };
        let v_cols = header(format!("u@{across_name}"), sampler.across_centres());
        let p_cols = header(format!("p@{along_name}"), sampler.along_centres());
        let v_refs: Vec<&str> = v_cols.iter().map(String::as_str).collect();
        let p_refs: Vec<&str> = p_cols.iter().map(String::as_str).collect();
        Ok(Self {
            velocity: CsvWriter::create(out_dir.join("profile_velocity.csv"), &v_refs)?,
            pressure: CsvWriter::create(out_dir.join("profile_pressure.csv"), &p_refs)?,
            sampler,
        })
    }

    /// Samples `world` and appends one row to each file.
    pub fn record(&mut self, world: &World<D>) -> Result<(), CsvError> {
        let profile = self.sampler.sample(world);
        let row = |values: &[f64]| {
            std::iter::once(world.time)
                .chain(values.iter().copied())
                .collect::<Vec<_>>()
        };
        self.velocity.row(&row(&profile.velocity))?;
        self.pressure.row(&row(&profile.pressure))
    }

    /// Flushes both files.
    pub fn finish(mut self) -> Result<(), CsvError> {
        self.velocity.flush()?;
        self.pressure.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Vec3;

    #[test]
    fn tube_bins_are_radial_and_channel_bins_span_both_walls() {
        let spec = ProfileSpec {
            axis: "x".into(),
            centre: vec![0.0, 0.0, 0.0],
            radius: 1.0,
            length: 2.0,
            across_bins: 4,
            along_bins: 2,
        };
        let tube = spec.sampler::<3>().unwrap();
        assert_eq!(tube.across_centres(), vec![0.125, 0.375, 0.625, 0.875]);
        assert_eq!(tube.along_centres(), vec![-0.5, 0.5]);
        let r = tube.across(&Vec3::new(5.0, 0.3, 0.4));
        assert!((r - 0.5).abs() < 1e-6);
        let channel = ProfileSpec {
            centre: vec![0.0, 0.0],
            ..spec.clone()
        }
        .sampler::<2>()
        .unwrap();
        assert_eq!(channel.across_centres(), vec![-0.75, -0.25, 0.25, 0.75]);
        assert_eq!(channel.across(&VecD::<2>::new(3.0, -0.6)), -0.6);
        assert_eq!(
            ProfileSpec {
                axis: "z".into(),
                ..spec.clone()
            }
            .sampler::<2>(),
            Err(ProfileError::Axis("z".into()))
        );
        assert_eq!(
            ProfileSpec {
                across_bins: 0,
                ..spec
            }
            .sampler::<3>(),
            Err(ProfileError::Size)
        );
    }
}
