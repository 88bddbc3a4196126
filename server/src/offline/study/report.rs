//! The study's Markdown report and its plots.

use super::dam_break::{ERROR_WINDOW, Status};
use super::methods::{self, METHODS, MethodComparison, SolveSummary};
use super::plot::{self, Chart, Curve};
use super::sweeps::Point;
use super::{PLOTS, StudyResults};
use anyhow::Result;
use std::fmt::Write;
use std::path::Path;

/// Front errors above this are drawn at it (and tagged), so one blown-up
/// run does not flatten the rest of the plot.
const PLOT_ERROR_CAP: f64 = 1.0;

/// Curves of `points` in order of first appearance: x = wall-clock seconds
/// per simulated second, y = front error in percent.
fn cost_curves(points: &[Point]) -> Vec<Curve> {
    let mut curves: Vec<Curve> = Vec::new();
    for p in points {
        let Some(error) = p.run.front_error else {
            continue;
        };
        let mut tag = match p.run.status {
            Status::Ok => p.tag.clone(),
            ref s => format!("{} ({})", p.tag, s.word()),
        };
        if error > PLOT_ERROR_CAP {
            tag.push_str(&format!(", off scale at {:.0e} %", 100.0 * error));
        }
        let point = (p.run.cost(), 100.0 * error.min(PLOT_ERROR_CAP), tag);
        match curves.iter_mut().find(|c| c.name == p.curve) {
            Some(c) => c.points.push(point),
            None => curves.push(Curve {
                name: p.curve.clone(),
                points: vec![point],
            }),
        }
    }
    curves
}

/// The method name as the report writes it (`WCSPH`, `DFSPH`).
fn method_title(method: &str) -> String {
    method.to_uppercase()
}

/// One curve per method and measure of the comparison: x = wall-clock
/// seconds per simulated second, y = |error| in percent.
fn method_curves(m: &MethodComparison) -> Vec<Curve> {
    let mut curves = Vec::new();
    for method in METHODS {
        let name = |measure: &str| format!("{}, {measure}", method_title(method));
        let of = |r: &&methods::DamBreakRun| r.method == method;
        curves.push(Curve {
            name: name("dam-break front"),
            points: m
                .dam_break
                .iter()
                .filter(of)
                .filter_map(|r| {
                    let e = r.run.front_error?;
                    Some((
                        r.run.cost(),
                        100.0 * e.min(PLOT_ERROR_CAP),
                        format!("{:.0}", r.run.a_over_dx),
                    ))
                })
                .collect(),
        });
        curves.push(Curve {
            name: name("hydrostatic pressure"),
            points: m
                .tank
                .iter()
                .filter(|r| r.method == method)
                .filter_map(|r| {
                    let e = r.pressure_error?;
                    Some((r.cost(), 100.0 * e, format!("{:.0}", 0.1 / r.spacing)))
                })
                .collect(),
        });
        curves.push(Curve {
            name: name("held-probe buoyancy"),
            points: m
                .probe
                .iter()
                .filter(|r| r.method == method)
                .filter_map(|r| {
                    let e = r.error?;
                    Some((
                        r.cost(),
                        100.0 * e.abs(),
                        format!("r/Δx {:.1}", r.radius_over_spacing),
                    ))
                })
                .collect(),
        });
    }
    curves
}

/// Iterations per step, `–` for a method without a pressure solve.
fn iterations(s: &SolveSummary) -> String {
    if s.iterations_per_step > 0.0 {
        format!("{:.1}", s.iterations_per_step)
    } else {
        "–".to_owned()
    }
}

/// The method comparison's section of the report.
fn methods_section(m: &MethodComparison) -> String {
    let mut s = format!(
        "## Fluid methods: WCSPH against DFSPH

The paper's WCSPH (`solver.method = \"wcsph\"`) against DFSPH \
(`solver.method = \"dfsph\"`, `solver.dt_max = 0.001`: the dam breaks' 10⁻⁴ s \
bounds the sound-speed step, which DFSPH does not take) on the same scenes at the \
same spacings, both with h/Δx = 1.3 in the 2D scenes (`{}`; at the dam break's 1.5 \
the DFSPH column at rest erupted). Density error: the mean over the steps of the mean compression \
max(ρ/ρ0 − 1, 0) over all particles, and the largest ρ/ρ0 − 1 of any step, as \
DFSPH reports them (its summed densities; WCSPH's from the continuity equation); \
iterations: both DFSPH solves per step (WCSPH has none).

![error against cost, by method](methods.png)

### Dam break

The 2D dam break (boundary particles), front error as in the resolution sweep.

| method | a/Δx | fluid particles | steps | front error (%) | mean density error (%) | max density error (%) | iterations per step | wall s / sim s | status | rerun |
|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|
",
        methods::H_OVER_SPACING_2D
    );
    for r in &m.dam_break {
        let run = &r.run;
        let _ = writeln!(
            s,
            "| {} | {:.0} | {} | {} | {} | {:.3} | {:.2} | {} | {:.2} | {} | `{}` |",
            method_title(&r.method),
            run.a_over_dx,
            run.fluid_particles,
            run.steps,
            percent(run.front_error),
            100.0 * run.solve.mean_density_error,
            100.0 * run.solve.max_density_error,
            iterations(&run.solve),
            run.cost(),
            run.status.word(),
            run.case.command(run.end_time)
        );
    }
    let _ = write!(
        s,
        "
### Tank at rest

The dam-break column held by a wall at x = a (`walls.0.max=[0.1,0.3]`): the mean \
pressure per depth bin (five bins from a quarter of the column down to 2h above the \
floor, particles 3h or more from the side walls, averaged over the last fifth of the \
run, as in `tests/tests/physics_tank_at_rest.rs`) against ρ0 g d; the error is the \
largest |p − ρ0 g d| / ρ0 g d over the bins.

| method | a/Δx | fluid particles | steps | sim s | pressure error (%) | bins (signed, %) | mean density error (%) | max density error (%) | iterations per step | wall s / sim s | rerun |
|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---|
"
    );
    for r in &m.tank {
        let bins: Vec<String> = r
            .bins
            .iter()
            .map(|b| format!("{:+.1}", 100.0 * b.error))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {:.0} | {} | {} | {:.2} | {} | {} | {:.3} | {:.2} | {} | {:.2} | `{}` |",
            method_title(&r.method),
            0.1 / r.spacing,
            r.fluid_particles,
            r.steps,
            r.sim_seconds,
            percent(r.pressure_error),
            bins.join(" "),
            100.0 * r.solve.mean_density_error,
            100.0 * r.solve.max_density_error,
            iterations(&r.solve),
            r.cost(),
            r.case.command(r.sim_seconds)
        );
    }
    let _ = write!(
        s,
        "
### Held probe

`{}`'s probe (radius 1.5 cm) lowered at 0.25 m/s and held with its centre {} cm \
under the resting surface (1.5 cm from the surface and the floor), driven \
in-process as the haptic study drives it; the vertical fluid force the world reports \
(the contact model's f0), averaged over the last {} s, against ρ0 g V. \
(`simulate` does not drive the probe, so the overrides are listed instead of a \
rerun command.)

| method | Δx (mm) | radius / Δx | fluid particles | steps | sim s | F_z (N) | ρ0 g V (N) | error (%) | mean density error (%) | max density error (%) | iterations per step | wall s / sim s | overrides |
|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|
",
        methods::PROBE_SCENE,
        100.0 * methods::PROBE_DEPTH,
        methods::PROBE_WINDOW
    );
    for r in &m.probe {
        let _ = writeln!(
            s,
            "| {} | {:.1} | {:.1} | {} | {} | {:.2} | {:.4} | {:.4} | {} | {:.3} | {:.2} | {} | {:.2} | `{}` |",
            method_title(&r.method),
            1000.0 * r.spacing,
            r.radius_over_spacing,
            r.fluid_particles,
            r.steps,
            r.sim_seconds,
            r.force_z,
            r.buoyancy,
            r.error
                .map_or("–".to_owned(), |e| format!("{:+.1}", 100.0 * e)),
            100.0 * r.solve.mean_density_error,
            100.0 * r.solve.max_density_error,
            iterations(&r.solve),
            r.cost(),
            r.case.overrides.join(" ")
        );
    }
    s.push('\n');
    s
}

/// Writes the PNGs of [`PLOTS`] into `out`.
pub fn plots(results: &StudyResults, out: &Path) -> Result<()> {
    let x = "wall-clock seconds per simulated second";
    let y = "max front error vs Martin & Moyce, 1 ≤ T ≤ 3 (%)";
    plot::log_log(
        &out.join(PLOTS[0]),
        &Chart {
            title: "Dam break: resolution (points tagged a/Δx)",
            x,
            y,
        },
        &cost_curves(&results.resolution),
    )?;
    plot::log_log(
        &out.join(PLOTS[1]),
        &Chart {
            title: "Dam break: CFL factor (points tagged cfl)",
            x,
            y,
        },
        &cost_curves(&results.cfl),
    )?;
    plot::log_log(
        &out.join(PLOTS[2]),
        &Chart {
            title: "Dam break: artificial viscosity α and h/Δx",
            x,
            y,
        },
        &cost_curves(&results.physics),
    )?;
    let tagged = |name: &str, points: Vec<(f64, f64, String)>| Curve {
        name: name.to_owned(),
        points,
    };
    let p = &results.poiseuille;
    plot::log_log(
        &out.join(PLOTS[3]),
        &Chart {
            title: "Poiseuille flow: artificial viscosity α (points tagged α)",
            x,
            y: "error against the analytic profile (%)",
        },
        &[
            tagged(
                "profile error (L2)",
                p.iter()
                    .map(|r| (r.cost(), 100.0 * r.profile_error, format!("{}", r.alpha)))
                    .collect(),
            ),
            tagged(
                "flow-rate error",
                p.iter()
                    .map(|r| (r.cost(), 100.0 * r.flow_rate_error, format!("{}", r.alpha)))
                    .collect(),
            ),
        ],
    )?;
    plot::log_log(
        &out.join(PLOTS[4]),
        &Chart {
            title: "Deformable ball: subdivision (points tagged level, vertices)",
            x,
            y: "strain error against the finest level (% of its max strain)",
        },
        &[tagged(
            "floating_ball",
            results
                .body
                .iter()
                .map(|r| {
                    (
                        r.cost(),
                        100.0 * r.relative_error,
                        format!("{} ({})", r.subdivision, r.vertices),
                    )
                })
                .collect(),
        )],
    )?;
    plot::log_log(
        &out.join(PLOTS[6]),
        &Chart {
            title: "WCSPH against DFSPH (points tagged a/Δx; held probe: radius/Δx)",
            x,
            y: "error (%): dam-break front, hydrostatic pressure, buoyancy",
        },
        &method_curves(&results.methods),
    )?;
    let h = &results.haptics;
    let rows = h.rows.iter().filter(|r| r.rms_error > 0.0);
    let curve = |name: &str, f: &dyn Fn(&super::haptics::RateRow) -> f64| Curve {
        name: name.to_owned(),
        points: rows
            .clone()
            .map(|r| (r.rate, f(r), format!("{} Hz", r.rate)))
            .collect(),
    };
    plot::log_log(
        &out.join(PLOTS[5]),
        &Chart {
            title: "Haptics: rendered force error vs contact-model rate",
            x: "contact-model update rate (Hz); the reference updates at 1000 Hz",
            y: "force error against the reference (N)",
        },
        &[
            curve("RMS error", &|r| r.rms_error),
            curve("max error", &|r| r.max_error),
            Curve {
                name: "RMS of the reference force itself".to_owned(),
                points: rows
                    .clone()
                    .map(|r| (r.rate, h.reference_rms_force, String::new()))
                    .collect(),
            },
        ],
    )
}

/// A relative error in percent: one decimal, scientific notation past
/// 1000 %, `–` when there is none.
fn percent(e: Option<f64>) -> String {
    match e {
        None => "–".to_owned(),
        Some(e) if 100.0 * e >= 1000.0 => format!("{:.1e}", 100.0 * e),
        Some(e) => format!("{:.1}", 100.0 * e),
    }
}

/// The table of one dam-break sweep.
fn dam_break_table(points: &[Point]) -> String {
    let mut s = String::from(
        "| method | value | fluid particles | boundary particles | steps | front error (%) | wall s / sim s | status | rerun |\n|---|---|---:|---:|---:|---:|---:|---|---|\n",
    );
    for p in points {
        let r = &p.run;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.2} | {} | `{}` |",
            p.curve,
            p.value,
            r.fluid_particles,
            r.boundary_particles,
            r.steps,
            percent(r.front_error),
            r.cost(),
            r.status.word(),
            r.case.command(r.end_time)
        );
    }
    s
}

/// The whole `README.md`.
pub fn markdown(results: &StudyResults) -> String {
    let mut s = String::new();
    let kind = if results.quick {
        "`sphaptic-server study --quick` (small runs only; the full study is `sphaptic-server study`)"
    } else {
        "`sphaptic-server study` (full)"
    };
    let _ = write!(
        s,
        "# What accuracy costs in time

Generated by {kind} on this machine with {} solver threads, in {:.0} s of wall clock. \
Costs are wall-clock seconds of the stepping loop (scene building excluded) per \
simulated second; the machine is shared, so they carry some noise. Every row ends \
with the `sphaptic-server simulate` command that reruns it (the front error itself \
is measured as in `tests/tests/physics_dam_break.rs`: the largest particle \
coordinate within four spacings of the floor plus half a spacing, against Martin & \
Moyce (1952), n² = 2, as the largest relative error over the reference points with \
{} ≤ T ≤ {}, T = t·sqrt(2g/a)). A run fails when a position turns NaN, a particle \
leaves the tank (`leak`), the front error exceeds 50 % (`blowup`) or it runs over \
its wall-clock budget.

",
        results.threads, results.wall_seconds, ERROR_WINDOW.0, ERROR_WINDOW.1
    );
    let _ = write!(
        s,
        "## Resolution

The dam breaks of `server/scenes/dam_break_2d.toml` (h/Δx = 1.5) and \
`server/scenes/dam_break_3d.toml` (h/Δx = 1.3), α = 0.1, cfl = 0.2, dt ≤ 10⁻⁴ s, with the \
tank as boundary particles and as compliant walls.

![front error against cost, resolution](resolution.png)

{}
",
        dam_break_table(&results.resolution)
    );
    let _ = write!(
        s,
        "## Time step

The 2D dam break with `solver.dt_max=1`, so the CFL condition alone sets the step, \
and the CFL safety factor raised until the run fails (the last row of each method is \
the first failure, if any factor up to {} failed).

![front error against cost, CFL factor](cfl.png)

{}
",
        super::sweeps::CFL_FACTORS[super::sweeps::CFL_FACTORS.len() - 1],
        dam_break_table(&results.cfl)
    );
    let _ = write!(
        s,
        "## Physics terms

Artificial viscosity α of eq. (7) over the range the paper quotes, and the smoothing \
length h/Δx, each against the 2D dam-break front (boundary particles).

![front error against cost, α and h/Δx](physics.png)

{}
",
        dam_break_table(&results.physics)
    );
    let _ = write!(
        s,
        "### α against Poiseuille flow

`server/scenes/channel_flow_2d.toml` (compliant walls W = 0.1 m apart, h = 2Δx, \
Δx = 5 mm, c = 40 m/s) against the analytic parabola `u = f/(2ν) y (W − Δx − y)` \
with the effective viscosity `ν = α h c / 16` of eq. (7) (see \
`tests/tests/physics_poiseuille.rs`). The body force is scaled with α \
(`f = 9.81 α / 0.1` m/s²) so the centreline speed stays near c/10; each run lasts \
five diffusion times `τ = (W − Δx)²/(π² ν)` and the profile is averaged over the last \
one, so a smaller α costs more simulated time.

![Poiseuille error against cost](poiseuille.png)

| α | ν (m²/s) | mean u analytic, over the bins (m/s) | mean u measured (m/s) | flow-rate error (%) | profile L2 error (%) | fluid particles | sim s | wall s / sim s | rerun |
|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|
"
    );
    for r in &results.poiseuille {
        let _ = writeln!(
            s,
            "| {} | {:.3e} | {:.3} | {:.3} | {:.1} | {:.1} | {} | {:.2} | {:.2} | `{}` |",
            r.alpha,
            r.nu,
            r.mean_analytic,
            r.mean_measured,
            100.0 * r.flow_rate_error,
            100.0 * r.profile_error,
            r.fluid_particles,
            r.sim_seconds,
            r.cost(),
            r.case.command(r.sim_seconds)
        );
    }
    let _ = write!(
        s,
        "
## Deformable body

`server/scenes/floating_ball.toml` (a light ball, radius 4 cm, splashing into a tank, \
two-way coupled) at each icosphere subdivision level for {:.2} simulated seconds. \
Deformation: the ball's vertical strain ε(t) = e_z(t)/e_z(0) − 1 (e_z the vertical \
extent of its vertices), sampled every 5 ms; the error of a level is \
max_t |ε − ε_finest| against the finest level run, also as a fraction of the \
finest level's largest |ε|.

![strain error against cost](body.png)

| subdivision | vertices | steps | max strain (%) | strain error | relative error (%) | centroid error (mm) | wall s / sim s | rerun |
|---:|---:|---:|---:|---:|---:|---:|---:|---|
",
        results.body.first().map_or(0.0, |r| r.sim_seconds)
    );
    for r in &results.body {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.2} | {:.4} | {:.1} | {:.2} | {:.2} | `{}` |",
            r.subdivision,
            r.vertices,
            r.steps,
            100.0 * r.max_strain,
            r.strain_error,
            100.0 * r.relative_error,
            1000.0 * r.centroid_error,
            r.cost(),
            r.case.command(r.sim_seconds)
        );
    }
    s.push('\n');
    let h = &results.haptics;
    let _ = write!(
        s,
        "## Haptics

`{}` ({} fluid particles) driven in-process by a scripted device: hold above the \
water, dip the probe centre to 4 cm above the floor (3.5 cm under the surface), \
stroke along x to +1.5 cm, −1.5 cm and back in 1 s, rise (smooth: the velocity is continuous); {:.1} s at a 1 kHz haptic loop \
stepping the proxy. At every contact-model update the probe target is set to the \
proxy's state, the solver steps until its time reaches the haptic clock and hands the \
proxy its contact model; the reference updates every tick (so its row is zero by \
construction). Reference force: RMS {:.3} N, max {:.3} N.

![force error against update rate](haptics.png)

| model update rate (Hz) | RMS force error (N) | max force error (N) | RMS error / RMS reference force | solver steps | wall s |
|---:|---:|---:|---:|---:|---:|
",
        h.scene,
        h.fluid_particles,
        super::haptics::DURATION,
        h.reference_rms_force,
        h.reference_max_force
    );
    for r in &h.rows {
        let _ = writeln!(
            s,
            "| {} | {:.4} | {:.4} | {:.3} | {} | {:.2} |",
            r.rate,
            r.rms_error,
            r.max_error,
            r.rms_error / h.reference_rms_force.max(f64::MIN_POSITIVE),
            r.solver_steps,
            r.wall_seconds
        );
    }
    let _ = write!(
        s,
        "
### Finest real-time resolution of each method

`sphaptic-server calibrate SCENE --method METHOD --target-rtf 1` on this machine, \
each method on its haptic scene (probe parked, fluid at rest; each trial steps for \
{} s of wall clock):
",
        results
            .calibrations
            .first()
            .map_or(0.0, |c| c.seconds_per_trial)
    );
    for c in &results.calibrations {
        let _ = write!(
            s,
            "
#### `{}` with {}

{}",
            c.scene.trim_start_matches("builtin:"),
            method_title(&c.method),
            c.table()
        );
    }
    s.push('\n');
    s.push_str(&methods_section(&results.methods));
    s
}
