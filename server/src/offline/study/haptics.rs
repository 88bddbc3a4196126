//! Haptics: how far the force a device renders moves away from the
//! reference when the solver hands the proxy a new contact model only every
//! `1/rate` seconds instead of every haptic tick.
//!
//! A [`SceneSimulation`] of `haptic_wcsph` is driven in-process (no IPC)
//! by a scripted device trajectory (a dip into the water, a horizontal
//! stroke, a rise), with the haptic loop at 1 kHz stepping a [`Proxy`]. At
//! every update the probe's target is set to the proxy's state, the solver
//! is stepped until its simulated time reaches the haptic clock, and its
//! contact model is handed to the proxy. The reference updates at every
//! tick.

use crate::haptics::proxy::Proxy;
use crate::runtime::{SceneSimulation, Simulation};
use crate::scene::{self, LoadedScene};
use anyhow::Result;
use nalgebra::Vector3;
use serde::Serialize;
use std::f64::consts::PI;
use std::time::Instant;

/// Haptic loop rate (Hz).
pub const HAPTIC_RATE: f64 = 1000.0;
/// Solver (contact model) update rates compared by the full study (Hz);
/// the last is the reference.
pub const RATES: [f64; 5] = [50.0, 100.0, 250.0, 500.0, 1000.0];
/// The rates of a quick study (Hz).
pub const QUICK_RATES: [f64; 3] = [50.0, 250.0, 1000.0];
/// The scene driven.
pub const SCENE: &str = "haptic_wcsph";

/// Length of the scripted trajectory (s).
pub const DURATION: f64 = 2.5;
/// Probe centre height above the water before and after the dip (m); the
/// free surface is at 0.06 m, the probe radius 0.015 m.
const Z_ABOVE: f64 = 0.09;
/// Probe centre height at the bottom of the dip (m): 3.5 cm under water.
const Z_DIPPED: f64 = 0.04;
/// Amplitude factor `S` of the horizontal stroke along x (m); the probe
/// reaches ±0.77 S.
const STROKE: f64 = 0.02;
/// Phase boundaries (s): hold, descend, stroke (one period), rise.
const PHASES: [f64; 4] = [0.2, 0.9, 1.9, DURATION];

/// Smooth step from 0 to 1 over `[0, 1]` (`(1 − cos πs)/2`) and its
/// derivative with respect to `s`.
pub fn ramp(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (0.5 * (1.0 - (PI * s).cos()), 0.5 * PI * (PI * s).sin())
}

/// Scripted device position (m) and velocity (m/s) at time `t` (s): hold
/// above the water, dip to [`Z_DIPPED`], stroke along x to +1.5 cm and
/// −1.5 cm and back, rise; position and velocity are continuous.
pub fn device(t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let [hold, down, stroke, up] = PHASES;
    let (mut x, mut vx) = (0.0, 0.0);
    let (z, vz) = if t < hold {
        (Z_ABOVE, 0.0)
    } else if t < down {
        let (s, ds) = ramp((t - hold) / (down - hold));
        let depth = Z_ABOVE - Z_DIPPED;
        (Z_ABOVE - depth * s, -depth * ds / (down - hold))
    } else if t < stroke {
        // x = S sin(2πs) sin(πs): out and back once, at rest at both ends.
        let period = stroke - down;
        let s = (t - down) / period;
        let (a, b) = (2.0 * PI * s, PI * s);
        x = STROKE * a.sin() * b.sin();
        vx = STROKE * (2.0 * PI * a.cos() * b.sin() + PI * a.sin() * b.cos()) / period;
        (Z_DIPPED, 0.0)
    } else {
        let (s, ds) = ramp((t - stroke) / (up - stroke));
        let depth = Z_ABOVE - Z_DIPPED;
        (Z_DIPPED + depth * s, depth * ds / (up - stroke))
    };
    (Vector3::new(x, 0.0, z), Vector3::new(vx, 0.0, vz))
}

/// Forces rendered at every tick of one run, and what the solver did.
struct Trace {
    forces: Vec<Vector3<f64>>,
    solver_steps: u64,
    wall_seconds: f64,
}

/// The daemon's solver and haptic threads stepped in one thread on
/// simulated time, free of how fast the machine is: at each of `ticks`
/// haptic ticks `now = n·dt`, every `ticks_per_update` ticks the probe's
/// target is set to the proxy's state, `sim` is stepped until its time
/// reaches `now` and its contact model is handed to the proxy; then the
/// proxy is stepped towards `device(now)` (position, velocity). Returns
/// the force rendered to the device at every tick.
pub fn replay(
    sim: &mut SceneSimulation,
    proxy: &mut Proxy,
    device: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>),
    ticks: usize,
    dt: f64,
    ticks_per_update: usize,
) -> Vec<Vector3<f64>> {
    let mut forces = Vec::with_capacity(ticks);
    for n in 0..ticks {
        let now = n as f64 * dt;
        if n.is_multiple_of(ticks_per_update) {
            sim.set_probe_target(0, proxy.position(), proxy.velocity());
            while sim.sim_time() < now {
                sim.step();
            }
            proxy.set_model(sim.contact_model(0), now);
        }
        let (x, v) = device(now);
        forces.push(proxy.step(&x, &v, now, dt).force);
    }
    forces
}

/// Runs the trajectory with a model update every `ticks_per_update` haptic
/// ticks.
fn trace(loaded: &LoadedScene, ticks_per_update: usize) -> Result<Trace> {
    let mut sim = SceneSimulation::new(loaded.clone())?;
    let mut proxy = Proxy::new(&loaded.scene.haptics, loaded.scene.haptics.profile()?);
    let dt = 1.0 / HAPTIC_RATE;
    let ticks = (DURATION * HAPTIC_RATE).round() as usize;
    proxy.reset(device(0.0).0);
    let start = Instant::now();
    let steps0 = sim.world().steps;
    let forces = replay(&mut sim, &mut proxy, device, ticks, dt, ticks_per_update);
    Ok(Trace {
        forces,
        solver_steps: sim.world().steps - steps0,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

/// Force error of one update rate against the reference.
#[derive(Clone, Debug, Serialize)]
pub struct RateRow {
    /// Contact-model update rate (Hz).
    pub rate: f64,
    /// RMS over the ticks of `|F − F_ref|` (N).
    pub rms_error: f64,
    /// Largest `|F − F_ref|` (N).
    pub max_error: f64,
    /// Solver steps of the run.
    pub solver_steps: u64,
    /// Wall-clock seconds of the run (solver and proxy).
    pub wall_seconds: f64,
}

/// The haptics part of the study.
#[derive(Clone, Debug, Serialize)]
pub struct HapticsStudy {
    /// Scene name.
    pub scene: String,
    /// Overrides of the scene.
    pub overrides: Vec<String>,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// RMS of the reference force magnitude (N), for scale.
    pub reference_rms_force: f64,
    /// Largest reference force magnitude (N).
    pub reference_max_force: f64,
    /// One row per rate compared.
    pub rows: Vec<RateRow>,
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (sum / n.max(1) as f64).sqrt()
}

/// Runs the reference and every rate of `rates` (Hz, each dividing
/// [`HAPTIC_RATE`]) on `haptic_wcsph` with `overrides`.
pub fn rates(overrides: &[String], rates: &[f64]) -> Result<HapticsStudy> {
    let loaded = scene::builtin(SCENE, overrides)?;
    let reference = trace(&loaded, 1)?;
    let mut rows = Vec::new();
    for &rate in rates {
        let every = (HAPTIC_RATE / rate).round().max(1.0) as usize;
        let own;
        let t = if every == 1 {
            &reference
        } else {
            own = trace(&loaded, every)?;
            &own
        };
        let errors: Vec<f64> = t
            .forces
            .iter()
            .zip(&reference.forces)
            .map(|(f, r)| (f - r).norm())
            .collect();
        let row = RateRow {
            rate,
            rms_error: rms(errors.iter().copied()),
            max_error: errors.iter().copied().fold(0.0, f64::max),
            solver_steps: t.solver_steps,
            wall_seconds: t.wall_seconds,
        };
        log::info!(
            "haptics at {rate} Hz: RMS force error {:.4} N, max {:.4} N",
            row.rms_error,
            row.max_error
        );
        rows.push(row);
    }
    Ok(HapticsStudy {
        scene: SCENE.to_owned(),
        overrides: overrides.to_vec(),
        fluid_particles: SceneSimulation::new(loaded)?.world().fluid_particle_count(),
        reference_rms_force: rms(reference.forces.iter().map(|f| f.norm())),
        reference_max_force: reference
            .forces
            .iter()
            .map(|f| f.norm())
            .fold(0.0, f64::max),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_velocity_is_the_derivative_of_its_position() {
        let h = 1e-6;
        for i in 1..250 {
            let t = i as f64 * 0.01;
            let (x0, _) = device(t - h);
            let (x1, _) = device(t + h);
            let (_, v) = device(t);
            assert!(((x1 - x0) / (2.0 * h) - v).norm() < 1e-4, "t = {t}");
        }
        assert!((device(0.0).0.z - Z_ABOVE).abs() < 1e-12);
        assert!((device(DURATION).0.z - Z_ABOVE).abs() < 1e-12);
    }
}
