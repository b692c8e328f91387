//! The time loop: set up the integrator on the splitter's partition, check the steps against
//! the stable steps, advance, keep the energy ledger, watch the run's health, write outputs,
//! and summarise.
//!
//! Energy balance (DESIGN §7), summed over the integrator's domains:
//! E_kin* + W_int + W_damp − W_ext − W_iface − E_kin*(0) = 0, with E_kin* = ½vᵀMv − (Δt²/8)aᵀMa
//! the shadow kinetic energy that central difference conserves exactly on linear systems. The
//! energy error is this imbalance over the largest of E_kin, W_int, |W_ext| seen so far.
//!
//! A run stops as energy growth when this error exceeds `health.energy_growth_tol` (energy
//! created). The shadow energy is conserved even by an unstable linear run (it becomes
//! indefinite), so instability is also watched on the mechanical energy
//! E_mech = ½v_{n+½}ᵀMv_{n+½} + W_int + W_damp: a stable run keeps it within a factor of about
//! 1/(1 − (Δt/Δt_crit)²) of the energy put in (E_kin*(0) + W_ext + W_iface); an unstable one
//! grows it exponentially past `health.max_energy_ratio`.

use crate::integrator::{Integrator, Part, Partition, Parts, SplitContext};
use crate::model::Model;
use crate::output::{self, CsvWriter, PvdSeries};
use crate::scenario::{MonitorKind, ResolvedMonitor, Scene};
use crate::stability::{self, StableStep};
use glam::DVec3;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Reached the end time.
    Completed,
    /// Refused before starting: a step above the stable step.
    Unstable,
    /// A NaN or infinity appeared.
    Nan,
    /// Energy was created beyond the tolerance.
    EnergyGrowth,
    /// Any other error (bad input, I/O).
    Error,
}

/// Options of a run that are not part of the scene.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Override of the output folder.
    pub out_dir: Option<PathBuf>,
    /// Show a progress line on stderr (only when it is a terminal and the run is > 1 s).
    pub progress: bool,
    /// Write no files at all (benchmarks, tests).
    pub no_files: bool,
    /// Keep the history rows and the final displacement field in the summary (`ldpm compare`).
    pub keep_history: bool,
}

/// A history kept in memory: the CSV's columns and rows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct History {
    /// Column names (as in history.csv).
    pub columns: Vec<String>,
    /// Rows of values.
    pub rows: Vec<Vec<f64>>,
}

impl History {
    /// Index of a column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

/// Energies at the end of a run [J].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Energies {
    /// Kinetic energy ½vᵀMv.
    pub kinetic: f64,
    /// Work of internal forces.
    pub internal_work: f64,
    /// Recoverable energy stored in the facets.
    pub stored: f64,
    /// Dissipated by the materials: internal work − stored.
    pub dissipated: f64,
    /// Work of loads and reactions.
    pub external_work: f64,
    /// Work of damping forces.
    pub damping_work: f64,
    /// Work of the interface multipliers on the domains (GC; ≤ 0 is energy lost).
    pub interface_work: f64,
}

/// Extremes of a monitored quantity over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MonitorStats {
    /// Largest value.
    pub max: f64,
    /// Smallest value.
    pub min: f64,
    /// Value at the end.
    pub last: f64,
    /// Time of the largest |value| [s].
    pub t_peak: f64,
}

/// The machine-readable summary of a run (`ldpm run --summary FILE`).
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// How the run ended.
    pub status: Status,
    /// A sentence for a person.
    pub message: String,
    /// Scene file.
    pub scene: String,
    /// Integrator name.
    pub integrator: String,
    /// Splitter name.
    pub splitter: String,
    /// Macro steps taken.
    pub steps: u64,
    /// Fine step Δt [s].
    pub dt: f64,
    /// Time advanced per macro step [s].
    pub macro_dt: f64,
    /// Simulated time reached [s].
    pub t_end: f64,
    /// Wall-clock time of the time loop [s].
    pub wall_s: f64,
    /// CPU time of the process during the loop [s].
    pub cpu_s: f64,
    /// Facet updates per wall-clock second.
    pub facet_updates_per_s: f64,
    /// Total facet updates.
    pub facet_updates: u64,
    /// Largest energy balance error over the run [-].
    pub energy_error_max: f64,
    /// Final energies.
    pub energies: Energies,
    /// Monitored quantities.
    pub monitors: BTreeMap<String, MonitorStats>,
    /// Guaranteed stable step of each part [s].
    pub stable_steps: BTreeMap<String, f64>,
    /// Facets in the short-step subdomain S (0 with one subdomain).
    pub facets_s: usize,
    /// Facets in the long-step subdomain L (all with one subdomain).
    pub facets_l: usize,
    /// Facets moved into S so that no tet is split between S and L
    /// ([`Partition::close_over_tets`]); included in `facets_s`.
    pub facets_closed_over_tets: usize,
    /// Interface energy: minus the work of the multipliers [J] (GC).
    pub interface_energy: f64,
    /// Ideal speedup 1/(f + (1 − f)/m) of the partition.
    pub speedup_ideal: f64,
    /// Output folder.
    pub out_dir: String,
    /// Files written.
    pub files: Vec<String>,
    /// The history, with `RunOptions::keep_history`.
    #[serde(skip)]
    pub history: Option<History>,
    /// Final translations of every model particle (x, y, z each) [m], with
    /// `RunOptions::keep_history`.
    #[serde(skip)]
    pub final_displacement: Vec<f64>,
}

impl Summary {
    /// A summary for a run that never started.
    pub fn failed(scene: &str, status: Status, message: String) -> Self {
        Summary {
            status,
            message,
            scene: scene.to_string(),
            integrator: String::new(),
            splitter: String::new(),
            steps: 0,
            dt: 0.0,
            macro_dt: 0.0,
            t_end: 0.0,
            wall_s: 0.0,
            cpu_s: 0.0,
            facet_updates_per_s: 0.0,
            facet_updates: 0,
            energy_error_max: 0.0,
            energies: Energies::default(),
            monitors: BTreeMap::new(),
            stable_steps: BTreeMap::new(),
            facets_s: 0,
            facets_l: 0,
            facets_closed_over_tets: 0,
            interface_energy: 0.0,
            speedup_ideal: 1.0,
            out_dir: String::new(),
            files: Vec::new(),
            history: None,
            final_displacement: Vec::new(),
        }
    }
}

/// CPU time of this process [s].
pub fn cpu_time() -> f64 {
    // SAFETY: getrusage writes into the zeroed struct we pass; no other invariants.
    unsafe {
        let mut r: libc::rusage = std::mem::zeroed();
        if libc::getrusage(libc::RUSAGE_SELF, &mut r) != 0 {
            return 0.0;
        }
        let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
        t(r.ru_utime) + t(r.ru_stime)
    }
}

/// A scene with its integrator set up and its steps checked: ready to run.
pub struct Prepared {
    /// The scene (model, monitors, settings).
    pub scene: Scene,
    /// The integrator, set up.
    pub integrator: Box<dyn Integrator>,
    /// Splitter name.
    pub splitter: String,
    /// The partition used (the splitter's, closed over tets: [`Partition::close_over_tets`]).
    pub partition: Partition,
    /// Facets the tet closure moved into S.
    pub closed_over_tets: usize,
    /// Guaranteed stable step of each part, by part name.
    pub stable: Vec<(String, StableStep)>,
    /// Step used on each part [s], by part name.
    pub used: Vec<(String, f64)>,
    /// Steps above their guaranteed stable step (one sentence each).
    pub problems: Vec<String>,
}

impl Prepared {
    /// Why the run must be refused: a step above its stable step without `allow_unstable`.
    pub fn refusal(&self) -> Option<String> {
        if self.problems.is_empty() || self.scene.file.health.allow_unstable {
            None
        } else {
            Some(self.problems.join("; "))
        }
    }
}

/// Split the model, set up the integrator, and check the steps against the guaranteed stable
/// steps ([`Prepared::problems`]; [`run`] refuses them unless `health.allow_unstable`).
pub fn prepare(mut scene: Scene) -> Result<Prepared, (Status, String)> {
    let dummy: Box<dyn Integrator> = Box::new(NoIntegrator);
    let mut integrator = std::mem::replace(&mut scene.file.integrator.value, dummy);
    let ctx = SplitContext {
        dt: integrator.fine_step(),
    };
    let (splitter_name, mut partition) = match &scene.file.splitter {
        Some(s) => (
            s.name.clone(),
            s.value
                .split(&scene.model, &ctx)
                .map_err(|e| (Status::Error, format!("splitter {}: {e}", s.name)))?,
        ),
        None => (
            "Single".to_string(),
            Partition {
                in_s: vec![false; scene.model.facets.len()],
            },
        ),
    };
    if let Some(s) = &scene.file.splitter {
        integrator.suggest_ratio(s.value.suggested_ratio(&scene.model, &ctx));
    }
    partition
        .analyse(&scene.model)
        .map_err(|e| (Status::Error, e))?;
    let closed_over_tets = partition.close_over_tets(&scene.model);
    integrator.setup(&scene.model, &partition).map_err(|e| {
        (
            Status::Error,
            format!("integrator {}: {e}", scene.file.integrator.name),
        )
    })?;
    let parts = integrator.parts();
    let mut stable = Vec::new();
    let mut used = Vec::new();
    let mut problems = Vec::new();
    for u in integrator.step_uses() {
        let part = &parts[u.part];
        let g = stability::gershgorin(part.domain);
        stable.push((part.name.to_string(), g));
        used.push((part.name.to_string(), u.dt));
        if u.dt > g.dt {
            problems.push(format!(
                "the step {:.4e} s on subdomain {} exceeds its guaranteed stable step {:.4e} s (Gershgorin bound, controlled by particle {}); reduce dt, or set health: (allow_unstable: true) to run anyway",
                u.dt, part.name, g.dt, g.particle
            ));
        }
    }
    drop(parts);
    Ok(Prepared {
        scene,
        integrator,
        splitter: splitter_name,
        partition,
        closed_over_tets,
        stable,
        used,
        problems,
    })
}

/// Placeholder left in the scene once its integrator has been taken out.
struct NoIntegrator;
impl Integrator for NoIntegrator {
    fn fine_step(&self) -> f64 {
        0.0
    }
    fn macro_step(&self) -> f64 {
        0.0
    }
    fn setup(&mut self, _: &Model, _: &Partition) -> Result<(), String> {
        Err("no integrator".into())
    }
    fn advance(&mut self, _: f64) {}
    fn parts(&self) -> Parts<'_> {
        Parts::Empty
    }
    fn step_uses(&self) -> Vec<crate::integrator::StepUse> {
        Vec::new()
    }
}

/// Where a monitor reads its values: (part, flat DOF index) pairs.
struct MonitorTap {
    kind: MonitorKind,
    taps: Vec<(usize, usize)>,
    count: f64,
}

fn taps(parts: &[Part<'_>], model: &Model, m: &ResolvedMonitor) -> MonitorTap {
    let ndof = model.ndof();
    let mut t = Vec::new();
    for &p in &m.particles {
        // Copies of the particle, one per part holding it (`global` is sorted by model id);
        // a reaction sums over every copy, the other monitors read the first.
        for (pi, part) in parts.iter().enumerate() {
            if let Ok(lp) = part.domain.global.binary_search(&p) {
                t.push((pi, lp * ndof + m.dof as usize));
                if m.kind != MonitorKind::Reaction {
                    break;
                }
            }
        }
    }
    MonitorTap {
        kind: m.kind,
        taps: t,
        count: m.particles.len() as f64,
    }
}

fn read_tap(parts: &[Part<'_>], t: &MonitorTap) -> f64 {
    let s: f64 = t
        .taps
        .iter()
        .map(|&(p, d)| {
            let st = parts[p].state;
            match t.kind {
                MonitorKind::Reaction => st.reaction[d],
                MonitorKind::Displacement => st.u[d],
                MonitorKind::Velocity => st.v[d],
            }
        })
        .sum();
    if t.kind == MonitorKind::Reaction {
        s
    } else {
        s / t.count
    }
}

/// The history being recorded: one row per recorded step, to the CSV file and/or kept in
/// memory, and the running statistics of every monitor.
struct Recorder {
    /// Where each monitor reads its values.
    taps: Vec<MonitorTap>,
    /// The CSV history file, if written.
    csv: Option<CsvWriter>,
    /// The rows kept in memory (`RunOptions::keep_history`).
    kept: Option<History>,
    /// Max, min, last value and time of the largest magnitude of every monitor.
    stats: Vec<MonitorStats>,
    /// Largest magnitude of every monitor so far.
    peak_abs: Vec<f64>,
    /// One row, reused: recording allocates nothing (only `keep_history` copies rows).
    row: Vec<f64>,
}

impl Recorder {
    fn new(taps: Vec<MonitorTap>, kept: Option<History>, n_columns: usize) -> Self {
        let n = taps.len();
        Recorder {
            taps,
            csv: None,
            kept,
            stats: vec![
                MonitorStats {
                    max: f64::NEG_INFINITY,
                    min: f64::INFINITY,
                    last: 0.0,
                    t_peak: 0.0
                };
                n
            ],
            peak_abs: vec![0.0; n],
            row: Vec::with_capacity(n_columns),
        }
    }

    /// Record the state at `step` (time `t`), whose ledger totals are `tt` and energy
    /// balance error `err`.
    fn record(
        &mut self,
        step: u64,
        t: f64,
        parts: &[Part<'_>],
        tt: &Totals,
        err: f64,
        iface: Option<crate::integrator::InterfaceReport>,
    ) -> Result<(), String> {
        let row = &mut self.row;
        row.clear();
        let es = stored(parts);
        row.extend([
            t,
            step as f64,
            tt.kinetic,
            tt.w_int,
            es,
            tt.w_int - es,
            tt.w_ext,
            tt.w_damp,
            tt.w_iface,
            err,
        ]);
        if let Some(i) = iface {
            row.extend([i.interface_energy, i.velocity_jump, i.displacement_drift]);
        }
        for (k, tap) in self.taps.iter().enumerate() {
            let v = read_tap(parts, tap);
            let s = &mut self.stats[k];
            s.max = s.max.max(v);
            s.min = s.min.min(v);
            s.last = v;
            if v.abs() > self.peak_abs[k] {
                self.peak_abs[k] = v.abs();
                s.t_peak = t;
            }
            row.push(v);
        }
        if let Some(w) = &mut self.csv {
            w.row(row)?;
        }
        if let Some(h) = &mut self.kept {
            h.rows.push(row.clone());
        }
        Ok(())
    }
}

/// Totals of the ledger over the parts.
#[derive(Clone, Copy, Debug, Default)]
struct Totals {
    kinetic: f64,
    half: f64,
    shadow: f64,
    w_int: f64,
    w_ext: f64,
    w_damp: f64,
    w_iface: f64,
    initial: f64,
}

fn totals(parts: &[Part<'_>]) -> Totals {
    let mut t = Totals::default();
    for p in parts {
        let (m, s) = (&p.domain.mass, p.state);
        let k = s.kinetic_energies(m);
        t.kinetic += k.plain;
        t.half += k.half_step;
        t.shadow += k.shadow;
        t.w_int += s.ledger.internal_work;
        t.w_ext += s.ledger.external_work;
        t.w_damp += s.ledger.damping_work;
        t.w_iface += s.ledger.interface_work;
        t.initial += s.ledger.initial_kinetic;
    }
    t
}

fn stored(parts: &[Part<'_>]) -> f64 {
    parts
        .iter()
        .map(|p| p.domain.stored_energy(&p.state.u))
        .sum()
}

/// First non-finite DOF: (model particle, part name).
fn find_nonfinite(parts: &[Part<'_>]) -> Option<(u32, &'static str)> {
    for p in parts {
        let n = p.domain.ndof;
        for (k, (u, v)) in p.state.u.iter().zip(&p.state.v).enumerate() {
            if !u.is_finite() || !v.is_finite() {
                return Some((p.domain.global[k / n], p.name));
            }
        }
    }
    None
}

/// The particle with the largest translational speed (model id, speed [m/s]).
fn fastest(parts: &[Part<'_>]) -> (u32, f64) {
    let mut best = (0, -1.0);
    for p in parts {
        let n = p.domain.ndof;
        for (lp, v) in p.state.v.chunks(n).enumerate() {
            let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if s > best.1 {
                best = (p.domain.global[lp], s);
            }
        }
    }
    best
}

/// Global views of u, v, θ over model particles (first copy of each particle).
fn global_fields(model: &Model, parts: &[Part<'_>]) -> (Vec<DVec3>, Vec<DVec3>, Vec<DVec3>) {
    let np = model.n_particles();
    let (mut u, mut v, mut th) = (vec![DVec3::ZERO; np], vec![DVec3::ZERO; np], Vec::new());
    let rot = model.ndof() == 6;
    if rot {
        th = vec![DVec3::ZERO; np];
    }
    let mut seen = vec![false; np];
    for p in parts {
        let n = p.domain.ndof;
        for (lp, &gp) in p.domain.global.iter().enumerate() {
            let g = gp as usize;
            if seen[g] {
                continue;
            }
            seen[g] = true;
            let b = lp * n;
            u[g] = DVec3::new(p.state.u[b], p.state.u[b + 1], p.state.u[b + 2]);
            v[g] = DVec3::new(p.state.v[b], p.state.v[b + 1], p.state.v[b + 2]);
            if rot {
                th[g] = DVec3::new(p.state.u[b + 3], p.state.u[b + 4], p.state.u[b + 5]);
            }
        }
    }
    (u, v, th)
}

struct Snapshots {
    dir: PathBuf,
    particles: PvdSeries,
    facets: PvdSeries,
    count: usize,
}

impl Snapshots {
    fn write(
        &mut self,
        model: &Model,
        parts: &[Part<'_>],
        t: f64,
        files: &mut Vec<String>,
    ) -> Result<(), String> {
        let (u, v, th) = global_fields(model, parts);
        let pname = format!("particles_{:04}.vtu", self.count);
        output::write_particles_vtu(
            &self.dir.join(&pname),
            &output::ParticleSnapshot {
                x0: &model.x0,
                u: &u,
                v: &v,
                theta: &th,
                radius: &model.radius,
            },
        )?;
        self.particles.add(t, &pname)?;
        let nf = model.facets.len();
        let mut damage = vec![0.0; nf];
        let mut opening = vec![0.0; nf];
        let mut stress = vec![[0.0; 3]; nf];
        for p in parts {
            let fields = p.domain.facet_fields(&p.state.u);
            for (k, f) in fields.iter().enumerate() {
                let m = p.domain.facets.model_id[k] as usize;
                damage[m] = f.damage;
                opening[m] = f.crack_opening;
                stress[m] = p.domain.sigma[k];
            }
        }
        let pairs: Vec<(u32, u32)> = (0..nf)
            .map(|k| (model.facets.i[k], model.facets.j[k]))
            .collect();
        let fname = format!("facets_{:04}.vtu", self.count);
        output::write_facets_vtu(
            &self.dir.join(&fname),
            &model.x0,
            &output::FacetSnapshot {
                pairs: &pairs,
                triangles: model.facet_vertices.as_deref(),
                damage: &damage,
                crack_opening: &opening,
                stress: &stress,
            },
        )?;
        self.facets.add(t, &fname)?;
        if self.count == 0 {
            files.push(self.dir.join("particles.pvd").display().to_string());
            files.push(self.dir.join("facets.pvd").display().to_string());
        }
        self.count += 1;
        Ok(())
    }
}

/// Run a prepared scene to its end or to its first failure.
///
/// The step loop runs on a thread of the current rayon pool (the global pool when called
/// from outside any pool): parallel force assembly started from a pool thread queues its
/// jobs on that thread's own deque, so the loop allocates nothing per step.
pub fn run(prep: Prepared, opts: &RunOptions) -> Summary {
    if rayon::current_thread_index().is_some() {
        run_on_pool_thread(prep, opts)
    } else {
        rayon::scope(|_| run_on_pool_thread(prep, opts))
    }
}

fn run_on_pool_thread(prep: Prepared, opts: &RunOptions) -> Summary {
    let Prepared {
        scene,
        mut integrator,
        splitter,
        partition,
        closed_over_tets,
        stable,
        used: _,
        problems,
    } = prep;
    let scene_name = scene.path.display().to_string();
    let mut summary = Summary::failed(&scene_name, Status::Completed, String::new());
    if !problems.is_empty() && !scene.file.health.allow_unstable {
        summary.status = Status::Unstable;
        summary.message = problems.join("; ");
        summary.integrator = scene.file.integrator.name.clone();
        return summary;
    }
    summary.integrator = scene.file.integrator.name.clone();
    summary.splitter = splitter;
    summary.dt = integrator.fine_step();
    summary.macro_dt = integrator.macro_step();
    for (name, s) in &stable {
        summary.stable_steps.insert(name.clone(), s.dt);
    }
    let model = &scene.model;
    let n_s = partition.in_s.iter().filter(|&&b| b).count();
    summary.facets_s = n_s;
    summary.facets_l = partition.in_s.len() - n_s;
    summary.facets_closed_over_tets = closed_over_tets;
    let macro_dt = integrator.macro_step();
    let m_ratio = (macro_dt / integrator.fine_step()).round().max(1.0);
    let f = if partition.in_s.is_empty() {
        0.0
    } else {
        n_s as f64 / partition.in_s.len() as f64
    };
    summary.speedup_ideal = if n_s == 0 {
        1.0
    } else {
        1.0 / (f + (1.0 - f) / m_ratio)
    };
    let duration = scene.file.duration.0;
    let n_steps = ((duration / macro_dt) - 1e-9).ceil().max(1.0) as u64;
    // Facet updates per macro step.
    let per_step: u64 = {
        let parts = integrator.parts();
        integrator
            .step_uses()
            .iter()
            .map(|u| parts[u.part].domain.facets.len() as u64 * (macro_dt / u.dt).round() as u64)
            .sum()
    };
    // Outputs.
    let out_dir = opts.out_dir.clone().unwrap_or_else(|| scene.output_dir());
    summary.out_dir = out_dir.display().to_string();
    let every = scene
        .file
        .output
        .history_every
        .unwrap_or_else(|| (n_steps / 1000).max(1) as usize)
        .max(1) as u64;
    let mut snaps = None;
    let monitor_names: Vec<String> = scene.monitors.iter().map(|m| m.name.clone()).collect();
    let taps_list: Vec<MonitorTap> = {
        let parts = integrator.parts();
        scene
            .monitors
            .iter()
            .map(|m| taps(&parts, model, m))
            .collect()
    };
    let has_interface = integrator.interface().is_some();
    let mut cols: Vec<String> = [
        "time",
        "step",
        "kinetic",
        "internal_work",
        "stored",
        "dissipated",
        "external_work",
        "damping_work",
        "interface_work",
        "energy_error",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if has_interface {
        cols.extend(["interface_energy", "velocity_jump", "displacement_drift"].map(String::from));
    }
    cols.extend(monitor_names.iter().cloned());
    let kept = opts.keep_history.then(|| History {
        columns: cols.clone(),
        rows: Vec::new(),
    });
    let mut rec = Recorder::new(taps_list, kept, cols.len());
    if !opts.no_files {
        if let Err(e) = std::fs::create_dir_all(&out_dir) {
            summary.status = Status::Error;
            summary.message = format!("{}: cannot create output folder: {e}", out_dir.display());
            return summary;
        }
        if scene.file.output.history {
            let path = out_dir.join("history.csv");
            match CsvWriter::create(&path, &cols) {
                Ok(w) => {
                    summary.files.push(path.display().to_string());
                    rec.csv = Some(w);
                }
                Err(e) => {
                    summary.status = Status::Error;
                    summary.message = e;
                    return summary;
                }
            }
        }
        if scene.file.output.snapshots > 0 {
            snaps = Some(Snapshots {
                particles: PvdSeries::new(&out_dir.join("particles.pvd")),
                facets: PvdSeries::new(&out_dir.join("facets.pvd")),
                dir: out_dir.clone(),
                count: 0,
            });
        }
    }
    let n_snap = scene.file.output.snapshots as u64;
    let tol = scene.file.health.energy_growth_tol;
    let ratio_max = scene.file.health.max_energy_ratio;
    let mut scale_max: f64 = 0.0;
    let mut input_max: f64 = 0.0;
    let mut err_max: f64 = 0.0;
    let t0 = Instant::now();
    let c0 = cpu_time();
    let show_progress = opts.progress && std::io::stderr().is_terminal();
    let mut last_progress = Instant::now();
    let mut stopped: Option<(Status, String)> = None;
    let mut step: u64 = 0;
    let mut t = 0.0;
    {
        let parts = integrator.parts();
        if let Err(e) = rec.record(0, 0.0, &parts, &totals(&parts), 0.0, integrator.interface()) {
            stopped = Some((Status::Error, e));
        }
        if let Some(s) = snaps.as_mut() {
            if let Err(e) = s.write(model, &parts, 0.0, &mut summary.files) {
                stopped = Some((Status::Error, e));
            }
        }
    }
    while stopped.is_none() && step < n_steps {
        integrator.advance(t);
        step += 1;
        t = step as f64 * macro_dt;
        let parts = integrator.parts();
        let tt = totals(&parts);
        let scale = tt
            .kinetic
            .abs()
            .max(tt.w_int.abs())
            .max(tt.w_ext.abs())
            .max(tt.initial.abs());
        scale_max = scale_max.max(scale);
        let imbalance = tt.shadow + tt.w_int + tt.w_damp - tt.w_ext - tt.w_iface - tt.initial;
        let err = if scale_max > 0.0 {
            imbalance / scale_max
        } else {
            0.0
        };
        if !err.is_finite() || !tt.kinetic.is_finite() {
            let (p, name) = find_nonfinite(&parts).unwrap_or((0, "?"));
            let facet = parts
                .iter()
                .find_map(|q| {
                    let d = q.domain;
                    d.sigma
                        .iter()
                        .position(|s| !s.iter().all(|v| v.is_finite()))
                        .map(|k| {
                            format!(
                                "; first non-finite traction on facet {} (particles {}-{})",
                                d.facets.model_id[k],
                                d.global[d.facets.i[k] as usize],
                                d.global[d.facets.j[k] as usize]
                            )
                        })
                })
                .unwrap_or_default();
            stopped = Some((
                Status::Nan,
                format!(
                    "NaN or infinity at step {step} (t = {t:.6e} s) at particle {p} (subdomain {name}){facet}; outputs up to the previous row are kept"
                ),
            ));
        } else {
            err_max = err_max.max(err.abs());
            input_max = input_max.max(tt.initial + tt.w_ext + tt.w_iface);
            let mech = tt.half + tt.w_int + tt.w_damp;
            let ratio = if input_max > 0.0 {
                mech / input_max
            } else {
                0.0
            };
            let why = if ratio > ratio_max {
                Some(format!(
                    "mechanical energy {mech:.4e} J is {ratio:.3e} times the energy put in ({input_max:.4e} J), above max_energy_ratio = {ratio_max}"
                ))
            } else if err > tol && step > 2 {
                Some(format!(
                    "the energy balance error {err:.3e} exceeds energy_growth_tol = {tol} ({imbalance:.4e} J created)"
                ))
            } else {
                None
            };
            if let Some(why) = why {
                let (p, speed) = fastest(&parts);
                stopped = Some((
                    Status::EnergyGrowth,
                    format!(
                        "energy growth at step {step} (t = {t:.6e} s): {why}; fastest particle {p} at {speed:.3e} m/s; the step is likely above the stable step"
                    ),
                ));
            }
        }
        let last = step == n_steps || stopped.is_some();
        if step.is_multiple_of(every) || last {
            if let Err(e) = rec.record(step, t, &parts, &tt, err, integrator.interface()) {
                stopped = Some((Status::Error, e));
            }
        }
        if let Some(s) = snaps.as_mut() {
            let k = s.count as u64;
            if k <= n_snap && (step * n_snap >= k * n_steps || last) {
                if let Err(e) = s.write(model, &parts, t, &mut summary.files) {
                    stopped = Some((Status::Error, e));
                }
            }
        }
        if show_progress
            && last_progress.elapsed().as_secs_f64() > 0.2
            && t0.elapsed().as_secs_f64() > 1.0
        {
            last_progress = Instant::now();
            let frac = step as f64 / n_steps as f64;
            let el = t0.elapsed().as_secs_f64();
            eprint!(
                "\r  {:5.1}%  step {step}/{n_steps}  t = {t:.3e} s  elapsed {el:.0} s  eta {:.0} s   ",
                100.0 * frac,
                el / frac.max(1e-9) * (1.0 - frac)
            );
        }
    }
    if show_progress && t0.elapsed().as_secs_f64() > 1.0 {
        eprintln!();
    }
    summary.wall_s = t0.elapsed().as_secs_f64();
    summary.cpu_s = cpu_time() - c0;
    summary.steps = step;
    summary.t_end = t;
    summary.facet_updates = per_step * step;
    summary.facet_updates_per_s = summary.facet_updates as f64 / summary.wall_s.max(1e-12);
    summary.energy_error_max = err_max;
    let parts = integrator.parts();
    let tt = totals(&parts);
    let es = stored(&parts);
    summary.energies = Energies {
        kinetic: tt.kinetic,
        internal_work: tt.w_int,
        stored: es,
        dissipated: tt.w_int - es,
        external_work: tt.w_ext,
        damping_work: tt.w_damp,
        interface_work: tt.w_iface,
    };
    summary.interface_energy = integrator.interface().map_or(0.0, |i| i.interface_energy);
    if opts.keep_history {
        let (u, _, _) = global_fields(model, &parts);
        summary.final_displacement = u.iter().flat_map(|x| x.to_array()).collect();
        summary.history = rec.kept.take();
    }
    for (k, name) in monitor_names.iter().enumerate() {
        if rec.stats[k].max.is_finite() {
            summary.monitors.insert(name.clone(), rec.stats[k]);
        }
    }
    match stopped {
        Some((s, m)) => {
            summary.status = s;
            summary.message = m;
        }
        None => {
            summary.message = format!(
                "completed {step} steps to t = {t:.6e} s in {:.2} s",
                summary.wall_s
            );
        }
    }
    summary
}
