//! `sphaptic-bridge`: a server instance's services over Zenoh, for a device
//! on another host (README, "Remote devices").
//!
//! `sphaptic-bridge server --instance NAME --listen tcp/ADDR:PORT [--iox2-prefix P]`
//! on the server's host; `sphaptic-bridge device --instance NAME --connect
//! tcp/ADDR:PORT [--local-instance NAME] [--iox2-prefix P]` on the device's
//! host, whose clients then connect to the local instance as if the server
//! ran there. SIGINT or SIGTERM ends either cleanly (exit status 0). Every
//! thread runs SCHED_FIFO 75 when granted.

use anyhow::Context;
use clap::{Parser, Subcommand};
use sphaptic_bridge::{Endpoint, Local, device_side, open_session, serve_side};
use sphaptic_client::signals::{received_signal, signal_name, stop_on_termination_signals};
use sphaptic_client::time::request_fifo;

/// SCHED_FIFO priority of every bridge thread, Zenoh's included: between a
/// device loop's (70, `sphaptic-bench`) and the server's haptic thread's
/// (80). Without it, on a loaded 2-core machine, the bridge's threads
/// waited behind a spinning real-time client: half the ticks of a bench
/// run went stale (no answer for over 10 ms).
const PRIORITY: i32 = 75;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Carries a sphaptic server instance over Zenoh to another host"
)]
struct Args {
    #[command(subcommand)]
    side: Side,
}

#[derive(Subcommand, Debug)]
enum Side {
    /// On the server's host: forward the instance's services to Zenoh.
    Server {
        /// The server's instance.
        #[arg(long, default_value = "default")]
        instance: String,
        /// Zenoh endpoint to listen on for the device side, e.g. `tcp/10.0.0.1:7447`.
        #[arg(long)]
        listen: String,
        /// The server's iceoryx2 file prefix.
        #[arg(long)]
        iox2_prefix: Option<String>,
    },
    /// On the device's host: offer the remote instance's services locally.
    Device {
        /// The remote server's instance.
        #[arg(long, default_value = "default")]
        instance: String,
        /// Zenoh endpoint of the server side, e.g. `tcp/10.0.0.1:7447`.
        #[arg(long)]
        connect: String,
        /// The local instance clients connect to (default: the remote's name).
        #[arg(long)]
        local_instance: Option<String>,
        /// The local clients' iceoryx2 file prefix.
        #[arg(long)]
        iox2_prefix: Option<String>,
    },
}

fn main() -> anyhow::Result<()> {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let args = Args::parse();
    let stop = stop_on_termination_signals().context("installing the SIGINT/SIGTERM handler")?;
    // Before any thread starts, so that they all inherit it.
    if let Err(e) = request_fifo(PRIORITY) {
        log::warn!("running without SCHED_FIFO {PRIORITY} ({e}): forces may come late under load");
    }
    match args.side {
        Side::Server {
            instance,
            listen,
            iox2_prefix,
        } => {
            let session = open_session(&Endpoint::Listen(listen.clone()))?;
            log::info!("server side of instance '{instance}' listening on {listen}");
            let local = Local {
                instance,
                prefix: iox2_prefix,
            };
            serve_side(&session, &local, stop)?;
        }
        Side::Device {
            instance,
            connect,
            local_instance,
            iox2_prefix,
        } => {
            let session = open_session(&Endpoint::Connect(connect.clone()))?;
            let local = Local {
                instance: local_instance.unwrap_or_else(|| instance.clone()),
                prefix: iox2_prefix,
            };
            log::info!(
                "device side: remote instance '{instance}' at {connect}, offered locally as '{}'",
                local.instance
            );
            device_side(&session, &instance, &local, stop)?;
        }
    }
    if let Some(signal) = received_signal() {
        log::info!("stopped by {}", signal_name(signal));
    }
    Ok(())
}
