//! The two untrusted-input paths the fuzz targets drive (`fuzz/`, README
//! "Fuzzing"), one function each, shared with the regression test that
//! replays every saved input on stable (`tests/tests/fuzz_regressions.rs`):
//!
//! * [`scene_case`]: bytes → scene TOML text and `--set` overrides →
//!   [`scene::load_str`] and [`scene::build`] under a memory limit of
//!   [`SCENE_MEMORY_LIMIT`] bytes, then two time steps of the built world.
//!   Either a world or an error that names its key; never a panic, and
//!   the heap never peaks beyond the limit plus [`HEAP_ALLOWANCE`].
//! * [`pose_case`]: bytes → a stream of raw [`ProbePose`]s, contact models
//!   and probe expiries → [`HapticCore`]. Every pose is answered or rejected
//!   with its `seq` and probe echoed, and every force is finite and within
//!   the device profile's `max_force`.
//!
//! Both panic (with the reason) when the code under test breaks one of
//! these properties: that is what the fuzzer reports as a crash.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Arc;
use std::sync::Once;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use nalgebra::{Matrix3, Vector3};
use sphaptic_proto::{DeviceLimits, ProbePose, force_flags};
use sphaptic_server::haptics::contact::ContactModel;
use sphaptic_server::haptics::device::DeviceProfile;
use sphaptic_server::haptics::proxy::HapticsConfig;
use sphaptic_server::runtime::Workspace;
use sphaptic_server::runtime::haptic::HapticCore;
use sphaptic_server::runtime::shared::{Counters, ProbeLink};
use sphaptic_server::scene::memory::MEMORY_LIMIT_VAR;
use sphaptic_server::scene::{self, AnyWorld, SceneError};

/// The memory limit the scene path runs under (bytes): 32 MiB, about
/// 200,000 fluid particles in 2D (WCSPH, 156 bytes each,
/// `scene/memory.rs`) or about 10,000 in 3D under DFSPH (the default
/// haptic scene's 5,040 are estimated at 15.0-15.5 MB; 8 MiB held its
/// earlier 2,560), so that every shipped scene builds and an accepted one
/// steps in about a second.
pub const SCENE_MEMORY_LIMIT: usize = 32 << 20;

/// Heap the scene path may hold beyond what the memory estimate counts
/// (bytes): the TOML text and its parsed tables, the key index, the rayon
/// pool, the scene's own structs. 8 MiB.
pub const HEAP_ALLOWANCE: usize = 8 << 20;

/// The line that starts the `--set` overrides in a scene input: the text
/// before it is the scene file, every line after it one `KEY=VALUE`.
pub const OVERRIDES_MARKER: &str = "\n#--set\n";

/// Time steps a built world takes (the solver's first steps see the
/// scene's whole parameter space; more would only slow the fuzzer).
const SCENE_STEPS: usize = 2;

/// A global allocator that counts live heap bytes and their peak; the fuzz
/// target and the regression test install it with `#[global_allocator]`
/// so that [`scene_case`] can hold the heap to the memory limit.
pub struct PeakAlloc;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);

impl PeakAlloc {
    /// Whether this allocator serves the process's allocations.
    pub fn installed() -> bool {
        INSTALLED.load(Ordering::Relaxed)
    }

    /// Live heap bytes now.
    pub fn live() -> usize {
        LIVE.load(Ordering::Relaxed)
    }

    /// Restarts the peak from the live bytes.
    pub fn reset_peak() {
        PEAK.store(LIVE.load(Ordering::Relaxed), Ordering::Relaxed);
    }

    /// The largest live heap since [`PeakAlloc::reset_peak`] (bytes).
    pub fn peak() -> usize {
        PEAK.load(Ordering::Relaxed)
    }

    fn grew(size: usize) {
        let live = LIVE.fetch_add(size, Ordering::Relaxed) + size;
        PEAK.fetch_max(live, Ordering::Relaxed);
    }
}

// SAFETY: defers every call to the system allocator; only counts bytes.
unsafe impl GlobalAlloc for PeakAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        INSTALLED.store(true, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            Self::grew(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        INSTALLED.store(true, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            Self::grew(layout.size());
        }
        p
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: same contract as the caller's.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
            Self::grew(new_size);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Sets [`MEMORY_LIMIT_VAR`] to [`SCENE_MEMORY_LIMIT`], once per process.
fn set_memory_limit() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // SAFETY: the first scene case sets it before any scene is read,
        // and nothing else in the fuzz target or the regression test
        // (which replays its cases on one thread) reads or writes the
        // environment meanwhile.
        unsafe { std::env::set_var(MEMORY_LIMIT_VAR, SCENE_MEMORY_LIMIT.to_string()) };
    });
}

/// How a scene input ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SceneOutcome {
    /// Not UTF-8: a scene file that `load_file` refuses before parsing.
    NotText,
    /// Refused at load or build with this error.
    Refused(String),
    /// Built and stepped; `Some` when the divergence guard stopped it.
    Built(Option<String>),
}

/// Splits a scene input into its TOML text and its `--set` overrides
/// (the lines after [`OVERRIDES_MARKER`]).
pub fn split_scene_input(text: &str) -> (&str, Vec<String>) {
    match text.split_once(OVERRIDES_MARKER) {
        Some((source, sets)) => (
            source,
            sets.lines()
                .filter(|l| !l.is_empty())
                .map(str::to_string)
                .collect(),
        ),
        None => (text, Vec::new()),
    }
}

/// Runs one scene input through load, build and [`SCENE_STEPS`] steps, as
/// `sphaptic-server simulate` would, and checks what came out: a refusal
/// names its key (or its line, or the override), and the heap (when
/// [`PeakAlloc`] is installed) stays within [`SCENE_MEMORY_LIMIT`] +
/// [`HEAP_ALLOWANCE`]. Panics when a check fails.
pub fn scene_case(data: &[u8]) -> SceneOutcome {
    set_memory_limit();
    let Ok(text) = std::str::from_utf8(data) else {
        return SceneOutcome::NotText;
    };
    let (source, overrides) = split_scene_input(text);
    PeakAlloc::reset_peak();
    let start = PeakAlloc::live();
    let outcome = match scene::load_str(source, "fuzz.toml", &overrides).and_then(|loaded| {
        let world = scene::build(&loaded)?;
        Ok((loaded, world))
    }) {
        Err(e) => {
            check_names_its_place(&e);
            SceneOutcome::Refused(e.to_string())
        }
        Ok((_, AnyWorld::Two(mut w))) => SceneOutcome::Built(
            (0..SCENE_STEPS).find_map(|_| w.step_checked().err().map(|d| d.to_string())),
        ),
        Ok((_, AnyWorld::Three(mut w))) => SceneOutcome::Built(
            (0..SCENE_STEPS).find_map(|_| w.step_checked().err().map(|d| d.to_string())),
        ),
    };
    if PeakAlloc::installed() {
        let grown = PeakAlloc::peak().saturating_sub(start);
        assert!(
            grown <= SCENE_MEMORY_LIMIT + HEAP_ALLOWANCE,
            "the scene path held {grown} bytes, beyond the {SCENE_MEMORY_LIMIT}-byte memory \
             limit and the {HEAP_ALLOWANCE}-byte allowance ({outcome:?})"
        );
    }
    outcome
}

/// A scene error says where it is: an invalid value names its key, a
/// parse error its line, an override its argument.
fn check_names_its_place(e: &SceneError) {
    let message = e.to_string();
    assert!(!message.trim().is_empty(), "an empty scene error: {e:?}");
    match e {
        SceneError::Invalid { key, .. } => assert!(
            !key.is_empty() && message.contains(key.as_str()),
            "an invalid-scene error that does not name its key: {e:?}"
        ),
        SceneError::Override { arg, .. } => assert!(
            message.contains(arg.as_str()),
            "an override error that does not name the override: {e:?}"
        ),
        _ => {}
    }
}

/// Reads little-endian fields off the front of a fuzz input; a short read
/// ends the input.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let (head, rest) = self.0.split_first_chunk::<N>()?;
        self.0 = rest;
        Some(*head)
    }

    fn u8(&mut self) -> Option<u8> {
        self.take::<1>().map(|[b]| b)
    }

    fn u32(&mut self) -> Option<u32> {
        self.take().map(u32::from_le_bytes)
    }

    fn u64(&mut self) -> Option<u64> {
        self.take().map(u64::from_le_bytes)
    }

    fn f64(&mut self) -> Option<f64> {
        self.take().map(f64::from_le_bytes)
    }

    fn vector(&mut self) -> Option<Vector3<f64>> {
        Some(Vector3::new(self.f64()?, self.f64()?, self.f64()?))
    }

    fn matrix(&mut self) -> Option<Matrix3<f64>> {
        let mut m = Matrix3::zeros();
        for v in m.iter_mut() {
            *v = self.f64()?;
        }
        Some(m)
    }

    /// A [`ProbePose`] from its 168 wire bytes, as the pose subscriber
    /// hands them over (any bit pattern is a valid `ProbePose`).
    fn pose(&mut self) -> Option<ProbePose> {
        let raw = self.take::<{ size_of::<ProbePose>() }>()?;
        // SAFETY: `ProbePose` is `repr(C)` of integers and floats only, for
        // which every bit pattern is a value; the read is unaligned-safe.
        Some(unsafe { std::ptr::read_unaligned(raw.as_ptr().cast::<ProbePose>()) })
    }

    /// A contact model from raw fields: any `f64`, NaN and infinities too,
    /// as a diverging solver could hand over.
    fn model(&mut self) -> Option<ContactModel> {
        Some(ContactModel {
            x0: self.vector()?,
            v0: self.vector()?,
            f0: self.vector()?,
            k: self.matrix()?,
            b: self.matrix()?,
            m: self.matrix()?,
            sim_time: self.f64()?,
            step: self.u64()?,
            in_contact: self.u8()? & 1 == 1,
        })
    }
}

/// Probes the pose path's core drives (probe ids beyond them are rejected).
const POSE_PROBES: usize = 2;

/// Counts of what a pose input did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PoseOutcome {
    /// Poses answered with a force.
    pub answered: u64,
    /// Poses rejected (zero force, `REJECTED`).
    pub rejected: u64,
    /// Contact models handed to a probe.
    pub models: u64,
}

/// Runs one pose input through a [`HapticCore`] of [`POSE_PROBES`] probes
/// with the default haptics settings: the first byte picks the device
/// profile, then each record's tag byte (mod 3) is a pose (168 wire bytes,
/// then a `u32` of server nanoseconds to advance), a contact model for a
/// probe (a byte for the probe, then the model's raw fields), or an
/// expiry of silent probes. Checks every answer: `seq` and probe echoed,
/// a rejection has zero force, and every force is finite with a finite
/// proxy position and `|F| ≤ max_force`, the answered `max_force` being
/// the stricter of the profile's and the pose's stated limit. Panics when
/// a check fails.
pub fn pose_case(data: &[u8]) -> PoseOutcome {
    let mut input = Bytes(data);
    let mut outcome = PoseOutcome::default();
    let Some(device) = input.u8() else {
        return outcome;
    };
    let config = HapticsConfig {
        device: DeviceProfile::NAMES[device as usize % DeviceProfile::NAMES.len()].to_string(),
        ..HapticsConfig::default()
    };
    let profile = config.profile().expect("a known device name");
    let links: Arc<[ProbeLink]> = (0..POSE_PROBES).map(|_| ProbeLink::default()).collect();
    let counters = Arc::new(Counters::default());
    let mut core = HapticCore::new(
        &config,
        profile,
        Workspace::default(),
        0.5,
        links.clone(),
        counters,
    );
    let mut now_ns: u64 = 1_000_000_000;
    while let Some(tag) = input.u8() {
        match tag % 3 {
            0 => {
                let (Some(pose), Some(advance)) = (input.pose(), input.u32()) else {
                    break;
                };
                now_ns = now_ns.saturating_add(advance as u64);
                let reply = core.answer(&pose, now_ns);
                assert_eq!(
                    (reply.seq, reply.probe_id),
                    (pose.seq, pose.probe_id),
                    "the answer does not echo the pose's seq and probe"
                );
                let force = Vector3::from(reply.force);
                assert!(
                    force.iter().all(|f| f.is_finite()),
                    "a non-finite force {force:?} for {pose:?}"
                );
                let limit = DeviceLimits::of(&pose)
                    .filter(DeviceLimits::is_valid)
                    .map_or(profile.max_force, |l| l.max_force.min(profile.max_force));
                assert!(
                    force.norm() <= limit * (1.0 + 1e-12),
                    "|F| = {} N beyond the {limit} N of {} and the pose's limits for {pose:?}",
                    force.norm(),
                    profile.name
                );
                if reply.flags & force_flags::REJECTED != 0 {
                    assert_eq!(force, Vector3::zeros(), "a rejected pose got a force");
                    outcome.rejected += 1;
                } else {
                    assert_eq!(reply.max_force, limit, "the answered limit for {pose:?}");
                    assert!(
                        reply.proxy_position.iter().all(|x| x.is_finite()),
                        "a non-finite proxy position {:?} for {pose:?}",
                        reply.proxy_position
                    );
                    outcome.answered += 1;
                }
            }
            1 => {
                let (Some(probe), Some(model)) = (input.u8(), input.model()) else {
                    break;
                };
                links[probe as usize % POSE_PROBES].model.publish(model);
                outcome.models += 1;
            }
            _ => core.expire(now_ns),
        }
    }
    outcome
}

/// Writes pose inputs in [`pose_case`]'s format: the seeds of the pose
/// corpus (`fuzz/seeds/pose/`) and the regression test's cases.
#[derive(Debug, Clone, Default)]
pub struct PoseInput(Vec<u8>);

impl PoseInput {
    /// An input for device profile `device` (an index into
    /// [`DeviceProfile::NAMES`]).
    pub fn new(device: u8) -> Self {
        Self(vec![device])
    }

    /// Appends a pose received `advance_ns` after the previous record.
    pub fn pose(mut self, pose: &ProbePose, advance_ns: u32) -> Self {
        self.0.push(0);
        // SAFETY: `ProbePose` is `repr(C)` with explicit padding
        // (`_reserved`), so all of its 168 bytes are initialised.
        let raw = unsafe {
            std::slice::from_raw_parts(
                (pose as *const ProbePose).cast::<u8>(),
                size_of::<ProbePose>(),
            )
        };
        self.0.extend_from_slice(raw);
        self.0.extend_from_slice(&advance_ns.to_le_bytes());
        self
    }

    /// Appends a contact model handed to `probe`.
    pub fn model(mut self, probe: u8, model: &ContactModel) -> Self {
        self.0.extend_from_slice(&[1, probe]);
        let fields = [&model.x0, &model.v0, &model.f0]
            .into_iter()
            .flat_map(|v| v.iter())
            .chain(
                [&model.k, &model.b, &model.m]
                    .into_iter()
                    .flat_map(|m| m.iter()),
            )
            .chain([&model.sim_time]);
        for v in fields {
            self.0.extend_from_slice(&v.to_le_bytes());
        }
        self.0.extend_from_slice(&model.step.to_le_bytes());
        self.0.push(model.in_contact as u8);
        self
    }

    /// Appends an expiry of the probes silent beyond the timeout.
    pub fn expire(mut self) -> Self {
        self.0.push(2);
        self
    }

    /// The bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.0
    }
}
