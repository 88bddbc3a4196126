//! `sphaptic-server bench-effects`: the cost of each effect, added one at a
//! time to the default haptic scene, and proof that an absent effect costs
//! nothing (its stage never runs).

use crate::scene::{self, AnyWorld};
use anyhow::{Result, bail};
use std::time::Instant;
use toml::{Table, Value};

/// One scene variant: a name and how it is derived from the base scene.
struct Variant {
    name: &'static str,
    edit: fn(&mut Table),
}

fn section<'a>(t: &'a mut Table, key: &str) -> Option<&'a mut Table> {
    t.get_mut(key).and_then(Value::as_table_mut)
}

/// The variants, each adding one effect to the previous one.
fn variants() -> Vec<Variant> {
    vec![
        Variant {
            name: "fluid",
            edit: |t| {
                t.remove("walls");
                t.remove("probe");
                t.remove("effects");
            },
        },
        Variant {
            name: "+ gravity",
            edit: |t| {
                t.remove("walls");
                t.remove("probe");
            },
        },
        Variant {
            name: "+ compliant walls",
            edit: |t| {
                t.remove("probe");
            },
        },
        Variant {
            name: "+ friction (μ_k = 0.3)",
            edit: |t| {
                t.remove("probe");
                set_wall_friction(t);
            },
        },
        Variant {
            name: "+ probe",
            edit: set_wall_friction,
        },
    ]
}

fn set_wall_friction(t: &mut Table) {
    if let Some(Value::Array(walls)) = t.get_mut("walls") {
        for w in walls {
            if let Some(w) = w.as_table_mut() {
                w.insert("mu_k".into(), Value::Float(0.3));
            }
        }
    }
}

/// What one variant cost.
struct Measurement {
    /// Active effects of the variant.
    effects: Vec<String>,
    /// Solver steps per wall-clock second.
    steps_per_second: f64,
    /// Microseconds per step by stage.
    stage_us: Vec<(String, f64)>,
}

/// Steps a variant for `seconds` of wall-clock time.
fn measure(source: &str, seconds: f64) -> Result<Measurement> {
    let loaded = scene::load_str(source, "bench-effects", &[])?;
    let AnyWorld::Three(mut world) = scene::build(&loaded)? else {
        bail!("the default scene is 3D");
    };
    // Keep the probe in the water so its stage does real work.
    for p in &mut world.probes {
        p.active = true;
        p.target = p.rest_position;
        p.target.z = 0.03;
    }
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed().as_secs_f64() < seconds || steps < 10 {
        world.step_checked()?;
        steps += 1;
    }
    let wall = start.elapsed().as_secs_f64();
    let per_stage = world
        .timers
        .report()
        .into_iter()
        .map(|(k, v)| (k.to_string(), 1e6 * v / steps as f64))
        .collect();
    Ok(Measurement {
        effects: world
            .active_effects()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        steps_per_second: steps as f64 / wall,
        stage_us: per_stage,
    })
}

/// Runs every variant and prints a Markdown table.
pub fn run(seconds: f64) -> Result<()> {
    let base = scene::BUILTIN
        .iter()
        .find(|(n, _)| *n == "haptic_wcsph")
        .map(|(_, s)| *s)
        .expect("haptic_wcsph is built in");
    let base: Table = toml::from_str(base)?;
    println!(
        "Cost of each effect on `haptic_wcsph` ({seconds} s per row; µs per solver step by stage)\n"
    );
    println!("| variant | active effects | steps/s | µs/step | stages (µs/step) |");
    println!("|---|---|---|---|---|");
    for v in variants() {
        let mut t = base.clone();
        (v.edit)(&mut t);
        if let Some(o) = section(&mut t, "output") {
            o.insert("frame_rate".into(), Value::Float(0.0));
        }
        let m = measure(&toml::to_string(&t)?, seconds)?;
        print_row(v.name, &m);
    }
    // Only a probe pressing a deformable ball, no fluid: the solver must
    // run faster than the 1 kHz haptic loop.
    let (_, ball) = scene::BUILTIN
        .iter()
        .find(|(n, _)| *n == "probe_ball")
        .expect("probe_ball is built in");
    print_row(
        "probe + deformable ball, no fluid",
        &measure(ball, seconds)?,
    );
    Ok(())
}

/// One Markdown row of the table.
fn print_row(name: &str, m: &Measurement) {
    {
        let (effects, rate) = (&m.effects, m.steps_per_second);
        let stages: Vec<String> = m
            .stage_us
            .iter()
            .map(|(k, us)| format!("{k} {us:.1}"))
            .collect();
        println!(
            "| {} | {} | {:.0} | {:.1} | {} |",
            name,
            effects.join(", "),
            rate,
            1e6 / rate,
            stages.join(", ")
        );
    }
}
