//! The C API (`client-c`) end to end: the C example (`probe.c`, linked
//! against the static library) and the C++ example (`chai3d_device.cpp`, a
//! CHAI3D-style device class and an OpenHaptics-style servo callback, linked
//! against the shared library) are compiled with the system's `cc` and
//! `c++` and run against the real daemon serving the default haptic scene;
//! each must connect, get only finite forces, none above the water and a
//! non-zero one once the probe is in it, and exit 0. Against the fixture
//! server, the API's error paths: a client used on another thread, a
//! refused control request, no new force yet.

use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use sphaptic_client_c as c;
use sphaptic_tests::{ServerProcess, unique_name, within, workspace_artifact, workspace_bin};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");
const RUN_MS: u64 = 3000;
/// What the static library needs linked after it, as
/// `cargo rustc -p sphaptic-client-c --crate-type staticlib -- --print native-static-libs`
/// lists it.
const NATIVE_STATIC_LIBS: [&str; 7] = [
    "-lgcc_s",
    "-lutil",
    "-lrt",
    "-lpthread",
    "-lm",
    "-ldl",
    "-lc",
];

/// Two real-time servers at once on a 2-core machine each fall behind
/// real time; the examples take turns.
static ONE_SERVER_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// `file` of the C library as cargo built it for this test: a dev-dependency
/// is built (all its crate types) under `target/<profile>/deps/`;
/// `target/<profile>/` holds a copy only after a build of the crate itself,
/// which may be older.
fn c_library(file: &str) -> PathBuf {
    workspace_artifact(&format!("deps/{file}"))
}

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

/// A system compiler: the program in `env_var` if set, else `default`.
struct Compiler {
    language: &'static str,
    env_var: &'static str,
    default: &'static str,
}

const C_COMPILER: Compiler = Compiler {
    language: "C",
    env_var: "CC",
    default: "cc",
};
const CXX_COMPILER: Compiler = Compiler {
    language: "C++",
    env_var: "CXX",
    default: "c++",
};

/// Compiles `source` (under `client-sdk/examples/`) with `compiler`, the
/// language standard `std` and the `link` arguments, into
/// `target/<profile>/c-api-examples/`; the executable. A missing compiler
/// fails the test, naming it.
fn compile(compiler: &Compiler, source: &str, std: &str, link: &[String]) -> PathBuf {
    let program = std::env::var(compiler.env_var).unwrap_or_else(|_| compiler.default.to_owned());
    let out_dir = workspace_artifact("deps").with_file_name("c-api-examples");
    std::fs::create_dir_all(&out_dir).unwrap();
    let exe = out_dir.join(Path::new(source).file_stem().unwrap());
    let output = Command::new(&program)
        .args(["-O2", "-Wall", "-Wextra", "-Werror", std])
        .arg("-I")
        .arg(repo().join("client-c/include"))
        .arg(repo().join("client-sdk/examples").join(source))
        .args(link)
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run the {} compiler `{program}` (install it, or name another in ${}): {e}",
                compiler.language, compiler.env_var
            )
        });
    assert!(
        output.status.success(),
        "{program} {source} failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    exe
}

/// The value of `key=` in `line`.
fn field(line: &str, key: &str) -> f64 {
    line.split_whitespace()
        .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
        .unwrap_or_else(|| panic!("no {key}= in {line:?}"))
        .parse()
        .unwrap_or_else(|e| panic!("{key} in {line:?}: {e}"))
}

/// Runs the example `exe` against a fresh default-scene daemon; asserts on
/// what every example prints and returns its stdout.
fn run_against_fluid_server(exe: &Path) -> String {
    let _turn = ONE_SERVER_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let server = ServerProcess::spawn(
        workspace_bin("sphaptic-server").to_str().unwrap(),
        &["serve"],
        &unique_name("capi"),
        Some(&unique_name("sphc")),
        Duration::from_secs(20),
    );
    let output = Command::new(exe)
        .args([
            server.instance.as_str(),
            server.prefix.as_deref().unwrap(),
            &RUN_MS.to_string(),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "{} exited with {}:\n{stdout}\n{stderr}",
        exe.display(),
        output.status
    );
    let expected = format!("connected instance={} probe=0", server.instance);
    assert!(stdout.contains(&expected), "{stdout}");
    for line in stdout.lines().filter(|l| l.starts_with("t=")) {
        let force = line.split_once("force=(").unwrap().1.trim_end_matches(')');
        for c in force.split(", ") {
            assert!(c.parse::<f64>().unwrap().is_finite(), "{line}");
        }
    }
    let summary = stdout
        .lines()
        .find(|l| l.starts_with("summary "))
        .unwrap_or_else(|| panic!("no summary in {stdout}"));
    eprintln!("{}: {summary}", exe.display());
    let ticks = field(summary, "ticks");
    assert!(ticks > 0.4 * RUN_MS as f64, "{summary}");
    assert!(field(summary, "answered") > 0.5 * ticks, "{summary}");
    assert_eq!(field(summary, "non_finite"), 0.0, "{summary}");
    assert!(
        field(summary, "above_max_force") < 0.01,
        "no force in the air: {summary}"
    );
    assert!(
        field(summary, "immersed_max_force") > 0.01,
        "the water pushes: {summary}"
    );
    let status = stdout
        .lines()
        .find(|l| l.starts_with("status "))
        .unwrap_or_else(|| panic!("no status in {stdout}"));
    assert!(field(status, "particles") > 0.0, "{status}");
    assert!(status.contains("fluid=dfsph"), "{status}");
    stdout
}

#[test]
fn c_example_links_the_static_library_and_feels_the_fluid() {
    let lib = c_library("libsphaptic_client_c.a");
    let link = [lib.display().to_string()]
        .into_iter()
        .chain(NATIVE_STATIC_LIBS.map(String::from))
        .collect::<Vec<_>>();
    let exe = compile(&C_COMPILER, "probe.c", "-std=c11", &link);
    within(Duration::from_secs(90), move || {
        let stdout = run_against_fluid_server(&exe);
        assert!(stdout.contains("control pause+resume ok"), "{stdout}");
    });
}

#[test]
fn cpp_chai3d_device_links_the_shared_library_and_feels_the_fluid() {
    let dir = c_library("libsphaptic_client_c.so")
        .parent()
        .unwrap()
        .display()
        .to_string();
    let link = [
        format!("-L{dir}"),
        "-lsphaptic_client_c".into(),
        format!("-Wl,-rpath,{dir}"),
    ];
    let exe = compile(&CXX_COMPILER, "chai3d_device.cpp", "-std=c++17", &link);
    within(Duration::from_secs(90), move || {
        let stdout = run_against_fluid_server(&exe);
        assert!(
            stdout.contains("closed, hardware force zeroed=yes"),
            "{stdout}"
        );
    });
}

fn last_error() -> String {
    // SAFETY: the library's NUL-terminated, thread-local message.
    unsafe { CStr::from_ptr(c::sphaptic_last_error_message()) }
        .to_string_lossy()
        .into_owned()
}

/// A connected client (raw, as C holds it) and its server, with the device
/// limits `limits` (`max_force`, `max_force_rate`, `max_stiffness`,
/// `max_damping`; none stated if `None`).
fn connect_to_fixture(limits: Option<[f64; 4]>) -> (ServerProcess, *mut c::SphapticClient) {
    let server = ServerProcess::spawn(
        FIXTURE,
        &["--stiffness", "500", "--damping", "0"],
        &unique_name("capi-fx"),
        Some(&unique_name("sphcf")),
        Duration::from_secs(10),
    );
    let instance = CString::new(server.instance.as_str()).unwrap();
    let prefix = CString::new(server.prefix.as_deref().unwrap()).unwrap();
    let mut options = c::SphapticOptions {
        instance: instance.as_ptr(),
        iceoryx2_prefix: prefix.as_ptr(),
        ..c::sphaptic_options_default()
    };
    if let Some([force, rate, stiffness, damping]) = limits {
        options.max_force = force;
        options.max_force_rate = rate;
        options.max_stiffness = stiffness;
        options.max_damping = damping;
    }
    let mut client = std::ptr::null_mut();
    // SAFETY: valid options (strings outlive the call) and out pointer.
    let rc = unsafe { c::sphaptic_connect(&options, &mut client) };
    assert_eq!(rc, c::SphapticResult::Ok, "{}", last_error());
    (server, client)
}

#[test]
fn error_paths_return_their_codes_and_messages() {
    within(Duration::from_secs(30), || {
        let (_server, client) = connect_to_fixture(None);
        let mut force = std::mem::MaybeUninit::<c::SphapticForce>::uninit();
        let mut pose = c::sphaptic_pose_default();
        pose.position[2] = -0.002; // in the wall
        // SAFETY: a live client used on its own thread, valid pointers.
        unsafe {
            assert_eq!(
                c::sphaptic_latest_force(client, force.as_mut_ptr()),
                c::SphapticResult::NoNewForce
            );
            let mut seq = 0;
            assert_eq!(
                c::sphaptic_send_pose(client, &pose, &mut seq),
                c::SphapticResult::Ok
            );
            assert_eq!(seq, 1);
            let mut rc = c::SphapticResult::NoNewForce;
            for _ in 0..5000 {
                rc = c::sphaptic_latest_force(client, force.as_mut_ptr());
                if rc != c::SphapticResult::NoNewForce {
                    break;
                }
                std::thread::sleep(Duration::from_micros(100));
            }
            assert_eq!(rc, c::SphapticResult::Ok, "{}", last_error());
            let answer = force.assume_init();
            assert_eq!(answer.seq, 1);
            assert!(answer.force.iter().all(|c| c.is_finite()));

            let key = CString::new("wall.colour").unwrap();
            let value = CString::new("red").unwrap();
            let mut reply = std::mem::MaybeUninit::<c::SphapticControlReply>::uninit();
            let rc = c::sphaptic_control(
                client,
                c::SphapticControlCommand::SetParameter as u32,
                key.as_ptr(),
                value.as_ptr(),
                3_000_000,
                reply.as_mut_ptr(),
            );
            assert_eq!(rc, c::SphapticResult::ControlRefused);
            assert!(last_error().contains("wall.colour"), "{}", last_error());
            assert_eq!(
                reply.assume_init().status,
                c::SphapticControlStatus::Rejected as u32
            );
            let rc = c::sphaptic_control(
                client,
                99,
                std::ptr::null(),
                std::ptr::null(),
                1000,
                std::ptr::null_mut(),
            );
            assert_eq!(rc, c::SphapticResult::InvalidArgument);
        }
        // Another thread may not use (or close) the client.
        let address = client as usize;
        std::thread::spawn(move || {
            let client = address as *mut c::SphapticClient;
            let pose = c::sphaptic_pose_default();
            // SAFETY: the call only reads the client's thread id, then refuses.
            let rc = unsafe { c::sphaptic_send_pose(client, &pose, std::ptr::null_mut()) };
            assert_eq!(rc, c::SphapticResult::WrongThread);
            // SAFETY: as above.
            assert_eq!(
                unsafe { c::sphaptic_close(client) },
                c::SphapticResult::WrongThread
            );
            assert!(last_error().contains("another thread"), "{}", last_error());
        })
        .join()
        .unwrap();
        // SAFETY: closed once, on its own thread.
        assert_eq!(unsafe { c::sphaptic_close(client) }, c::SphapticResult::Ok);
    });
}

/// `sphaptic_tick_counts` counts every `sphaptic_render` tick once by
/// source, and the device-side passivity controller (on, with stated
/// limits) leaves a fresh spring alone: the fixture wall (500 N/m) answers
/// each pose with the force at that pose, which the port books as stored
/// energy `½ k x²` (plus what the backward difference dissipates), never
/// as created, so no tick is damped.
#[test]
fn tick_counts_count_every_render_by_source_and_a_fresh_wall_is_not_damped() {
    within(Duration::from_secs(30), || {
        let (_server, client) = connect_to_fixture(Some([3.3, 1000.0, 1000.0, 5.0]));
        const TICKS: u64 = 1000;
        let mut pose = c::sphaptic_pose_default();
        let mut force = std::mem::MaybeUninit::<c::SphapticForce>::uninit();
        let mut timeouts = 0;
        let mut largest_push = 0.0f64;
        for tick in 0..TICKS {
            // Into the wall and out, 3 mm deep at 2 Hz, at the device's 1 kHz.
            let phase = 2.0 * std::f64::consts::PI * 2.0 * tick as f64 * 1e-3;
            pose.position[2] = -0.0015 * (1.0 - phase.cos());
            // SAFETY: a live client on its own thread, valid pointers.
            let rc = unsafe { c::sphaptic_render(client, &pose, 2000, force.as_mut_ptr()) };
            match rc {
                c::SphapticResult::Ok => {
                    // SAFETY: written on Ok.
                    let f = unsafe { force.assume_init_ref() };
                    assert!(f.force.iter().all(|c| c.is_finite()), "{:?}", f.force);
                    largest_push = largest_push.max(f.force[2]);
                }
                c::SphapticResult::Timeout => timeouts += 1,
                other => panic!("render: {other:?}: {}", last_error()),
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let mut counts = c::SphapticTickCounts::default();
        // SAFETY: as above.
        let rc = unsafe { c::sphaptic_tick_counts(client, &mut counts) };
        assert_eq!(rc, c::SphapticResult::Ok, "{}", last_error());
        println!("{counts:?}, largest push {largest_push:.3} N");
        assert_eq!(
            counts.answered + counts.model_rendered + counts.stale,
            TICKS,
            "{counts:?}"
        );
        assert_eq!(counts.stale, timeouts, "{counts:?}");
        assert!(counts.answered > TICKS / 2, "{counts:?}");
        assert_eq!(counts.damped, 0, "{counts:?}");
        // The wall pushes back (0.75 N at 3 mm through the server's
        // coupling), within the stated 3.3 N.
        assert!(
            largest_push > 0.25 && largest_push <= 3.3 + 1e-9,
            "{largest_push}"
        );
        // SAFETY: closed once, on its own thread.
        assert_eq!(unsafe { c::sphaptic_close(client) }, c::SphapticResult::Ok);
    });
}
