//! The memory estimate that refuses oversized scenes at load
//! (`scene::memory`) against what building and stepping a world really
//! allocates, counted by this test binary's global allocator; and a scene
//! far beyond any machine is refused within a second, the estimate in the
//! message.

use sphaptic_server::scene::memory::Footprint;
use sphaptic_server::scene::{self, AnyWorld, SceneError};
use sphaptic_server::sim::fluid::MethodKind;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The system allocator, counting the bytes live and their peak.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
/// One measurement at a time (the counters are global).
static MEASURING: Mutex<()> = Mutex::new(());

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        PEAK.fetch_max(live, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Peak bytes above the start of building `name` with `set` and stepping it
/// 5 times, and the world's footprint.
fn measure(name: &str, set: &[&str]) -> (f64, Footprint) {
    let _one = MEASURING.lock().unwrap();
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let loaded = scene::builtin(name, &set).expect("loads");
    rayon::broadcast(|_| ()); // the pool exists before counting
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let footprint = match scene::build(&loaded).expect("builds") {
        AnyWorld::Two(mut w) => {
            for _ in 0..5 {
                w.step();
            }
            footprint_of(
                &loaded,
                w.fluid_particle_count(),
                w.boundary_particle_count(),
                w.fluid.as_ref().unwrap().grid_spec().cell_count(),
                2,
            )
        }
        AnyWorld::Three(mut w) => {
            for _ in 0..5 {
                w.step();
            }
            footprint_of(
                &loaded,
                w.fluid_particle_count(),
                w.boundary_particle_count(),
                w.fluid.as_ref().unwrap().grid_spec().cell_count(),
                3,
            )
        }
    };
    ((PEAK.load(Ordering::Relaxed) - base) as f64, footprint)
}

fn footprint_of(
    loaded: &scene::LoadedScene,
    fluid: usize,
    boundary: usize,
    cells: usize,
    dimension: usize,
) -> Footprint {
    let p = &loaded.scene.solver;
    Footprint {
        dimension,
        method: p.method,
        h_over_spacing: f64::from(p.h_over_spacing),
        neighbour_skin: f64::from(p.neighbour_skin),
        threads: rayon::current_num_threads(),
        fluid: fluid as f64,
        boundary: boundary as f64,
        cells: cells as f64,
    }
}

#[test]
fn the_estimate_bounds_what_building_and_stepping_allocates_within_a_factor_of_two() {
    for (name, set, method) in [
        (
            "dam_break_2d",
            &["fluid.spacing=0.001"][..],
            MethodKind::Wcsph,
        ),
        (
            "dam_break_3d",
            &["fluid.spacing=0.01"][..],
            MethodKind::Wcsph,
        ),
        (
            "dam_break_2d",
            &[
                "fluid.spacing=0.001",
                "solver.method=dfsph",
                "solver.h_over_spacing=1.3",
            ][..],
            MethodKind::Dfsph,
        ),
        (
            "haptic_default",
            &["fluid.spacing=0.004"][..],
            MethodKind::Dfsph,
        ),
    ] {
        let (peak, footprint) = measure(name, set);
        assert_eq!(footprint.method, method);
        let estimate = footprint.bytes();
        println!(
            "{name} {set:?}: {:.0} fluid + {:.0} boundary particles, {:.0} cells: peak {:.3e} B \
             ({:.1} B per fluid particle), estimate {estimate:.3e} B ({:.2}×)",
            footprint.fluid,
            footprint.boundary,
            footprint.cells,
            peak,
            peak / footprint.fluid,
            estimate / peak
        );
        assert!(peak <= estimate && estimate <= 2.0 * peak, "{name} {set:?}");
    }
}

#[test]
fn a_scene_beyond_the_machines_memory_is_refused_within_a_second_naming_the_estimate() {
    // 1 µm over the 0.1 × 0.2 m column: 2e10 lattice points, terabytes.
    let start = Instant::now();
    let loaded = scene::builtin("dam_break_2d", &["fluid.spacing=1e-6".into()]).unwrap();
    let Err(SceneError::Invalid { key, message, .. }) = scene::build(&loaded) else {
        panic!("2e10 particles were accepted");
    };
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(key, "fluid.spacing");
    assert!(message.contains("2.000e10 fluid particles"), "{message}");
    assert!(message.contains("GiB"), "{message}");
}
