//! The `[fluid]` section (with `[[fluid.blocks]]` and `[domain]`): the
//! fluid's material and resolution, its lattice placement, its sound-speed
//! limits and the inert-block rule.
//!
//! ```toml
//! [fluid]
//! density = 1000.0             # ρ0 (kg/m³)
//! spacing = 0.01               # Δx (m); particle mass ρ0 Δx^D
//! [[fluid.blocks]]
//! min = [0.0, 0.0]
//! max = [0.1, 0.05]
//! [domain]                     # optional: the grid box and periodic axes
//! min = [-0.1, -0.1]
//! max = [0.2, 0.2]
//! periodic = ["x"]
//! ```

use super::bodies::clear_of_bodies;
use super::error::{SceneError, SceneText, invalid, positive, vec_d};
use super::memory::{Footprint, check_fits, memory_limit};
use super::rules::{Breach, Inert, Limits, Targets};
use crate::sim::body::DeformableBody;
use crate::sim::boundary::geometry::Surface;
use crate::sim::dfsph::{Dfsph, DfsphParameters};
use crate::sim::eos::Tait;
use crate::sim::fluid::interaction::MAX_PARTICLES;
use crate::sim::fluid::{Fluid, Method, MethodKind};
use crate::sim::fluid::{FluidParticles, SphParameters};
use crate::sim::grid::GridSpec;
use crate::sim::kernel::CubicSpline;
use crate::sim::world::World;
use crate::sim::{Real, VecD};
use serde::Deserialize;

/// The simulation box.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Lower corner (m), `dimension` components.
    pub min: Vec<f64>,
    /// Upper corner (m), `dimension` components.
    pub max: Vec<f64>,
    /// Periodic axes by name (`"x"`, `"y"`, `"z"`); the period is `max − min`.
    #[serde(default)]
    pub periodic: Vec<String>,
}

/// The fluid: material, resolution and initial blocks.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Rest density `ρ0` (kg/m³). Default 1000 (water).
    #[serde(default = "default_density")]
    pub density: f64,
    /// Initial particle spacing `Δx` (m); the particle mass is `ρ0 Δx^D`.
    pub spacing: f64,
    /// Boxes filled with particles on a lattice of step `spacing`, at rest,
    /// with hydrostatic density below each block's top; lattice points
    /// behind a wall are left out and those within half a spacing in front
    /// of one are moved out to half a spacing.
    pub blocks: Vec<BlockSpec>,
    /// Uniform initial pressure `p0` (Pa) added to the hydrostatic one: the
    /// density starts at eq. (8)'s inverse of `p0 + ρ0 g d`. A fluid held by
    /// walls on all sides (a pressurised pipe) keeps it, so its walls carry a
    /// normal load and hence Coulomb friction (eq. 22). Default 0.
    #[serde(default)]
    pub pressure: f64,
}

fn default_density() -> f64 {
    1000.0
}

/// A box of fluid.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockSpec {
    /// Lower corner (m).
    pub min: Vec<f64>,
    /// Upper corner (m).
    pub max: Vec<f64>,
}

/// Moves a lattice point may make away from walls before it is left out.
const PLACEMENT_MOVES: usize = 8;

/// The fluid of `spec`: particles on a lattice of step `fluid.spacing` in
/// each block, hydrostatic below its top along `gravity` (eq. 8 inverted),
/// carved against the `walls` and `bodies`; the equation of state from
/// `params` (the rule under eq. 9 unless `solver.sound_speed` is set) and
/// the neighbour grid over `domain`; with what each wall carved out of each
/// block (the walls that removed a point). `probe_samples` boundary
/// particles of the probes are counted in its memory estimate.
// Each argument is one section of the scene or one thing built from it.
#[allow(clippy::too_many_arguments)]
pub(super) fn build_fluid<const D: usize>(
    at: SceneText<'_>,
    spec: &FluidSpec,
    params: SphParameters,
    domain: Option<&DomainSpec>,
    gravity: Option<VecD<D>>,
    walls: &[&[Box<dyn Surface<D>>]],
    bodies: &[DeformableBody],
    probe_samples: f64,
) -> Result<(Fluid<D>, Vec<Carved>), SceneError> {
    positive(at, "fluid.spacing", spec.spacing)?;
    positive(at, "fluid.density", spec.density)?;
    if !(spec.pressure.is_finite() && spec.pressure >= 0.0) {
        return Err(invalid(
            at,
            "fluid.pressure",
            format!("must be finite and ≥ 0, got {}", spec.pressure),
        ));
    }
    if spec.blocks.is_empty() {
        return Err(invalid(
            at,
            "fluid.blocks",
            "a fluid needs at least one block".into(),
        ));
    }
    let dx = spec.spacing as Real;
    let rho0 = spec.density as Real;
    let mut blocks = Vec::new();
    for (i, b) in spec.blocks.iter().enumerate() {
        let min = vec_d::<D>(at, &format!("fluid.blocks.{i}.min"), &b.min)?;
        let max = vec_d::<D>(at, &format!("fluid.blocks.{i}.max"), &b.max)?;
        if (0..D).any(|k| max[k] - min[k] < dx) {
            return Err(invalid(
                at,
                &format!("fluid.blocks.{i}"),
                format!("every side must be at least one spacing ({dx} m)"),
            ));
        }
        blocks.push((min, max));
    }
    let g_norm = gravity.map_or(0.0, |g| g.norm());
    let g_dir = gravity.filter(|_| g_norm > 0.0).map(|g| g / g_norm);
    // Fluid height H along gravity, for the rule under eq. (9).
    let height = blocks
        .iter()
        .map(|(min, max)| g_dir.map_or(0.0, |d| (max - min).abs().dot(&d.abs())))
        .fold(0.0, Real::max);
    let eos = match params.sound_speed {
        Some(c) => {
            positive(at, "solver.sound_speed", c as f64)?;
            Tait::from_sound_speed(rho0, params.gamma, c)
        }
        None if g_norm > 0.0 => Tait::from_rule(rho0, params.gamma, g_norm, height),
        None => {
            return Err(invalid(at, "solver.sound_speed", "without gravity the rule under eq. (9) has no fluid height to work from: set solver.sound_speed (m/s), about 10× the fastest expected flow".into()));
        }
    };
    let h = params.h_over_spacing * dx;
    let kernel = CubicSpline::<D>::new(h);
    let mut bounds = blocks.clone();
    bounds.extend(walls.iter().copied().flatten().map(|s| s.bounds()));
    let (dmin, dmax, periodic) = grid_box::<D>(at, domain, &bounds, kernel.support())?;
    check_periodic_tiling(at, &blocks, dx, (dmin, dmax), periodic)?;
    let mut footprint = footprint(params, dx, &blocks, walls, (dmin, dmax), kernel.support());
    footprint.boundary += probe_samples;
    check_fits(at, &footprint, spec.spacing, memory_limit())?;
    if params.method == MethodKind::Wcsph && footprint.fluid > MAX_PARTICLES as f64 {
        return Err(invalid(
            at,
            "fluid.spacing",
            format!(
                "{:.3e} lattice points exceed the {MAX_PARTICLES} fluid particles WCSPH's packed \
                 neighbour indices can address; use a coarser spacing or smaller blocks",
                footprint.fluid
            ),
        ));
    }
    let mut particles = FluidParticles::<D> {
        mass: rho0 * dx.powi(D as i32),
        ..Default::default()
    };
    let mut carved = Vec::new();
    for (blocks_done, (min, max)) in blocks.iter().enumerate() {
        let counts: [usize; D] =
            std::array::from_fn(|k| ((max[k] - min[k]) / dx + 1e-4).floor() as usize);
        // The block's top along gravity, for hydrostatic initial density.
        let top = g_dir.map_or(0.0, |d| {
            (0..1usize << D)
                .map(|corner| {
                    let c = VecD::<D>::from_fn(
                        |k, _| if corner >> k & 1 == 1 { max[k] } else { min[k] },
                    );
                    c.dot(&d)
                })
                .fold(Real::INFINITY, Real::min)
        });
        let total: usize = counts.iter().product();
        // Lattice points behind a wall are left out, so a box block fills a
        // tube or clips to a mesh; points less than half a spacing in front
        // of a wall (where the contact law would start compressed) move out
        // along its normal to half a spacing, where fluid rests against a
        // wall, and again from the next wall that is then too close (a
        // polygon's corner: dropping such points left a 32-sided tube's fill
        // 7 % short of its volume, which a pressurised fluid expands into),
        // and are left out only if that does not settle in a few moves.
        let reach = (max - min).norm() + dx;
        let too_close = |x: &VecD<D>| {
            walls.iter().enumerate().find_map(|(w, surfaces)| {
                surfaces.iter().find_map(|s| {
                    s.closest(*x, reach)
                        .filter(|hit| hit.distance < 0.499 * dx)
                        .map(|hit| (w, hit))
                })
            })
        };
        // The wall behind which a point lies and its distance from that
        // wall's surface, or `None` when the point does not settle.
        let place = |mut x: VecD<D>| {
            for moves in 0..=PLACEMENT_MOVES {
                match too_close(&x) {
                    None => return Ok(x),
                    Some((w, hit)) if hit.distance < 0.0 && moves == 0 => {
                        return Err(Some((w, (x - hit.point).norm())));
                    }
                    Some((_, hit)) => x += hit.normal * (0.5 * dx - hit.distance),
                }
            }
            Err(None)
        };
        let first = carved.len();
        carved.extend((0..walls.len()).map(|wall| Carved {
            block: blocks_done,
            wall,
            lattice: total,
            removed: 0,
            far: 0,
        }));
        for n in 0..total {
            let mut rem = n;
            let lattice = VecD::<D>::from_fn(|k, _| {
                let i = rem % counts[k];
                rem /= counts[k];
                min[k] + (i as Real + 0.5) * dx
            });
            let x = match place(lattice) {
                Ok(x) => x,
                Err(behind) => {
                    if let Some((w, distance)) = behind {
                        let c = &mut carved[first + w];
                        c.removed += 1;
                        c.far += usize::from(distance > FAR_SPACINGS * dx);
                    }
                    continue;
                }
            };
            if !clear_of_bodies(bodies, &x) {
                continue;
            }
            let depth = g_dir.map_or(0.0, |d| x.dot(&d) - top).max(0.0);
            particles.push(
                x,
                eos.density_at_pressure(spec.pressure as Real + rho0 * g_norm * depth),
            );
        }
    }
    let grid = GridSpec::new(dmin, dmax, kernel.support(), periodic, params.grid_reach);
    carved.retain(|c| c.removed > 0);
    let block_volume: Real = blocks.iter().map(|(min, max)| (max - min).product()).sum();
    let mut fluid = match params.method {
        MethodKind::Wcsph => Fluid::wcsph(params, kernel, eos, particles, dx, grid),
        MethodKind::Dfsph => {
            let dfsph = Dfsph::new(
                dfsph_parameters(&params),
                kernel,
                grid,
                rho0,
                vec![],
                vec![],
                0,
            );
            Fluid::new(particles, dx, Method::Dfsph(dfsph))
        }
    };
    fluid.block_volume = block_volume;
    Ok((fluid, carved))
}

/// Lattice points removed behind a wall farther than this many spacings
/// from its surface are reported ([`Carved::far`]).
pub(super) const FAR_SPACINGS: Real = 3.0;

/// The lattice points of one block that one wall removed (they lay behind
/// it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Carved {
    /// Index of the block in `fluid.blocks`.
    pub block: usize,
    /// Index of the wall in `walls`.
    pub wall: usize,
    /// Lattice points of the block.
    pub lattice: usize,
    /// Points the wall removed.
    pub removed: usize,
    /// Of those, the ones farther than [`FAR_SPACINGS`] from the wall's
    /// surface (behind a plane's infinite extension, past its square).
    pub far: usize,
}

/// What the world of these blocks at `spacing` (m), walls and grid box will hold
/// ([`Footprint`]): every lattice point of the blocks (an upper bound on
/// the particles carving leaves), every wall's surface sampled at half the
/// spacing as boundary particles would be (an upper bound: compliant walls
/// keep none), the grid's cells of size `support / grid_reach`; all in
/// `f64`, so a scene of absurd size is counted, not overflowed.
fn footprint<const D: usize>(
    params: SphParameters,
    spacing: Real,
    blocks: &[(VecD<D>, VecD<D>)],
    walls: &[&[Box<dyn Surface<D>>]],
    (dmin, dmax): (VecD<D>, VecD<D>),
    support: Real,
) -> Footprint {
    let dx = f64::from(spacing);
    let lattice: f64 = blocks
        .iter()
        .map(|(min, max)| {
            (0..D)
                .map(|k| (f64::from(max[k] - min[k]) / dx + 1e-4).floor())
                .product::<f64>()
        })
        .sum();
    let area: f64 = walls
        .iter()
        .copied()
        .flatten()
        .map(|s| f64::from(s.area()))
        .sum();
    let cell = f64::from(support) / f64::from(params.grid_reach.max(1));
    Footprint {
        dimension: D,
        method: params.method,
        h_over_spacing: f64::from(params.h_over_spacing),
        neighbour_skin: f64::from(params.neighbour_skin),
        threads: rayon::current_num_threads(),
        fluid: lattice,
        boundary: area / (0.5 * dx).powi(D as i32 - 1),
        cells: (0..D)
            .map(|k| (f64::from(dmax[k] - dmin[k]) / cell).ceil().max(1.0))
            .product(),
    }
}

/// The DFSPH parameters of the `[solver]` section: the step bounds and
/// Courant number every method shares, and the implicit method's keys.
fn dfsph_parameters(p: &SphParameters) -> DfsphParameters {
    DfsphParameters {
        cfl: p.cfl,
        dt_max: p.dt_max,
        dt_min: p.dt_min,
        density_tolerance: p.density_tolerance,
        divergence_tolerance: p.divergence_tolerance,
        max_density_iterations: p.max_iterations,
        max_divergence_iterations: p.max_iterations,
        viscosity: p.viscosity,
        relaxation: p.relaxation,
        warm_start: p.warm_start,
        neighbour_skin: p.neighbour_skin,
        ..DfsphParameters::default()
    }
}

/// Rejects a fluid block that spans a periodic axis with a lattice that does
/// not tile the period: the `floor(period / Δx)` layers would leave a gap at
/// the seam (or, rounded up, an overlap), and the fluid would expand into it
/// within a few sound crossings, losing its `fluid.pressure` (and with it the
/// walls' Coulomb grip) and disturbing the flow at the seam.
fn check_periodic_tiling<const D: usize>(
    at: SceneText<'_>,
    blocks: &[(VecD<D>, VecD<D>)],
    dx: Real,
    (dmin, dmax): (VecD<D>, VecD<D>),
    periodic: [bool; D],
) -> Result<(), SceneError> {
    for k in (0..D).filter(|&k| periodic[k]) {
        let period = dmax[k] - dmin[k];
        let layers = (period / dx).round();
        let spans = |(min, max): &(VecD<D>, VecD<D>)| max[k] - min[k] > period - 0.5 * dx;
        if blocks.iter().any(spans) && (period - layers * dx).abs() > 1e-3 * dx {
            let axis = ["x", "y", "z"][k];
            return Err(invalid(
                at,
                "fluid.spacing",
                format!(
                    "{dx} m does not tile the periodic {axis} period of {period} m ({:.2} spacings): \
                     the fluid would expand into the gap at the seam and lose its pressure; \
                     use {} m ({layers} layers) or make the period a multiple of the spacing",
                    period / dx,
                    period / layers.max(1.0)
                ),
            ));
        }
    }
    Ok(())
}

/// The simulation box: the scene's `[domain]` (refused when it has no
/// extent along some axis), or the bounds of the fluid blocks and walls
/// with a margin of four supports.
fn grid_box<const D: usize>(
    at: SceneText<'_>,
    domain: Option<&DomainSpec>,
    blocks: &[(VecD<D>, VecD<D>)],
    support: Real,
) -> Result<(VecD<D>, VecD<D>, [bool; D]), SceneError> {
    let mut periodic = [false; D];
    match domain {
        Some(d) => {
            let min = vec_d::<D>(at, "domain.min", &d.min)?;
            let max = vec_d::<D>(at, "domain.max", &d.max)?;
            if let Some(k) = (0..D).find(|&k| max[k] <= min[k]) {
                return Err(invalid(
                    at,
                    "domain.max",
                    format!(
                        "the domain has no extent along {}: max = {} m is not above min = {} m \
                         (the neighbour grid would clamp every particle into one layer of cells); \
                         make max exceed min on every axis, or leave `[domain]` out to fit it \
                         to the blocks and walls",
                        ["x", "y", "z"][k],
                        max[k],
                        min[k]
                    ),
                ));
            }
            for axis in &d.periodic {
                let k = match axis.as_str() {
                    "x" => 0,
                    "y" => 1,
                    "z" if D == 3 => 2,
                    other => {
                        return Err(invalid(
                            at,
                            "domain.periodic",
                            format!(
                                "unknown axis `{other}` (use x, y{})",
                                if D == 3 { ", z" } else { "" }
                            ),
                        ));
                    }
                };
                if max[k] - min[k] < 3.0 * support {
                    return Err(invalid(
                        at,
                        "domain.periodic",
                        format!(
                            "a periodic axis needs a length of at least 3 kernel supports ({} m)",
                            3.0 * support
                        ),
                    ));
                }
                periodic[k] = true;
            }
            Ok((min, max, periodic))
        }
        None => {
            let mut min = VecD::<D>::repeat(Real::INFINITY);
            let mut max = VecD::<D>::repeat(Real::NEG_INFINITY);
            for (a, b) in blocks {
                min = min.inf(a);
                max = max.sup(b);
            }
            let margin = VecD::<D>::repeat(4.0 * support);
            Ok((min - margin, max + margin, periodic))
        }
    }
}

/// The WCSPH step of the fluid at rest above `solver.dt_min`: the signal
/// criterion `cfl·h/(c_s(1 + 0.6α))` and the viscous-diffusion criterion
/// `(D + 2)h/(4αc_s)` (`sim::fluid::time_step`). Both scale as `1/c_s`, so
/// `c_s ≤ c_s·dt_rest/dt_min` holds.
pub(super) fn sound_speed_within_step(l: &Limits) -> Option<Breach> {
    let (c, rest) = (l.sound_speed?, l.rest_step?);
    let dt_min = l.dt_min;
    let dt_rest = f64::from(rest.signal.min(rest.diffusion));
    let c_max = c * dt_rest / dt_min;
    (dt_rest < dt_min).then(|| Breach {
        key: "solver.sound_speed".into(),
        limit: format!(
            "c_s = {c:.4e} m/s needs a step below solver.dt_min = {dt_min:e} s: at rest the signal \
             criterion cfl·h/(c_s(1 + 0.6α)) is {:.3e} s and the viscous-diffusion criterion \
             (D + 2)h/(4αc_s) is {:.3e} s",
            rest.signal, rest.diffusion
        ),
        holds: Some(format!(
            "c_s ≤ {c_max:.4e} m/s would hold (or lower solver.alpha, or solver.dt_min)"
        )),
    })
}

/// The sound speed from below: above the free-fall speed `sqrt(2 g H)` of
/// the tallest block along `gravity` (the flow must stay subsonic for the
/// weakly compressible model of eq. 9).
pub(super) fn sound_speed_subsonic(
    fluid: Option<&FluidSpec>,
    gravity: Option<&[f64]>,
    l: &Limits,
) -> Option<Breach> {
    let (fluid, g, c) = (fluid?, gravity?, l.sound_speed?);
    let g_norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
    if g_norm <= 0.0 {
        return None;
    }
    let height = fluid
        .blocks
        .iter()
        .map(|b| {
            (0..g.len())
                .map(|k| ((b.max[k] - b.min[k]) * g[k] / g_norm).abs())
                .sum::<f64>()
        })
        .fold(0.0, f64::max);
    let v_fall = (2.0 * g_norm * height).sqrt();
    (c <= v_fall).then(|| Breach {
        key: "solver.sound_speed".into(),
        limit: format!(
            "c_s = {c:.4} m/s does not exceed the free-fall speed sqrt(2gH) = {v_fall:.4} m/s \
             of the {height} m fluid column, so the flow would be supersonic for the weakly \
             compressible model"
        ),
        holds: Some(format!(
            "c_s ≥ {:.4} m/s (10·sqrt(2gH), eq. 9) keeps density \
             variations near 1 %, anything above {v_fall:.4} m/s at least keeps it subsonic",
            10.0 * v_fall
        )),
    })
}

/// Per block of `spec`: whether fluid particles of `world` lie in its box.
/// Carving moves a lattice point at most half a spacing, and lattice points
/// start half a spacing inside their block, so a block's particles stay in
/// its closed box.
pub(super) fn blocks_filled<const D: usize>(
    spec: Option<&FluidSpec>,
    world: &World<D>,
) -> Vec<bool> {
    let (Some(spec), Some(sph)) = (spec, &world.fluid) else {
        return Vec::new();
    };
    spec.blocks
        .iter()
        .map(|b| {
            let slack = 1e-3 * spec.spacing;
            sph.particles.positions.iter().any(|x| {
                (0..D).all(|k| {
                    let xk = f64::from(x[k]);
                    xk >= b.min[k] - slack && xk <= b.max[k] + slack
                })
            })
        })
        .collect()
}

/// A `[[fluid.blocks]]` box left without a particle by carving (every
/// lattice point behind a wall, inside a body or too close to one).
pub(super) fn empty_fluid_blocks(t: &Targets) -> Vec<Inert> {
    t.block_filled
        .iter()
        .enumerate()
        .filter(|(_, filled)| !**filled)
        .map(|(i, _)| Inert {
            key: format!("fluid.blocks.{i}"),
            message: "holds no fluid particle: every lattice point lies behind a wall, inside \
                      a body or within half a spacing of one; move the block in front of the \
                      walls (on their fluid side) and clear of the bodies"
                .into(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::error::KeyPlaces;
    use super::*;
    use crate::sim::fluid::interaction::InteractionStats;
    use crate::sim::fluid::time_step::{StepInputs, StepLimits};

    const AT: SceneText<'static> = SceneText {
        origin: "t.toml",
        places: &KeyPlaces::NONE,
    };

    /// One block `[0, x_max] × [0, 0.05]` of water at spacing `dx` (m).
    fn spec(dx: f64, x_max: f64) -> FluidSpec {
        FluidSpec {
            density: 1000.0,
            spacing: dx,
            blocks: vec![BlockSpec {
                min: vec![0.0, 0.0],
                max: vec![x_max, 0.05],
            }],
            pressure: 0.0,
        }
    }

    fn fluid(spec: &FluidSpec, domain: Option<&DomainSpec>) -> Result<Fluid<2>, SceneError> {
        let gravity = Some(VecD::<2>::new(0.0, -9.81));
        build_fluid::<2>(
            AT,
            spec,
            SphParameters::default(),
            domain,
            gravity,
            &[],
            &[],
            0.0,
        )
        .map(|(fluid, _)| fluid)
    }

    #[test]
    fn lattice_fills_a_box_with_one_particle_per_cell_at_hydrostatic_density() {
        let sph = fluid(&spec(0.01, 0.1), None).unwrap();
        let p = &sph.particles;
        // 0.1 / 0.01 × 0.05 / 0.01 cells, one particle at each centre.
        assert_eq!(p.positions.len(), 10 * 5);
        assert!((p.mass - 1000.0 * 0.01 * 0.01).abs() < 1e-6);
        assert!((p.positions[0] - VecD::<2>::new(0.005, 0.005)).norm() < 1e-6);
        assert!((p.positions[49] - VecD::<2>::new(0.095, 0.045)).norm() < 1e-6);
        // The bottom row lies 0.045 m below the top: p = ρ0 g d = 441.45 Pa.
        let pressures = sph.pressures();
        let bottom = pressures[0];
        assert!((bottom - 441.45).abs() < 0.5, "{bottom}");
        let top = pressures[49];
        assert!((top - 1000.0 * 9.81 * 0.005).abs() < 0.5, "{top}");
    }

    #[test]
    fn lattice_spanning_a_periodic_axis_that_it_does_not_tile_is_rejected_naming_the_spacing() {
        let domain = DomainSpec {
            min: vec![0.0, -0.1],
            max: vec![0.1, 0.2],
            periodic: vec!["x".into()],
        };
        // 0.1 m / 0.007 m = 14.29 layers: a gap at the seam.
        let Err(SceneError::Invalid { key, message, .. }) = fluid(&spec(0.007, 0.1), Some(&domain))
        else {
            panic!("a period of 14.29 spacings must be rejected");
        };
        assert_eq!(key, "fluid.spacing");
        assert!(
            message.contains("does not tile the periodic x period of 0.1 m (14.29 spacings)"),
            "{message}"
        );
        // 0.1 m / 0.01 m = 10 layers tile the period.
        let sph = fluid(&spec(0.01, 0.1), Some(&domain)).unwrap();
        assert_eq!(sph.particles.positions.len(), 50);
        // A block that does not span the period needs no tiling.
        assert!(fluid(&spec(0.007, 0.05), Some(&domain)).is_ok());
    }

    /// The limits of a fluid at rest with `h = 0.013 m`, `cfl = 0.4`,
    /// `dt_min = 1 µs`, sound speed `c` (m/s) and artificial viscosity `α`.
    fn rest_limits(c: Real, alpha: Real) -> Limits {
        let inputs = StepInputs {
            h: 0.013,
            spacing: 0.01,
            cfl: 0.4,
            alpha,
            beta: 10.0,
            sound_speed_at_rest: c,
        };
        let rest = InteractionStats {
            max_sound_speed: c,
            max_approach_speed: 0.0,
        };
        Limits {
            dt_min: 1e-6,
            cfl: 0.4,
            h: Some(0.013),
            sound_speed: Some(f64::from(c)),
            rest_step: Some(StepLimits::new::<2>(&inputs, &rest, 0.0, 0.0)),
            ..Limits::default()
        }
    }

    #[test]
    fn sound_speed_rules_name_the_limit_and_the_speed_that_holds() {
        // Without α: c_s ≤ 0.4·0.013/1e-6 = 5200 m/s.
        let limits = rest_limits(5300.0, 0.0);
        let breach = sound_speed_within_step(&limits).unwrap();
        assert_eq!(breach.key, "solver.sound_speed");
        assert_eq!(
            breach.holds.as_deref(),
            Some("c_s ≤ 5.2000e3 m/s would hold (or lower solver.alpha, or solver.dt_min)")
        );
        assert_eq!(sound_speed_within_step(&rest_limits(5100.0, 0.0)), None);
        // At α = 10 the signal speed at rest is 7 c_s: c_s ≤ 5200/7 m/s.
        let breach = sound_speed_within_step(&rest_limits(1000.0, 10.0)).unwrap();
        assert!(
            breach
                .holds
                .as_deref()
                .unwrap()
                .starts_with("c_s ≤ 7.4286e2 m/s"),
            "{breach:?}"
        );
        assert_eq!(sound_speed_within_step(&rest_limits(740.0, 10.0)), None);
        // A 0.05 m column under 9.81 m/s²: sqrt(2gH) = 0.9905 m/s.
        let slow = Limits {
            sound_speed: Some(0.9),
            ..limits
        };
        let g = [0.0, -9.81];
        let breach = sound_speed_subsonic(Some(&spec(0.01, 0.1)), Some(&g), &slow).unwrap();
        assert!(
            breach.limit.contains("sqrt(2gH) = 0.9905 m/s"),
            "{}",
            breach.limit
        );
        assert_eq!(
            sound_speed_subsonic(Some(&spec(0.01, 0.1)), None, &slow),
            None
        );
    }
}
