//! `sphaptic-server bench`: fluid particle-steps per second of the 3D dam
//! break at several sizes and thread counts. Each measurement runs in a
//! child process so its peak memory is its own.

use crate::scene::{self, AnyWorld};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// One measurement.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BenchResult {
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

/// Measures one configuration in this process.
pub fn measure(n: usize, threads: usize, seconds: f64) -> Result<BenchResult> {
    let spacing = spacing_for(n)?;
    let loaded = scene::builtin("dam_break_3d", &[format!("fluid.spacing={spacing}")])?;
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
        let mut steps = 0u64;
        while start.elapsed().as_secs_f64() < seconds || steps < 3 {
            world.step();
            steps += 1;
        }
        let wall = start.elapsed().as_secs_f64();
        let fluid = world.fluid_particle_count();
        let pps = fluid as f64 * steps as f64 / wall;
        let peak = peak_rss_bytes();
        Ok(BenchResult {
            requested_particles: n,
            fluid_particles: fluid,
            boundary_particles: world.boundary_particle_count(),
            threads,
            steps,
            wall_seconds: wall,
            particle_steps_per_second: pps,
            ns_per_particle_step: 1e9 / pps,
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
    seconds: f64,
    json: Option<&Path>,
) -> Result<()> {
    if let Ok(one) = std::env::var("SPHAPTIC_BENCH_ONE") {
        // Child mode: one measurement, JSON on stdout.
        let (n, t) = one
            .split_once(',')
            .context("SPHAPTIC_BENCH_ONE=N,THREADS")?;
        let r = measure(n.parse()?, t.parse()?, seconds)?;
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    let exe = std::env::current_exe()?;
    let mut results = Vec::new();
    println!("3D dam break, fluid particle-steps per second ({seconds} s per row)");
    println!(
        "{:>10} {:>10} {:>8} {:>14} {:>12} {:>10}",
        "particles", "boundary", "threads", "steps/s·part", "ns/part·step", "B/part"
    );
    for &n in particles {
        for &t in threads {
            let out = Command::new(&exe)
                .args(["bench", "--seconds", &seconds.to_string()])
                .env("SPHAPTIC_BENCH_ONE", format!("{n},{t}"))
                .output()?;
            if !out.status.success() {
                bail!(
                    "bench child failed: {}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            let r: BenchResult = serde_json::from_slice(&out.stdout)?;
            println!(
                "{:>10} {:>10} {:>8} {:>14.3e} {:>12.0} {:>10.0}",
                r.fluid_particles,
                r.boundary_particles,
                r.threads,
                r.particle_steps_per_second,
                r.ns_per_particle_step,
                r.bytes_per_particle
            );
            results.push(r);
        }
    }
    // Linear scaling: time per particle-step at the largest size over the smallest, per thread count.
    for &t in threads {
        let rows: Vec<&BenchResult> = results.iter().filter(|r| r.threads == t).collect();
        if let (Some(small), Some(large)) = (rows.first(), rows.last())
            && rows.len() > 1
        {
            {
                println!(
                    "{t} thread(s): ns per particle-step at {} / at {} = {:.2}",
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
