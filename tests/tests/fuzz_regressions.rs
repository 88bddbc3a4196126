//! The fuzz targets' inputs replayed on stable, through the same functions
//! the targets call (`sphaptic_tests::fuzz_paths`): every shipped scene,
//! the committed seeds (`fuzz/seeds/<target>/`) and every input a fuzz run
//! found (`fuzz/regressions/<target>/`), plus pose sequences written here
//! whose answers are known.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use nalgebra::{Matrix3, Vector3};
use sphaptic_proto::{DeviceLimits, ProbePose, pose_flags};
use sphaptic_server::haptics::contact::ContactModel;
use sphaptic_tests::fuzz_paths::{
    OVERRIDES_MARKER, PeakAlloc, PoseInput, PoseOutcome, SceneOutcome, pose_case, scene_case,
};

#[global_allocator]
static HEAP: PeakAlloc = PeakAlloc;

/// Serialises this file's tests: the heap peak `scene_case` checks is the
/// whole process's, and another test's panic (its backtrace symbolised)
/// can take tens of MiB.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The files of `dir` (none if it does not exist), sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| p.is_file());
    v.sort();
    v
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// One test replays every scene input, on one thread: `scene_case` sets the
/// memory limit in the environment and measures the process's heap peak.
#[test]
fn scene_inputs_build_or_are_refused_naming_their_key() {
    let _serial = one_at_a_time();
    assert!(PeakAlloc::installed());
    // Every shipped scene builds and steps under the fuzz memory limit.
    let shipped = files(&repo().join("server/scenes"));
    assert!(shipped.len() >= 10);
    for path in shipped {
        let outcome = scene_case(&read(&path));
        assert_eq!(outcome, SceneOutcome::Built(None), "{}", path.display());
    }
    // The seeds (shipped scenes coarsened by an override, bad overrides)
    // and what fuzz runs found; the file name says which outcome it is.
    let mut inputs = files(&repo().join("fuzz/seeds/scene_text"));
    let found = files(&repo().join("fuzz/regressions/scene_text"));
    assert!(!inputs.is_empty() && !found.is_empty());
    inputs.extend(found);
    for path in inputs {
        let outcome = scene_case(&read(&path));
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        match &outcome {
            SceneOutcome::Built(None) if name.starts_with("builds_") => {}
            SceneOutcome::Refused(_) if name.starts_with("refused_") => {}
            _ => panic!("{name}: {outcome:?}"),
        }
    }
}

#[test]
fn a_scene_input_splits_into_text_and_overrides() {
    let _serial = one_at_a_time();
    let input = format!("name = \"t\"{OVERRIDES_MARKER}fluid.spacing=0.01\n\nsolver.cfl=0.1\n");
    let (source, sets) = sphaptic_tests::fuzz_paths::split_scene_input(&input);
    assert_eq!(source, "name = \"t\"");
    assert_eq!(sets, ["fluid.spacing=0.01", "solver.cfl=0.1"]);
}

/// A pose at `z` (m) moving at `vz` (m/s), 1 ms after the previous one.
fn pose(seq: u64, z: f64, vz: f64) -> ProbePose {
    ProbePose {
        seq,
        client_time_ns: seq * 1_000_000,
        position: [0.0, 0.0, z],
        linear_velocity: [0.0, 0.0, vz],
        flags: pose_flags::HAS_VELOCITY,
        ..ProbePose::default()
    }
}

/// A floor at `z = 0` of stiffness `k` (N/m) as the solver would model it
/// for a probe `depth` (m) below it.
fn floor(k: f64, depth: f64, step: u64) -> ContactModel {
    let zz = Vector3::z() * Vector3::z().transpose();
    ContactModel {
        x0: Vector3::new(0.0, 0.0, -depth),
        f0: Vector3::new(0.0, 0.0, k * depth),
        k: zz * k,
        b: Matrix3::identity() * 2.0,
        step,
        in_contact: true,
        ..ContactModel::default()
    }
}

/// The pose sequences the pose corpus is seeded with (`fuzz/seeds/pose/`,
/// kept equal to these by [`pose_seeds_are_the_committed_files`]), and what
/// each must come to.
fn pose_seeds() -> Vec<(&'static str, PoseInput, PoseOutcome)> {
    // Pressing 1 cm into a floor ten times stiffer than any device renders:
    // the force clamps at max_force.
    let mut press = PoseInput::new(0);
    for seq in 1..=24 {
        let z = -0.01 * (seq as f64 / 24.0);
        if seq % 4 == 1 {
            press = press.model(0, &floor(1e4, -z, seq));
        }
        press = press.pose(&pose(seq, z, -0.05), 1_000_000);
    }
    // Two probes, one fed non-finite models (rejected by the proxy), the
    // other poses beyond the workspace, too fast, non-finite or for an
    // unknown probe, then silence and an expiry.
    let mut nan_model = floor(300.0, 0.001, 1);
    nan_model.k[(2, 2)] = f64::NAN;
    let mut infinite_force = floor(300.0, 0.001, 2);
    infinite_force.f0.z = f64::INFINITY;
    let mut bad = PoseInput::new(1)
        .model(0, &nan_model)
        .model(1, &infinite_force)
        .pose(&pose(1, -0.001, 0.0), 1_000_000);
    let far = ProbePose {
        position: [3.0, 0.0, 0.0],
        ..pose(2, 0.0, 0.0)
    };
    let nan = ProbePose {
        orientation: [f64::NAN, 0.0, 0.0, 0.0],
        ..pose(3, 0.0, 0.0)
    };
    let unknown = ProbePose {
        probe_id: 7,
        ..pose(4, 0.0, 0.0)
    };
    for p in [far, pose(3, 0.0, 80.0), nan, unknown] {
        bad = bad.pose(&p, 1_000_000);
    }
    let second = ProbePose {
        probe_id: 1,
        ..pose(6, -0.001, 0.0)
    };
    bad = bad
        .pose(&second, 1_000_000)
        .pose(&pose(7, -0.001, 0.0), u32::MAX)
        .expire()
        .pose(&pose(8, -0.001, 0.0), 1_000_000);
    // The same press by a client that states 1 N (a third of the Omni's
    // 3.3 N), relaxed to 2 N halfway and lowered to 0.5 N at the end (the
    // held force must drop to it at once); one pose states a NaN rate and
    // one a zero stiffness: both rejected.
    let stated = |max_force: f64| DeviceLimits {
        max_force,
        max_force_rate: 400.0,
        max_stiffness: 800.0,
        max_damping: 4.0,
    };
    let mut limited = PoseInput::new(0);
    for seq in 1..=24 {
        let z = -0.01 * (seq as f64 / 24.0);
        if seq % 4 == 1 {
            limited = limited.model(0, &floor(1e4, -z, seq));
        }
        let mut p = pose(seq, z, -0.05);
        stated(match seq {
            1..=12 => 1.0,
            13..=22 => 2.0,
            _ => 0.5,
        })
        .state_in(&mut p);
        if seq == 20 {
            p.max_force_rate = f64::NAN;
        }
        if seq == 21 {
            p.max_stiffness = 0.0;
        }
        limited = limited.pose(&p, 1_000_000);
    }
    vec![
        (
            "press_with_client_limits.bin",
            limited,
            PoseOutcome {
                answered: 22,
                rejected: 2,
                models: 6,
            },
        ),
        (
            "press_stiff_floor.bin",
            press,
            PoseOutcome {
                answered: 24,
                rejected: 0,
                models: 6,
            },
        ),
        (
            "rejected_poses_and_models.bin",
            bad,
            PoseOutcome {
                answered: 4,
                rejected: 4,
                models: 2,
            },
        ),
    ]
}

#[test]
fn pose_seeds_answer_within_the_device_limits() {
    let _serial = one_at_a_time();
    for (name, input, expected) in pose_seeds() {
        assert_eq!(pose_case(input.bytes()), expected, "{name}");
    }
    for path in files(&repo().join("fuzz/regressions/pose")) {
        pose_case(&read(&path));
    }
}

/// The committed pose seeds are the sequences above; `UPDATE_FUZZ_SEEDS=1`
/// rewrites them.
#[test]
fn pose_seeds_are_the_committed_files() {
    let _serial = one_at_a_time();
    let dir = repo().join("fuzz/seeds/pose");
    let update = std::env::var_os("UPDATE_FUZZ_SEEDS").is_some();
    for (name, input, _) in pose_seeds() {
        let path = dir.join(name);
        if update {
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(&path, input.bytes()).unwrap();
        }
        assert_eq!(
            read(&path),
            input.bytes(),
            "{name} differs: UPDATE_FUZZ_SEEDS=1 rewrites it"
        );
    }
}
