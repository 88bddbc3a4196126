//! Scene path: bytes → scene TOML text and `--set` overrides → load, build
//! under a memory limit, two steps (`sphaptic_tests::fuzz_paths::scene_case`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use sphaptic_tests::fuzz_paths::{PeakAlloc, scene_case};

#[global_allocator]
static HEAP: PeakAlloc = PeakAlloc;

fuzz_target!(|data: &[u8]| {
    scene_case(data);
});
