//! `sphaptic-probe`: a scripted probe client. Drives a probe along a script
//! (TOML file or preset) at a fixed rate, logs a CSV of time, pose, force and
//! round trip, and prints a summary.
//!
//! `sphaptic-probe [SCRIPT.toml | --preset dip|stir|plunge] [--instance NAME]
//!  [--probe-id N] [--origin X,Y,Z] [--rate HZ] [--csv FILE] [--loop-for SECONDS]
//!  [--max-force N] [--max-force-rate N/S] [--max-stiffness N/M] [--max-damping NS/M]`
//!
//! The `--max-*` flags state the device's own limits to the server in every
//! pose (`ClientBuilder::device_limits`; any not given is left to the
//! scene's profile, none given states none).
//!
//! SIGINT (Ctrl-C) or SIGTERM ends the loop before the next tick: zero force
//! is commanded, the CSV is completed and flushed (one row per tick run),
//! the summary is printed after a `stopped by SIGINT after T s` line, and
//! the exit status is 0. A second signal ends the process at once.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Parser;
use sphaptic_client::cli::DeviceLimitArgs;
use sphaptic_client::script::{Script, ScriptedDevice};
use sphaptic_client::signals::{received_signal, signal_name, stop_on_termination_signals};
use sphaptic_client::{Client, DeviceLoop, Tick};

#[derive(Parser, Debug)]
#[command(version, about = "Scripted probe client for a sphaptic server")]
struct Args {
    /// Script file (TOML); see `sphaptic_client::script` for the format.
    script: Option<PathBuf>,
    /// Built-in script instead of a file: dip, stir or plunge.
    #[arg(long, conflicts_with = "script")]
    preset: Option<String>,
    /// Server instance.
    #[arg(long, default_value = "default")]
    instance: String,
    /// Probe to drive.
    #[arg(long, default_value_t = 0)]
    probe_id: u32,
    /// Scene point the script's origin maps to (m), e.g. the fluid surface centre.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, default_values_t = [0.0, 0.0, 0.0])]
    origin: Vec<f64>,
    /// Loop rate (Hz).
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// CSV log: t, position, force, round trip (µs), flags.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Run this long (s), repeating the script; default one pass.
    #[arg(long)]
    loop_for: Option<f64>,
    /// Watchdog timeout (ms): zero force after this long without an answer.
    #[arg(long, default_value_t = 10.0)]
    watchdog_ms: f64,
    /// iceoryx2 file prefix (must match the server's).
    #[arg(long)]
    iox2_prefix: Option<String>,
    #[command(flatten)]
    limits: DeviceLimitArgs,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    // Before connecting, so a Ctrl-C at any point ends the run cleanly.
    let stop = stop_on_termination_signals().context("installing the SIGINT/SIGTERM handler")?;
    let script = match (&args.script, &args.preset) {
        (Some(path), _) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            Script::from_toml(&text)?
        }
        (None, Some(name)) => Script::preset(name)?,
        (None, None) => bail!("give a SCRIPT file or --preset dip|stir|plunge"),
    };
    let trajectory = script.compile()?;
    let [ox, oy, oz] = args.origin[..] else {
        bail!("--origin takes three comma-separated numbers, e.g. --origin 0,0,0.06");
    };
    let period = trajectory.duration();
    let duration = args.loop_for.unwrap_or(period);
    let mut client = args
        .limits
        .state_in(
            Client::builder()
                .instance(&args.instance)
                .probe_id(args.probe_id)
                .iceoryx2_prefix(args.iox2_prefix.as_deref()),
        )
        .connect()?;
    let mut csv = match &args.csv {
        Some(path) => {
            let mut f = std::io::BufWriter::new(
                std::fs::File::create(path)
                    .with_context(|| format!("creating {}", path.display()))?,
            );
            writeln!(f, "t,x,y,z,fx,fy,fz,round_trip_us,flags")?;
            Some(f)
        }
        None => None,
    };
    let mut device = ScriptedDevice::new(trajectory, [ox, oy, oz]);
    let mut peak = [0.0f64; 3];
    let mut write_error = None;
    let mut last_t = 0.0;
    let stats = DeviceLoop::new(args.rate)
        .watchdog_timeout(Duration::from_secs_f64(args.watchdog_ms * 1e-3))
        .run_until(
            &mut client,
            &mut device,
            Some(Duration::from_secs_f64(duration)),
            stop,
            |tick: &Tick| {
                last_t = tick.t;
                for (p, f) in peak.iter_mut().zip(tick.commanded) {
                    if f.abs() > p.abs() {
                        *p = f;
                    }
                }
                if let Some(f) = csv.as_mut() {
                    let [x, y, z] = tick.pose.position;
                    let [fx, fy, fz] = tick.commanded;
                    let rt = tick
                        .round_trip_ns
                        .map(|n| format!("{:.1}", n as f64 * 1e-3))
                        .unwrap_or_default();
                    let flags = tick.answer.map(|a| a.flags).unwrap_or(0);
                    if let Err(e) = writeln!(
                        f,
                        "{:.6},{x:.6},{y:.6},{z:.6},{fx:.6},{fy:.6},{fz:.6},{rt},{flags}",
                        tick.t
                    ) {
                        write_error.get_or_insert(e);
                    }
                }
            },
        )?;
    if let Some(e) = write_error {
        bail!("writing the CSV failed: {e}");
    }
    if let Some(mut f) = csv {
        f.flush()?;
    }
    if stats.stopped {
        let by = received_signal().map_or("the stop flag".into(), signal_name);
        println!("sphaptic-probe: stopped by {by} after {last_t:.3} s");
    }
    let us = |q: f64| stats.round_trip_ns.value_at_quantile(q) as f64 * 1e-3;
    let [lx, ly, lz] = device.last_force();
    println!(
        "sphaptic-probe: {} ticks at {} Hz, round trip p50 {:.1} µs p99 {:.1} µs max {:.1} µs, \
         ticks {} answered, {} rendered from the model, {} stale ({} late answers dropped), \
         {} rejected, {} watchdog trips, peak force [{:.3}, {:.3}, {:.3}] N, \
         final force [{lx:.3}, {ly:.3}, {lz:.3}] N",
        stats.ticks,
        args.rate,
        us(0.5),
        us(0.99),
        stats.round_trip_ns.max() as f64 * 1e-3,
        stats.answered,
        stats.model_rendered,
        stats.stale_ticks,
        stats.stale_answers,
        stats.rejected,
        stats.watchdog_trips,
        peak[0],
        peak[1],
        peak[2]
    );
    Ok(())
}
