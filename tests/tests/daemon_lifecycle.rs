//! The daemon as a value, in one process with real iceoryx2 services: a
//! start that fails after the solver and haptic threads are running (the
//! hello service is held by a service of other types) returns the error and
//! leaves no thread running; then start, serve and shut down twice with the
//! same instance name, which works only if each shutdown closed its
//! services, and leaves nothing in /dev/shm or under /tmp/iceoryx2.
//!
//! One test function: the thread counts are of the whole process.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use nalgebra::Vector3;
use sphaptic_client::ProbePose;
use sphaptic_proto::{builders, service};
use sphaptic_server::haptics::contact::ContactModel;
use sphaptic_server::runtime::{Daemon, DaemonError, ServeOptions, Simulation};
use sphaptic_tests::{SpringWall, leftover_files, unique_name, within};

/// Names of this process's threads (`/proc/self/task/*/comm`).
fn thread_names() -> Vec<String> {
    std::fs::read_dir("/proc/self/task")
        .expect("/proc/self/task")
        .flatten()
        .filter_map(|task| std::fs::read_to_string(task.path().join("comm")).ok())
        .map(|comm| comm.trim_end().to_owned())
        .collect()
}

/// How many of this process's threads are the daemon's workers.
fn worker_threads() -> usize {
    thread_names()
        .iter()
        .filter(|n| *n == "sphaptic-solver" || *n == "sphaptic-haptic")
        .count()
}

/// Waits up to 1 s for the process to have `count` threads: a joined
/// thread may still be listed for a moment while the kernel reaps it,
/// a running one stays.
fn settles_to(count: usize) -> usize {
    let until = Instant::now() + Duration::from_secs(1);
    loop {
        let now = thread_names().len();
        if now == count || Instant::now() > until {
            return now;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// [`SpringWall`] that records the name of the thread it was dropped on:
/// the solver thread drops it when its loop ends.
struct Watched {
    wall: SpringWall,
    dropped_on: Arc<Mutex<Option<String>>>,
}

impl Drop for Watched {
    fn drop(&mut self) {
        let name = std::thread::current().name().map(str::to_owned);
        *self.dropped_on.lock().unwrap() = name;
    }
}

impl Simulation for Watched {
    fn step(&mut self) -> f64 {
        self.wall.step()
    }
    fn sim_time(&self) -> f64 {
        self.wall.sim_time()
    }
    fn set_probe_target(&mut self, probe: usize, position: Vector3<f64>, velocity: Vector3<f64>) {
        self.wall.set_probe_target(probe, position, velocity)
    }
    fn release_probe(&mut self, probe: usize) {
        self.wall.release_probe(probe)
    }
    fn contact_model(&self, probe: usize) -> ContactModel {
        self.wall.contact_model(probe)
    }
    fn max_probes(&self) -> usize {
        self.wall.max_probes()
    }
    fn reset(&mut self) {
        self.wall.reset()
    }
    fn set_parameter(&mut self, key: &str, value: &str) -> Result<(), String> {
        self.wall.set_parameter(key, value)
    }
    fn particle_count(&self) -> usize {
        self.wall.particle_count()
    }
    fn active_effects(&self) -> Vec<String> {
        self.wall.active_effects()
    }
    fn stage_seconds(&self) -> Vec<(String, f64)> {
        self.wall.stage_seconds()
    }
}

fn watched() -> (Box<dyn Simulation>, Arc<Mutex<Option<String>>>) {
    let dropped_on = Arc::new(Mutex::new(None));
    let sim = Watched {
        wall: SpringWall::new(0.0, 500.0, 1.0, 1),
        dropped_on: Arc::clone(&dropped_on),
    };
    (Box::new(sim), dropped_on)
}

/// Serves one client on another thread, polling the daemon until it is
/// done: the client sends up to 200 poses and stops at the 50th force it
/// receives (a loaded machine may miss a deadline); the forces received.
fn serve_one_client(daemon: &mut Daemon, options: &ServeOptions) -> usize {
    let builder = sphaptic_client::Client::builder()
        .instance(&options.instance)
        .iceoryx2_prefix(options.iceoryx2_prefix.as_deref())
        .probe_id(0);
    let client = std::thread::spawn(move || {
        let mut client = builder.connect().expect("connects");
        let mut answered = 0;
        for _ in 0..200 {
            if answered == 50 {
                break;
            }
            if client
                .exchange(ProbePose::default(), Duration::from_millis(50))
                .is_ok()
            {
                answered += 1;
            }
        }
        answered
    });
    while !client.is_finished() {
        daemon.poll(Duration::from_millis(2)).expect("no signal");
    }
    client.join().expect("client thread")
}

#[test]
fn failed_start_leaves_no_thread_and_restart_with_the_same_instance_serves() {
    within(Duration::from_secs(60), || {
        let prefix = unique_name("sphd");
        let mut options = ServeOptions {
            instance: unique_name("life"),
            iceoryx2_prefix: Some(prefix.clone()),
            print_status: false,
            ..ServeOptions::default()
        };
        options.haptic_thread.realtime_priority = None;
        let baseline = thread_names().len();
        assert_eq!(worker_threads(), 0);

        // Another owner holds the hello service with other payload types:
        // the daemon gets past both thread starts and fails on the hello.
        let config = builders::iceoryx_config(Some(&prefix)).unwrap();
        let node = NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .unwrap();
        let hello = builders::service_name(&options.instance, service::HELLO).unwrap();
        let squatter = node
            .service_builder(&hello)
            .request_response::<u64, u64>()
            .create()
            .unwrap();
        let (sim, dropped_on) = watched();
        let failed = Daemon::start(options.clone(), sim);
        assert!(
            matches!(
                failed,
                Err(DaemonError::HelloService(
                    RequestResponseOpenOrCreateError::RequestResponseOpenError(
                        RequestResponseOpenError::IncompatibleRequestOrResponseType
                    )
                ))
            ),
            "{:?}",
            failed.err()
        );
        assert_eq!(
            dropped_on.lock().unwrap().as_deref(),
            Some("sphaptic-solver"),
            "the solver thread ran and ended before start returned"
        );
        assert_eq!(settles_to(baseline), baseline, "{:?}", thread_names());
        assert_eq!(worker_threads(), 0);
        drop(squatter);
        drop(node);

        for cycle in 0..2 {
            let (sim, dropped_on) = watched();
            let mut daemon = Daemon::start(options.clone(), sim)
                .unwrap_or_else(|e| panic!("cycle {cycle}: {e}"));
            assert_eq!(worker_threads(), 2, "cycle {cycle}");
            let answered = serve_one_client(&mut daemon, &options);
            assert_eq!(answered, 50, "cycle {cycle}");
            let summary = daemon.shutdown().expect("clean shutdown");
            assert!(summary.poses_answered >= 50, "cycle {cycle}: {summary:?}");
            assert_eq!(
                dropped_on.lock().unwrap().as_deref(),
                Some("sphaptic-solver")
            );
            assert_eq!(settles_to(baseline), baseline, "{:?}", thread_names());
            assert_eq!(worker_threads(), 0);
        }
        assert_eq!(leftover_files(&prefix), Vec::<String>::new());
    });
}
