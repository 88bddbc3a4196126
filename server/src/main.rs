//! `sphaptic-server`: the daemon and the offline tools.
//!
//! Without a subcommand it serves the embedded default haptic scene.

use anyhow::Result;
use clap::{Parser, Subcommand};
use sphaptic_server::offline::{self, SimulateOptions};
use sphaptic_server::runtime::{self, SceneSimulation, ServeOptions};
use sphaptic_server::scene::{self, LoadedScene};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "sphaptic-server",
    version,
    about = "Feel a fluid: SPH with compliant walls and deformable bodies, served to haptic devices over iceoryx2"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scene offline as fast as possible and write a ParaView series.
    Simulate {
        /// Scene file, or the name of a built-in scene.
        scene: String,
        /// Simulated seconds (default: the scene's output.end_time).
        #[arg(long)]
        end: Option<f64>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Frames per simulated second (default: the scene's output.frame_rate).
        #[arg(long)]
        frame_rate: Option<f64>,
        /// Override a scene field: `--set fluid.spacing=0.004`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Serve a 3D scene to haptic devices over iceoryx2 (the default).
    Serve {
        /// Scene file or built-in scene name (default: the embedded
        /// `haptic_default`).
        scene: Option<String>,
        /// Server instance: services are `sphaptic/<instance>/...`.
        #[arg(long, default_value = "default")]
        instance: String,
        /// Override a scene field: `--set probe.radius=0.02`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Busy-poll for poses this long (µs) before sleeping on the event,
        /// for the lowest latency at the cost of CPU.
        #[arg(long, default_value_t = 0)]
        spin_us: u64,
        /// Predict each probe's next pose from its rhythm and busy-poll
        /// from this long (µs) before it is due (0 = off): removes the
        /// event wake-up from the round trip for about 2·N µs of CPU per
        /// pose.
        #[arg(long, default_value_t = 0)]
        anticipate_us: u64,
        /// iceoryx2 resource prefix, to isolate this server's shared memory
        /// (clients must use the same).
        #[arg(long)]
        iox2_prefix: Option<String>,
        /// Frames per wall second on the `view` services (what
        /// `sphaptic-view live` shows) and in the recording; 0 turns both off.
        #[arg(long, default_value_t = 30.0)]
        view_rate: f64,
        /// Most fluid particles in a view frame; more are decimated.
        #[arg(long, default_value_t = 100_000)]
        view_max_points: usize,
        /// Record the served scene as a ParaView series `DIR/<scene>.pvd`
        /// (fluid, walls, bodies, probes, wall forces, frames.csv) at the
        /// view rate, off the real-time threads.
        #[arg(long, value_name = "DIR")]
        record: Option<std::path::PathBuf>,
    },
    /// Cost of each effect, added one at a time to the default scene.
    BenchEffects {
        /// Wall-clock seconds per variant.
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
    },
    /// Fluid particle-steps and simulated seconds per wall second of the 3D
    /// dam break at several sizes, thread counts and fluid methods.
    Bench {
        /// Particle counts to measure.
        #[arg(long, value_delimiter = ',', default_values_t = [1_000usize, 5_000, 10_000, 100_000, 1_000_000])]
        particles: Vec<usize>,
        /// Thread counts to measure.
        #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2])]
        threads: Vec<usize>,
        /// Fluid methods to measure (`wcsph`, `dfsph`); DFSPH runs at
        /// `solver.dt_max = 1 ms`.
        #[arg(long, value_delimiter = ',', default_values_t = [String::from("wcsph")])]
        method: Vec<String>,
        /// Wall-clock seconds per measurement.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Write the results as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Accuracy against cost: run the sweeps and write a Markdown report,
    /// study.json and PNG plots.
    Study {
        /// Small runs only (a few minutes).
        #[arg(long)]
        quick: bool,
        /// Output directory; without it, `sphaptic-study` in the system's
        /// temporary directory (`--out docs/study` regenerates the
        /// committed report).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Find the finest fluid spacing of a scene that holds a real-time
    /// factor on this machine.
    Calibrate {
        /// Scene file, or the name of a built-in scene.
        scene: String,
        /// Override a scene field: `--set solver.alpha=0.05`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Real-time factor (simulated / wall seconds) to hold.
        #[arg(long, default_value_t = 1.0)]
        target_rtf: f64,
        /// Wall-clock seconds of stepping per tried spacing.
        #[arg(long, default_value_t = 2.5)]
        seconds: f64,
        /// Fluid methods to search, each in turn (`wcsph`, `dfsph`); none:
        /// the scene's own.
        #[arg(long, value_delimiter = ',')]
        method: Vec<String>,
    },
    /// The same 2D and 3D dam break with boundary-particle and compliant
    /// walls: particles, cost and front error, as a Markdown table.
    CompareWalls {
        /// Simulated seconds per run (0.23 s reaches T = 3.2).
        #[arg(long, default_value_t = 0.23)]
        end: f64,
        /// Fluid spacing of the 2D dam break (m).
        #[arg(long, default_value_t = 0.005)]
        spacing_2d: f64,
        /// Fluid spacing of the 3D dam break (m).
        #[arg(long, default_value_t = 0.01)]
        spacing_3d: f64,
        /// Override a scene field in every run: `--set solver.alpha=0.05`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Runs per case; the fastest wall-clock time is reported.
        #[arg(long, default_value_t = 3)]
        repeats: usize,
    },
}

/// Loads `name` as a file if it exists, else as a built-in scene.
pub fn load_scene(name: &str, overrides: &[String]) -> Result<LoadedScene, scene::SceneError> {
    let path = PathBuf::from(name);
    if path.exists() || name.ends_with(".toml") {
        scene::load_file(&path, overrides)
    } else {
        scene::builtin(name, overrides)
    }
}

/// The scene `sphaptic-server` serves when given none.
const DEFAULT_SCENE: &str = "haptic_default";

/// How a scene is served.
struct ServeArgs<'a> {
    scene: &'a str,
    instance: &'a str,
    set: &'a [String],
    spin_us: u64,
    anticipate_us: u64,
    iox2_prefix: Option<String>,
    view: runtime::view::ViewConfig,
    record: Option<std::path::PathBuf>,
}

/// Loads, builds and serves a scene until SIGINT/SIGTERM.
fn serve(args: ServeArgs<'_>) -> Result<()> {
    let ServeArgs {
        scene: scene_name,
        instance,
        set,
        spin_us,
        anticipate_us,
        iox2_prefix,
        view,
        record,
    } = args;
    let loaded = load_scene(scene_name, set)?;
    let haptics = loaded.scene.haptics.clone();
    let series = loaded.scene.name.clone();
    let sim = SceneSimulation::new(loaded)?;
    for w in &sim.world().warnings {
        log::warn!("{w}");
    }
    log::info!(
        "serving `{scene_name}` as instance `{instance}`: {} fluid particles, effects: {}",
        sim.world().fluid_particle_count(),
        sim.world().active_effects().join(", ")
    );
    let mut options = ServeOptions {
        instance: instance.to_string(),
        haptics,
        ..ServeOptions::default()
    };
    options.haptic_thread.spin = std::time::Duration::from_micros(spin_us);
    options.haptic_thread.anticipate = std::time::Duration::from_micros(anticipate_us);
    options.iceoryx2_prefix = iox2_prefix;
    options.view = view;
    options.record = record.map(|dir| runtime::Recording { dir, name: series });
    // Accept poses within the scene's domain plus half a metre.
    if let Some(sph) = &sim.world().fluid {
        let g = sph.grid_spec();
        let half = g.period().map(f64::from) * 0.5;
        options.workspace.center = g.origin.map(f64::from) + half;
        options.workspace.radius = half.norm() + 0.5;
    }
    // What the daemon did, once it has shut down.
    println!("{}", runtime::serve(options, Box::new(sim))?);
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Some(Command::Simulate {
            scene,
            end,
            out,
            frame_rate,
            set,
        }) => {
            let loaded = load_scene(&scene, &set)?;
            let world = scene::build(&loaded)?;
            let warnings = match &world {
                scene::AnyWorld::Two(w) => &w.warnings,
                scene::AnyWorld::Three(w) => &w.warnings,
            };
            for w in warnings {
                log::warn!("{w}");
            }
            let options = SimulateOptions {
                end_time: end.unwrap_or(loaded.scene.output.end_time),
                frame_rate: frame_rate.unwrap_or(loaded.scene.output.frame_rate),
                out_dir: out,
                name: loaded.scene.name.clone(),
                profiles: loaded.scene.output.profiles.clone(),
            };
            let summary = offline::simulate(world, &options)?;
            println!("{}", summary.describe());
            Ok(())
        }
        Some(Command::Bench {
            particles,
            threads,
            method,
            seconds,
            json,
        }) => offline::bench::run(&particles, &threads, &method, seconds, json.as_deref()),
        Some(Command::Study { quick, out }) => {
            let out = out.unwrap_or_else(|| std::env::temp_dir().join("sphaptic-study"));
            offline::study::run(&offline::study::StudyOptions {
                quick,
                out: out.clone(),
            })
            .map(|_| println!("study: wrote {}", out.join("README.md").display()))
        }
        Some(Command::Calibrate {
            scene,
            set,
            target_rtf,
            seconds,
            method,
        }) => {
            let options = offline::calibrate::CalibrateOptions {
                target_rtf,
                seconds,
                ..Default::default()
            };
            let found = offline::calibrate::per_method(
                &load_scene(&scene, &set)?,
                &set,
                &method,
                &options,
            )?;
            for c in &found {
                println!("## {} with {}\n\n{}", c.scene, c.method, c.table());
            }
            Ok(())
        }
        Some(Command::CompareWalls {
            end,
            spacing_2d,
            spacing_3d,
            set,
            repeats,
        }) => {
            let options = offline::compare::CompareOptions {
                end_time: end,
                spacing_2d,
                spacing_3d,
                overrides: set,
                repeats,
            };
            print!(
                "{}",
                offline::compare::markdown(&offline::compare::compare(&options)?)
            );
            Ok(())
        }
        Some(Command::Serve {
            scene,
            instance,
            set,
            spin_us,
            anticipate_us,
            iox2_prefix,
            view_rate,
            view_max_points,
            record,
        }) => serve(ServeArgs {
            scene: scene.as_deref().unwrap_or(DEFAULT_SCENE),
            instance: &instance,
            set: &set,
            spin_us,
            anticipate_us,
            iox2_prefix,
            view: runtime::view::ViewConfig {
                rate_hz: view_rate,
                max_points: view_max_points,
            },
            record,
        }),
        Some(Command::BenchEffects { seconds }) => offline::effects::run(seconds),
        None => serve(ServeArgs {
            scene: DEFAULT_SCENE,
            instance: "default",
            set: &[],
            spin_us: 0,
            anticipate_us: 0,
            iox2_prefix: None,
            view: runtime::view::ViewConfig::default(),
            record: None,
        }),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Diagnostics (warnings, the daemon's status line, progress) go to
    // stderr through `log`, at info and above unless `RUST_LOG` says
    // otherwise; what a command produces (tables, summaries) to stdout.
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    match runtime::pool::on_worker_pool(|| run(cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
