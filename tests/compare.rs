//! `ldpm compare`: errors against a reference run or an analytic solution, against run time,
//! with sweeps, and its outputs (table, CSV, JSON, SVG).

use ldpm::compare::{compare, expand_sweep, svg, CompareArgs};
use ldpm_engine::exec::Exec;
use ldpm_engine::run::Status;
use std::path::PathBuf;

fn args(scene: &str, integrators: &[&str], sweeps: &[&str]) -> CompareArgs {
    CompareArgs {
        scene: PathBuf::from(scene),
        integrators: integrators.iter().map(|s| s.to_string()).collect(),
        sweeps: sweeps.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    }
}

#[test]
fn sweeps_expand_to_one_spec_per_value() {
    assert_eq!(
        expand_sweep("GravouilCombescure(dt: 1e-7, ratio: [1, 2, 5])").unwrap(),
        [
            "GravouilCombescure(dt: 1e-7, ratio: 1)",
            "GravouilCombescure(dt: 1e-7, ratio: 2)",
            "GravouilCombescure(dt: 1e-7, ratio: 5)"
        ]
    );
    assert_eq!(
        expand_sweep("CentralDifference(dt: [1e-7, 2e-7], damping: [0, 1])")
            .unwrap()
            .len(),
        4
    );
    assert_eq!(
        expand_sweep("CentralDifference(dt: [1e-7").unwrap_err(),
        "sweep 'CentralDifference(dt: [1e-7': '[' without a matching ']'"
    );
}

#[test]
fn two_material_bar_error_falls_with_dt_and_gc_trades_error_for_time() {
    let a = args(
        "scenarios/bimaterial-bar.ron",
        &[
            "CentralDifference(dt: 4e-7)",
            "CentralDifference(dt: 2e-7)",
            "CentralDifference(dt: 1e-7)",
            "CentralDifference(dt: 5e-8)",
        ],
        &["GravouilCombescure(dt: 4e-7, ratio: [1, 2, 5, 10])"],
    );
    let reg = ldpm::registry().unwrap();
    let rows = compare(&a, &reg, &Exec::Current).unwrap();
    println!("{}", ldpm::compare::markdown(&rows));
    assert_eq!(rows.len(), 8);
    assert!(rows.iter().all(|r| r.status == Status::Completed));
    // The finest central difference is the reference and is not scored against itself.
    let refs: Vec<&str> = rows
        .iter()
        .filter(|r| r.reference)
        .map(|r| r.integrator.as_str())
        .collect();
    assert_eq!(refs, ["CentralDifference(dt: 5e-8)"]);
    assert!(rows[3].error_l2.is_nan() && rows[3].errors.is_empty());
    // Central difference: the error falls with dt.
    assert!(
        rows[0].error_l2 > rows[1].error_l2 && rows[1].error_l2 > rows[2].error_l2,
        "{rows:?}"
    );
    assert!(rows[0].field_error > rows[2].field_error);
    // GC with m = 1 is central difference at dt (same error to round-off).
    assert!((rows[4].error_l2 / rows[0].error_l2 - 1.0).abs() < 1e-6);
    // Larger m: fewer (macro) steps, larger error, and GC stays accurate to a few percent.
    for k in 5..8 {
        assert!(rows[k].steps < rows[k - 1].steps);
        assert!(
            rows[k].error_l2 >= rows[4].error_l2 * 0.9,
            "{}",
            rows[k].integrator
        );
        assert!(
            rows[k].error_l2 < 0.05,
            "{}: {}",
            rows[k].integrator,
            rows[k].error_l2
        );
    }
    for r in &rows[4..] {
        println!(
            "{}: error_l2 {:.3e}, wall {:.3} s, interface energy {:.3e} J",
            r.integrator, r.error_l2, r.wall_s, r.interface_energy
        );
    }
    // At least one run is on the Pareto front, never the reference.
    assert!(rows.iter().any(|r| r.pareto));
    assert!(!rows[3].pareto);
}

#[test]
fn analytic_solutions_score_runs_and_outputs_are_written() {
    let dir = std::env::temp_dir().join("ldpm-compare-out");
    let _ = std::fs::remove_dir_all(&dir);
    let a = CompareArgs {
        out: dir.clone(),
        json: Some(dir.join("runs.json")),
        ..args("scenarios/bar-wave.ron", &[], &[])
    };
    let reg = ldpm::registry().unwrap();
    let text = ldpm::compare::command(&a, &reg, &Exec::Current).unwrap();
    assert!(text.starts_with("| integrator | status |"), "{text}");
    let runs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("runs.json")).unwrap()).unwrap();
    let runs = runs.as_array().unwrap();
    assert_eq!(runs.len(), 3);
    for r in runs {
        for key in [
            "integrator",
            "wall_s",
            "cpu_s",
            "error_l2",
            "error_max",
            "status",
        ] {
            assert!(r.get(key).is_some(), "{key}");
        }
    }
    // The two coarser runs are scored against d'Alembert for the monitors.
    let first = &runs[0]["errors"];
    for m in ["F_left", "v_middle", "u_right"] {
        let e = first[m]["l2"].as_f64().unwrap();
        assert!(e > 0.0 && e < 0.2, "{m}: {e}");
    }
    let csv = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4);
    // The SVG parses, has labelled axes, one marker per scored run and the Pareto front.
    let text = std::fs::read_to_string(dir.join("compare.svg")).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let markers = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle") && n.attribute("class") == Some("run"))
        .count();
    assert_eq!(markers, 2);
    let labels: Vec<&str> = doc
        .descendants()
        .filter(|n| {
            n.has_tag_name("text") && matches!(n.attribute("class"), Some("xlabel" | "ylabel"))
        })
        .filter_map(|n| n.text())
        .collect();
    assert_eq!(labels, ["run time (wall) [s]", "relative L2 error [-]"]);
}

#[test]
fn svg_marks_only_the_pareto_front_filled() {
    let reg = ldpm::registry().unwrap();
    let rows = compare(
        &args(
            "scenarios/bimaterial-bar.ron",
            &["CentralDifference(dt: 1e-7)"],
            &["GravouilCombescure(dt: 4e-7, ratio: [1, 10])"],
        ),
        &reg,
        &Exec::Current,
    )
    .unwrap();
    let doc_text = svg(&rows);
    let doc = roxmltree::Document::parse(&doc_text).unwrap();
    let filled = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle") && n.attribute("fill") == Some("#c00"))
        .count();
    assert_eq!(filled, rows.iter().filter(|r| r.pareto).count());
}
