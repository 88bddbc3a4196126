//! `sphaptic-server study --quick` through its library entry point: the
//! report, `study.json` and every plot are written, every number in the
//! tables parses, and the results agree with what they are checked
//! against (Martin & Moyce within the validation test's 10 % at the scene
//! defaults; the haptic reference has zero error against itself), and the
//! fluid-method comparison has both methods at every spacing with finite
//! numbers.

use sphaptic_server::offline::study::{self, PLOTS, StudyOptions, dam_break::Status};

/// Cells of the Markdown table rows of `report` whose first cell starts
/// with `prefix`.
fn rows<'a>(report: &'a str, prefix: &str) -> Vec<Vec<&'a str>> {
    report
        .lines()
        .filter(|l| l.starts_with(&format!("| {prefix}")))
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .collect()
}

#[test]
fn quick_study_writes_report_json_and_plots_with_parsable_numbers() {
    let out = std::env::temp_dir().join(format!("sphaptic-study-quick-{}", std::process::id()));
    let results = study::run(&StudyOptions {
        quick: true,
        out: out.clone(),
    })
    .expect("quick study runs");

    for png in PLOTS {
        let bytes = std::fs::read(out.join(png)).expect("plot written");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png} is a PNG");
        assert!(bytes.len() > 10_000, "{png} has content");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    assert_eq!(json["quick"], true);

    // Every dam-break row: particles and cost parse, the error parses or
    // is absent (a NaN run), and the rerun command names its scene.
    let report = std::fs::read_to_string(out.join("README.md")).unwrap();
    let dam_rows = rows(&report, "2D");
    assert_eq!(
        dam_rows.len()
            + rows(&report, "3D").len()
            + rows(&report, "α swept").len()
            + rows(&report, "h/Δx swept").len(),
        results.resolution.len() + results.cfl.len() + results.physics.len()
    );
    for r in &dam_rows {
        assert!(r[2].parse::<usize>().unwrap() > 0, "{r:?}");
        assert!(r[6].parse::<f64>().unwrap() > 0.0, "{r:?}");
        assert!(r[5] == "–" || r[5].parse::<f64>().is_ok(), "{r:?}");
        assert!(
            r[8].starts_with("`sphaptic-server simulate dam_break_"),
            "{r:?}"
        );
    }

    // The scene defaults (α = 0.1, h/Δx = 1.5, cfl = 0.2) at a/Δx = 10 and
    // 20 with boundary particles stay within the validation test's 10 %.
    for p in results
        .resolution
        .iter()
        .filter(|p| p.curve == "2D, boundary particles")
    {
        assert_eq!(p.run.status, Status::Ok, "{}", p.value);
        let e = p.run.front_error.unwrap();
        assert!(e < 0.10, "{}: front error {:.1} %", p.value, 100.0 * e);
    }
    // The CFL sweep stops at its first failure.
    for pair in results.cfl.windows(2) {
        if pair[0].curve == pair[1].curve {
            assert_eq!(pair[0].run.status, Status::Ok);
        }
    }

    // Poiseuille at the scene's α = 0.1 matches the analytic flow rate as
    // tests/tests/physics_poiseuille.rs matches the centreline (15 %).
    for r in &results.poiseuille {
        assert!(r.flow_rate_error < 0.15, "α = {}: {:?}", r.alpha, r);
    }
    // The finest body level is the body reference: zero error against itself.
    let finest = results.body.last().unwrap();
    assert_eq!(finest.strain_error, 0.0);
    assert!(
        results
            .body
            .iter()
            .all(|b| b.max_strain.is_finite() && b.vertices > 0)
    );
    let table_rows = |cells: usize| {
        rows(&report, "")
            .into_iter()
            .filter(move |r| r.len() == cells && r[0].parse::<f64>().is_ok())
            .collect::<Vec<_>>()
    };
    let poiseuille_rows = table_rows(10);
    assert_eq!(poiseuille_rows.len(), results.poiseuille.len());
    let body_rows = table_rows(9);
    assert_eq!(body_rows.len(), results.body.len());
    for r in poiseuille_rows.iter().chain(&body_rows) {
        let n = r.len();
        assert!(r[..n - 1].iter().all(|c| c.parse::<f64>().is_ok()), "{r:?}");
        assert!(r[n - 1].starts_with("`sphaptic-server simulate "), "{r:?}");
    }

    // Haptics: the reference row (1 kHz) is the reference itself.
    let h = &results.haptics;
    let reference = h.rows.iter().find(|r| r.rate == 1000.0).unwrap();
    assert_eq!(reference.rms_error, 0.0);
    assert!(
        h.rows
            .iter()
            .all(|r| r.rms_error.is_finite() && r.max_error >= r.rms_error)
    );
    let rate_rows = table_rows(6);
    assert_eq!(rate_rows.len(), h.rows.len());
    for r in rate_rows {
        assert!(r[1..].iter().all(|c| c.parse::<f64>().is_ok()), "{r:?}");
    }
    assert_eq!(results.calibrations.len(), 2);
    for c in &results.calibrations {
        assert!(!c.trials.is_empty(), "{} with {}", c.scene, c.method);
    }
    assert_eq!(
        results
            .calibrations
            .iter()
            .map(|c| c.method.as_str())
            .collect::<Vec<_>>(),
        ["wcsph", "dfsph"]
    );
    assert!(report.contains("real-time factor"));

    // Fluid methods: WCSPH and DFSPH at every spacing of each scene, every
    // measure finite, iterations only for DFSPH, and one report row each.
    let m = &results.methods;
    assert!(report.contains("## Fluid methods: WCSPH against DFSPH"));
    let finite = |v: f64| v.is_finite();
    for runs in [m.dam_break.len(), m.tank.len(), m.probe.len()] {
        assert!(runs >= 4 && runs % 2 == 0, "{runs} runs");
    }
    let solves = m
        .dam_break
        .iter()
        .map(|r| (&r.method, &r.run.solve, r.run.cost()))
        .chain(m.tank.iter().map(|r| (&r.method, &r.solve, r.cost())))
        .chain(m.probe.iter().map(|r| (&r.method, &r.solve, r.cost())));
    for (method, solve, cost) in solves {
        assert!(finite(cost) && cost > 0.0, "{method}: cost {cost}");
        assert!(
            finite(solve.mean_density_error) && solve.max_density_error >= solve.mean_density_error,
            "{method}: {solve:?}"
        );
        match method.as_str() {
            "wcsph" => assert_eq!(solve.iterations_per_step, 0.0),
            _ => assert!(solve.iterations_per_step >= 2.0, "{method}: {solve:?}"),
        }
    }
    for r in &m.dam_break {
        let e = r.run.front_error.expect("front measured");
        assert!(finite(e), "{}: {e}", r.method);
    }
    for r in &m.tank {
        let e = r.pressure_error.expect("depth bins sampled");
        assert!(finite(e) && r.bins.len() >= 3, "{}: {:?}", r.method, r.bins);
    }
    for r in &m.probe {
        let e = r.error.expect("probe run completed");
        assert!(finite(e) && r.buoyancy > 0.0, "{}: {r:?}", r.method);
        // Held under water, the fluid pushes the probe up.
        assert!(r.force_z > 0.0, "{}: F_z = {}", r.method, r.force_z);
    }
    let method_rows = rows(&report, "WCSPH").len() + rows(&report, "DFSPH").len();
    assert_eq!(
        method_rows,
        m.dam_break.len() + m.tank.len() + m.probe.len()
    );
    for r in rows(&report, "WCSPH").iter().chain(&rows(&report, "DFSPH")) {
        assert!(r[1].parse::<f64>().unwrap() > 0.0, "{r:?}");
        assert!(r[2].parse::<f64>().unwrap() > 0.0, "{r:?}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}
