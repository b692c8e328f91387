//! Prepare and run scenes in memory: no files written, the history kept.

use ldpm_engine::exec::Exec;
use ldpm_engine::run::{self, History, Prepared, RunOptions, Summary};
use ldpm_engine::scenario::Scene;

/// Prepare a scene on the current pool; panics with the status and message on failure.
#[track_caller]
pub fn prepare(scene: Scene) -> Prepared {
    run::prepare(scene, &Exec::Current).unwrap_or_else(|e| panic!("{:?}: {e}", e.status()))
}

/// The options of an in-memory run: no files, history and final displacement kept.
pub fn in_memory() -> RunOptions {
    RunOptions {
        no_files: true,
        keep_history: true,
        ..Default::default()
    }
}

/// Run a prepared scene with no files on `exec`, keeping the history
/// ([`Summary::history`]) and the final displacement.
pub fn run_kept_on(prep: Prepared, exec: &Exec) -> Summary {
    run::run(prep, &in_memory(), exec)
}

/// Run a prepared scene with no files on the current pool, keeping the history.
pub fn run_kept(prep: Prepared) -> Summary {
    run_kept_on(prep, &Exec::Current)
}

/// Column `name` of a kept history (panics naming the column if there is none).
#[track_caller]
pub fn column(history: &History, name: &str) -> Vec<f64> {
    let c = history.column(name).unwrap_or_else(|| {
        panic!(
            "no history column {name}; the columns are {:?}",
            history.columns
        )
    });
    history.rows.iter().map(|r| r[c]).collect()
}
