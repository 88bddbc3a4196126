//! `sphaptic-bench`: the latency harness (issue 5, item 9).
//!
//! `sphaptic-bench [--instance NAME | --spawn-server [SCENE]] [--rate HZ]
//!  [--duration SECONDS] [--deadline-us N] [--press DEPTH,PERIOD | --preset dip|stir|plunge
//!  [--origin X,Y,Z]] [--json FILE] [--hgrm FILE]
//!  [--max-force N] [--max-force-rate N/S] [--max-stiffness N/M] [--max-damping NS/M]`
//!
//! Runs a device loop at `--rate` against a server for `--duration` and
//! measures the round trip from pose published to force received, the loop's
//! period jitter, deadline misses (no answer within `--deadline-us`, default
//! one period) and stale answers. Every tick is counted as answered in time,
//! rendered from the newest answer's model (`Client::render`), or stale (no
//! model young enough); each model-rendered tick's force is compared with
//! the answer to that same pose when it arrives later (RMS, max, relative
//! to the RMS of those answers), beside the error of holding the model's
//! own answer force instead. The device-side passivity observer's energy
//! (end and lowest) and the ticks its controller damped are reported too
//! (`Client::render`). `--press` moves the device up and down along
//! z (`DEPTH` m below `--position`, period `PERIOD` s) so that the late
//! ticks have a changing force to predict; `--preset` drives one of
//! `sphaptic-probe`'s scripts instead (`stir` through the water, repeated
//! for the whole run). The `--max-*` flags state the
//! device's own limits to the server in every pose
//! (`ClientBuilder::device_limits`; any not given is left to the scene's
//! profile, none given states none). Then, in the same run, a raw iceoryx2 ping-pong with the same
//! payloads (a `ProbePose` out, a `ContactForce` back) between this process
//! and a copy of itself started as an echo peer woken the same way as the
//! server's haptic thread: the baseline, and the ratio of the two.
//!
//! SIGINT (Ctrl-C) or SIGTERM ends the measurement in progress before its
//! next tick (the device loop commands zero force), skips what was still to
//! come (a stop during the server run skips the baseline), and prints and
//! writes the results measured so far, marked `interrupted`; exit status 0.
//! A second signal ends the process at once.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Parser;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use sphaptic_client::cli::DeviceLimitArgs;
use sphaptic_client::model::{ModelError, ModelErrorMeter};
use sphaptic_client::script::{Script, ScriptedDevice};
use sphaptic_client::signals::{received_signal, signal_name, stop_on_termination_signals};
use sphaptic_client::time::{monotonic_ns, request_fifo, sleep_until_ns, tighten_timer_slack};
use sphaptic_client::{
    Client, DeviceLoop, HapticDevice, LoopStats, ProbePose, WaitMode, pose_flags,
};
use sphaptic_proto::{ContactForce, builders, qos};

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Round-trip latency of a sphaptic server against a raw iceoryx2 baseline"
)]
struct Args {
    /// Server instance to measure.
    #[arg(long, default_value = "default", conflicts_with = "spawn_server")]
    instance: String,
    /// Start `sphaptic-server serve [SCENE]` (next to this binary) for the run.
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    spawn_server: Option<String>,
    /// Loop rate (Hz).
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Duration of each measurement (s).
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Write the results as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the server round-trip distribution (HdrHistogram percentile text, µs) here.
    #[arg(long)]
    hgrm: Option<PathBuf>,
    /// How long each tick waits for its answer (µs); default one period. A
    /// deadline below the round trip makes answers late for real, to
    /// measure the answer model's error.
    #[arg(long)]
    deadline_us: Option<u64>,
    /// Press the device `DEPTH` metres down from `--position` and back
    /// (a raised cosine of period `PERIOD` seconds, velocity sent), instead
    /// of holding it.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_name = "DEPTH,PERIOD"
    )]
    press: Option<Vec<f64>>,
    /// Drive the device along a built-in script instead (dip, stir or
    /// plunge, as `sphaptic-probe --preset`), repeated for the whole run,
    /// its origin at `--origin`.
    #[arg(long, conflicts_with = "press")]
    preset: Option<String>,
    /// Scene point the preset's origin maps to (m), e.g. the fluid surface centre.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, default_values_t = [0.0, 0.0, 0.0])]
    origin: Vec<f64>,
    /// Probe position held during the run (m).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, default_values_t = [0.0, 0.0, 0.1])]
    position: Vec<f64>,
    /// With --spawn-server: let the server's haptic thread busy-poll this
    /// long (µs) after each pose (`sphaptic-server serve --spin-us`).
    #[arg(long, default_value_t = 0)]
    server_spin_us: u64,
    /// With --spawn-server: let the server predict each pose and poll from
    /// this long (µs) before it is due (`sphaptic-server serve --anticipate-us`).
    #[arg(long, default_value_t = 0)]
    server_anticipate_us: u64,
    /// Wait for answers by spinning (default) or on the event.
    #[arg(long, default_value = "spin", value_parser = ["spin", "event"])]
    wait: String,
    /// iceoryx2 file prefix (must match the server's).
    #[arg(long)]
    iox2_prefix: Option<String>,
    /// Internal: run as the baseline's echo peer on this service prefix.
    #[arg(long, hide = true)]
    echo_peer: Option<String>,
    #[command(flatten)]
    limits: DeviceLimitArgs,
}

/// Quantiles of a nanosecond histogram, in microseconds.
#[derive(Debug, Clone, Copy, serde::Serialize)]
struct Quantiles {
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
}

impl Quantiles {
    fn of(h: &Histogram<u64>) -> Self {
        let us = |v: u64| v as f64 * 1e-3;
        Self {
            p50: us(h.value_at_quantile(0.5)),
            p99: us(h.value_at_quantile(0.99)),
            p999: us(h.value_at_quantile(0.999)),
            max: us(h.max()),
        }
    }
}

#[derive(Debug, serde::Serialize)]
struct Report {
    command: String,
    /// The signal that cut the run short (`"SIGINT"`, `"SIGTERM"`), if any.
    interrupted: Option<String>,
    instance: String,
    spawned_scene: Option<String>,
    wait: String,
    rate_hz: f64,
    duration_s: f64,
    deadline_us: f64,
    press: Option<Vec<f64>>,
    /// The script driven (`--preset`) and where its origin was (m).
    preset: Option<String>,
    origin: Option<[f64; 3]>,
    samples: u64,
    deadline_misses: u64,
    /// Ticks answered within the deadline.
    answered: u64,
    /// Late ticks rendered from the newest answer's model.
    model_rendered: u64,
    /// Late ticks without a young enough model (watchdog hold or zero).
    stale_ticks: u64,
    /// Model-rendered forces against the late answers to the same poses.
    model_error: ModelError,
    /// Ticks on which the device-side passivity controller added damping.
    damped_ticks: u64,
    /// The device-side passivity observer's energy at the end of the run
    /// and its lowest over the run (J; the energy counts from connecting,
    /// warm-up included).
    observer_energy_j: f64,
    observer_energy_min_j: f64,
    /// Late answers discarded by the exchange (they arrived after their tick).
    stale: u64,
    model_stale: u64,
    client_realtime: bool,
    round_trip_us: Quantiles,
    period_jitter_us: Quantiles,
    baseline_samples: u64,
    baseline_deadline_misses: u64,
    baseline_round_trip_us: Quantiles,
    ratio_p50: f64,
}

/// A device resting at `at`, or pressed `depth` metres down along z and
/// back with period `period` seconds (`z = z0 − depth (1 − cos ωt) / 2`,
/// its velocity sent with the pose).
struct Bench {
    at: [f64; 3],
    press: Option<(f64, f64)>,
}

impl HapticDevice for Bench {
    fn read_pose(&mut self, t: f64) -> ProbePose {
        let mut pose = ProbePose {
            position: self.at,
            ..ProbePose::default()
        };
        if let Some((depth, period)) = self.press {
            let omega = std::f64::consts::TAU / period;
            pose.position[2] -= 0.5 * depth * (1.0 - (omega * t).cos());
            pose.linear_velocity[2] = -0.5 * depth * omega * (omega * t).sin();
            pose.flags = pose_flags::HAS_VELOCITY;
        }
        pose
    }

    fn write_force(&mut self, _force: [f64; 3], _t: f64) {}
}

/// A child process terminated (SIGTERM, then SIGKILL) when dropped.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        for _ in 0..300 {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let path = exe.parent().context("binary directory")?.join(name);
    if !path.exists() {
        bail!(
            "{} not found; build it (cargo build --release --bins)",
            path.display()
        );
    }
    Ok(path)
}

fn connect(
    args: &Args,
    instance: &str,
    within: Duration,
    stop: &AtomicBool,
) -> anyhow::Result<Client> {
    let until = monotonic_ns() + within.as_nanos() as u64;
    loop {
        let result = args
            .limits
            .state_in(Client::builder())
            .instance(instance)
            .iceoryx2_prefix(args.iox2_prefix.as_deref())
            .wait_mode(if args.wait == "event" {
                WaitMode::Event
            } else {
                WaitMode::Spin
            })
            .connect();
        match result {
            Ok(c) => return Ok(c),
            Err(e) if monotonic_ns() > until || stop.load(Ordering::Acquire) => {
                return Err(e.into());
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if let Some(prefix) = &args.echo_peer {
        return echo_peer(prefix, args.iox2_prefix.as_deref());
    }
    let [x, y, z] = args.position[..] else {
        bail!("--position takes three comma-separated numbers");
    };
    let origin = match args.origin[..] {
        [ox, oy, oz] => [ox, oy, oz],
        _ => bail!("--origin takes three comma-separated numbers, e.g. --origin 0,0,0.08"),
    };
    let press = match args.press.as_deref() {
        None => None,
        Some(&[depth, period]) if depth.is_finite() && period.is_finite() && period > 0.0 => {
            Some((depth, period))
        }
        Some(other) => bail!("--press takes DEPTH,PERIOD (m, s > 0), got {other:?}"),
    };
    if !(args.rate.is_finite() && args.rate > 0.0) {
        bail!("--rate must be a positive number of Hz, got {}", args.rate);
    }
    let deadline = args.deadline_us.map_or(
        Duration::from_secs_f64(1.0 / args.rate),
        Duration::from_micros,
    );
    let stop = stop_on_termination_signals().context("installing the SIGINT/SIGTERM handler")?;
    let duration = Duration::from_secs_f64(args.duration);
    let (instance, _server) = match &args.spawn_server {
        Some(scene) => {
            let instance = format!("bench-{}", std::process::id());
            let mut cmd = Command::new(sibling("sphaptic-server")?);
            cmd.arg("serve");
            if !scene.is_empty() {
                cmd.arg(scene);
            }
            cmd.args([
                "--instance",
                &instance,
                "--spin-us",
                &args.server_spin_us.to_string(),
                "--anticipate-us",
                &args.server_anticipate_us.to_string(),
            ])
            .stdout(Stdio::null());
            (
                instance,
                Some(Guard(cmd.spawn().context("starting sphaptic-server")?)),
            )
        }
        None => (args.instance.clone(), None),
    };
    let mut client = connect(&args, &instance, Duration::from_secs(60), stop)?;
    // Warm up: connections, caches, the server's first solver steps.
    // The loop runs SCHED_FIFO 70 (below the server's haptic thread) when granted, as a device servo loop would.
    let device_loop = || DeviceLoop::new(args.rate).deadline(deadline).realtime(70);
    let mut device: Box<dyn HapticDevice> = match &args.preset {
        Some(name) => Box::new(ScriptedDevice::new(
            Script::preset(name)?.compile()?,
            origin,
        )),
        None => Box::new(Bench {
            at: [x, y, z],
            press,
        }),
    };
    device_loop().run_until(
        &mut client,
        &mut *device,
        Some(Duration::from_millis(500)),
        stop,
        |_| {},
    )?;
    let mut meter = ModelErrorMeter::new();
    let (mut energy, mut energy_min) = (0.0_f64, f64::INFINITY);
    let stats =
        device_loop().run_until(&mut client, &mut *device, Some(duration), stop, |tick| {
            meter.tick(tick);
            energy = tick.observer_energy;
            energy_min = energy_min.min(energy);
        })?;
    drop(client);
    drop(_server);

    let baseline = if stop.load(Ordering::Acquire) {
        LoopStats::new()
    } else {
        baseline(&args, duration, stop)?
    };
    let report = Report {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        interrupted: received_signal().map(signal_name),
        instance,
        spawned_scene: args.spawn_server.clone(),
        wait: args.wait.clone(),
        rate_hz: args.rate,
        duration_s: args.duration,
        deadline_us: deadline.as_secs_f64() * 1e6,
        press: args.press.clone(),
        preset: args.preset.clone(),
        origin: args.preset.as_ref().map(|_| origin),
        samples: stats.round_trip_ns.len(),
        deadline_misses: stats.deadline_misses,
        answered: stats.answered,
        model_rendered: stats.model_rendered,
        stale_ticks: stats.stale_ticks,
        model_error: meter.result(),
        damped_ticks: stats.damped_ticks,
        observer_energy_j: energy,
        observer_energy_min_j: if stats.ticks > 0 { energy_min } else { 0.0 },
        stale: stats.stale_answers,
        model_stale: stats.model_stale,
        client_realtime: stats.realtime,
        round_trip_us: Quantiles::of(&stats.round_trip_ns),
        period_jitter_us: Quantiles::of(&stats.period_jitter_ns),
        baseline_samples: baseline.round_trip_ns.len(),
        baseline_deadline_misses: baseline.deadline_misses,
        baseline_round_trip_us: Quantiles::of(&baseline.round_trip_ns),
        ratio_p50: Quantiles::of(&stats.round_trip_ns).p50
            / Quantiles::of(&baseline.round_trip_ns).p50,
    };
    print_table(&report);
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.hgrm {
        write_hgrm(path, &stats.round_trip_ns)?;
    }
    Ok(())
}

fn print_table(r: &Report) {
    if let Some(signal) = &r.interrupted {
        println!(
            "sphaptic-bench: interrupted by {signal}: the results below cover the part measured \
             before it"
        );
    }
    println!(
        "sphaptic-bench: {} Hz for {} s against instance '{}' (wait: {}, deadline {:.0} µs{})",
        r.rate_hz,
        r.duration_s,
        r.instance,
        r.wait,
        r.deadline_us,
        match (&r.press, &r.preset, r.origin) {
            (Some(p), _, _) => format!(", pressed {} m every {} s", p[0], p[1]),
            (None, Some(name), Some([x, y, z])) => format!(", preset {name} from ({x}, {y}, {z})"),
            _ => String::new(),
        }
    );
    println!(
        "{:<28} {:>9} {:>9} {:>9} {:>9}",
        "µs", "p50", "p99", "p99.9", "max"
    );
    for (name, q) in [
        ("round trip (server)", r.round_trip_us),
        ("round trip (raw iceoryx2)", r.baseline_round_trip_us),
        ("period jitter", r.period_jitter_us),
    ] {
        if name.contains("raw") && r.baseline_samples == 0 && r.interrupted.is_some() {
            println!("{name:<28} not measured (interrupted before it)");
            continue;
        }
        println!(
            "{name:<28} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
            q.p50, q.p99, q.p999, q.max
        );
    }
    println!(
        "samples {}, deadline misses {}, stale answers {}, model-stale answers {}, baseline misses {}, p50 ratio server/raw {:.2}",
        r.samples,
        r.deadline_misses,
        r.stale,
        r.model_stale,
        r.baseline_deadline_misses,
        r.ratio_p50
    );
    let e = &r.model_error;
    println!(
        "ticks: answered {}, rendered from the model {}, stale {}",
        r.answered, r.model_rendered, r.stale_ticks
    );
    println!(
        "model-rendered force vs the later answer: n {}, rms {:.4} N, max {:.4} N, answer rms {:.4} N, \
         relative {:.1} %; holding the model's answer instead: rms {:.4} N",
        e.n,
        e.rms,
        e.max,
        e.answer_rms,
        100.0 * e.relative,
        e.hold_rms
    );
    println!(
        "device-side passivity observer: energy {:.3e} J at the end, lowest {:.3e} J; \
         controller damped {} ticks",
        r.observer_energy_j, r.observer_energy_min_j, r.damped_ticks
    );
}

/// HdrHistogram's percentile-distribution text (the `.hgrm` format), in µs.
fn write_hgrm(path: &Path, h: &Histogram<u64>) -> anyhow::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        f,
        "{:>12} {:>14} {:>10} {:>14}\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    )?;
    for v in h.iter_quantiles(1) {
        let q = v.quantile_iterated_to();
        let inv = if q < 1.0 {
            format!("{:>14.2}", 1.0 / (1.0 - q))
        } else {
            format!("{:>14}", "")
        };
        writeln!(
            f,
            "{:>12.3} {:>14.12} {:>10} {inv}",
            v.value_iterated_to() as f64 * 1e-3,
            q,
            v.count_since_last_iteration()
        )?;
    }
    writeln!(
        f,
        "#[Mean    = {:>12.3}, StdDeviation   = {:>12.3}]\n#[Max     = {:>12.3}, Total count    = {:>12}]",
        h.mean() * 1e-3,
        h.stdev() * 1e-3,
        h.max() as f64 * 1e-3,
        h.len()
    )?;
    Ok(())
}

/// Ports of one ping-pong side.
struct PingPong {
    _node: Node<ipc::Service>,
    out_pub: iceoryx2::port::publisher::Publisher<ipc::Service, ProbePose, ()>,
    out_notify: iceoryx2::port::notifier::Notifier<ipc::Service>,
    back_sub: iceoryx2::port::subscriber::Subscriber<ipc::Service, ContactForce, ()>,
    back_listener: iceoryx2::port::listener::Listener<ipc::Service>,
}

type PubSub<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
type Event = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// The baseline's ping (pose out) and pong (force back) services with their events.
fn baseline_services(
    node: &Node<ipc::Service>,
    prefix: &str,
) -> anyhow::Result<(PubSub<ProbePose>, Event, PubSub<ContactForce>, Event)> {
    let name =
        |s: &str| ServiceName::new(&format!("{prefix}/{s}")).map_err(|e| anyhow::anyhow!("{e:?}"));
    let e = |e: &dyn std::fmt::Debug| anyhow::anyhow!("{e:?}");
    let ping = node
        .service_builder(&name("ping")?)
        .publish_subscribe::<ProbePose>()
        .subscriber_max_buffer_size(qos::POSE_BUFFER)
        .open_or_create()
        .map_err(|x| e(&x))?;
    let ping_event = node
        .service_builder(&name("ping")?)
        .event()
        .open_or_create()
        .map_err(|x| e(&x))?;
    let pong = node
        .service_builder(&name("pong")?)
        .publish_subscribe::<ContactForce>()
        .subscriber_max_buffer_size(qos::FORCE_BUFFER)
        .open_or_create()
        .map_err(|x| e(&x))?;
    let pong_event = node
        .service_builder(&name("pong")?)
        .event()
        .open_or_create()
        .map_err(|x| e(&x))?;
    Ok((ping, ping_event, pong, pong_event))
}

fn node(iox2_prefix: Option<&str>) -> anyhow::Result<Node<ipc::Service>> {
    let config = builders::iceoryx_config(iox2_prefix)?;
    NodeBuilder::new()
        .config(&config)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("{e:?}"))
}

/// The raw ping-pong at the same rate, deadline and wait mode as the
/// client, until `duration` has passed or `stop` is set.
fn baseline(args: &Args, duration: Duration, stop: &AtomicBool) -> anyhow::Result<LoopStats> {
    let prefix = format!("sphaptic-bench/{}", std::process::id());
    let node = node(args.iox2_prefix.as_deref())?;
    let (ping, ping_event, pong, pong_event) = baseline_services(&node, &prefix)?;
    let e = |e: &dyn std::fmt::Debug| anyhow::anyhow!("{e:?}");
    let side = PingPong {
        out_pub: ping.publisher_builder().create().map_err(|x| e(&x))?,
        out_notify: ping_event.notifier_builder().create().map_err(|x| e(&x))?,
        back_sub: pong.subscriber_builder().create().map_err(|x| e(&x))?,
        back_listener: pong_event.listener_builder().create().map_err(|x| e(&x))?,
        _node: node,
    };
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args(["--echo-peer", &prefix]);
    if let Some(p) = &args.iox2_prefix {
        cmd.args(["--iox2-prefix", p]);
    }
    let _peer = Guard(cmd.spawn().context("starting the echo peer")?);
    while ping.dynamic_config().number_of_subscribers() == 0 && !stop.load(Ordering::Acquire) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let period_ns = (1e9 / args.rate) as u64;
    let spin = args.wait != "event";
    let run = |ticks: u64, record: bool| -> LoopStats {
        let mut stats = LoopStats::new();
        tighten_timer_slack();
        stats.realtime = request_fifo(70).is_ok();
        let mut due = monotonic_ns();
        for seq in 1..=ticks {
            if stop.load(Ordering::Acquire) {
                stats.stopped = true;
                break;
            }
            sleep_until_ns(due);
            let sent = monotonic_ns();
            let pose = ProbePose {
                seq,
                client_time_ns: sent,
                ..ProbePose::default()
            };
            let _ = side.out_pub.send_copy(pose);
            let _ = side.out_notify.notify();
            let deadline = sent + period_ns;
            let answered = loop {
                if let Ok(Some(s)) = side.back_sub.receive()
                    && s.seq == seq
                {
                    break true;
                }
                let now = monotonic_ns();
                if now > deadline {
                    break false;
                }
                if !spin {
                    let _ = side
                        .back_listener
                        .timed_wait(|_| {}, Duration::from_nanos(deadline - now));
                }
            };
            let now = monotonic_ns();
            if record {
                if answered {
                    let _ = stats.round_trip_ns.record((now - sent).max(1));
                } else {
                    stats.deadline_misses += 1;
                }
            }
            stats.ticks += 1;
            due += period_ns;
            if due < now {
                due = now;
            }
        }
        stats
    };
    let ticks = (duration.as_secs_f64() * args.rate) as u64;
    run((0.5 * args.rate) as u64, false);
    Ok(run(ticks, true))
}

/// The echo peer: woken by the ping event like the server's haptic thread
/// (SCHED_FIFO when granted), answers each ping with a pong of the same seq.
fn echo_peer(prefix: &str, iox2_prefix: Option<&str>) -> anyhow::Result<()> {
    let _ = request_fifo(80);
    let node = node(iox2_prefix)?;
    let (ping, ping_event, pong, pong_event) = baseline_services(&node, prefix)?;
    let e = |e: &dyn std::fmt::Debug| anyhow::anyhow!("{e:?}");
    let sub = ping.subscriber_builder().create().map_err(|x| e(&x))?;
    let listener = ping_event.listener_builder().create().map_err(|x| e(&x))?;
    let publisher = pong.publisher_builder().create().map_err(|x| e(&x))?;
    let notifier = pong_event.notifier_builder().create().map_err(|x| e(&x))?;
    while node.wait(Duration::ZERO).is_ok() {
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(50));
        while let Ok(Some(sample)) = sub.receive() {
            let seq = sample.seq;
            drop(sample);
            let _ = publisher.send_copy(ContactForce {
                seq,
                ..ContactForce::default()
            });
            let _ = notifier.notify();
        }
    }
    Ok(())
}
