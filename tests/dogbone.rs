//! The LDPM concrete dog-bone in tension (van Vliet & van Mier shape, fine particles in the
//! neck): Gravouil-Combescure with (Δt, mΔt) against central difference with Δt, both through
//! the run loop (`ldpm_engine::run::run`) on the same mesh.
//!
//! Asserted: both runs complete and pass the peak (the force falls below 90% of the peak before
//! the end); the reaction-force histories agree within 2% of the peak force up to the peak; the
//! peak forces within 3%; the interface energy stays a small fraction of the external work.
//! Printed: the peak forces, the largest pre-peak difference, the measured wall-clock (and CPU)
//! speedup of GC over CD beside the ideal 1/(f + (1 − f)/m), the interface energy as a fraction
//! of the external work, and the kinetic energy at the peak as a fraction of the external work.
//!
//! * `dogbone_light_gc_matches_central_difference` (default, ~15 s): a half-size dog-bone
//!   (D = 50 mm, thickness 25 mm) with the same particle sizes in the neck, 25116 facets.
//!   Measured (2 cores, test profile): peak 2.604 kN (CD) vs 2.603 kN (GC), pre-peak
//!   difference 0.06% of the peak, speedup 1.5–1.8 (ideal 1.74), interface energy 4e-5 W_ext.
//! * `dogbone_full_gc_matches_central_difference` (`#[ignore]`, ~80 s of time loops): the scene
//!   `scenarios/dogbone.ron` itself, 113988 facets. Measured: peak 10.297 kN, CD vs GC within
//!   0.004%, speedup 1.81 (ideal 1.91); on the earlier mesh (112548 facets) 10.347 kN,
//!   pre-peak difference 0.013% of the peak, speedup 1.56 wall / 1.84 CPU (ideal 1.92),
//!   interface energy 8e-5 W_ext.
//! * `dogbone_scene_partition_and_steps` (default, < 1 s): the scene's partition (S in the
//!   refined neck), m ≥ 4 and ideal speedup > 1.5, steps within the guaranteed stable steps.
//!
//! `cargo test --test dogbone -- --nocapture` prints the numbers; add `--include-ignored` for
//! the full scene. Wall-clock speedups depend on what else the machine runs.

use ldpm_engine::exec::Exec;
use ldpm_engine::integrator::IntegratorSpec;
use ldpm_engine::run::{self, RunOptions, Status, Summary};
use ldpm_engine::scenario::{parse_spec, Scene};
use std::path::{Path, PathBuf};

/// The half-size dog-bone: D = 50 mm (height 75 mm, neck 30 mm), thickness 25 mm; coarse
/// particles 6–12 mm, fine 3–6 mm over the middle 15 mm of the neck (graded over 4 mm). The
/// top face is pulled at 0.05 m/s (ramp 50 us), the bottom face held. ByStableStep puts the
/// facets of the fine particles in S (f ≈ 0.43) and suggests m = 4 (stable steps S 2.6e-7 s,
/// L 4.9e-7 s; Δt = 1e-7 s, mΔt = 4e-7 s = 0.81 of L's bound): ideal speedup ≈ 1.74.
const LIGHT: &str = r#"(
    title: "half-size LDPM dog-bone in tension (test variant of scenarios/dogbone.ron)",
    mesh: Ldpm(
        shape: DogBone(width: 0.05, thickness: 0.025),
        d_min: 0.006, d_max: 0.012,
        zones: [(region: Slab(axis: Y, min: 0.03, max: 0.045), d_min: 0.003, d_max: 0.006, transition: 0.004)],
        seed: 1,
    ),
    materials: [(law: DamageLattice())],
    sets: {
        "bottom": Plane(point: (0, 0, 0), normal: (0, 1, 0), tol: 1e-6),
        "top": Plane(point: (0, 0.075, 0), normal: (0, 1, 0), tol: 1e-6),
    },
    boundary: [
        Fixed(set: "bottom", dofs: [X, Y, Z, RX, RY, RZ]),
        Fixed(set: "top", dofs: [X, Z, RX, RY, RZ]),
        Velocity(set: "top", dof: Y, value: 0.05, ramp: 5e-5),
    ],
    integrator: GravouilCombescure(dt: 1e-7),
    splitter: ByStableStep(threshold: 4.5e-7),
    duration: 2.6e-4,
    monitors: [
        Reaction(name: "F_top", set: "top", dof: Y),
        Displacement(name: "u_top", set: "top", dof: Y),
    ],
)"#;

/// The monitor compared between the runs (the reaction at the pulled face, positive in tension).
const FORCE: &str = "F_top";

/// Run the scene `text` (file name `file`, relative paths against `dir`) on the prebuilt `mesh`
/// with its own integrator (`integrator: None`) or the given spec, without a splitter for a
/// single-step integrator; one history row every `every` macro steps, kept in memory.
fn run_with(
    text: &str,
    file: &str,
    dir: &Path,
    mesh: &ldpm_engine::mesh::MeshData,
    integrator: Option<&str>,
    every: usize,
) -> Summary {
    let reg = ldpm::registry().unwrap();
    let mut parsed = Scene::parse(text, file, &reg).unwrap_or_else(|e| panic!("{e}"));
    if let Some(spec) = integrator {
        parsed.integrator = parse_spec::<dyn IntegratorSpec>(&reg, spec)
            .unwrap_or_else(|e| panic!("integrator '{spec}': {e}"));
        parsed.splitter = None;
    }
    parsed.output.history_every = Some(every);
    let scene =
        Scene::compile_with_mesh(parsed, Some(mesh.clone()), text, file, &dir.join(file), dir)
            .unwrap_or_else(|e| panic!("{e}"));
    let prepared = run::prepare(scene, &Exec::Current).unwrap_or_else(|e| panic!("{e}"));
    let summary = run::run(
        prepared,
        &RunOptions {
            no_files: true,
            keep_history: true,
            ..Default::default()
        },
        &Exec::Current,
    );
    assert_eq!(summary.status, Status::Completed, "{}", summary.message);
    summary
}

/// (time, force, kinetic, external work) columns of a kept history.
fn columns(s: &Summary) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let h = s.history.as_ref().expect("history kept");
    let col = |name: &str| {
        let c = h.column(name).unwrap_or_else(|| panic!("no column {name}"));
        h.rows.iter().map(|r| r[c]).collect::<Vec<f64>>()
    };
    (
        col("time"),
        col(FORCE),
        col("kinetic"),
        col("external_work"),
    )
}

/// Index and value of the largest entry.
fn peak(v: &[f64]) -> (usize, f64) {
    v.iter()
        .copied()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a })
}

/// GC (the scene's integrator) against CentralDifference at the scene's fine step.
fn gc_against_cd(label: &str, text: &str, file: &str, dir: &Path) {
    let reg = ldpm::registry().unwrap();
    let parsed = Scene::parse(text, file, &reg).unwrap_or_else(|e| panic!("{e}"));
    let dt = parsed.integrator.value.fine_step();
    let t_mesh = std::time::Instant::now();
    let mesh = Scene::build_mesh(&parsed, text, file, dir).unwrap_or_else(|e| panic!("{e}"));
    let t_mesh = t_mesh.elapsed().as_secs_f64();
    // One history row every `rows_every` coarse steps of GC, and every m·rows_every steps of
    // CD: the rows fall at the same times.
    let rows_every = 2;
    let gc = run_with(text, file, dir, &mesh, None, rows_every);
    let m = (gc.macro_dt / gc.dt).round() as usize;
    assert_eq!(gc.dt, dt);
    assert!(m >= 2, "GC runs with m = {m}");
    let cd_spec = format!("CentralDifference(dt: {dt:e})");
    let cd = run_with(text, file, dir, &mesh, Some(&cd_spec), m * rows_every);

    let (t_gc, f_gc, _, _) = columns(&gc);
    let (t_cd, f_cd, k_cd, w_cd) = columns(&cd);
    assert_eq!(t_gc.len(), t_cd.len(), "history rows of GC and CD");
    for (a, b) in t_gc.iter().zip(&t_cd) {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs().max(1e-12),
            "row times {a} vs {b}"
        );
    }
    let (k_peak, peak_cd) = peak(&f_cd);
    let (k_peak_gc, peak_gc) = peak(&f_gc);
    let before = (0..=k_peak)
        .map(|k| (f_gc[k] - f_cd[k]).abs())
        .fold(0.0, f64::max)
        / peak_cd;
    let peak_err = (peak_gc - peak_cd).abs() / peak_cd;
    let last = f_cd.len() - 1;
    let ie_frac = gc.diagnostic("interface_energy").abs() / gc.energies.external_work;
    let ke_frac = k_cd[k_peak] / w_cd[k_peak];
    let speed_wall = cd.wall_s / gc.wall_s;
    let speed_cpu = cd.cpu_s / gc.cpu_s;
    let (n_s, n_l) = (gc.levels[0].facets, gc.levels[1].facets);
    println!(
        "{label}: {} facets ({} in S, f = {:.4}), dt = {dt:e} s, m = {m}, m dt = {:e} s; mesh built in {t_mesh:.2} s",
        n_s + n_l,
        n_s,
        n_s as f64 / (n_s + n_l) as f64,
        gc.macro_dt
    );
    println!(
        "  peak {FORCE}: CD {peak_cd:.6e} N at t = {:.4e} s, GC {peak_gc:.6e} N at t = {:.4e} s: difference {:.3}%",
        t_cd[k_peak],
        t_gc[k_peak_gc],
        100.0 * peak_err
    );
    println!(
        "  history up to the peak: max |F_GC - F_CD| = {:.3}% of the peak; at the end CD {:.4e} N, GC {:.4e} N",
        100.0 * before,
        f_cd[last],
        f_gc[last]
    );
    println!(
        "  interface energy {:.4e} J = {:.3e} of the external work {:.4e} J (GC); kinetic energy at the peak {:.3}% of the external work (CD)",
        gc.diagnostic("interface_energy"),
        ie_frac,
        gc.energies.external_work,
        100.0 * ke_frac
    );
    println!(
        "  time loop: CD {:.2} s wall ({:.2} s CPU), GC {:.2} s wall ({:.2} s CPU): measured speedup {speed_wall:.2} wall, {speed_cpu:.2} CPU (ideal {:.3})",
        cd.wall_s, cd.cpu_s, gc.wall_s, gc.cpu_s, gc.speedup_ideal
    );
    println!(
        "  facet updates: CD {:.3e} ({:.3e}/s), GC {:.3e} ({:.3e}/s)",
        cd.facet_updates as f64,
        cd.facet_updates_per_s,
        gc.facet_updates as f64,
        gc.facet_updates_per_s
    );

    assert!(peak_cd > 0.0 && peak_gc > 0.0);
    assert!(
        k_peak < last && f_cd[k_peak..].iter().any(|&f| f < 0.9 * peak_cd),
        "CD does not pass the peak: the force never falls below 90% of {peak_cd} N after it"
    );
    assert!(
        f_gc[k_peak_gc..].iter().any(|&f| f < 0.9 * peak_gc),
        "GC does not pass the peak"
    );
    assert!(
        before < 0.02,
        "histories before the peak differ by {:.3}% of the peak",
        100.0 * before
    );
    assert!(
        peak_err < 0.03,
        "peak forces differ by {:.3}%",
        100.0 * peak_err
    );
    assert!(ie_frac < 0.01, "interface energy is {ie_frac:.3e} of W_ext");
    assert!(
        ke_frac < 0.05,
        "not quasi-static: E_kin = {ke_frac:.3} W_ext at the peak"
    );
    // The ideal speedup of the partition, from the counts.
    let f = n_s as f64 / (n_s + n_l) as f64;
    assert!((gc.speedup_ideal - 1.0 / (f + (1.0 - f) / m as f64)).abs() < 1e-9);
}

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

#[test]
fn dogbone_light_gc_matches_central_difference() {
    gc_against_cd(
        "dog-bone (half size)",
        LIGHT,
        "dogbone-light.ron",
        &scenarios_dir(),
    );
}

#[test]
#[ignore = "minutes: the full scenarios/dogbone.ron, GC and CD"]
fn dogbone_full_gc_matches_central_difference() {
    let dir = scenarios_dir();
    let text = std::fs::read_to_string(dir.join("dogbone.ron")).unwrap();
    gc_against_cd(
        "dog-bone (scenarios/dogbone.ron)",
        &text,
        "dogbone.ron",
        &dir,
    );
}

/// The scene file itself: it loads, its splitter puts the fine neck in S with m ≥ 4 and an
/// ideal speedup above 1.5, and every step is within its subdomain's guaranteed stable step.
#[test]
fn dogbone_scene_partition_and_steps() {
    let reg = ldpm::registry().unwrap();
    let p = ldpm::prepare(&scenarios_dir().join("dogbone.ron"), &reg, &Exec::Current)
        .unwrap_or_else(|e| panic!("{}", e.1));
    assert!(p.problems.is_empty(), "{:?}", p.problems);
    let used: Vec<f64> = p.checks.iter().map(|c| c.dt).collect();
    assert_eq!(used.len(), 2, "two subdomains");
    let (lo, hi) = used
        .iter()
        .fold((f64::INFINITY, 0.0f64), |a, &u| (a.0.min(u), a.1.max(u)));
    let m = (hi / lo).round() as usize;
    let nf = p.plan.facet_level.len();
    let s = p.plan.facet_counts()[0];
    let f = s as f64 / nf as f64;
    let ideal = 1.0 / (f + (1.0 - f) / m as f64);
    println!(
        "dogbone.ron: {} facets, f = {f:.4} in S, m = {m}, ideal speedup {ideal:.3}; stable steps {:?}",
        nf,
        p.checks.iter().map(|c| (c.name.clone(), c.stable.dt)).collect::<Vec<_>>()
    );
    assert!(m >= 4, "m = {m}");
    assert!(ideal > 1.5, "ideal speedup {ideal}");
    // The facets of S lie in the refined neck (the fine zone and its graded transition).
    let model = &p.scene.model;
    for (k, &level) in p.plan.facet_level.iter().enumerate() {
        if level == 0 {
            let y = model.facets.centroid[k].y;
            assert!((0.05..=0.10).contains(&y), "S facet {k} at y = {y}");
        }
    }
}
