//! The `ldpm` program as a library: the registry of every plugin linked into this build, and
//! the commands (`check`, `run`, `list`) as functions, so tests drive exactly what the CLI does.

pub mod check;
pub mod cli;
pub mod compare;
#[cfg(feature = "mpi")]
pub mod distributed;
pub mod plot;

pub use check::check_text;

use ldpm_engine::exec::Exec;
use ldpm_engine::registry::Registry;
use ldpm_engine::run::{self, Prepared, RunOptions, Status, Summary};
use ldpm_engine::scenario::{Scene, SceneError};
use ldpm_engine::stability;
use std::fmt::Write as _;
use std::path::Path;

// A plugin crate that nothing references is not linked and registers nothing: reference each.
#[cfg(feature = "central-difference")]
use ldpm_central_difference as _;
#[cfg(feature = "damage-lattice")]
use ldpm_damage_lattice as _;
#[cfg(feature = "elastic")]
use ldpm_elastic as _;
#[cfg(feature = "gravouil-combescure")]
use ldpm_gravouil_combescure as _;
#[cfg(feature = "mesh-basic")]
use ldpm_mesh_basic as _;
#[cfg(feature = "ldpm-mesh")]
use ldpm_mesh_gen as _;
#[cfg(feature = "polymer")]
use ldpm_polymer as _;
#[cfg(feature = "prakash-hjelmstad")]
use ldpm_prakash_hjelmstad as _;
#[cfg(feature = "splitters")]
use ldpm_splitters as _;

/// Every plugin linked into this build.
pub fn registry() -> Result<Registry, String> {
    Registry::from_inventory().map_err(|e| e.to_string())
}

/// The text `ldpm list` prints: every plugin by kind, with summary and parameters.
pub fn list_text(reg: &Registry) -> String {
    let mut s = String::new();
    let mut last = None;
    for (kind, name, summary, params) in reg.describe() {
        if last != Some(kind) {
            let _ = writeln!(s, "\n{}s:", kind.noun());
            last = Some(kind);
        }
        let _ = writeln!(s, "  {name} — {summary}");
        for p in params {
            let _ = writeln!(
                s,
                "      {:<16} [{}] default {}: {}",
                p.name, p.unit, p.default, p.doc
            );
        }
    }
    s
}

/// Load and prepare a scene (no time step taken); set-up work runs on `exec`. A duration
/// that is not a whole number of the macro steps is refused ([`Prepared::check_duration`]).
pub fn prepare(path: &Path, reg: &Registry, exec: &Exec) -> Result<Prepared, (Status, String)> {
    let scene = Scene::load(path, reg).map_err(|e: SceneError| (Status::Error, e.to_string()))?;
    let p = run::prepare(scene, exec).map_err(|e| (e.status(), e.to_string()))?;
    // A duration that is not a whole number of macro steps is refused (the last step lands
    // on the duration; every step of every level has its length).
    p.check_duration()
        .map_err(|e| (e.status(), e.to_string()))?;
    Ok(p)
}

/// Run a scene file as `ldpm run` does, on `exec`'s threads; never panics on bad input.
pub fn run_file(path: &Path, reg: &Registry, opts: &RunOptions, exec: &Exec) -> Summary {
    match prepare(path, reg, exec) {
        Ok(p) => run::run(p, opts, exec),
        Err((status, msg)) => Summary::failed(&path.display().to_string(), status, msg),
    }
}

/// The human-readable end of `ldpm run`.
pub fn summary_text(s: &Summary) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "status: {:?} — {}", s.status, s.message);
    if s.steps == 0 && s.status != Status::Completed {
        return t;
    }
    let _ = writeln!(
        t,
        "{} steps of {:.3e} s ({}), t = {:.4e} s, wall {:.2} s, cpu {:.2} s, {:.3e} facet updates/s",
        s.steps, s.macro_dt, s.integrator, s.t_end, s.wall_s, s.cpu_s, s.facet_updates_per_s
    );
    for (name, m) in &s.monitors {
        let peak = if m.max.abs() >= m.min.abs() {
            m.max
        } else {
            m.min
        };
        let _ = writeln!(
            t,
            "  {name}: peak {peak:.6e} at t = {:.4e} s, final {:.6e}",
            m.t_peak, m.last
        );
    }
    let e = &s.energies;
    let _ = writeln!(
        t,
        "energy [J]: external work {:.6e} = kinetic {:.6e} + stored {:.6e} + dissipated {:.6e} + damping {:.6e} + interface loss {:.6e}; largest balance error {:.3e} of the energy",
        e.external_work,
        e.kinetic,
        e.stored,
        e.dissipated,
        e.damping_work,
        0.0 - e.interface_work,
        s.energy_error_max
    );
    if s.levels.len() > 1 {
        let counts: Vec<String> = s.levels.iter().map(|l| l.facets.to_string()).collect();
        let _ = writeln!(
            t,
            "  levels: {} facets (finest first); ideal speedup {:.3}",
            counts.join(" / "),
            s.speedup_ideal
        );
    }
    if !s.diagnostics.is_empty() {
        let d: Vec<String> = s
            .diagnostics
            .iter()
            .map(|(k, v)| {
                if v.fract() == 0.0 && v.abs() < 1e9 {
                    format!("{k} {v}")
                } else {
                    format!("{k} {v:.4e}")
                }
            })
            .collect();
        let _ = writeln!(t, "  {}: {}", s.integrator, d.join(", "));
    }
    if !s.files.is_empty() {
        let _ = writeln!(t, "files in {}: {}", s.out_dir, s.files.join(", "));
    }
    t
}

/// `ldpm mesh SCENE`: build the scene's mesh, write it (ldpm mesh format and VTU) to
/// `out_dir`, and return the report: counts, volume, particle sizes, stable step per material.
pub fn mesh_command(path: &Path, reg: &Registry, out_dir: &Path) -> Result<String, String> {
    use ldpm_engine::output;
    let file = path.display().to_string();
    let text = Scene::read(path).map_err(|e| e.to_string())?;
    let parsed = Scene::parse(&text, &file, reg).map_err(|e| e.to_string())?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let t0 = std::time::Instant::now();
    let mesh = Scene::build_mesh(&parsed, &text, &file, &dir).map_err(|e| e.to_string())?;
    let build_s = t0.elapsed().as_secs_f64();
    let mut s = String::new();
    let _ = writeln!(s, "mesh {} built in {build_s:.2} s", parsed.mesh.name);
    #[cfg(feature = "ldpm-mesh")]
    {
        let _ = writeln!(s, "{}", ldpm_mesh_gen::stats::mesh_stats(&mesh));
    }
    #[cfg(not(feature = "ldpm-mesh"))]
    {
        let _ = writeln!(
            s,
            "particles {}, facets {}, tets {}, volume {:.6e} m³",
            mesh.particles.len(),
            mesh.facets.len(),
            mesh.tets.len(),
            mesh.particles.volume.iter().sum::<f64>()
        );
    }
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let mut files = Vec::new();
    #[cfg(feature = "mesh-basic")]
    {
        let p = out_dir.join("mesh.ldpm");
        ldpm_mesh_basic::format::write(&mesh, &p)?;
        files.push(p);
    }
    let zeros = vec![glam::DVec3::ZERO; mesh.particles.len()];
    let pv = out_dir.join("mesh_particles.vtu");
    output::write_particles_vtu(
        &pv,
        &output::ParticleSnapshot {
            x0: &mesh.particles.position,
            u: &zeros,
            v: &zeros,
            theta: &[],
            radius: &mesh.particles.radius,
            ids: &[],
        },
    )?;
    files.push(pv);
    // Stable steps per material zone, from the compiled model.
    let scene = Scene::compile_with_mesh(parsed, Some(mesh), &text, &file, path, &dir)
        .map_err(|e| e.to_string())?;
    // The facets in model order (sorted by material), with their material.
    let m = &scene.model;
    let nf = m.facets.len();
    let pairs: Vec<(u32, u32)> = (0..nf).map(|k| (m.facets.i[k], m.facets.j[k])).collect();
    let mut material = vec![0u32; nf];
    for r in &m.ranges {
        material[r.start..r.end].fill(r.material as u32);
    }
    let fv = out_dir.join("mesh_facets.vtu");
    output::write_facets_vtu(
        &fv,
        &output::FacetMesh::new(
            &m.x0,
            &pairs,
            m.facet_vertices.as_deref(),
            &material,
            &m.material_names,
        ),
        &output::FacetSnapshot {
            damage: &vec![0.0; nf],
            crack_opening: &vec![0.0; nf],
            stress: &vec![[0.0; 3]; nf],
            level: &[],
            ids: &[],
        },
    )?;
    files.push(fv);
    let d = ldpm_engine::model::Domain::whole(&scene.model);
    let steps = stability::local_steps(&d);
    let m = &scene.model;
    for r in &m.ranges {
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for k in r.start..r.end {
            for p in [d.facets.i[k], d.facets.j[k]] {
                let dt = steps[p as usize];
                lo = lo.min(dt);
                hi = hi.max(dt);
            }
        }
        let _ = writeln!(
            s,
            "zone {} ({} facets): local stable step {lo:.4e} .. {hi:.4e} s",
            m.material_names[r.material],
            r.end - r.start
        );
    }
    let g = stability::gershgorin(&d);
    let _ = writeln!(
        s,
        "whole mesh: guaranteed stable step {:.4e} s (particle {})",
        g.dt, g.particle
    );
    let _ = writeln!(
        s,
        "files: {}",
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(s)
}
