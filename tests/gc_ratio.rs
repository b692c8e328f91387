//! A ratio suggested by the ByStableStep splitter is capped by L's guaranteed stable step once
//! the interface masses are split, so `ldpm run` never refuses a scene for its own suggestion.

use ldpm_engine::exec::Exec;
use ldpm_engine::run;
use ldpm_engine::scenario::Scene;
use std::path::Path;

#[test]
fn suggested_ratio_is_capped_by_the_stable_step_of_l() {
    // With this threshold the splitter suggests m = 7 from the local steps; after the tet
    // closure and the mass split L's guaranteed step is 7.12e-7 s, and 7 dt would exceed
    // 0.95 of it.
    let text = std::fs::read_to_string("scenarios/dogbone.ron")
        .unwrap()
        .replace(
            "ByStableStep(threshold: 4.5e-7)",
            "ByStableStep(threshold: 5.8e-7)",
        );
    assert!(text.contains("threshold: 5.8e-7"));
    let reg = ldpm::registry().unwrap();
    let file = Scene::parse(&text, "dogbone", &reg).unwrap();
    let scene = Scene::compile(
        file,
        &text,
        "dogbone",
        Path::new("dogbone.ron"),
        Path::new("scenarios"),
    )
    .unwrap();
    let prep = run::prepare(scene, &Exec::Current)
        .map_err(|e| e.to_string())
        .unwrap();
    assert!(prep.problems.is_empty(), "{:?}", prep.problems);
    let m = prep.stepper.macro_step() / prep.scene.file.integrator.value.fine_step();
    assert_eq!(m.round(), 6.0);
    let lines = prep.stepper.describe().join("\n");
    assert!(
        lines.contains("m = 6 (suggested by the splitter, capped at 0.95 of L's stable step)"),
        "{lines}"
    );
}
