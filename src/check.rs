//! `ldpm check`: what a prepared scene will build and run, section by section — the model,
//! the splitter's plan and the levels the stepper built, every part's step against its stable
//! step, and the outputs — without taking a step.

use ldpm_engine::run::{self, Prepared};
use ldpm_engine::stability;
use std::fmt::Write as _;

/// The report `ldpm check` prints.
pub fn check_text(prep: &Prepared) -> String {
    let mut s = String::new();
    model_section(&mut s, prep);
    plan_section(&mut s, prep);
    parts_section(&mut s, prep);
    run_section(&mut s, prep);
    s
}

/// Scene, mesh, materials, boundary conditions and sets.
fn model_section(s: &mut String, prep: &Prepared) {
    let sc = &prep.scene;
    let m = &sc.model;
    let _ = writeln!(
        s,
        "scene: {} {}",
        sc.path.display(),
        if sc.file.title.is_empty() {
            String::new()
        } else {
            format!("— {}", sc.file.title)
        }
    );
    let _ = writeln!(
        s,
        "mesh: {}: {} particles ({} DOFs each), {} facets, {} tets",
        sc.file.mesh.name,
        m.n_particles(),
        m.ndof(),
        m.facets.len(),
        m.tets.len()
    );
    let vol: f64 = m
        .facets
        .area
        .iter()
        .zip(&m.facets.length)
        .map(|(a, l)| a * l / 3.0)
        .sum();
    let mass: f64 = m.mass.iter().sum();
    let _ = writeln!(
        s,
        "  facet volume Σ A·ℓ/3 = {vol:.6e} m³, total mass {mass:.6e} kg"
    );
    for r in &m.ranges {
        let mat = &m.materials[r.material];
        let h = mat.history_len();
        let _ = writeln!(
            s,
            "material {}: {} facets, {}",
            m.material_names[r.material],
            r.end - r.start,
            if h == 0 {
                "no history".to_string()
            } else {
                format!("{h} history values per facet")
            }
        );
    }
    let _ = writeln!(
        s,
        "boundary: {} prescribed DOFs, {} loaded DOFs; sets: {}",
        m.constraints.len(),
        m.loads.len(),
        m.sets
            .iter()
            .map(|(k, v)| format!("{k} ({})", v.len()))
            .collect::<Vec<_>>()
            .join(", ")
    );
}

/// The splitter's plan and the levels the stepper built, with the ideal speedup.
fn plan_section(s: &mut String, prep: &Prepared) {
    let levels = prep.levels();
    let _ = writeln!(
        s,
        "integrator: {}; splitter: {}: {} level(s) in its plan, {} built",
        prep.integrator,
        prep.splitter,
        prep.plan.n_levels,
        levels.len()
    );
    if prep.closed_over_tets > 0 {
        let _ = writeln!(
            s,
            "  {} facets moved to a finer level so that no tet is split across levels (its volumetric strain needs all four nodes)",
            prep.closed_over_tets
        );
    }
    let finest = levels.iter().map(|l| l.dt).fold(f64::INFINITY, f64::min);
    for (k, l) in levels.iter().enumerate() {
        let _ = writeln!(
            s,
            "level {k}: {} facets, {} particles, step {:.4e} s ({}x the finest), guaranteed stable step {:.4e} s, margin {:.3}",
            l.facets,
            l.particles,
            l.dt,
            (l.dt / finest).round(),
            l.stable_step,
            l.stable_step / l.dt
        );
    }
    if levels.len() > 1 {
        let _ = writeln!(
            s,
            "  ideal speedup over central difference at the finest step, 1/Σ(f_k/M_k) = {:.3}",
            run::LevelSummary::speedup_ideal(&levels)
        );
    }
    let counts: Vec<String> = prep
        .plan
        .facet_counts()
        .iter()
        .map(|c| c.to_string())
        .collect();
    let _ = writeln!(
        s,
        "  plan: facets per level {} (finest first); suggested ratios {}",
        counts.join(" / "),
        prep.plan
            .ratios
            .iter()
            .map(|r| r.map_or("-".to_string(), |r| r.to_string()))
            .collect::<Vec<_>>()
            .join(", ")
    );
}

/// Every part: its stable steps, the step it uses, and its memory.
fn parts_section(s: &mut String, prep: &Prepared) {
    let parts = prep.stepper.parts();
    for (part, check) in parts.iter().zip(&prep.checks) {
        let g = check.stable;
        let pw = stability::power_iteration(part.domain, 200);
        let used = check.dt_checked;
        let _ = writeln!(
            s,
            "part {} (level {}): {} particles, {} facets",
            part.name,
            part.level,
            part.domain.n_particles(),
            part.domain.facets.len()
        );
        let _ = writeln!(
            s,
            "  stable step: Gershgorin bound {:.4e} s (particle {}), power iteration {:.4e} s (particle {})",
            g.dt, g.particle, pw.dt, pw.particle
        );
        let _ = writeln!(
            s,
            "  chosen dt {:.4e} s = {:.3} of the guaranteed bound (safety factor {:.3})",
            used,
            used / g.dt,
            g.dt / used
        );
        if used > 0.95 * g.dt && used <= g.dt {
            let _ = writeln!(
                s,
                "  warning: less than 5% margin to the guaranteed stable step"
            );
        }
        let (fb, pb) = part.domain.bytes();
        let _ = writeln!(
            s,
            "  memory: {:.0} bytes per facet, {:.0} bytes per particle",
            fb as f64 / part.domain.facets.len().max(1) as f64,
            pb as f64 / part.domain.n_particles().max(1) as f64
        );
    }
    for d in prep.stepper.describe() {
        let _ = writeln!(s, "{d}");
    }
}

/// What will be built and written, and the run's step count; the problems found.
fn run_section(s: &mut String, prep: &Prepared) {
    let sc = &prep.scene;
    let m = &sc.model;
    let parts = prep.stepper.parts();
    let hist_facets: usize = m
        .ranges
        .iter()
        .filter(|r| m.materials[r.material].history_len() > 0)
        .map(|r| r.end - r.start)
        .sum();
    let out = &sc.file.output;
    let _ = writeln!(
        s,
        "will build: {} domain(s); material history for {} of {} facets; {}; {}; outputs: {}{}",
        parts.len(),
        hist_facets,
        m.facets.len(),
        if parts.len() > 1 {
            "interface data"
        } else {
            "no interface data"
        },
        if m.ndof() == 6 {
            "rotational DOFs"
        } else {
            "no rotational DOFs"
        },
        if out.history {
            "history.csv"
        } else {
            "no history"
        },
        if out.snapshots > 0 {
            format!(", {} VTU snapshots", out.snapshots)
        } else {
            ", no snapshots".into()
        }
    );
    let _ = writeln!(
        s,
        "run: {} steps of {:.4e} s to t = {:.4e} s",
        prep.n_steps(),
        prep.stepper.macro_step(),
        sc.file.duration.0
    );
    for p in &prep.problems {
        let _ = writeln!(s, "problem: {p}");
    }
}
