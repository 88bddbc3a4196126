fn main() {
    let path = std::env::args().nth(1).unwrap();
    let sets: Vec<String> = std::env::args().skip(2).filter(|a| a != "--set").collect();
    let l = sphaptic_server::scene::load_file(std::path::Path::new(&path), &sets).unwrap();
    let mut w = sphaptic_server::scene::build_world::<3>(&l).unwrap();
    let n = w.fluid_particle_count();
    let t = std::time::Instant::now();
    let mut steps = 0;
    while t.elapsed().as_secs_f64() < 5.0 {
        w.step();
        steps += 1;
    }
    let el = t.elapsed().as_secs_f64();
    println!(
        "n={n} steps={steps} pps={:.3e} dt={:.2e}",
        (n * steps) as f64 / el,
        w.dt
    );
    println!("{:?}", w.timers.report());
}
