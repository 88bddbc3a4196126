//! Plane Poiseuille flow (`server/scenes/channel_flow_2d.toml`) against the
//! analytic parabola, for several artificial viscosities α (eq. 7).
//!
//! The effective kinematic viscosity is `ν = α h c / 16` in 2D (see
//! `tests/tests/physics_poiseuille.rs`), so the steady profile is
//! `u(y) = f/(2ν) y_w (W' − y_w)` with `W' = W − Δx` between the stuck
//! first layers. The body force is scaled with α (`f = g α / 0.1`) so the
//! centreline speed stays at the scene's value (a tenth of the sound
//! speed); each run lasts five diffusion times `τ = W'²/(π² ν)` and the
//! profile is averaged over the last one.

use super::dam_break::Case;
use crate::scene;
use crate::sim::fluid::Method;
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::f64::consts::PI;
use std::time::Instant;

/// The scene.
pub const SCENE: &str = "channel_flow_2d";
/// Channel width W of the scene (m).
const WIDTH: f64 = 0.1;
/// Body force of the scene at α = 0.1 (m/s²).
const FORCE_AT_ALPHA_0_1: f64 = 9.81;
/// Run length and averaging window in diffusion times.
const RUN_TAUS: f64 = 5.0;
/// Solver steps between profile samples.
const SAMPLE_EVERY: u64 = 10;

/// One α of the Poiseuille sweep.
#[derive(Clone, Debug, Serialize)]
pub struct PoiseuilleRun {
    /// The case (scene and overrides).
    pub case: Case,
    /// Artificial viscosity α.
    pub alpha: f64,
    /// Effective viscosity `α h c / 16` (m²/s).
    pub nu: f64,
    /// Mean of the analytic profile over the profile bins (m/s; `f W'²/(12
    /// ν)` in the limit of fine bins).
    pub mean_analytic: f64,
    /// Measured mean velocity over the profile bins (m/s).
    pub mean_measured: f64,
    /// `|Q − Q_analytic| / Q_analytic` of the flow rate.
    pub flow_rate_error: f64,
    /// `sqrt(Σ (u − u_a)² / Σ u_a²)` over the profile bins.
    pub profile_error: f64,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Wall-clock seconds of the stepping loop.
    pub wall_seconds: f64,
}

impl PoiseuilleRun {
    /// Wall-clock seconds per simulated second.
    pub fn cost(&self) -> f64 {
        self.wall_seconds / self.sim_seconds.max(f64::MIN_POSITIVE)
    }
}

/// Runs the channel to steady state at each α of `alphas` (each with
/// [`super::sweeps::alpha_overrides`]).
pub fn sweep(alphas: &[f64]) -> Result<Vec<PoiseuilleRun>> {
    alphas.iter().map(|&a| run(a)).collect()
}

fn run(alpha: f64) -> Result<PoiseuilleRun> {
    let f = FORCE_AT_ALPHA_0_1 * alpha / 0.1;
    let mut set = super::sweeps::alpha_overrides(SCENE, alpha)?;
    set.push(format!("effects.body_force=[{f},0.0]"));
    let case = Case::new(SCENE, &set);
    let loaded = scene::builtin(SCENE, &case.overrides)?;
    let sampler = loaded
        .scene
        .output
        .profiles
        .clone()
        .context("channel_flow_2d has [output.profiles]")?
        .sampler::<2>()?;
    let dx = loaded.scene.fluid.as_ref().map_or(0.0, |fl| fl.spacing);
    let mut world = scene::build_world::<2>(&loaded)?;
    let Some(sph) = &world.fluid else {
        bail!("{SCENE} has no fluid");
    };
    let Method::Wcsph(wcsph) = &sph.method else {
        bail!("{SCENE}: the Poiseuille study measures WCSPH's artificial viscosity");
    };
    let nu = alpha * wcsph.kernel.h() as f64 * wcsph.eos.sound_speed_at_rest() as f64 / 16.0;
    let w = WIDTH - dx;
    let tau = w * w / (PI * PI * nu);
    let end = RUN_TAUS * tau;
    let centres = sampler.across_centres();
    let mut sums = vec![0.0; centres.len()];
    let mut counts = vec![0usize; centres.len()];
    let start = Instant::now();
    while world.time < end {
        world
            .step_checked()
            .with_context(|| format!("{SCENE} at α = {alpha}"))?;
        if !world.time.is_finite() {
            bail!("{SCENE} at α = {alpha}: time became {}", world.time);
        }
        if world.time > end - tau && world.steps.is_multiple_of(SAMPLE_EVERY) {
            let p = sampler.sample(&world);
            for b in 0..centres.len() {
                sums[b] += p.velocity[b] * p.velocity_counts[b] as f64;
                counts[b] += p.velocity_counts[b];
            }
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    let (mut err2, mut ref2, mut measured, mut analytic, mut bins) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (b, &y) in centres.iter().enumerate() {
        if counts[b] == 0 {
            continue;
        }
        let u = sums[b] / counts[b] as f64;
        let yw = y + 0.5 * WIDTH - 0.5 * dx;
        let ua = (f / (2.0 * nu) * yw * (w - yw)).max(0.0);
        err2 += (u - ua).powi(2);
        ref2 += ua * ua;
        measured += u;
        analytic += ua;
        bins += 1.0;
    }
    let (mean_measured, mean_bins) = (measured / bins, analytic / bins);
    log::info!(
        "Poiseuille α = {alpha}: mean u {mean_measured:.3} m/s vs {mean_bins:.3} m/s, {:.1} wall s",
        wall_seconds
    );
    Ok(PoiseuilleRun {
        case,
        alpha,
        nu,
        mean_analytic: mean_bins,
        mean_measured,
        flow_rate_error: (mean_measured - mean_bins).abs() / mean_bins,
        profile_error: (err2 / ref2).sqrt(),
        fluid_particles: world.fluid_particle_count(),
        sim_seconds: world.time,
        wall_seconds,
    })
}
