//! The registry: the exact set of built-in plugins, documented parameters, and a researcher's
//! own plugin crate used from a scene.

mod common;

use ldpm_engine::integrator::{Integrator, SubdomainSplitter};
use ldpm_engine::material::MaterialKernel;
use ldpm_engine::mesh::MeshSource;
use ldpm_engine::registry::Registry;
use ldpm_engine::run::{self, RunOptions, Status};
use ldpm_plugin_example as _;

#[test]
fn builtin_names_are_exactly_these() {
    let r = ldpm::registry().unwrap();
    assert_eq!(
        r.names::<dyn MeshSource>(),
        ["Chain", "ChronoImport", "CubicLattice", "Import", "Ldpm"]
    );
    // BilinearSpring comes from the example crate linked into this test, not from ldpm.
    assert_eq!(
        r.names::<dyn MaterialKernel>(),
        ["BilinearSpring", "DamageLattice", "Elastic", "Polymer"]
    );
    assert_eq!(
        r.names::<dyn Integrator>(),
        ["CentralDifference", "GravouilCombescure"]
    );
    assert_eq!(
        r.names::<dyn SubdomainSplitter>(),
        ["ByMaterial", "ByStableStep", "Region", "Single"]
    );
}

#[test]
fn every_parameter_is_documented() {
    let r = ldpm::registry().unwrap();
    let docs = r.describe();
    for (kind, name, fields) in r.fields() {
        let (_, _, summary, params) = docs.iter().find(|d| d.0 == kind && d.1 == name).unwrap();
        assert!(!summary.is_empty(), "{name} has no summary");
        let mut documented: Vec<&str> = params.iter().map(|p| p.name).collect();
        let mut actual: Vec<&str> = fields.to_vec();
        documented.sort_unstable();
        actual.sort_unstable();
        assert_eq!(
            documented,
            actual,
            "{} {name}: documented parameters differ from its fields",
            kind.noun()
        );
        for p in *params {
            assert!(
                !p.unit.is_empty() && !p.doc.is_empty() && !p.default.is_empty(),
                "{name}.{}",
                p.name
            );
        }
    }
}

#[test]
fn duplicate_names_are_rejected() {
    let mut r = Registry::empty();
    r.add(ldpm_engine::material_registration!(
        "Elastic",
        ldpm_elastic::Elastic
    ))
    .unwrap();
    let e = r
        .add(ldpm_engine::material_registration!(
            "Elastic",
            ldpm_elastic::Elastic
        ))
        .unwrap_err();
    assert_eq!(e.to_string(), "material 'Elastic' is registered twice");
}

#[test]
fn list_prints_every_plugin_with_units() {
    let r = ldpm::registry().unwrap();
    let text = ldpm::list_text(&r);
    for (_, name, _, params) in r.describe() {
        assert!(text.contains(&format!("  {name} — ")), "{name} missing");
        for p in params {
            assert!(text.contains(&format!("[{}]", p.unit)));
        }
    }
}

/// Reaction of one bilinear facet pulled or pushed slowly: the ratio of the two is
/// e_compression / e_tension, so the plugin's law is what runs.
fn reaction(v: f64) -> f64 {
    let text = format!(
        r#"(
        mesh: Chain(n: 2, length: 0.1, area: 1e-4),
        materials: [(law: BilinearSpring(e_tension: 10e9, e_compression: 20e9, density: 2400))],
        sets: {{ "left": Ids([0]), "right": Ids([1]) }},
        boundary: [Fixed(set: "left", dofs: [X, Y, Z]), Velocity(set: "right", dof: X, value: {v:e}, ramp: 1e-3)],
        integrator: CentralDifference(dt: 1e-6),
        duration: 1e-3,
        monitors: [Reaction(name: "F", set: "left", dof: X), Displacement(name: "u", set: "right", dof: X)],
    )"#
    );
    let s = run::run(
        common::prepared(&text),
        &RunOptions {
            no_files: true,
            ..Default::default()
        },
    );
    assert_eq!(s.status, Status::Completed, "{}", s.message);
    s.monitors["F"].last / s.monitors["u"].last
}

#[test]
fn example_plugin_material_runs_from_a_scene() {
    let kt = reaction(1e-3);
    let kc = reaction(-1e-3);
    // Axial stiffness E A / L: 10e9 · 1e-4 / 0.1 = 1e7 N/m in tension.
    assert!((kt.abs() / 1e7 - 1.0).abs() < 0.01, "{kt}");
    assert!((kc / kt - 2.0).abs() < 0.01, "{kc} / {kt}");
}
