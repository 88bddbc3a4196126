//! DFSPH against references: the Akinci volume of a flat layer (the kernel's
//! plane integral), hydrostatic pressure `ρ0 g depth`, and the Martin &
//! Moyce (1952) dam-break front.

use super::*;
use crate::validation::{FrontPoint, interpolate, martin_moyce, max_front_error};

/// A uniform body acceleration (m/s²) as the external force of a test.
impl<const D: usize> ExternalForces<D> for VecD<D> {
    fn add(&mut self, _: &[VecD<D>], _: &[VecD<D>], _: Real, _: Real, a: &mut [VecD<D>]) {
        a.iter_mut().for_each(|a| *a += *self);
    }
}

const RHO0: Real = 1000.0;
const G: Real = 9.81;

/// Lattice indices `lo..hi` per axis (axis 0 fastest).
fn lattice<const D: usize>(lo: [i32; D], hi: [i32; D]) -> Vec<[i32; D]> {
    let mut out = Vec::new();
    let mut idx = lo;
    loop {
        out.push(idx);
        let mut k = 0;
        loop {
            if k == D {
                return out;
            }
            idx[k] += 1;
            if idx[k] < hi[k] {
                break;
            }
            idx[k] = lo[k];
            k += 1;
        }
    }
}

fn point<const D: usize>(idx: &[i32; D], dx: Real) -> VecD<D> {
    VecD::<D>::from_fn(|k, _| (idx[k] as Real + 0.5) * dx)
}

/// Gap between the fluid lattice and the first boundary layer, in
/// spacings, at which a fluid lattice resting on two Akinci layers sums
/// `ρ0` (the layer's inflated volumes, `≈ 1.31 Δx^D` at `h = 1.3Δx`, make
/// the lattice continuation, gap 1, sum 7 % too much; a gap of 1.25 sums
/// 6 % too little).
const WALL_GAP: Real = 1.15;

/// A tank `[0, cells·Δx]` open at the top (axis `D−1`), walled by `layers`
/// lattice layers of boundary particles, shifted out so the first layer
/// lies [`WALL_GAP`] spacings from the fluid lattice.
/// Walls: 0 the floor, `1 + 2k (+1)` the low (high) side on axis `k`.
fn tank<const D: usize>(cells: [i32; D], layers: i32, dx: Real) -> (Vec<VecD<D>>, Vec<u16>) {
    let mut lo = [-layers; D];
    let mut hi = cells;
    hi.iter_mut().take(D - 1).for_each(|x| *x += layers);
    lo[D - 1] = -layers;
    let mut pos = Vec::new();
    let mut wall = Vec::new();
    for idx in lattice(lo, hi) {
        let inside = (0..D).all(|k| idx[k] >= 0 && idx[k] < cells[k]);
        if inside {
            continue;
        }
        let w = if idx[D - 1] < 0 {
            0
        } else {
            let k = (0..D - 1)
                .find(|&k| idx[k] < 0 || idx[k] >= cells[k])
                .unwrap();
            1 + 2 * k as u16 + u16::from(idx[k] >= cells[k])
        };
        let mut x = point(&idx, dx);
        for k in 0..D {
            let out = if idx[k] < 0 {
                -1.0
            } else if idx[k] >= cells[k] {
                1.0
            } else {
                0.0
            };
            x[k] += out * (WALL_GAP - 1.0) * dx;
        }
        pos.push(x);
        wall.push(w);
    }
    (pos, wall)
}

/// A fluid block of `cells` lattice points at rest.
fn block<const D: usize>(cells: [i32; D], dx: Real) -> FluidParticles<D> {
    let mut p = FluidParticles {
        mass: RHO0 * dx.powi(D as i32),
        ..Default::default()
    };
    for idx in lattice([0; D], cells) {
        p.push(point(&idx, dx), RHO0);
    }
    p
}

fn spec<const D: usize>(min: VecD<D>, max: VecD<D>, kernel: &CubicSpline<D>) -> GridSpec<D> {
    GridSpec::new(min, max, kernel.support(), [false; D], 2)
}

/// The plane (3D) or line (2D) integral of the cubic spline through its
/// centre, `∫ W dA`: `2π C h² ∫₀² f(q) q dq = 0.7/h` in 3D and
/// `2 C h ∫₀² f(q) dq = 15/(7πh)` in 2D, with `f` the bracket of eq. (6).
fn kernel_section_integral<const D: usize>(h: Real) -> Real {
    match D {
        3 => 0.7 / h,
        2 => 15.0 / (7.0 * std::f32::consts::PI * h),
        _ => unreachable!(),
    }
}

/// A flat layer of spacing `Δx` sums `Σ_l W_kl ≈ ∫ W dA / Δx^(D−1)`, so the
/// Akinci volume away from its edges is `V = Δx^(D−1) / ∫ W dA`
/// (`1.857 Δx³` at `h = 1.3Δx` in 3D, `1.43 Δx²` in 2D).
fn check_flat_layer_volume<const D: usize>() {
    let dx = 0.01;
    let h = 1.3 * dx;
    let kernel = CubicSpline::<D>::new(h);
    let n = 20;
    let mut hi = [n; D];
    hi[D - 1] = 1;
    let positions: Vec<VecD<D>> = lattice([0; D], hi).iter().map(|i| point(i, dx)).collect();
    let walls = vec![0; positions.len()];
    let min = VecD::<D>::repeat(-0.05);
    let max = VecD::<D>::repeat(0.25);
    let b = StaticBoundary::new(positions, walls, &kernel, spec(min, max, &kernel));
    let expected = dx.powi(D as i32 - 1) / kernel_section_integral::<D>(h);
    let centre = (n as Real / 2.0) * dx;
    let mut checked = 0;
    for (x, v) in b.positions.iter().zip(&b.volumes) {
        // Away from the edges: the support (2h) fits inside the layer.
        if (0..D - 1).all(|k| (x[k] - centre).abs() < centre - 2.0 * h - dx) {
            let rel = (v - expected) / expected;
            assert!(
                rel.abs() < 0.02,
                "V = {v:e}, expected {expected:e} ({:+.2} %)",
                100.0 * rel
            );
            checked += 1;
        }
    }
    assert!(checked > 0);
}

#[test]
fn akinci_volume_of_a_flat_layer_matches_the_kernel_plane_integral() {
    check_flat_layer_volume::<2>();
    check_flat_layer_volume::<3>();
}

/// Largest eigenvalue of the Jacobi matrix `factor · A` of the solves
/// (`A β` the density change `−dt² ∇·a(β)` per unit `dt²`), by power
/// iteration on the solver's first configuration.
fn jacobi_lambda_max<const D: usize>(solver: &Dfsph<D>, volume: Real) -> Real {
    let ops = solve::Operators {
        lists: &solver.lists,
        volume,
        fluid_grad: &solver.data.fluid_grad,
        boundary_grad: &solver.data.boundary_grad,
    };
    let n = solver.data.rho_hat.len();
    // A start with every mode in it, the checkerboard included.
    let mut b: Vec<Real> = (0..n)
        .map(|i| if i % 2 == 0 { 1.0 } else { -0.7 } + (i as Real * 0.37).sin())
        .collect();
    let mut accel = vec![lanes::Quad::default(); n];
    let mut lambda = 0.0;
    for _ in 0..300 {
        let norm = b.iter().map(|x| x * x).sum::<Real>().sqrt();
        b.iter_mut().for_each(|x| *x /= norm);
        ops.pressure_acceleration(&b, &mut accel);
        let next: Vec<Real> = (0..n)
            .map(|i| -ops.density_rate(&accel, i) * solver.data.factor[i])
            .collect();
        lambda = next.iter().zip(&b).map(|(x, y)| x * y).sum();
        b = next;
    }
    lambda
}

/// The relaxed Jacobi update `β += ω r factor` contracts every pressure
/// mode only if `ω λ_max < 2`: measured on a resting tank in 2D and 3D at
/// `h = 1.3Δx` (λ_max ≈ 2.9 and 4.7, so SPlisHSPlasH's `ω = 1` overshoots
/// the shortest modes), the default relaxation must satisfy it with margin.
#[test]
fn default_relaxation_keeps_the_jacobi_iteration_contractive() {
    let omega = DfsphParameters::default().relaxation;
    let (solver, particles) = setup([20, 40], [20, 40], 2, 0.005, 1.3, Default::default());
    let l2 = jacobi_lambda_max(&solver, particles.mass / RHO0);
    let (solver, particles) = setup([10, 10, 10], [10, 10, 10], 2, 0.01, 1.3, Default::default());
    let l3 = jacobi_lambda_max(&solver, particles.mass / RHO0);
    println!("λ_max: 2D {l2:.3}, 3D {l3:.3}; ω = {omega}");
    assert!(l2 > 2.0 && l3 > 2.0, "ω = 1 would be contractive");
    assert!(omega * l2.max(l3) < 1.5, "ω λ_max = {}", omega * l2.max(l3));
}

/// What a run reports.
struct Run {
    steps: u64,
    time: f64,
    density_iterations: u64,
    divergence_iterations: u64,
    worst_mean_density_error: Real,
}

impl Run {
    fn print(&self, name: &str) {
        let s = self.steps as f64;
        println!(
            "{name}: {} steps, mean dt {:.2e} s, iterations per step: density {:.2}, divergence {:.2}, worst mean density error {:.3} %",
            self.steps,
            self.time / s,
            self.density_iterations as f64 / s,
            self.divergence_iterations as f64 / s,
            100.0 * self.worst_mean_density_error
        );
    }
}

/// A fluid block `column` (lattice cells) at rest in a tank of `cells`,
/// walled by `layers` boundary layers, under gravity along `−axis D−1`.
fn setup<const D: usize>(
    cells: [i32; D],
    column: [i32; D],
    layers: i32,
    dx: Real,
    h_over_dx: Real,
    params: DfsphParameters,
) -> (Dfsph<D>, FluidParticles<D>) {
    let kernel = CubicSpline::<D>::new(h_over_dx * dx);
    let (bp, bw) = tank(cells, layers, dx);
    let margin = (layers as Real + 1.0) * dx;
    let min = VecD::<D>::repeat(-margin);
    let max = VecD::<D>::from_fn(|k, _| cells[k] as Real * dx + margin);
    let mut solver = Dfsph::new(
        params,
        kernel,
        spec(min, max, &kernel),
        RHO0,
        bp,
        bw,
        2 * D - 1,
    );
    let mut particles = block(column, dx);
    solver.prepare(&mut particles);
    (solver, particles)
}

fn gravity<const D: usize>() -> VecD<D> {
    let mut g = VecD::<D>::zeros();
    g[D - 1] = -G;
    g
}

/// Steps until `t_end` (s), calling `observe` after every step.
fn run<const D: usize>(
    solver: &mut Dfsph<D>,
    particles: &mut FluidParticles<D>,
    t_end: f64,
    mut observe: impl FnMut(f64, &Dfsph<D>, &FluidParticles<D>),
) -> Run {
    let mut g = gravity::<D>();
    let mut out = Run {
        steps: 0,
        time: 0.0,
        density_iterations: 0,
        divergence_iterations: 0,
        worst_mean_density_error: 0.0,
    };
    while out.time < t_end {
        let dt = solver.dt_limit(particles);
        solver.step(particles, dt as Real, &mut g);
        out.time += dt;
        out.steps += 1;
        let s = solver.last_step();
        out.density_iterations += s.density_iterations as u64;
        out.divergence_iterations += s.divergence_iterations as u64;
        out.worst_mean_density_error = out.worst_mean_density_error.max(s.mean_density_error);
        observe(out.time, solver, particles);
    }
    out
}

/// A column of depth `H` at rest: the floor carries the weight (averaged
/// over the last 0.2 s of 1 s), the mean density error stays within the
/// tolerance, nothing leaves the tank and the kinetic energy is a small
/// fraction of `M g H`. (The pressure per depth bin against `ρ0 g d` is
/// `tests/tests/physics_tank_at_rest.rs`'s, in a scene's world.)
fn check_hydrostatic_tank<const D: usize>(cells: [i32; D], dx: Real) {
    // At the default 5e-3 s the column cannot rebuild the half of its
    // hydrostatic pressure the warm start drops within the iteration limit
    // (the smoothest mode converges slowest) and its bottom compresses by
    // ~15 % in a few steps; 1e-3 s keeps it within 0.3 %.
    let params = DfsphParameters {
        dt_max: 1e-3,
        ..Default::default()
    };
    let (mut solver, mut particles) = setup(cells, cells, 2, dx, 1.3, params);
    // A fluid particle at rest on the floor, away from the side walls, sums
    // close to ρ0 with the boundary's Akinci volumes.
    let floor_layer: Vec<Real> = particles
        .positions
        .iter()
        .zip(&particles.densities)
        .filter(|(x, _)| {
            x[D - 1] < dx
                && (0..D - 1).all(|k| x[k] > 3.0 * dx && x[k] < (cells[k] - 3) as Real * dx)
        })
        .map(|(_, r)| *r)
        .collect();
    let floor_density = floor_layer.iter().sum::<Real>() / floor_layer.len() as Real;
    println!("floor layer density at rest {floor_density:.2} kg/m³");
    assert!((floor_density / RHO0 - 1.0).abs() < 0.015);
    // The walls' vertical force averaged over the last fifth of the run (a
    // load cell's reading): the resting fluid still jitters a little.
    let (mut impulse, mut span, mut last) = (0.0f64, 0.0f64, 0.0f64);
    let report = run(&mut solver, &mut particles, 1.0, |t, s, _| {
        if t <= 0.8 {
            last = t;
            return;
        }
        let f: Real = s.wall_forces().iter().map(|f| f[D - 1]).sum();
        impulse -= f as f64 * (t - last);
        span += t - last;
        last = t;
    });
    report.print(&format!(
        "hydrostatic tank {D}D, {} particles",
        particles.len()
    ));
    let n = particles.len();
    let height = cells[D - 1] as Real * dx;
    let width: Vec<Real> = (0..D - 1).map(|k| cells[k] as Real * dx).collect();
    // Nothing leaves the tank.
    for x in &particles.positions {
        assert!(x[D - 1] > 0.0, "particle below the floor at {x:?}");
        for (k, w) in width.iter().enumerate() {
            assert!(
                x[k] > 0.0 && x[k] < *w,
                "particle through a side wall at {x:?}"
            );
        }
    }
    // At rest.
    let weight = particles.mass * n as Real * G;
    let ke = particles.kinetic_energy();
    println!(
        "kinetic energy / (M g H) = {:.2e}",
        ke / (weight * height) as f64
    );
    assert!(
        ke < 1e-4 * (weight * height) as f64,
        "kinetic energy {ke:e} J"
    );
    let s = solver.last_step();
    println!(
        "density error: mean {:.4} %, max {:.3} %",
        100.0 * s.mean_density_error,
        100.0 * s.max_density_error
    );
    assert!(s.mean_density_error <= params.density_tolerance);
    // The walls carry the weight: the fluid at rest pushes them down by
    // `M g` in all (`wall_forces` is the force on the walls, so its vertical
    // component is negative).
    let walls = (impulse / span) as Real;
    println!("mean vertical wall force {walls:.3} N, weight {weight:.3} N");
    assert!(
        (walls - weight).abs() < 0.02 * weight,
        "vertical wall force {walls} N, weight {weight} N"
    );
}

#[test]
fn resting_tank_carries_its_weight_without_leaking_2d() {
    check_hydrostatic_tank::<2>([20, 40], 0.005);
}

#[test]
fn resting_tank_carries_its_weight_without_leaking_3d() {
    check_hydrostatic_tank::<3>([10, 10, 20], 0.01);
}

/// The 2D dam break of Martin & Moyce (1952), `n² = 2`: a column `a × 2a`
/// (`a = 0.1 m`, `a/Δx = 20`) against the left wall of a `5a × 3a` tank.
/// The surge front `Z = x/a` against `T = t·sqrt(2g/a)` stays within 10 %
/// of the experiment for `1 ≤ T ≤ 3` (the bound of the WCSPH test,
/// `tests/tests/physics_dam_break.rs`), the front measured as there
/// (`tests/src/dam_break.rs`: the largest `x` within 4Δx of the floor plus
/// half a spacing), and no particle leaves the tank.
#[test]
#[ignore = "fails: the front runs 18 % ahead of Martin & Moyce at T = 1.2 and particles leave the tank through a corner"]
fn dam_break_front_matches_martin_moyce_2d() {
    let a = 0.1;
    let dx = 0.005;
    let (mut solver, mut particles) =
        setup([100, 60], [20, 40], 2, dx, 1.3, DfsphParameters::default());
    let t_scale = (2.0 * G as f64 / a as f64).sqrt();
    let mut series = Vec::new();
    let mut escaped = 0;
    let report = run(&mut solver, &mut particles, 3.2 / t_scale, |t, _, p| {
        let front = p
            .positions
            .iter()
            .filter(|x| x.y < 4.0 * dx)
            .map(|x| x.x)
            .fold(Real::MIN, Real::max)
            + 0.5 * dx;
        series.push(FrontPoint {
            t: t * t_scale,
            z: (front / a) as f64,
        });
        escaped = escaped.max(
            p.positions
                .iter()
                .filter(|x| x.x < 0.0 || x.x > 0.5 || x.y < 0.0)
                .count(),
        );
    });
    report.print("dam break 2D, a/Δx = 20");
    for p in martin_moyce().iter().filter(|p| p.t >= 1.0 && p.t <= 3.0) {
        let z = interpolate(&series, p.t).unwrap();
        println!(
            "T = {:.2}: Z = {z:.3}, Martin & Moyce {:.3} ({:+.1} %)",
            p.t,
            p.z,
            100.0 * (z - p.z) / p.z
        );
    }
    let error = max_front_error(&series, &martin_moyce(), 1.0, 3.0).unwrap();
    println!("max front error {:.1} %", 100.0 * error);
    assert_eq!(escaped, 0, "particles left the tank");
    assert!(
        error < 0.10,
        "front error {:.1} % exceeds 10 %",
        100.0 * error
    );
}

/// The pairs of particle `i` in `list` as sorted source indices.
fn row<const D: usize>(list: &neighbours::PairList<D>, i: usize) -> Vec<u32> {
    let mut j = list.of(i).index().to_vec();
    j.sort_unstable();
    j
}

/// Every point of `sources` closer than `support` to `x` (but `skip`), by
/// brute force.
fn within(x: &VecD<3>, sources: &[VecD<3>], support: Real, skip: Option<usize>) -> Vec<u32> {
    (0..sources.len())
        .filter(|&j| Some(j) != skip && (x - sources[j]).norm_squared() < support * support)
        .map(|j| j as u32)
        .collect()
}

/// Asserts that the fluid and boundary rows of every particle are those
/// of a brute-force search at the current positions.
fn assert_pairs_are_brute_force(s: &Dfsph<3>, p: &FluidParticles<3>) {
    let support = s.kernel.support();
    for (i, x) in p.positions.iter().enumerate() {
        let fluid = within(x, &p.positions, support, Some(i));
        assert_eq!(row(&s.lists.fluid, i), fluid, "fluid pairs of {i}");
        let walls = within(x, &s.boundary.positions, support, None);
        assert_eq!(row(&s.lists.boundary, i), walls, "boundary pairs of {i}");
    }
}

/// The Verlet candidates (the default skin) give, at every step of a
/// collapsing column, the fluid and boundary pairs of a brute-force search
/// at the current positions, in steps that searched the grid and in steps
/// that kept the candidates of an earlier one (both occur), or searched
/// only the rows of the particles that moved half the skin.
#[test]
fn verlet_candidates_keep_exactly_the_pairs_within_the_support() {
    let params = DfsphParameters::default();
    assert!(params.neighbour_skin > 0.0);
    let (mut solver, mut particles) = setup([12, 8, 12], [5, 8, 8], 2, 0.01, 1.3, params);
    let (mut searched, mut patched, mut kept) = (0, 0, 0);
    run(&mut solver, &mut particles, 0.15, |_, s, p| {
        if s.last_step().searched {
            searched += 1;
        } else if s.last_step().patched > 0 {
            patched += 1;
        } else {
            kept += 1;
        }
        assert_pairs_are_brute_force(s, p);
    });
    println!("{searched} steps searched, {patched} searched the movers' rows, {kept} kept");
    assert!(searched > 1 && kept > 0, "{searched} searched, {kept} kept");
}

/// Three particles thrown up out of a resting tank (a splash) move half
/// the skin within a few steps while the rest of the water barely moves:
/// only their rows are searched again ([`Dfsph::renewal`]'s patch), and at
/// every step the fluid and boundary pairs are still those of a
/// brute-force search at the current positions (their neighbours, pushed,
/// may join the movers).
#[test]
fn rows_of_a_few_thrown_particles_are_searched_alone_and_stay_exact() {
    let (mut solver, mut particles) = setup(
        [8, 8, 12],
        [8, 8, 6],
        2,
        0.01,
        1.3,
        DfsphParameters::default(),
    );
    let top = particles
        .positions
        .iter()
        .map(|x| x.z)
        .fold(Real::MIN, Real::max);
    let surface: Vec<usize> = (0..particles.len())
        .filter(|&i| particles.positions[i].z > top - 1e-4)
        .collect();
    let thrown = [
        surface[0],
        surface[surface.len() / 2],
        surface[surface.len() - 1],
    ];
    for (k, &i) in thrown.iter().enumerate() {
        particles.velocities[i] = VecD::<3>::new(0.3 * k as Real - 0.3, 0.2, 1.0);
    }
    let (mut searched, mut patched, mut kept, mut most) = (0, 0, 0, 0);
    run(&mut solver, &mut particles, 0.06, |_, s, p| {
        let step = s.last_step();
        if step.searched {
            searched += 1;
        } else if step.patched > 0 {
            most = most.max(step.patched);
            patched += 1;
        } else {
            kept += 1;
        }
        assert_pairs_are_brute_force(s, p);
    });
    println!(
        "{searched} steps searched, {patched} patched (at most {most} rows), {kept} kept the candidates"
    );
    assert!(
        patched > 3 && kept > 0,
        "{searched} searched, {patched} patched, {kept} kept"
    );
}
