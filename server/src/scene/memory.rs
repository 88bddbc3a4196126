//! The memory a scene's world will need, estimated before anything is
//! allocated, and the limit it is held against: a scene that would not fit
//! is refused at load with the estimate, the limit and the key to change,
//! instead of aborting in an allocation tens of seconds later.
//!
//! The limit is the machine's `MemAvailable` (`/proc/meminfo`), or
//! `SPHAPTIC_MEMORY_LIMIT` (bytes) when that is set.

use super::error::{SceneError, SceneText, invalid};
use crate::sim::fluid::MethodKind;

/// The environment variable that overrides the memory limit (bytes).
pub const MEMORY_LIMIT_VAR: &str = "SPHAPTIC_MEMORY_LIMIT";

/// What a world holds, counted before it is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    /// 2 or 3.
    pub dimension: usize,
    /// The fluid method.
    pub method: MethodKind,
    /// Smoothing length over spacing `h/Δx`.
    pub h_over_spacing: f64,
    /// DFSPH's neighbour skin, a fraction of the support `2h`.
    pub neighbour_skin: f64,
    /// Worker threads (rayon's pool).
    pub threads: usize,
    /// Fluid particles (the lattice points, before carving).
    pub fluid: f64,
    /// Boundary particles.
    pub boundary: f64,
    /// Neighbour-grid cells.
    pub cells: f64,
}

impl Footprint {
    /// Bytes per fluid particle, from the element sizes of the arrays each
    /// method keeps (`Real = f32`, a `D`-vector `4D` bytes):
    ///
    /// * both: the particles (`r`, `v`, `a`: `12D`; `ρ`, `dρ/dt`, id: 12),
    ///   the reorder scratch (`4D + 8`), the grid's cell and order (8);
    /// * WCSPH: the predicted state (`ρ*`, `p/ρ²`, `c`, `v*`: `4D + 12`) and
    ///   one row of `(dv/dt, dρ/dt)` for every particle per thread
    ///   (`4D + 4` each), so `20D + 40 + T(4D + 4)`: 104 bytes in 2D and
    ///   132 in 3D on two threads;
    /// * DFSPH: eight scalars, three vectors (the positions at the last
    ///   search among them) and four 16-byte quads (the solves' velocities
    ///   and pressure accelerations, the viscosity's positions and
    ///   velocities) of its own (`12D + 96`), and the pair lists: per
    ///   Verlet candidate, within `(1 + skin) 2h`, its index and image and
    ///   room for its pair's index and its `(∇W, W)` quad (25); the
    ///   candidates are about the volume of `(1 + skin)` supports over
    ///   `Δx^D`.
    ///
    /// Vectors grown by pushing hold up to twice their length, so each is
    /// counted 1.5 times, but the pair lists, grown row by row, twice. Measured with a counting allocator
    /// (`tests/tests/memory_estimate.rs`, two threads), the peak of
    /// building a world and stepping it 5 times, boundary particles and
    /// grid included: `dam_break_2d` at 1 mm (20,000 particles) 175 bytes
    /// per fluid particle with WCSPH (estimate 1.08× the peak), 1,001 with
    /// DFSPH at `h/Δx = 1.3` (1.84×); `dam_break_3d` at 1 cm 642 (1.08×,
    /// most of it its 17,128 boundary particles); `haptic_default` (8 cm
    /// deep) at 4 mm 2,219 (1.46×).
    /// Not counted: the buffers of the DFSPH movers' patch, which at their
    /// largest (a third of the fluid moved,
    /// [`crate::sim::dfsph::PATCH_COST`]) add about two thirds of the
    /// lists'.
    pub fn bytes_per_particle(&self) -> f64 {
        let d = self.dimension as f64;
        let shared = 16.0 * d + 28.0;
        let own = match self.method {
            MethodKind::Wcsph => 4.0 * d + 12.0 + self.threads as f64 * (4.0 * d + 4.0),
            MethodKind::Dfsph => {
                let reach = 2.0 * self.h_over_spacing;
                let neighbours = match self.dimension {
                    2 => std::f64::consts::PI * reach * reach,
                    _ => 4.0 / 3.0 * std::f64::consts::PI * reach.powi(3),
                };
                let candidates = neighbours * (1.0 + self.neighbour_skin).powf(d);
                return 1.5 * (shared + 12.0 * d + 96.0) + 2.0 * candidates * 25.0;
            }
        };
        1.5 * (shared + own)
    }

    /// Bytes per boundary particle: position, wall, grid cell and order
    /// (`4D + 10`), DFSPH's volume and pair lists as for the fluid; counted
    /// 1.5 times.
    fn bytes_per_boundary_particle(&self) -> f64 {
        let d = self.dimension as f64;
        1.5 * (4.0 * d + 10.0)
    }

    /// Estimated bytes of the whole world: fluid and boundary particles and
    /// the grid's cell starts and cursors (8 bytes per cell).
    pub fn bytes(&self) -> f64 {
        self.fluid * self.bytes_per_particle()
            + self.boundary * self.bytes_per_boundary_particle()
            + 8.0 * self.cells
    }
}

/// The memory limit (bytes): `SPHAPTIC_MEMORY_LIMIT` when set, otherwise
/// `MemAvailable` of `/proc/meminfo`; `None` when neither can be read (the
/// check is then skipped).
pub fn memory_limit() -> Option<f64> {
    if let Some(v) = std::env::var_os(MEMORY_LIMIT_VAR) {
        return v.to_str().and_then(|s| s.trim().parse::<f64>().ok());
    }
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Refuses a world whose estimate exceeds `limit`, naming `fluid.spacing`
/// and the spacing at which the fluid would fit (the estimate is nearly
/// all per particle, which scales as `Δx^-D`).
pub(super) fn check_fits(
    at: SceneText<'_>,
    footprint: &Footprint,
    spacing: f64,
    limit: Option<f64>,
) -> Result<(), SceneError> {
    let Some(limit) = limit else {
        return Ok(());
    };
    let needed = footprint.bytes();
    if needed <= limit {
        return Ok(());
    }
    let gib = |b: f64| b / (1u64 << 30) as f64;
    let fits = spacing * (needed / limit).powf(1.0 / footprint.dimension as f64);
    Err(invalid(
        at,
        "fluid.spacing",
        format!(
            "the scene needs about {:.2} GiB ({:.3e} fluid particles at {:.0} bytes, {:.3e} \
             boundary particles, {:.3e} grid cells), more than the {:.2} GiB available \
             (MemAvailable, or {MEMORY_LIMIT_VAR}); a spacing of at least {fits:.3e} m \
             (or smaller fluid.blocks or [domain]) would fit",
            gib(needed),
            footprint.fluid,
            footprint.bytes_per_particle(),
            footprint.boundary,
            footprint.cells,
            gib(limit),
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::super::error::{KeyPlaces, Place};
    use super::*;

    fn footprint(method: MethodKind, dimension: usize) -> Footprint {
        Footprint {
            dimension,
            method,
            h_over_spacing: 1.3,
            neighbour_skin: 0.2,
            threads: 2,
            fluid: 1e6,
            boundary: 0.0,
            cells: 0.0,
        }
    }

    #[test]
    fn wcsph_bytes_per_particle_follow_its_arrays() {
        let two = footprint(MethodKind::Wcsph, 2).bytes_per_particle();
        let three = footprint(MethodKind::Wcsph, 3).bytes_per_particle();
        assert_eq!((two, three), (1.5 * 104.0, 1.5 * 132.0));
    }

    #[test]
    fn an_oversized_scene_is_refused_with_estimate_limit_and_the_spacing_that_fits() {
        let places = KeyPlaces::parse("[fluid]\nspacing = 0.001\n").unwrap();
        let at = SceneText {
            origin: "big.toml",
            places: &places,
        };
        let f = footprint(MethodKind::Wcsph, 2);
        let Err(SceneError::Invalid {
            place,
            key,
            message,
            ..
        }) = check_fits(at, &f, 0.001, Some(1e8))
        else {
            panic!("1.56e8 bytes do not fit in 1e8");
        };
        assert_eq!(
            (place, key.as_str()),
            (Place::Written { line: 2, column: 1 }, "fluid.spacing")
        );
        assert!(message.contains("about 0.15 GiB"), "{message}");
        assert!(message.contains("the 0.09 GiB available"), "{message}");
        // Δx·sqrt(1.56) = 1.249 mm fits.
        assert!(message.contains("at least 1.249e-3 m"), "{message}");
        assert!(check_fits(at, &f, 0.001, Some(2e8)).is_ok());
        assert!(check_fits(at, &f, 0.001, None).is_ok());
    }
}
