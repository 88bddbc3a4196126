//! The 2D dam break of `server/scenes/dam_break_2d.toml` (n² = 2 column) against
//! Martin & Moyce (1952): surge front Z = x/a against T = t·sqrt(2g/a)
//! within 10 % for 1 ≤ T ≤ 3, and no particle leaves the tank.

use sphaptic_tests::dam_break::dam_break_front_error;

#[test]
fn dam_break_front_matches_martin_moyce_with_boundary_particles() {
    // a / Δx = 20.
    let (error, escaped) = dam_break_front_error(&["fluid.spacing=0.005"]);
    println!("max front error {:.1} %", 100.0 * error);
    assert_eq!(escaped, 0, "particles left the tank");
    assert!(
        error < 0.10,
        "front error {:.1} % exceeds 10 %",
        100.0 * error
    );
}
