//! `sphaptic-server bench`: fluid particle-steps per second and simulated
//! seconds per wall second of the 3D dam break at several sizes, thread
//! counts and fluid methods. Each measurement runs in a child process so its
//! peak memory is its own.

use crate::scene::{self, AnyWorld};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// One measurement.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BenchResult {
    /// Fluid method (`solver.method`).
    pub method: String,
    /// Requested fluid particle count.
    pub requested_particles: usize,
    /// Actual fluid particles.
    pub fluid_particles: usize,
    /// Boundary particles.
    pub boundary_particles: usize,
    /// Worker threads.
    pub threads: usize,
    /// Steps measured.
    pub steps: u64,
    /// Wall-clock seconds measured.
    pub wall_seconds: f64,
    /// Fluid particle-steps per second.
    pub particle_steps_per_second: f64,
    /// Nanoseconds per fluid particle-step.
    pub ns_per_particle_step: f64,
    /// Simulated seconds of the measured steps.
    pub sim_seconds: f64,
    /// Simulated seconds per wall-clock second.
    pub sim_per_wall: f64,
    /// Mean time step (s).
    pub mean_dt: f64,
    /// Pressure-solve iterations per step (both solves; 0 for WCSPH).
    pub iterations_per_step: f64,
    /// Peak resident memory of the process (bytes).
    pub peak_rss_bytes: u64,
    /// Peak resident memory per fluid particle (bytes).
    pub bytes_per_particle: f64,
}

/// The particle spacing that gives about `n` fluid particles in the
/// built-in 3D dam break (a column `a × 2a × w`).
fn spacing_for(n: usize) -> Result<f64> {
    let loaded = scene::builtin("dam_break_3d", &[])?;
    let fluid = loaded
        .scene
        .fluid
        .as_ref()
        .context("dam_break_3d has a fluid")?;
    let volume: f64 = fluid
        .blocks
        .iter()
        .map(|b| {
            b.min
                .iter()
                .zip(&b.max)
                .map(|(a, b)| b - a)
                .product::<f64>()
        })
        .sum();
    Ok((volume / n as f64).cbrt())
}

/// The overrides that select `method` on the dam break (and on the other
/// scenes the study compares the methods on): DFSPH at SPlisHSPlasH's 1 ms
/// step bound, in place of the dam breaks' `dt_max = 1e-4 s`, which is a
/// bound of the sound-speed step DFSPH does not take.
pub fn method_overrides(method: &str) -> Result<Vec<String>> {
    Ok(match method {
        "wcsph" => vec![],
        "dfsph" => vec![
            "solver.method=\"dfsph\"".into(),
            "solver.dt_max=0.001".into(),
        ],
        other => bail!("unknown method `{other}` (known: wcsph, dfsph)"),
    })
}

/// Measures one configuration in this process.
pub fn measure(n: usize, threads: usize, method: &str, seconds: f64) -> Result<BenchResult> {
    let spacing = spacing_for(n)?;
    let mut overrides = vec![format!("fluid.spacing={spacing}")];
    overrides.extend(method_overrides(method)?);
    let loaded = scene::builtin("dam_break_3d", &overrides)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        let AnyWorld::Three(mut world) = scene::build(&loaded)? else {
            bail!("dam_break_3d is 3D");
        };
        // Warm up: first steps touch fresh memory.
        for _ in 0..3 {
            world.step();
        }
        let start = Instant::now();
        let t0 = world.time;
        let mut steps = 0u64;
        let mut iterations = 0u64;
        while start.elapsed().as_secs_f64() < seconds || steps < 3 {
            world.step();
            steps += 1;
            if let Some(s) = world
                .fluid
                .as_ref()
                .and_then(|f| f.method.get().pressure_solve())
            {
                iterations += u64::from(s.density_iterations + s.divergence_iterations);
            }
        }
        let sim = world.time - t0;
        let wall = start.elapsed().as_secs_f64();
        let fluid = world.fluid_particle_count();
        let pps = fluid as f64 * steps as f64 / wall;
        let peak = peak_rss_bytes();
        Ok(BenchResult {
            method: method.into(),
            requested_particles: n,
            fluid_particles: fluid,
            boundary_particles: world.boundary_particle_count(),
            threads,
            steps,
            wall_seconds: wall,
            particle_steps_per_second: pps,
            ns_per_particle_step: 1e9 / pps,
            sim_seconds: sim,
            sim_per_wall: sim / wall,
            mean_dt: sim / steps as f64,
            iterations_per_step: iterations as f64 / steps as f64,
            peak_rss_bytes: peak,
            bytes_per_particle: peak as f64 / fluid as f64,
        })
    })
}

/// Peak resident set size of this process (`VmHWM`), 0 where unknown.
fn peak_rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// Runs every configuration in a child process, prints a table and
/// optionally writes JSON.
pub fn run(
    particles: &[usize],
    threads: &[usize],
    methods: &[String],
    seconds: f64,
    json: Option<&Path>,
) -> Result<()> {
    if let Ok(one) = std::env::var("SPHAPTIC_BENCH_ONE") {
        // Child mode: one measurement, JSON on stdout.
        let mut parts = one.split(',');
        let (Some(n), Some(t), Some(m)) = (parts.next(), parts.next(), parts.next()) else {
            bail!("SPHAPTIC_BENCH_ONE=N,THREADS,METHOD");
        };
        let r = measure(n.parse()?, t.parse()?, m, seconds)?;
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    for m in methods {
        method_overrides(m)?;
    }
    let exe = std::env::current_exe()?;
    let mut results = Vec::new();
    println!("3D dam break, fluid particle-steps per second ({seconds} s per row)");
    println!(
        "{:>6} {:>9} {:>9} {:>7} {:>13} {:>12} {:>9} {:>10} {:>8} {:>7}",
        "method",
        "particles",
        "boundary",
        "threads",
        "part·steps/s",
        "ns/part·step",
        "mean dt",
        "sim s/s",
        "it/step",
        "B/part"
    );
    for m in methods {
        for &n in particles {
            for &t in threads {
                let r = child(&exe, n, t, m, seconds)?;
                println!(
                    "{:>6} {:>9} {:>9} {:>7} {:>13.3e} {:>12.0} {:>9.2e} {:>10.4} {:>8.2} {:>7.0}",
                    r.method,
                    r.fluid_particles,
                    r.boundary_particles,
                    r.threads,
                    r.particle_steps_per_second,
                    r.ns_per_particle_step,
                    r.mean_dt,
                    r.sim_per_wall,
                    r.iterations_per_step,
                    r.bytes_per_particle
                );
                results.push(r);
            }
        }
    }
    // Linear scaling: time per particle-step at the largest size over the
    // smallest, per method and thread count.
    for m in methods {
        for &t in threads {
            let rows: Vec<&BenchResult> = results
                .iter()
                .filter(|r| r.threads == t && &r.method == m)
                .collect();
            if let (Some(small), Some(large)) = (rows.first(), rows.last())
                && rows.len() > 1
            {
                println!(
                    "{m}, {t} thread(s): ns per particle-step at {} / at {} = {:.2}",
                    large.fluid_particles,
                    small.fluid_particles,
                    large.ns_per_particle_step / small.ns_per_particle_step
                );
            }
        }
    }
    if let Some(path) = json {
        std::fs::write(path, serde_json::to_string_pretty(&results)?)?;
    }
    Ok(())
}

/// One measurement in a child process.
fn child(exe: &Path, n: usize, threads: usize, method: &str, seconds: f64) -> Result<BenchResult> {
    let out = Command::new(exe)
        .args(["bench", "--seconds", &seconds.to_string()])
        .env("SPHAPTIC_BENCH_ONE", format!("{n},{threads},{method}"))
        .output()?;
    if !out.status.success() {
        bail!(
            "bench child failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(serde_json::from_slice(&out.stdout)?)
}
