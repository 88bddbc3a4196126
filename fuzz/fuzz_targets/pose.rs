//! Pose path: bytes → raw `ProbePose`s, contact models and expiries → the
//! haptic core (`sphaptic_tests::fuzz_paths::pose_case`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use sphaptic_tests::fuzz_paths::pose_case;

fuzz_target!(|data: &[u8]| {
    pose_case(data);
});
