//! Conservation laws of the SPH sums: in a fully periodic box with no
//! external force, total linear momentum is conserved (the pair terms are
//! antisymmetric) and the artificial viscosity only removes kinetic energy.

use sphaptic_server::scene;

const BOX: &str = r#"
name = "periodic_box"
dimension = 2
[domain]
min = [0.0, 0.0]
max = [0.2, 0.2]
periodic = ["x", "y"]
[solver]
sound_speed = 10.0
alpha = 0.1
[fluid]
spacing = 0.005
[[fluid.blocks]]
min = [0.0, 0.0]
max = [0.2, 0.2]
"#;

#[test]
fn momentum_is_conserved_and_viscosity_dissipates_kinetic_energy() {
    let loaded = scene::load_str(BOX, "periodic_box", &[]).unwrap();
    let mut world = scene::build_world::<2>(&loaded).unwrap();
    {
        let p = &mut world.fluid.as_mut().unwrap().particles;
        // A smooth shear flow plus a deterministic jitter, zero mean.
        let n = p.len();
        for (k, (x, v)) in p.positions.iter().zip(p.velocities.iter_mut()).enumerate() {
            let jitter = ((k * 7919 % 101) as f32 / 101.0 - 0.5) * 0.05;
            v.x = 0.3 * (2.0 * std::f32::consts::PI * x.y / 0.2).sin() + jitter;
            v.y = 0.2 * (2.0 * std::f32::consts::PI * x.x / 0.2).cos() - jitter;
        }
        assert!(n > 1000);
    }
    world.prepare();
    let sph = world.fluid.as_ref().unwrap();
    let p0 = sph.particles.momentum();
    let ke0 = sph.particles.kinetic_energy();
    let scale = sph.particles.mass * sph.particles.len() as f32 * 0.3;
    // Kinetic energy trades with the elastic energy of the weakly
    // compressible fluid from step to step, so it is compared over windows
    // of 100 steps, longer than a sound crossing of the box.
    let mut ke_prev = ke0;
    for window in 0..12 {
        for _ in 0..100 {
            world.step();
        }
        let ke = world.fluid.as_ref().unwrap().particles.kinetic_energy();
        assert!(
            ke < ke_prev * 1.01,
            "kinetic energy grew in window {window}: {ke_prev:e} -> {ke:e}"
        );
        ke_prev = ke;
    }
    let sph = world.fluid.as_ref().unwrap();
    let dp = (sph.particles.momentum() - p0).norm();
    println!("momentum drift {dp:.3e} of scale {scale:.3e}; KE {ke0:.4e} -> {ke_prev:.4e}");
    assert!(
        dp < 1e-4 * scale,
        "momentum drifted by {dp:e} (scale {scale:e})"
    );
    assert!(
        ke_prev < 0.9 * ke0,
        "kinetic energy did not decay: {ke0:e} -> {ke_prev:e}"
    );
}
