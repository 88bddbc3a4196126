//! A sphaptic daemon serving the analytic [`SpringWall`] fixture, for the
//! process-level tests.
//!
//! `sphaptic-fixture-server --instance NAME [--iox2-prefix P] [--probes N]
//!  [--wall-z Z] [--stiffness K] [--damping B] [--step-cost S] [--device NAME]
//!  [--anticipate-us N] [--diverge-at T]`

use sphaptic_server::runtime::{ServeOptions, serve};
use sphaptic_tests::SpringWall;

fn main() -> anyhow::Result<()> {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let mut options = ServeOptions::default();
    let mut wall = SpringWall::new(0.0, 500.0, 1.0, 1);
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || {
            args.next()
                .ok_or_else(|| anyhow::anyhow!("{flag} needs a value"))
        };
        match flag.as_str() {
            "--instance" => options.instance = value()?,
            "--iox2-prefix" => options.iceoryx2_prefix = Some(value()?),
            "--probes" => {
                wall = SpringWall::new(wall.wall_z, wall.stiffness, wall.damping, value()?.parse()?)
            }
            "--wall-z" => wall.wall_z = value()?.parse()?,
            "--stiffness" => wall.stiffness = value()?.parse()?,
            "--damping" => wall.damping = value()?.parse()?,
            "--step-cost" => wall.step_cost = value()?.parse()?,
            "--diverge-at" => wall.diverge_at = Some(value()?.parse()?),
            "--device" => options.haptics.device = value()?,
            "--anticipate-us" => {
                options.haptic_thread.anticipate =
                    std::time::Duration::from_micros(value()?.parse()?)
            }
            other => anyhow::bail!("unknown argument {other}"),
        }
    }
    println!("{}", serve(options, Box::new(wall))?);
    Ok(())
}
