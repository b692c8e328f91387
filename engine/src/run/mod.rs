//! A run in named stages: **prepare** (split the model into levels, close the plan over tets,
//! build the integrator's stepper, check every level's step against its guaranteed stable
//! step) and **drive** (the time loop: advance, watch the [`health`], record the
//! [`recorder`] history, write [`snapshots`], show [`progress`]), then summarise
//! ([`summary::Summary`]).
//!
//! Run safety: one run per output folder ([`lock`]); SIGINT/SIGTERM end the run at the next
//! step boundary with status `interrupted` and a checkpoint ([`signals`], installed by the
//! CLI); `output.checkpoint_every` writes checkpoints and [`RunOptions::restart`] continues
//! from one bit for bit ([`restart`], file format in [`crate::checkpoint`]).
//!
//! Parsing, validating and building the model, boundary conditions and monitors happen before,
//! in [`crate::scenario`].

pub mod columns;
mod health;
pub mod lock;
pub mod profile;
mod progress;
mod recorder;
pub mod restart;
pub mod signals;
mod snapshots;
pub mod summary;

pub use summary::{
    cpu_time, Energies, History, LevelSummary, MonitorStats, Status, Summary, LEDGER_COLUMNS,
};

use crate::exec::Exec;
use crate::integrator::{Gather, IntegratorSpec, Stepper};
use crate::output::CsvWriter;
use crate::plan::{SplitContext, SplitPlan};
use crate::scenario::Scene;
use crate::stability::{self, StableStep};
use health::{Health, Totals};
use progress::Progress;
use recorder::Recorder;
pub use snapshots::Pieces;
use snapshots::{global_fields, Snapshots};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Most macro steps a run may take (a step count beyond it is a wrong unit or a typo: a run of
/// 10⁹ steps of even a small model takes days).
pub const MAX_STEPS: u64 = 1_000_000_000;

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
    /// Continue from this checkpoint ([`crate::checkpoint`]) instead of starting at t = 0:
    /// `history.csv` is cut to the rows written up to it and continued, snapshots continue
    /// their numbering. Refused when the scene changed in a way that affects the state.
    pub restart: Option<PathBuf>,
    /// With `restart`: the stepper holds the checkpoint's state already
    /// ([`restore_checkpoint`]: a distributed run restores it before its ranks agree to
    /// start), so the run reads only the rest of the main file (step, health, recorder,
    /// snapshots) and no piece.
    pub restored: bool,
    /// A flag read once per macro step: when it holds a signal number (non-zero) the run ends
    /// at this step boundary with status `interrupted`, a checkpoint and flushed outputs. The
    /// CLI passes [`signals::install`]'s; `None`: the run cannot be interrupted this way.
    pub interrupt: Option<&'static AtomicI32>,
    /// End the run as interrupted once this macro step is reached (a checkpoint written, status
    /// `interrupted`), as a signal would: for batch jobs with a time limit and for tests.
    pub stop_after: Option<u64>,
    /// Write the VTU snapshots on the time loop's thread instead of the snapshot writer
    /// thread (the same bytes, the loop waits for each file): the reference the writer is
    /// tested against.
    pub inline_snapshots: bool,
    /// Write no checkpoint, for this reason (a caller whose state a checkpoint would not
    /// hold); an interrupted run says `no checkpoint: REASON`. (A distributed run does write
    /// them: [`RunOptions::checkpoint_collective`].)
    pub no_checkpoint: Option<&'static str>,
    /// A distributed run's rank joins every checkpoint: with [`RunOptions::pieces`] it writes
    /// its own piece of it (the facet state of the chunks it owns, the state of the particles
    /// it owns: [`crate::checkpoint`], "Pieces"), and the ranks agree in one all-gather that
    /// every piece is written; rank 0 (the rank with files) then writes the main file.
    /// Without `pieces`, a rank that writes no files (`no_files`) builds the checkpoint's
    /// contents as the writing rank does (saving a domain gathers its facet state from the
    /// chunks' owners, a collective every rank joins at the same step:
    /// [`crate::dist::ChunkExchange::gather_chunks`]) and drops them.
    pub checkpoint_collective: bool,
    /// A distributed run's share of the VTU snapshots ([`Pieces`]): this rank
    /// writes its pieces (also when `no_files`), rank 0 the `.pvtu` files and the series. It
    /// also writes its piece of every checkpoint ([`RunOptions::checkpoint_collective`]) into
    /// the output folder, which every rank must therefore reach.
    pub pieces: Option<Arc<snapshots::Pieces>>,
    /// Called with the message when an output of this process fails (a file not written:
    /// history, snapshot, checkpoint, the output folder), before the run goes on to end. A
    /// distributed run's rank passes one that reports and aborts the job: the other ranks
    /// cannot see this rank's failure and would wait for it in the next exchange. `None`: the
    /// run ends with status `error` as usual.
    pub on_output_error: Option<fn(&str)>,
    /// Drop the model's facet geometry ([`crate::model::Model::release_facets`]) once the
    /// outputs are open and the checkpoint hashes computed, when nothing else holds the
    /// scene: the domains have their own copies. `ldpm run` sets it (a distributed run's
    /// ranks, which keep only their own chunks' facets, as well); a run that prepares
    /// several steppers from one scene (`ldpm compare`) keeps the model whole.
    pub release_model_facets: bool,
    /// Called once the time loop has ended, while the stepper and its state are still held
    /// (a distributed run reads its resident memory there).
    pub at_loop_end: Option<fn()>,
}

/// One part of a stepper with its step checked against its guaranteed stable step.
#[derive(Clone, Debug)]
pub struct PartCheck {
    /// Part name ("whole", "S", "L", ...).
    pub name: String,
    /// Its time level (0 = finest).
    pub level: usize,
    /// The step it advances with [s].
    pub dt: f64,
    /// The step compared with the stable step [s] (the step, or Δt√(2γ) for γ > ½).
    pub dt_checked: f64,
    /// Its guaranteed stable step (Gershgorin bound).
    pub stable: StableStep,
}

/// A scene with its stepper built and its steps checked: ready to run.
pub struct Prepared {
    /// The scene (model, monitors, settings); shared by every stepper built from it.
    pub scene: Arc<Scene>,
    /// Integrator name.
    pub integrator: String,
    /// The running integrator.
    pub stepper: Box<dyn Stepper>,
    /// Splitter name.
    pub splitter: String,
    /// The plan used (the splitter's, closed over tets: [`SplitPlan::close_over_tets`]).
    pub plan: SplitPlan,
    /// Facets the tet closure moved to a finer level.
    pub closed_over_tets: usize,
    /// Facets the grading moved to a finer level ([`SplitPlan::grade`]: a particle is shared
    /// by at most two adjacent levels).
    pub graded: usize,
    /// Every part's step against its stable step, in part order.
    pub checks: Vec<PartCheck>,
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

    /// The levels as built, finest first (parts on the same level are added up).
    pub fn levels(&self) -> Vec<LevelSummary> {
        let parts = self.stepper.parts();
        let mut levels: Vec<LevelSummary> = Vec::new();
        for (part, check) in parts.iter().zip(&self.checks) {
            if levels.len() <= part.level {
                levels.resize(part.level + 1, LevelSummary::default());
            }
            let l = &mut levels[part.level];
            l.facets += part.domain.n_facets();
            l.particles += part.domain.n_particles();
            l.dt = part.state.dt;
            l.stable_step = if l.stable_step > 0.0 {
                l.stable_step.min(check.stable.dt)
            } else {
                check.stable.dt
            };
        }
        levels.retain(|l| l.facets > 0 || l.particles > 0);
        levels
    }

    /// Macro steps the run takes ([`steps_to`]): the duration over the macro step when it is
    /// a whole number of them (which `ldpm run` and `ldpm check` require:
    /// [`Prepared::check_duration`]), else the first macro step past the duration.
    pub fn n_steps(&self) -> u64 {
        steps_to(self.scene.file.duration.0, self.stepper.macro_step()).0
    }

    /// Refuse a scene duration that is not a whole number of the stepper's macro steps
    /// (within [`STEP_MULTIPLE_TOLERANCE`]), naming the nearest valid durations: the last
    /// step would overshoot it. `ldpm run` and `ldpm check` call it on the scene's own
    /// integrator (`ldpm::prepare`); a program that drives the stepper itself, or `ldpm
    /// compare`'s other integrators, may run past the duration to the next step.
    pub fn check_duration(&self) -> Result<(), PrepareError> {
        let (duration, macro_dt) = (self.scene.file.duration.0, self.stepper.macro_step());
        if steps_to(duration, macro_dt).1 {
            return Ok(());
        }
        use crate::span::Step::Field;
        Err(PrepareError::Duration {
            at: self.scene.place(&[&[Field("duration")]]),
            duration,
            macro_dt,
            levels: self.stepper.parts().len() > 1,
        })
    }
}

/// How close to a whole number of macro steps a duration must be: a millionth of a step
/// (round-off in duration / macro step is below 1e-15 relative, at most 2.2e-7 steps for the
/// largest runs of [`MAX_STEPS`]).
pub const STEP_MULTIPLE_TOLERANCE: f64 = 1e-6;

/// Macro steps of `macro_dt` [s] to reach `duration` [s] (at least 1), and whether the
/// duration is a multiple of the step within [`STEP_MULTIPLE_TOLERANCE`] steps; when it is
/// not, the count is rounded up (the first step at or past the duration).
pub fn steps_to(duration: f64, macro_dt: f64) -> (u64, bool) {
    let x = duration / macro_dt;
    let n = x.round();
    if (x - n).abs() <= STEP_MULTIPLE_TOLERANCE && n >= 1.0 {
        (n as u64, true)
    } else {
        (x.ceil().max(1.0) as u64, false)
    }
}

impl Prepared {}

/// Why a scene cannot be prepared: its splitter failed, its plan does not fit the model, or
/// its integrator cannot build a stepper on the plan.
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    /// The splitter refused the model.
    #[error("{at}splitter {splitter}: {message}")]
    Split {
        /// Where in the scene file (`file:line:col: `).
        at: String,
        /// Splitter name.
        splitter: String,
        /// Its words.
        message: String,
    },
    /// The splitter's plan does not fit the model.
    #[error("{at}splitter {splitter}: {source}")]
    Plan {
        /// Where in the scene file (`file:line:col: `).
        at: String,
        /// Splitter name.
        splitter: String,
        /// What is wrong with the plan.
        source: crate::plan::PlanError,
    },
    /// The run would take more macro steps than [`MAX_STEPS`] (or infinitely many).
    #[error("{at}the run would take {steps:.3e} macro steps of {macro_dt:e} s to reach the duration {duration:e} s; at most {max:.0e} are allowed: raise dt or shorten the duration")]
    Steps {
        /// Where in the scene file (`file:line:col: `).
        at: String,
        /// Macro steps the run would take.
        steps: f64,
        /// The stepper's macro step [s].
        macro_dt: f64,
        /// The scene's duration [s].
        duration: f64,
        /// [`MAX_STEPS`].
        max: f64,
    },
    /// The duration is not a whole number of the integrator's macro steps: the last step
    /// would overshoot it (every step of a run has the same length, so that the subcycling of
    /// every level stays exact). The message names the two nearest valid durations.
    #[error("{at}{}", duration_message(*duration, *macro_dt, *levels))]
    Duration {
        /// Where in the scene file (`file:line:col: `).
        at: String,
        /// The scene's duration [s].
        duration: f64,
        /// The stepper's macro step [s].
        macro_dt: f64,
        /// Whether the macro step is a product of level ratios (the message says so).
        levels: bool,
    },
    /// A part's guaranteed stable step is NaN, zero or infinite ([`stability::guaranteed`]).
    #[error("level {level} (subdomain {part}): {source}")]
    Bound {
        /// Part name.
        part: String,
        /// Its level.
        level: usize,
        /// Why its bound cannot be used.
        source: stability::BoundError,
    },
    /// The integrator cannot run on the plan.
    #[error("{at}integrator {integrator}: {source}")]
    Build {
        /// Where in the scene file (`file:line:col: `).
        at: String,
        /// Integrator name.
        integrator: String,
        /// Why.
        source: crate::integrator::BuildError,
    },
}

impl PrepareError {
    /// The run status of a scene that cannot be prepared.
    pub fn status(&self) -> Status {
        Status::Error
    }
}

/// Prepare a scene with its own integrator (see [`prepare_with`]).
pub fn prepare(scene: Scene, exec: &Exec) -> Result<Prepared, PrepareError> {
    let scene = Arc::new(scene);
    let name = scene.file.integrator.name.clone();
    prepare_with(&scene, &name, &*scene.file.integrator.value, exec)
}

/// Split the scene's model (its splitter, told the finest step of `spec`), close the plan over
/// tets, build the stepper of `spec` (named `name`), and check every part's step against its
/// guaranteed stable step ([`Prepared::problems`]; [`run`] refuses them unless
/// `health.allow_unstable`). Any number of steppers can be prepared from one scene.
pub fn prepare_with(
    scene: &Arc<Scene>,
    name: &str,
    spec: &dyn IntegratorSpec,
    exec: &Exec,
) -> Result<Prepared, PrepareError> {
    let model = &scene.model;
    use crate::span::Step::Field;
    // Errors are placed at the scene's splitter, or its integrator when `spec` is that one.
    let own = std::ptr::addr_eq(spec, &*scene.file.integrator.value);
    let at_integrator = |field: Option<&str>| match (own, field) {
        (false, _) => scene.place(&[]),
        (true, None) => scene.place(&[&[Field("integrator")]]),
        (true, Some(f)) => scene.place(&[&[Field("integrator"), Field(f)], &[Field("integrator")]]),
    };
    let at_splitter = || scene.place(&[&[Field("splitter")]]);
    let ctx = SplitContext {
        dt: spec.fine_step(),
    };
    let (splitter, plan) = match &scene.file.splitter {
        Some(s) => (
            s.name.clone(),
            s.value
                .split(model, &ctx)
                .map_err(|message| PrepareError::Split {
                    at: at_splitter(),
                    splitter: s.name.clone(),
                    message,
                })?,
        ),
        None => ("Single".to_string(), SplitPlan::single(model)),
    };
    let (plan, (closed_over_tets, graded)) =
        close(plan, model).map_err(|source| PrepareError::Plan {
            at: at_splitter(),
            splitter: splitter.clone(),
            source,
        })?;
    let stepper = exec
        .install(|| spec.build(model, &plan, exec))
        .map_err(|source| PrepareError::Build {
            at: at_integrator(None),
            integrator: name.to_string(),
            source,
        })?;
    let duration = scene.file.duration.0;
    let macro_dt = stepper.macro_step();
    let steps = duration / macro_dt;
    if !(steps.is_finite() && steps <= MAX_STEPS as f64) {
        return Err(PrepareError::Steps {
            at: at_integrator(Some("dt")),
            steps,
            macro_dt,
            duration,
            max: MAX_STEPS as f64,
        });
    }
    let (checks, problems) = check_steps(&*stepper)?;
    Ok(Prepared {
        scene: scene.clone(),
        integrator: name.to_string(),
        stepper,
        splitter,
        plan,
        closed_over_tets,
        graded,
        checks,
        problems,
    })
}

/// The words of [`PrepareError::Duration`]: the duration and the macro step, the steps it
/// would take, the nearest valid durations below (at least one step) and above, printed with
/// the fewest significant digits that give their number of steps.
fn duration_message(duration: f64, macro_dt: f64, levels: bool) -> String {
    let x = duration / macro_dt;
    let (lo, hi) = (x.floor().max(1.0), x.ceil().max(2.0));
    let show = |n: f64| {
        let t = n * macro_dt;
        (1..=17)
            .map(|p| format!("{:.*e}", p - 1, t))
            .find(|s| {
                s.parse::<f64>()
                    .is_ok_and(|v| steps_to(v, macro_dt) == (n as u64, true))
            })
            .unwrap_or_else(|| format!("{t:e}"))
    };
    format!(
        "the duration {} s is not a multiple of the macro step {} s ({x:.3} steps): use {} s ({lo} step{}) or {} s ({hi} steps), or change dt{}",
        short(duration),
        short(macro_dt),
        show(lo),
        if lo == 1.0 { "" } else { "s" },
        show(hi),
        if levels { " or the ratios" } else { "" }
    )
}

/// `x` with the fewest significant digits that read back within 1e-12 of it (`3.5e-7` for
/// 7e-8 · 5 = 3.5000000000000004e-7).
fn short(x: f64) -> String {
    (1..=17)
        .map(|p| format!("{:.*e}", p - 1, x))
        .find(|s| {
            s.parse::<f64>()
                .is_ok_and(|v| (v - x).abs() <= 1e-12 * x.abs())
        })
        .unwrap_or_else(|| format!("{x:e}"))
}

/// Validate a plan, close it over tets and grade it; the facets moved by each.
fn close(
    mut plan: SplitPlan,
    model: &crate::model::Model,
) -> Result<(SplitPlan, (usize, usize)), crate::plan::PlanError> {
    plan.validate(model)?;
    let moved = plan.close(model);
    Ok((plan, moved))
}

/// Every part's check, and the steps above their bounds (one sentence each).
type Checks = (Vec<PartCheck>, Vec<String>);

/// Every part's step against its guaranteed stable step, and the steps above it; a bound
/// that cannot be used (NaN, zero, infinite) refuses the run.
fn check_steps(stepper: &dyn Stepper) -> Result<Checks, PrepareError> {
    let parts = stepper.parts();
    let mut checks = Vec::new();
    let mut problems = Vec::new();
    let uses = stepper.step_uses();
    for (k, part) in parts.iter().enumerate() {
        let g = stability::guaranteed(part.domain).map_err(|source| PrepareError::Bound {
            part: part.name.to_string(),
            level: part.level,
            source,
        })?;
        let dt_checked = uses
            .iter()
            .find(|u| u.part == k)
            .map_or(part.state.dt, |u| u.dt);
        if dt_checked > g.dt {
            problems.push(format!(
                "the step {:.4e} s on level {} (subdomain {}) exceeds its guaranteed stable step {:.4e} s (Gershgorin bound, controlled by particle {}); reduce dt, or set health: (allow_unstable: true) to run anyway",
                dt_checked, part.level, part.name, g.dt, g.particle
            ));
        }
        checks.push(PartCheck {
            name: part.name.to_string(),
            level: part.level,
            dt: part.state.dt,
            dt_checked,
            stable: g,
        });
    }
    Ok((checks, problems))
}

/// Restore the stepper of `prep` to the state the checkpoint `path` holds (written by a run
/// of the same scene: refused, naming the sections, when the scene changed as for a
/// restart); the macro step it was written after. For programs that examine a run's state
/// without running on from it (`ldpm-bench` replays the force kernels on a post-peak state).
pub fn load_checkpoint(prep: &mut Prepared, path: &Path) -> Result<u64, String> {
    restore_checkpoint(prep, path).map(|r| r.step)
}

/// What [`restore_checkpoint`] restored and read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Restored {
    /// The macro step the checkpoint was written after.
    pub step: u64,
    /// What was read of its pieces.
    pub pieces: crate::checkpoint::PieceReads,
}

/// [`load_checkpoint`], saying what was read: a rank of a distributed run whose domains keep
/// only their own chunks reads only the pieces that hold them (and, owner-computes, its DOFs),
/// and the run it then starts with [`RunOptions::restored`] reads none again.
pub fn restore_checkpoint(prep: &mut Prepared, path: &Path) -> Result<Restored, String> {
    let scene = prep.scene.clone();
    let mut rec = Recorder::new(&*prep.stepper, scene.model.ndof(), &scene.monitors, false);
    let hashes = restart::section_hashes(&scene, &*prep.stepper, &prep.plan, &rec.columns);
    let mut health = Health::new(&scene.file.health);
    restart::resume(
        path,
        &hashes,
        Some(&mut *prep.stepper),
        &mut health,
        &mut rec,
    )
    .map(|r| Restored {
        step: r.step,
        pieces: r.pieces,
    })
    .map_err(|e| format!("checkpoint {}: {e}", path.display()))
}

/// Run a prepared scene to its end or to its first failure, on `exec`'s threads.
pub fn run(prep: Prepared, opts: &RunOptions, exec: &Exec) -> Summary {
    exec.install(|| drive(prep, opts))
}

/// The summary of a prepared run before its first step: names, steps, levels.
fn start_summary(prep: &Prepared) -> Summary {
    let mut s = Summary::failed(
        &prep.scene.path.display().to_string(),
        Status::Completed,
        String::new(),
    );
    s.integrator = prep.integrator.clone();
    s.splitter = prep.splitter.clone();
    s.dt = prep
        .checks
        .iter()
        .map(|c| c.dt)
        .fold(f64::INFINITY, f64::min);
    s.macro_dt = prep.stepper.macro_step();
    for c in &prep.checks {
        s.stable_steps.insert(c.name.clone(), c.stable.dt);
    }
    s.levels = prep.levels();
    s.plan_levels = prep.plan.facet_counts();
    s.speedup_ideal = LevelSummary::speedup_ideal(&s.levels);
    s.facets_closed_over_tets = prep.closed_over_tets;
    s.facets_graded = prep.graded;
    s
}

/// Facet updates per macro step: every part's facets times its substeps.
fn facet_updates_per_step(stepper: &dyn Stepper) -> u64 {
    let h = stepper.macro_step();
    stepper
        .parts()
        .iter()
        .map(|p| p.domain.n_facets() as u64 * (h / p.state.dt).round() as u64)
        .sum()
}

/// The time loop.
fn drive(prep: Prepared, opts: &RunOptions) -> Summary {
    let mut summary = start_summary(&prep);
    if let Some(why) = prep.refusal() {
        summary.status = Status::Unstable;
        summary.message = why;
        return summary;
    }
    let n_steps = prep.n_steps();
    let mut scene = prep.scene;
    let model = &scene.model;
    let mut stepper = prep.stepper;
    let every = scene
        .file
        .output
        .history_every
        .unwrap_or_else(|| (n_steps / 1000).max(1) as usize)
        .max(1) as u64;
    let mut rec = Recorder::new(&*stepper, model.ndof(), &scene.monitors, opts.keep_history);
    let ck_every = scene.file.output.checkpoint_every;
    // The scene's hashes, when a checkpoint may be written or read.
    let may_checkpoint = opts.restart.is_some()
        || (!opts.no_files
            && (ck_every > 0 || opts.interrupt.is_some() || opts.stop_after.is_some()));
    let hashes = if may_checkpoint {
        restart::section_hashes(&scene, &*stepper, &prep.plan, &rec.columns)
    } else {
        Vec::new()
    };
    let mut health = Health::new(&scene.file.health);
    // A restart reads and checks its checkpoint before any output is touched.
    let resumed = match &opts.restart {
        Some(path) => match restart::resume(
            path,
            &hashes,
            (!opts.restored).then_some(&mut *stepper as &mut dyn Stepper),
            &mut health,
            &mut rec,
        ) {
            Ok(r) => Some(r),
            Err(e) => {
                summary.status = Status::Error;
                summary.message = format!("checkpoint {}: {e}", path.display());
                return summary;
            }
        },
        None => None,
    };
    let mut stopped: Option<(Status, String)> = None;
    let (_lock, mut snaps) = match open_outputs(
        &scene,
        opts,
        n_steps,
        &mut rec,
        &mut summary,
        resumed.as_ref(),
    ) {
        Ok(s) => s,
        Err(e) => {
            output_failed(opts, &Some((Status::Error, e.clone())));
            summary.status = Status::Error;
            summary.message = e;
            return summary;
        }
    };
    if opts.release_model_facets {
        // Nothing reads the model's facets from here on (the snapshot encoder has its own).
        if let Some(s) = Arc::get_mut(&mut scene) {
            s.model.release_facets();
        }
    }
    let model = &scene.model;
    let ck_path =
        (!opts.no_files).then(|| Path::new(&summary.out_dir).join(restart::CHECKPOINT_FILE));
    let mut progress = Progress::new(opts.progress, n_steps);
    let (t0, c0) = (Instant::now(), cpu_time());
    let macro_dt = stepper.macro_step();
    let start = resumed.as_ref().map_or(0, |r| r.step);
    summary.restarted_from_step = start;
    let (mut step, mut t) = (start, start as f64 * macro_dt);
    // Where the loop's time goes (see `profile`): the steps, the ledger and health checks,
    // snapshots and checkpoints here; the recorder times its own stages.
    let mut times = profile::TimeBreakdown::default();
    let mut in_steps = 0.0;
    // A distributed run's checkpoints are written in per-rank pieces: each rank writes the
    // state of its own particles and chunks, and nothing is gathered to rank 0 for them.
    let piece_checkpoints = opts.checkpoint_collective
        && opts.pieces.is_some()
        && stepper
            .parts()
            .iter()
            .any(|p| p.domain.exchange().is_some());
    // What an owner-computes run gathers before a row: the DOFs the monitors read.
    let row_dofs = rec.tapped_dofs(stepper.parts().len());
    if resumed.is_none() {
        io(
            rec.record(0, 0.0, &*stepper, &Totals::of(&stepper.parts()), 0.0),
            &mut stopped,
        );
        output_failed(opts, &stopped);
    }
    let checkpoint = |step: u64,
                      stepper: &dyn Stepper,
                      health: &Health,
                      rec: &Recorder,
                      snaps: &Option<Snapshots>,
                      summary: &mut Summary|
     -> Result<(), String> {
        if let Some(why) = opts.no_checkpoint {
            return Err(why.into());
        }
        // The checkpoint lists the snapshots written: every one handed to the writer must
        // be on disk first (on every rank of a distributed run: its pieces, before it joins
        // the gather that the writing rank waits for).
        let flushed = snaps.as_ref().map_or(Ok(()), |s| s.flush());
        // A distributed run's ranks each write the facet state of their own chunks (and,
        // owner-computes, the state of their own particles) to a piece ([`crate::checkpoint`],
        // "Pieces"); rank 0 the rest, and the list of pieces. A rank that fails (its snapshot
        // pieces, its checkpoint piece) still joins every collective, and every rank then
        // fails alike.
        if piece_checkpoints {
            let pc = opts
                .pieces
                .as_ref()
                .expect("a run with piece checkpoints has pieces");
            let x = stepper
                .parts()
                .iter()
                .find_map(|p| p.domain.exchange())
                .expect("a run with piece checkpoints has an exchange");
            let main = Path::new(&summary.out_dir).join(restart::CHECKPOINT_FILE);
            let piece = crate::checkpoint::PieceWriter::new(pc.rank, pc.ranks, step);
            let times = snaps.as_ref().map_or(&[][..], |s| &s.times[..]);
            let (mut w, piece) =
                restart::payload(&hashes, step, stepper, health, rec, times, Some(piece))
                    .map_err(|e| format!("checkpoint {}: {e}", main.display()))?;
            let piece = piece.expect("a piece asked for is returned").finish();
            let dir = main.with_file_name(crate::checkpoint::PIECES_DIR);
            let sum = crate::checkpoint::fnv1a(&piece.buf);
            let name = crate::checkpoint::piece_name(step, pc.rank, pc.ranks, sum);
            let written = flushed
                .and_then(|()| {
                    std::fs::create_dir_all(&dir)
                        .map_err(|e| format!("{}: cannot create: {e}", dir.display()))
                })
                .and_then(|()| {
                    let bytes = piece.file_bytes_with_checksum(sum);
                    crate::output::write_atomic(&dir.join(&name), &bytes)
                });
            // Every rank learns every piece's checksum and whether it was written (a
            // collective: the ranks agree on the outcome). The checksum's 64 bits ride as
            // two exact integers (each below 2^32), not as the bits of an f64.
            let got = x.all_gather(&[
                (sum >> 32) as f64,
                (sum & 0xffff_ffff) as f64,
                f64::from(u8::from(written.is_err())),
            ]);
            if let Err(e) = written {
                return Err(format!("checkpoint: {e}"));
            }
            let failed: Vec<usize> = (0..pc.ranks).filter(|&r| got[3 * r + 2] != 0.0).collect();
            if !failed.is_empty() {
                return Err(format!(
                    "checkpoint: rank(s) {failed:?} could not write their pieces in {}",
                    dir.display()
                ));
            }
            let Some(path) = &ck_path else {
                return Ok(());
            };
            let listed: Vec<(String, u64)> = (0..pc.ranks)
                .map(|r| {
                    let sum = ((got[3 * r] as u64) << 32) | got[3 * r + 1] as u64;
                    let name = crate::checkpoint::piece_name(step, r, pc.ranks, sum);
                    (format!("{}/{name}", crate::checkpoint::PIECES_DIR), sum)
                })
                .collect();
            restart::list_pieces(&mut w, &listed);
            crate::checkpoint::write_file(path, &w)?;
            restart::remove_old_pieces(&dir, step, &listed);
            summary.checkpoint = path.display().to_string();
            return Ok(());
        }
        flushed?;
        let Some(path) = &ck_path else {
            if opts.checkpoint_collective {
                // The rank that writes needs this rank's facet state: join the gather.
                restart::payload(&hashes, step, stepper, health, rec, &[], None)
                    .map_err(|e| format!("checkpoint: {e}"))?;
                return Ok(());
            }
            return Err("no checkpoint: the run writes no files".into());
        };
        let times = snaps.as_ref().map_or(&[][..], |s| &s.times[..]);
        let (mut w, _) = restart::payload(&hashes, step, stepper, health, rec, times, None)
            .map_err(|e| format!("checkpoint {}: {e}", path.display()))?;
        restart::list_pieces(&mut w, &[]);
        crate::checkpoint::write_file(path, &w)?;
        // The pieces of an earlier distributed checkpoint in this folder are stale now.
        restart::remove_old_pieces(
            &path.with_file_name(crate::checkpoint::PIECES_DIR),
            step,
            &[],
        );
        summary.checkpoint = path.display().to_string();
        Ok(())
    };
    // The steps whose state the history records (besides a step the run stops at).
    let scheduled = |step: u64| step.is_multiple_of(every) || step == n_steps;
    // Why the run was interrupted: the signal's name, or the requested stop.
    let mut cause: Option<String> = None;
    while stopped.is_none() && step < n_steps {
        if let Some(sig) = opts
            .interrupt
            .map(|f| f.load(Ordering::SeqCst))
            .filter(|&s| s != 0)
        {
            summary.signal = sig;
            cause = Some(signals::name(sig));
            break;
        }
        if opts.stop_after.is_some_and(|k| step >= k) {
            cause = Some("the requested stop (--stop-after, RunOptions::stop_after)".into());
            break;
        }
        // A distributed run's chunks decided to move at the last step move now, and the
        // macro steps between decisions are counted (collective).
        let left = n_steps.saturating_sub(step);
        stepper.each_domain_mut(&mut |d| d.between_macro_steps(left));
        // A step whose state is recorded computes its stored energy with its forces.
        for p in stepper.parts().iter() {
            p.domain.want_stored_energy(scheduled(step + 1));
        }
        let clock = Instant::now();
        stepper.advance(t);
        in_steps += clock.elapsed().as_secs_f64();
        step += 1;
        t = step as f64 * macro_dt;
        let clock = Instant::now();
        let tt = Totals::of(&stepper.parts());
        let (mut err, mut why) = health.check(step, t, &stepper.parts(), &tt);
        if why.is_some() {
            // The stop names a particle (the fastest, the first NaN): an owner-computes run
            // gathers the whole state first (every rank stops alike: the totals are global),
            // and the check, whose running extremes are maxima, gives the same verdict again.
            stepper.gather_state(Gather::Everywhere);
            (err, why) = health.check(step, t, &stepper.parts(), &tt);
        }
        times.ledger += clock.elapsed().as_secs_f64();
        stopped = why;
        // An owner-computes distributed run holds the current state of its own particles
        // only: the whole state is gathered before a snapshot (to every rank: each writes
        // its pieces) or a checkpoint without pieces (to rank 0, which writes it; one with
        // pieces needs nothing: each rank writes its own DOFs), the monitors' DOFs to
        // rank 0 before a row (a collective: every rank decides alike, from the same global
        // totals; the other ranks' rows and checkpoint contents are not written).
        let snapshot_due = snaps
            .as_ref()
            .is_some_and(|s| s.due(step, stopped.is_some()));
        let checkpoint_due = ck_every > 0 && (step.is_multiple_of(ck_every) || step == n_steps);
        if stopped.is_some() || snapshot_due {
            stepper.gather_state(Gather::Everywhere);
        } else if checkpoint_due && !piece_checkpoints {
            stepper.gather_state(Gather::ToRoot);
        } else if scheduled(step) {
            stepper.gather_state(Gather::Rows(&row_dofs));
        }
        // A state with a NaN is not recorded: the outputs end at the last finite state.
        let finite = !matches!(stopped, Some((Status::Nan, _)));
        if finite && (scheduled(step) || stopped.is_some()) {
            io(rec.record(step, t, &*stepper, &tt, err), &mut stopped);
        }
        // A failed write of the snapshot writer ends the run (one atomic load per step).
        // Read once: the writer thread may fail at any moment, and every rank of a distributed
        // run must decide alike whether it writes the snapshot below (a collective).
        let writer_failed = snaps.as_ref().and_then(Snapshots::error);
        if let Some(e) = writer_failed.clone() {
            stopped.get_or_insert((Status::Error, e));
        }
        // An output error of this process alone (the history row, the writer) reaches the hook
        // now: on a distributed run's rank the hook ends the job, before the snapshot below
        // could start a collective the other ranks are not making (moved chunks' state).
        output_failed(opts, &stopped);
        if let Some(s) = snaps
            .as_mut()
            .filter(|s| finite && writer_failed.is_none() && s.due(step, stopped.is_some()))
        {
            let clock = Instant::now();
            io(
                s.write(model, &stepper.parts(), t, &mut summary.files),
                &mut stopped,
            );
            times.snapshots += clock.elapsed().as_secs_f64();
        }
        // Every `checkpoint_every` steps, and at the end of a completed run.
        if ck_every > 0 && stopped.is_none() && (step.is_multiple_of(ck_every) || step == n_steps) {
            let clock = Instant::now();
            let r = checkpoint(step, &*stepper, &health, &rec, &snaps, &mut summary);
            io(r, &mut stopped);
            times.checkpoints += clock.elapsed().as_secs_f64();
        }
        // In the loop, `error` is an output's failure (the health checks have statuses of
        // their own).
        output_failed(opts, &stopped);
        progress.tick(step, t);
    }
    if cause.is_none() && opts.restored && step == start {
        // A distributed restart that took no step (its checkpoint is of the run's last
        // step): each rank restored only what it advances, so its halo is not current for
        // the summary's stored energy; the whole state, as at a stop (a collective every
        // rank reaches alike).
        stepper.gather_state(Gather::Everywhere);
    }
    if let Some(name) = cause {
        // The state reached, whole (the loop stopped before a step that would gather it).
        stepper.gather_state(Gather::Everywhere);
        // The checkpoint first (its row count and monitor statistics are those of the rows
        // written so far), then the row of this step if it was not recorded: the history
        // ends at the state reached, and a restart drops that row and continues as the
        // straight run does.
        let ck = checkpoint(step, &*stepper, &health, &rec, &snaps, &mut summary);
        let recorded = step.is_multiple_of(every);
        if !recorded {
            let tt = Totals::of(&stepper.parts());
            let err = health.check(step, t, &stepper.parts(), &tt).0;
            io(rec.record(step, t, &*stepper, &tt, err), &mut stopped);
        }
        let scene_path = scene.path.display();
        let what = match ck {
            Ok(()) => format!(
                "checkpoint written to {c}; continue with: ldpm run {scene_path} --out {o} --restart {c}",
                c = summary.checkpoint,
                o = summary.out_dir
            ),
            Err(e) => format!("no checkpoint: {e}"),
        };
        stopped = Some(match stopped {
            Some((st, m)) => (st, format!("interrupted by {name} after step {step}; {m}")),
            None => (
                Status::Interrupted,
                format!(
                    "interrupted by {name} after step {step} of {n_steps} (t = {t:.6e} s): outputs flushed, {what}"
                ),
            ),
        });
    }
    // Every snapshot handed to the writer is written before the run ends (completed,
    // interrupted or failed); a failed write fails the run, naming the file.
    if let Some(s) = snaps.as_mut() {
        let clock = Instant::now();
        if let Err(e) = s.finish() {
            stopped = Some(match stopped {
                Some((Status::Error, m)) if m == e => (Status::Error, m),
                Some((_, m)) => (Status::Error, format!("{e}; {m}")),
                None => (Status::Error, e),
            });
            output_failed(opts, &stopped);
        }
        times.snapshots += clock.elapsed().as_secs_f64();
    }
    progress.finish();
    summary.wall_s = t0.elapsed().as_secs_f64();
    let [ledger, monitors, history] = rec.seconds;
    times.ledger += ledger;
    times.monitors = monitors;
    times.history = history;
    let forces = stepper
        .parts()
        .iter()
        .map(|p| (p.name.to_string(), p.domain.force_stats.seconds))
        .collect();
    let stages = stepper
        .stage_seconds()
        .into_iter()
        .map(|(n, s)| (n.to_string(), s))
        .collect();
    times.finish(in_steps, forces, stages, summary.wall_s);
    summary.time_breakdown = times;
    summary.cpu_s = cpu_time() - c0;
    summary.energy_error_max = health.err_max;
    finish_summary(
        &mut summary,
        &*stepper,
        &scene,
        &mut rec,
        opts,
        step - start,
        step,
        t,
        stopped,
    );
    summary
}

/// The output stages of a run: the folder's lock (taken before anything is written), the
/// history file and the snapshot series; a restart (`resumed`) continues both.
fn open_outputs(
    scene: &Scene,
    opts: &RunOptions,
    n_steps: u64,
    rec: &mut Recorder,
    summary: &mut Summary,
    resumed: Option<&restart::Resume>,
) -> Result<(Option<lock::OutputLock>, Option<Snapshots>), String> {
    let out = &scene.file.output;
    let dir = opts.out_dir.clone().unwrap_or_else(|| scene.output_dir());
    summary.out_dir = dir.display().to_string();
    if opts.no_files {
        // A distributed run's rank without files still writes its snapshot pieces.
        let Some(pieces) = opts.pieces.clone().filter(|_| out.snapshots > 0) else {
            return Ok((None, None));
        };
        std::fs::create_dir_all(&dir)
            .map_err(|e| format!("{}: cannot create output folder: {e}", dir.display()))?;
        let times = resumed.map_or(&[][..], |r| &r.snapshot_times[..]);
        let mut files = Vec::new();
        let s = Snapshots::resume(
            &dir,
            &scene.model,
            out.snapshots,
            n_steps,
            times,
            &mut files,
            opts.inline_snapshots,
            Some(pieces),
        )?;
        return Ok((None, Some(s)));
    }
    std::fs::create_dir_all(&dir)
        .map_err(|e| format!("{}: cannot create output folder: {e}", dir.display()))?;
    let (lock, note) = lock::OutputLock::acquire(&dir)?;
    summary.notes.extend(note);
    if out.history {
        let path = dir.join("history.csv");
        rec.csv = Some(match resumed {
            Some(r) => CsvWriter::resume(&path, &rec.columns, r.rows)?,
            None => CsvWriter::create(&path, &rec.columns)?,
        });
        summary.files.push(path.display().to_string());
        // What the columns are (units, monitors' sets), for `ldpm plot`.
        let meta = dir.join("history.json");
        crate::output::write_atomic(&meta, columns::history_json(scene, &rec.columns).as_bytes())?;
        summary.files.push(meta.display().to_string());
    }
    // Snapshot files of an earlier run in this folder would mix with this run's: removed (a
    // restart keeps the ones its checkpoint lists).
    let kept = resumed.map_or(0, |r| r.snapshot_times.len());
    summary.notes.extend(snapshots::remove_stale(&dir, kept)?);
    let snaps = if out.snapshots == 0 {
        None
    } else {
        Some(match resumed {
            Some(r) => Snapshots::resume(
                &dir,
                &scene.model,
                out.snapshots,
                n_steps,
                &r.snapshot_times,
                &mut summary.files,
                opts.inline_snapshots,
                opts.pieces.clone(),
            )?,
            None => Snapshots::new(
                &dir,
                &scene.model,
                out.snapshots,
                n_steps,
                opts.inline_snapshots,
                opts.pieces.clone(),
            )?,
        })
    };
    Ok((Some(lock), snaps))
}

/// Tell [`RunOptions::on_output_error`] about a failed output (`stopped` with status
/// `error`), if the caller asked.
fn output_failed(opts: &RunOptions, stopped: &Option<(Status, String)>) {
    if let (Some(hook), Some((Status::Error, m))) = (opts.on_output_error, stopped) {
        hook(m);
    }
}

/// An output error stops the run.
fn io(r: Result<(), String>, stopped: &mut Option<(Status, String)>) {
    if let Err(e) = r {
        *stopped = Some((Status::Error, e));
    }
}

/// The end of the summary: times, counts, energies, monitors, diagnostics, status.
#[allow(clippy::too_many_arguments)]
fn finish_summary(
    summary: &mut Summary,
    stepper: &dyn Stepper,
    scene: &Scene,
    rec: &mut Recorder,
    opts: &RunOptions,
    taken: u64,
    step: u64,
    t: f64,
    stopped: Option<(Status, String)>,
) {
    if let Some(f) = opts.at_loop_end {
        f();
    }
    summary.steps = step;
    summary.t_end = t;
    summary.facet_updates = facet_updates_per_step(stepper) * taken;
    summary.facet_updates_per_s = summary.facet_updates as f64 / summary.wall_s.max(1e-12);
    let parts = stepper.parts();
    let tt = Totals::of(&parts);
    let es = health::stored(&parts);
    summary.energies = Energies {
        kinetic: tt.kinetic,
        internal_work: tt.w_int,
        stored: es,
        dissipated: tt.w_int - es,
        external_work: tt.w_ext,
        damping_work: tt.w_damp,
        interface_work: tt.w_iface,
    };
    for (name, v) in stepper.report() {
        summary.diagnostics.insert(name.to_string(), v);
    }
    if opts.keep_history {
        let (u, _, _) = global_fields(&scene.model, &parts);
        summary.final_displacement = u.iter().flat_map(|x| x.to_array()).collect();
        summary.history = rec.kept.take();
    }
    for (name, s) in rec.monitor_stats() {
        summary.monitors.insert(name.clone(), s);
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
}
