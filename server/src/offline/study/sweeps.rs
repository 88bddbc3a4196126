//! The dam-break sweeps of the study: resolution, time step (CFL factor)
//! and the physics terms (artificial viscosity α, smoothing length h/Δx).

use super::dam_break::{self, Case, Run, Status};
use crate::scene;
use anyhow::Result;
use serde::Serialize;

/// One run of a sweep: which curve it belongs to, the swept value, the run.
#[derive(Clone, Debug, Serialize)]
pub struct Point {
    /// Curve (method) name, e.g. `2D, boundary particles`.
    pub curve: String,
    /// The swept parameter and its value, e.g. `a/Δx = 20`.
    pub value: String,
    /// Short label drawn next to the point on the plot, e.g. `20`.
    pub tag: String,
    /// The measured run.
    pub run: Run,
}

/// How big the sweeps are.
#[derive(Clone, Copy, Debug)]
pub struct Size {
    /// Small runs only (a few minutes in all).
    pub quick: bool,
    /// Wall-clock budget of one run (s).
    pub budget_seconds: f64,
}

/// Wall models compared: the scene override and the curve name.
const WALL_MODELS: [(&str, &str); 2] = [
    ("particles", "boundary particles"),
    ("compliant", "compliant walls"),
];

/// Column width of both dam-break scenes (m).
const A: f64 = 0.1;

/// `a/Δx` as text: an integer when it is one, else one decimal.
fn ratio_text(ratio: f64) -> String {
    if (ratio - ratio.round()).abs() < 1e-6 {
        format!("{ratio:.0}")
    } else {
        format!("{ratio:.1}")
    }
}

/// A relative error as a percentage for the progress lines, `-` when
/// there is none.
pub(super) fn percent_or_dash(error: Option<f64>) -> String {
    error.map_or("-".to_owned(), |e| format!("{:.1} %", 100.0 * e))
}

/// `walls.0.model=<model>`.
pub(super) fn wall_override(model: &str) -> String {
    format!("walls.0.model={model}")
}

/// `fluid.spacing=<spacing>`.
pub(super) fn spacing_override(spacing: f64) -> String {
    format!("fluid.spacing={spacing}")
}

/// Fluid spacing of the CFL and physics sweeps: `a/Δx = 10` quick, 20 full
/// (the validation test's resolution).
fn base_spacing(size: Size) -> f64 {
    if size.quick { 0.01 } else { 0.005 }
}

fn point(curve: &str, value: String, tag: String, case: Case, size: Size) -> Result<Point> {
    let run = dam_break::measure(&case, size.budget_seconds)?;
    log::info!(
        "{curve}, {value}: front error {}, {:.2} wall s per sim s, {}",
        percent_or_dash(run.front_error),
        run.cost(),
        run.status.word()
    );
    Ok(Point {
        curve: curve.to_owned(),
        value,
        tag,
        run,
    })
}

/// The 2D dam break at `a/Δx` = 10, 20, 40, 80 (quick: 10, 20) and the 3D
/// one at 8, 10, 13.3 (quick: 8), each with boundary particles and with
/// compliant walls.
pub fn resolution(size: Size) -> Result<Vec<Point>> {
    let scenes: [(&str, &str, &[f64]); 2] = if size.quick {
        [
            ("dam_break_2d", "2D", &[0.01, 0.005]),
            ("dam_break_3d", "3D", &[0.0125]),
        ]
    } else {
        [
            ("dam_break_2d", "2D", &[0.01, 0.005, 0.0025, 0.00125]),
            ("dam_break_3d", "3D", &[0.0125, 0.01, 0.0075]),
        ]
    };
    let mut points = Vec::new();
    for (scene, dim, spacings) in scenes {
        for (model, model_name) in WALL_MODELS {
            for &dx in spacings {
                let case = Case::new(scene, &[spacing_override(dx), wall_override(model)]);
                let ratio = A / dx;
                points.push(point(
                    &format!("{dim}, {model_name}"),
                    format!("a/Δx = {}", ratio_text(ratio)),
                    ratio_text(ratio),
                    case,
                    size,
                )?);
            }
        }
    }
    Ok(points)
}

/// CFL factors tried, in increasing order, up to the largest the scene
/// validator accepts at the scene's `α = 0.1` (0.306: WCSPH's least damping
/// `cfl ≤ (α/3.5)^(1/3)`, issue 15); the sweep of one wall model stops at the
/// first that fails. (Before the WCSPH step knew its viscous, advection and
/// boundary-repulsion limits, runs failed below 1 and the list went on to
/// 3; then it went to 1, where the boundary particles leaked, their front
/// error tripled from 0.8 on and the compliant walls leaked from 0.6.)
pub const CFL_FACTORS: [f64; 4] = [0.1, 0.2, 0.25, 0.3];

/// The 2D dam break at the base spacing with `solver.dt_max` lifted (so
/// the CFL condition alone sets the step), `solver.cfl` swept upwards
/// until the run fails (NaN, leak, error blowup), for both wall models.
pub fn cfl(size: Size) -> Result<Vec<Point>> {
    let dx = base_spacing(size);
    let mut points = Vec::new();
    for (model, model_name) in WALL_MODELS {
        let curve = format!("2D, {model_name}, a/Δx = {}", ratio_text(A / dx));
        for cfl in CFL_FACTORS {
            let case = Case::new(
                "dam_break_2d",
                &[
                    spacing_override(dx),
                    wall_override(model),
                    "solver.dt_max=1".to_owned(),
                    format!("solver.cfl={cfl}"),
                ],
            );
            let p = point(&curve, format!("cfl = {cfl}"), format!("{cfl}"), case, size)?;
            let failed = p.run.status != Status::Ok;
            points.push(p);
            if failed {
                break;
            }
        }
    }
    Ok(points)
}

/// Artificial viscosity α of eq. (7), the range the paper quotes.
pub const ALPHAS: [f64; 5] = [0.01, 0.02, 0.03, 0.05, 0.1];

/// Smoothing length over spacing `h/Δx`.
pub const H_OVER_SPACING: [f64; 4] = [1.2, 1.3, 1.5, 1.8];

/// The overrides that set `solver.alpha = alpha` in the WCSPH scene
/// `scene_name`, and, where the scene's `cfl` exceeds the largest WCSPH's
/// least-damping rule admits at `alpha` ([`scene::wcsph_largest_cfl`]:
/// 0.142 at α = 0.01, 0.179 at 0.02, against the scenes' 0.2), that `cfl`
/// (just inside it, against f32 rounding).
pub fn alpha_overrides(scene_name: &str, alpha: f64) -> Result<Vec<String>> {
    let mut set = vec![format!("solver.alpha={alpha}")];
    let cfl = f64::from(scene::builtin(scene_name, &[])?.scene.solver.cfl);
    let largest = scene::wcsph_largest_cfl(alpha);
    if cfl > largest {
        set.push(format!("solver.cfl={}", 0.999 * largest));
    }
    Ok(set)
}

/// The 2D dam break (boundary particles, base spacing) with α swept over
/// [`ALPHAS`] (each with [`alpha_overrides`]) and, separately, `h/Δx` over
/// [`H_OVER_SPACING`]; every other parameter as in the scene (α = 0.1,
/// h/Δx = 1.5).
pub fn physics(size: Size) -> Result<Vec<Point>> {
    let dx = base_spacing(size);
    let mut points = Vec::new();
    let sweeps: [(&str, &str, &[f64]); 2] = [
        ("solver.alpha", "α", &ALPHAS),
        ("solver.h_over_spacing", "h/Δx", &H_OVER_SPACING),
    ];
    for (key, symbol, values) in sweeps {
        let curve = format!("{symbol} swept (2D, a/Δx = {})", ratio_text(A / dx));
        for &v in values {
            let mut set = vec![spacing_override(dx), wall_override("particles")];
            if key == "solver.alpha" {
                set.extend(alpha_overrides("dam_break_2d", v)?);
            } else {
                set.push(format!("{key}={v}"));
            }
            let case = Case::new("dam_break_2d", &set);
            points.push(point(
                &curve,
                format!("{symbol} = {v}"),
                format!("{v}"),
                case,
                size,
            )?);
        }
    }
    Ok(points)
}
