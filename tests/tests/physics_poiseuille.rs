//! Steady Poiseuille flow with compliant walls against the analytic
//! parabola of a Newtonian fluid whose kinematic viscosity is the
//! artificial viscosity's effective one.
//!
//! **Effective viscosity.** Monaghan (2005) gives `ν = α h c / 8` (2D) and
//! `α h c / 10` (3D), `h` the paper's smoothing length (half the kernel
//! support), `c` the sound speed at rest, for eq. (7) applied to *every*
//! pair. Eq. (7) acts only on approaching pairs (`v_ij·r_ij < 0`): in a
//! shear flow `u(y) e_x` that is the pairs with `u'·x·y < 0`, and the
//! viscous stress `∝ ∫ x²y² W'(r)/r³ d^D r` over half the directions is half
//! the full integral, so the reference here is `ν = α h c / 16` (2D) and
//! `α h c / 20` (3D). The scenes use `h = 2 Δx`, where the lattice sum of
//! that integral is within 3 % of the continuum (at `1.3 Δx` it is 12 % off
//! and a sheared flow measures about `α h c / 11`: not a converged
//! continuum viscosity).
//!
//! **No slip.** The fluid is pressurised (`fluid.pressure`) so every wall
//! particle carries a normal load, and the wall's Coulomb friction (eq. 22,
//! `μ_k p ≥ τ_w`) stops the first particle layer. The no-slip plane is that
//! layer's centre line, half a spacing from the wall: the analytic profile
//! spans `W − Δx` (2D) or the radius `R − Δx/2` (3D).

use sphaptic_server::offline::profiles::ProfileSpec;
use sphaptic_server::scene;
use sphaptic_server::sim::body::Dim;
use sphaptic_server::sim::fluid::Method;

/// Least-squares parabola `u = c0 + c1 y + c2 y²` through `(y, u)`;
/// returns the coefficients and the coefficient of determination R².
fn parabola_fit(points: &[(f64, f64)]) -> ([f64; 3], f64) {
    // Normal equations, 3×3, solved by Cramer's rule.
    let mut m = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    for &(y, u) in points {
        let basis = [1.0, y, y * y];
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] += basis[r] * basis[c];
            }
            b[r] += basis[r] * u;
        }
    }
    let det = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(&m);
    let coeffs: [f64; 3] = std::array::from_fn(|k| {
        let mut mk = m;
        for r in 0..3 {
            mk[r][k] = b[r];
        }
        det(&mk) / d
    });
    let mean = points.iter().map(|p| p.1).sum::<f64>() / points.len() as f64;
    let (mut ss_res, mut ss_tot) = (0.0, 0.0);
    for &(y, u) in points {
        let fit = coeffs[0] + coeffs[1] * y + coeffs[2] * y * y;
        ss_res += (u - fit).powi(2);
        ss_tot += (u - mean).powi(2);
    }
    (coeffs, 1.0 - ss_res / ss_tot)
}

/// Runs the built-in scene `name` to `seconds`, averaging its
/// `[output.profiles]` section profile over the last `average` seconds;
/// returns `(bin centre, mean axial velocity)` pairs, `h` and `c`.
fn steady_profile<const D: usize>(
    name: &str,
    seconds: f64,
    average: f64,
) -> (Vec<(f64, f64)>, f64, f64)
where
    Dim<D>: scene::Dimension<D>,
{
    let loaded = scene::builtin(name, &[]).expect("scene loads");
    let spec: ProfileSpec = loaded.scene.output.profiles.clone().expect("profiles");
    let sampler = spec.sampler::<D>().unwrap();
    let mut world = scene::build_world::<D>(&loaded).expect("scene builds");
    let centres = sampler.across_centres();
    // Particle-weighted time average: Σ (bin mean × bin count) / Σ count.
    let mut sums = vec![0.0; centres.len()];
    let mut counts = vec![0usize; centres.len()];
    while world.time < seconds {
        world.step();
        if world.time > seconds - average && world.steps.is_multiple_of(10) {
            let p = sampler.sample(&world);
            for b in 0..centres.len() {
                if p.velocity_counts[b] > 0 {
                    sums[b] += p.velocity[b] * p.velocity_counts[b] as f64;
                    counts[b] += p.velocity_counts[b];
                }
            }
        }
        if world.steps.is_multiple_of(2000) {
            let p = sampler.sample(&world);
            println!(
                "t = {:.3} s: u(centre) = {:.3} m/s, u(wall bin) = {:.3} m/s",
                world.time,
                p.velocity[if D == 2 { centres.len() / 2 } else { 0 }],
                p.velocity[if D == 2 { 0 } else { centres.len() - 1 }]
            );
        }
    }
    let Method::Wcsph(sph) = &world.fluid.as_ref().unwrap().method else {
        panic!("the channel flow runs the paper's WCSPH");
    };
    let h = sph.kernel.h() as f64;
    let c = sph.eos.sound_speed_at_rest() as f64;
    let profile = centres
        .iter()
        .zip(sums.iter().zip(&counts))
        .map(|(&y, (&s, &n))| (y, s / n as f64))
        .collect();
    (profile, h, c)
}

#[test]
fn plane_poiseuille_profile_matches_f_over_2nu_y_w_minus_y() {
    let (f, w, dx, alpha) = (9.81, 0.1, 0.005, 0.1);
    let (profile, h, c) = steady_profile::<2>("channel_flow_2d", 1.5, 0.5);
    let nu = alpha * h * c / 16.0;
    let w_eff = w - dx;
    let u_c = f * w_eff * w_eff / (8.0 * nu);
    for (y, u) in &profile {
        let yw = y + 0.5 * w - 0.5 * dx;
        let analytic = f / (2.0 * nu) * yw * (w_eff - yw);
        println!("y = {y:+.4} m: u = {u:.3} m/s, analytic {analytic:.3} m/s");
    }
    let (coeffs, r2) = parabola_fit(&profile);
    let u_mid = coeffs[0] - coeffs[1] * coeffs[1] / (4.0 * coeffs[2]);
    println!(
        "centreline: fit {u_mid:.3} m/s, analytic {u_c:.3} m/s (ν = αhc/16 = {nu:.3e} m²/s; \
         with Monaghan's all-pairs αhc/8 it would be {:.3} m/s), R² = {r2:.4}",
        0.5 * u_c
    );
    assert!(r2 >= 0.95, "parabola fit R² = {r2:.4}");
    let err = (u_mid - u_c).abs() / u_c;
    assert!(
        err < 0.15,
        "centreline velocity {u_mid:.3} m/s vs {u_c:.3} m/s ({:.1} % off)",
        100.0 * err
    );
}

/// Hagen-Poiseuille in the 3D tube of `server/scenes/tube_flow.toml`:
/// `u(r) = f (R0² − r²) / (4ν)`, `ν = α h c / 20`, `R0` the radius of the
/// stuck first layer (the radius of the circle with the polygon's area,
/// less Δx/2).
/// About 2 650 particles with h = 2Δx (≈ 270 neighbours each) for 2 s:
/// tens of minutes on two shared cores, too slow for the suite, so it runs
/// on request: `cargo test --release -p sphaptic-tests --test
/// physics_poiseuille -- --ignored`.
///
/// Measured (681 s): centreline fit 2.00 m/s against 1.92 m/s (+4 %),
/// parabola R² = 0.995. The flow needs the 2 s: the centreline overshoots
/// to 2.43 m/s at 0.58 s and decays while the near-wall particles settle
/// and stick (averaged over 0.5-0.8 s it is still 18 % high).
#[test]
#[ignore = "3D study, tens of minutes"]
fn hagen_poiseuille_profile_matches_f_over_4nu_r0_squared_minus_r_squared() {
    let (f, radius, segments, dx, alpha) = (9.81, 0.03, 48.0, 0.004, 0.1);
    let (profile, h, c) = steady_profile::<3>("tube_flow", 2.0, 0.5);
    let nu = alpha * h * c / 20.0;
    // Radius of the circle with the 48-gon's area, less half a spacing.
    let angle = std::f64::consts::TAU / segments;
    let r0 = radius * (angle.sin() / angle).sqrt() - 0.5 * dx;
    let u_c = f * r0 * r0 / (4.0 * nu);
    let measured: Vec<(f64, f64)> = profile.into_iter().filter(|p| p.1.is_finite()).collect();
    for (r, u) in &measured {
        let analytic = f / (4.0 * nu) * (r0 * r0 - r * r);
        println!("r = {r:.4} m: u = {u:.3} m/s, analytic {analytic:.3} m/s");
    }
    // u = c0 + c2 r² (even in r): fit over ±r so the odd term vanishes.
    let mirrored: Vec<(f64, f64)> = measured
        .iter()
        .flat_map(|&(r, u)| [(r, u), (-r, u)])
        .collect();
    let (coeffs, r2) = parabola_fit(&mirrored);
    println!(
        "centreline: fit {:.3} m/s, analytic {u_c:.3} m/s (ν = αhc/20 = {nu:.3e} m²/s), R² = {r2:.4}",
        coeffs[0]
    );
    assert!(r2 >= 0.95, "parabola fit R² = {r2:.4}");
    let err = (coeffs[0] - u_c).abs() / u_c;
    assert!(
        err < 0.15,
        "centreline velocity {:.3} m/s vs {u_c:.3} m/s ({:.1} % off)",
        coeffs[0],
        100.0 * err
    );
}
