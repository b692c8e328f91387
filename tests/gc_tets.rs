//! A tet's volumetric strain ε_V needs all four of its nodes, so no tet may be split between
//! the subdomains S and L: `run::prepare` closes the splitter's partition over tets
//! (`SplitPlan::close_over_tets`). With m = 1 Gravouil–Combescure is central difference
//! written on two subdomains, so on an LDPM mesh with a material that reads ε_V (Polymer) the
//! two must agree to round-off on the closed partition, and part on the raw one.

use ldpm_engine::exec::Exec;
use ldpm_engine::integrator::Part;
use ldpm_engine::model::Model;
use ldpm_engine::plan::{SplitContext, SplitPlan};
use ldpm_engine::run;
use ldpm_engine::scenario::Scene;
use std::path::Path;

fn scene_text(integrator: &str) -> String {
    format!(
        r#"(
    mesh: Ldpm(shape: Box(size: (0.02, 0.02, 0.04)), d_min: 0.003, d_max: 0.005, seed: 5),
    materials: [(law: Polymer())],
    sets: {{
        "bottom": Box(min: (-1, -1, -1), max: (1, 1, 0.0005)),
        "top": Box(min: (-1, -1, 0.0395), max: (1, 1, 1)),
    }},
    boundary: [
        Fixed(set: "bottom", dofs: [X, Y, Z, RX, RY, RZ]),
        Velocity(set: "top", dof: Z, value: -1.0, ramp: 2e-6),
    ],
    integrator: {integrator},
    splitter: Region(shape: Box(min: (-1, -1, 0.013), max: (1, 1, 0.027))),
    duration: 6e-5,
)"#
    )
}

const DT: f64 = 2e-7;
const STEPS: u64 = 300;

fn scene(integrator: &str) -> Scene {
    let text = scene_text(integrator);
    let reg = ldpm::registry().unwrap();
    let file = Scene::parse(&text, "<gc_tets>", &reg).unwrap_or_else(|e| panic!("{e}"));
    Scene::compile(
        file,
        &text,
        "<gc_tets>",
        Path::new("gc_tets.ron"),
        Path::new("tests"),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// Displacement of every model DOF (first copy of each particle) after `STEPS` steps.
fn global_u(model: &Model, parts: &[Part<'_>]) -> Vec<f64> {
    let n = model.ndof();
    let mut u = vec![f64::NAN; model.n_particles() * n];
    for p in parts.iter().rev() {
        for (lp, &gp) in p.domain.global.iter().enumerate() {
            let (g, l) = (gp as usize * n, lp * n);
            u[g..g + n].copy_from_slice(&p.state.u[l..l + n]);
        }
    }
    u
}

fn drive(sc: Scene, plan: &SplitPlan) -> Vec<f64> {
    let mut integrator = sc
        .file
        .integrator
        .value
        .build(&sc.model, plan, &Exec::Current)
        .unwrap();
    let h = integrator.macro_step();
    for k in 0..STEPS {
        integrator.advance(k as f64 * h);
    }
    let u = global_u(&sc.model, &integrator.parts());
    u
}

fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

#[test]
fn partition_closed_over_tets_keeps_gc_ratio_one_equal_to_central_difference() {
    let gc = format!("GravouilCombescure(dt: {DT:e}, ratio: 1)");
    let cd = format!("CentralDifference(dt: {DT:e})");
    // The partition `ldpm run` uses, and the splitter's own.
    let prep = run::prepare(scene(&gc), &Exec::Current).unwrap_or_else(|e| panic!("{e}"));
    let closed = prep.plan.clone();
    let moved = prep.closed_over_tets;
    let sc = scene(&gc);
    let split = sc.file.splitter.as_ref().unwrap();
    let raw = split
        .value
        .split(&sc.model, &SplitContext { dt: DT })
        .unwrap();
    let model = &sc.model;
    assert!(model.needs_volumetric_strain());
    // The closure only adds facets to S, exactly `moved` of them, and leaves no tet split.
    let (fine, raw_fine) = (
        |k: usize| closed.facet_level[k] == 0,
        |k: usize| raw.facet_level[k] == 0,
    );
    let nf = raw.facet_level.len();
    let added = (0..nf).filter(|&k| fine(k) && !raw_fine(k)).count();
    assert!((0..nf).all(|k| fine(k) || !raw_fine(k)));
    assert_eq!(added, moved);
    assert!(moved > 0, "the slab splits tets");
    let mut side = vec![None; model.tets.len()];
    for (k, &t) in model.facets.tet.iter().enumerate() {
        let s = &mut side[t as usize];
        assert!(s.is_none_or(|b| b == fine(k)), "tet {t} is split");
        *s = Some(fine(k));
    }
    let mut again = closed.clone();
    assert_eq!(again.close_over_tets(model), 0, "closing is idempotent");
    // m = 1 against central difference.
    let u_cd = drive(scene(&cd), &closed);
    let u_closed = drive(scene(&gc), &closed);
    let u_raw = drive(scene(&gc), &raw);
    let (d_closed, d_raw) = (rel_diff(&u_closed, &u_cd), rel_diff(&u_raw, &u_cd));
    println!(
        "{} facets, {} tets; {moved} facets moved into S; GC m = 1 vs CD after {STEPS} steps: relative displacement difference {d_closed:.3e} (closed partition), {d_raw:.3e} (splitter's partition)",
        model.facets.len(),
        model.tets.len()
    );
    assert!(d_closed < 1e-11, "{d_closed}");
    assert!(d_raw > 1e-6, "{d_raw}");
}
