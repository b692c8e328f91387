//! The scenario files run, and the parameters and setup errors of GravouilCombescure.

mod common;
use common::*;
use ldpm_engine::exec::Exec;
use ldpm_engine::registry::{Plugin, PluginKind};
use ldpm_engine::run::{self, RunOptions, Status};
use ldpm_gravouil_combescure::GravouilCombescure;

#[test]
fn documented_parameters_match_the_fields() {
    let reg = registry();
    for (kind, name, fields) in reg.fields() {
        if kind != PluginKind::Integrator || name != "GravouilCombescure" {
            continue;
        }
        let docs: Vec<&str> = GravouilCombescure::PARAMS.iter().map(|p| p.name).collect();
        assert_eq!(docs, fields.to_vec());
    }
}

#[test]
fn bimaterial_bar_scene_runs_with_interface_diagnostics() {
    let sc = scenario_file("bimaterial-bar.ron");
    let prep = run::prepare(sc, &Exec::Current).unwrap_or_else(|e| panic!("{e}"));
    assert!(prep.problems.is_empty(), "{:?}", prep.problems);
    let lines = prep.stepper.describe().join("\n");
    println!("{lines}");
    for want in [
        "m = 10 (given)",
        "interface: 1 particles",
        "stable steps (Gershgorin): S",
    ] {
        assert!(lines.contains(want), "describe lacks '{want}'");
    }
    let s = run::run(
        prep,
        &RunOptions {
            no_files: true,
            ..Default::default()
        },
        &Exec::Current,
    );
    println!(
        "{:?}: {}; interface energy {:.4e} J of W_ext {:.4e} J; speedup_ideal {:.3}",
        s.status,
        s.message,
        s.diagnostic("interface_energy"),
        s.energies.external_work,
        s.speedup_ideal
    );
    assert_eq!(s.status, Status::Completed);
    assert_eq!((s.levels[0].facets, s.levels[1].facets), (400, 400));
    assert!((s.speedup_ideal - 1.0 / (0.5 + 0.5 / 10.0)).abs() < 1e-12);
    assert!(
        s.diagnostic("interface_energy") >= 0.0
            && s.diagnostic("interface_energy") < 1e-3 * s.energies.external_work
    );
    assert!(s.energy_error_max < 1e-3);
}

const BAR: &str = r#"(
    mesh: Chain(n: 11, length: 1.0),
    materials: [(law: Elastic(e0: 200e9, density: 7800))],
    integrator: INTEGRATOR,
    SPLITTER
    duration: 1e-4,
)"#;

fn prepared(integrator: &str, splitter: &str) -> Result<run::Prepared, String> {
    let text = BAR
        .replace("INTEGRATOR", integrator)
        .replace("SPLITTER", splitter);
    let reg = registry();
    let f =
        ldpm_engine::scenario::Scene::parse(&text, "<test>", &reg).map_err(|e| e.to_string())?;
    let sc = ldpm_engine::scenario::Scene::compile(
        f,
        &text,
        "<test>",
        std::path::Path::new("t.ron"),
        std::path::Path::new("."),
    )
    .map_err(|e| e.to_string())?;
    run::prepare(sc, &Exec::Current).map_err(|e| e.to_string())
}

#[test]
fn ratio_comes_from_the_scene_or_the_splitter_else_setup_fails() {
    let err = prepared("GravouilCombescure(dt: 1e-6)", "").err().unwrap();
    assert!(
        err.contains("ratio is not given and the splitter suggests none"),
        "{err}"
    );
    let p = prepared(
        "GravouilCombescure(dt: 1e-6)",
        "splitter: ByStableStep(threshold: 1e-3, safety: 0.5),",
    )
    .unwrap();
    // Every particle is below the threshold: L is empty, so any ratio is stable for it and
    // the suggestion is 1.
    assert_eq!(p.stepper.macro_step(), 1e-6);
    let p = prepared(
        "GravouilCombescure(dt: 1e-6, ratio: 4)",
        "splitter: Single(),",
    )
    .unwrap();
    assert_eq!(p.stepper.macro_step(), 4e-6);
    assert_eq!(p.stepper.parts().len(), 1);
    for (bad, msg) in [
        (
            "GravouilCombescure(dt: 1e-6, ratio: 0)",
            "ratio must be an integer >= 1",
        ),
        (
            "GravouilCombescure(dt: 1e-6, ratio: 2, gamma_s: 0.3)",
            "gamma_s must be in [0.5, 1]",
        ),
        (
            "GravouilCombescure(dt: -1e-6, ratio: 2)",
            "dt must be > 0 s",
        ),
        (
            "GravouilCombescure(dt: 1e-6, ratio: 2, mass_split: Equal)",
            "Equal",
        ),
    ] {
        let err = prepared(bad, "").err().unwrap();
        assert!(err.contains(msg), "{bad}: {err}");
    }
}

#[test]
fn gamma_above_one_half_is_checked_against_its_own_stability_limit() {
    // Explicit Newmark (β = 0) is stable for ωΔt ≤ √(2/γ): the step reported to the check is
    // Δt √(2γ).
    let p = prepared(
        "GravouilCombescure(dt: 1e-6, ratio: 2, gamma_l: 1.0)",
        "splitter: Single(),",
    )
    .unwrap();
    let used = p.checks.iter().find(|c| c.name == "L").unwrap().dt_checked;
    assert!((used - 2e-6 * 2f64.sqrt()).abs() < 1e-18);
}
