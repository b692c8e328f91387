//! Distributed runs (feature `mpi`, issue 14): `mpirun --oversubscribe -np N` of the built
//! `ldpm` binary. Run with `cargo test --release --features mpi --test mpi_runs` (needs Open
//! MPI's `mpirun`; `.ci/run` installs it).
//!
//! * The dog-bone (shortened: CD 200 steps, GC 100 coarse steps) and a cracking notched prism
//!   (CD and GC, the ligament cracks: dissipated energy > 0): history.csv on 1, 2 and 3 ranks is
//!   byte-identical to the single-process run's; so is the bimaterial bar with PrakashHjelmstad,
//!   and a struck Polymer prism (a law with a volumetric stress), CD and GC, and the prism
//!   squeezed between friction platens (CD). Central difference, Gravouil–Combescure and
//!   Prakash–Hjelmstad run owner-computes (each rank advances its own particles and exchanges
//!   its halo): rank 0 says so.
//! * Checkpoints (`output.checkpoint_every`, `--stop-after`) of 2 and 3 ranks are a main file
//!   and one piece per rank; merged on one process (a restart stopped at once) they are the
//!   single-process file byte for byte; a restart on 2 and 3 ranks, or on one process from a
//!   3-rank checkpoint, gives the straight run's history.csv (the prisms CD, GC and PH, the
//!   prism between friction platens, Polymer GC); a missing or foreign piece is refused.
//! * A SIGTERM to one rank stops every rank at the same step boundary (status `interrupted`,
//!   the history kept and ending at that step, a checkpoint written); a SIGKILL of one rank ends the job (mpirun's
//!   message) and the history rows written so far are kept.
//! * Snapshots on 2 and 3 ranks: per-rank pieces and a `.pvtu` per snapshot, whose union is
//!   the single-process snapshot bit for bit (read back with meshio).
//! * A bad scene is refused on every rank with the single-process message, once.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const LDPM: &str = env!("CARGO_BIN_EXE_ldpm");

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/mpi")
        .join(name)
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("mpi_runs")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `mpirun --oversubscribe -np N ldpm ARGS` (root allowed: CI runs as root).
fn mpirun(np: usize, args: &[&str]) -> Command {
    let mut c = Command::new("mpirun");
    c.args(["--oversubscribe", "-np", &np.to_string(), LDPM])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .stdin(Stdio::null());
    c
}

/// A scene edit: a checkpoint every 250 macro steps.
const CHECKPOINT_EVERY_250: (&str, &str) =
    ("history_every:", "checkpoint_every: 250, history_every:");
/// A scene edit: three snapshots.
const SNAPSHOTS_3: (&str, &str) = ("history_every: 10", "history_every: 10, snapshots: 3");

/// The scene `data(name)` with each `(from, to)` of `edits` made (each `from` must be in it),
/// written to `path`; returns `path`.
fn variant(name: &str, edits: &[(&str, &str)], path: PathBuf) -> PathBuf {
    let mut text = std::fs::read_to_string(data(name)).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{name} has no {from:?}");
        text = text.replace(from, to);
    }
    std::fs::write(&path, text).unwrap();
    path
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The history of `scene` run by one plain process, then on 1, 2, 3 ranks: all the same bytes.
fn identical_on_1_2_3_ranks(scene: &str) -> String {
    let dir = scratch(scene);
    let path = data(scene);
    let scene_arg = path.to_str().unwrap();
    let single = dir.join("single");
    let o = Command::new(LDPM)
        .args(["run", scene_arg, "--out", single.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let reference = std::fs::read_to_string(single.join("history.csv")).unwrap();
    assert!(reference.lines().count() > 10, "{reference}");
    for np in [1, 2, 3] {
        let out = dir.join(format!("np{np}"));
        let o = mpirun(np, &["run", scene_arg, "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "np {np}: {}", text(&o));
        let stderr = String::from_utf8_lossy(&o.stderr);
        if np > 1 {
            assert!(
                stderr.contains(&format!("distributed: {np} ranks")),
                "np {np}: {stderr}"
            );
            let (kept, all) = facets_kept(&stderr);
            // Rank 0 holds the facets of its own chunks only: its share of the facet work
            // per coarse step, which for central difference (one evaluation per step) is
            // its facets.
            assert!(0 < kept && kept < all, "np {np}: {stderr}");
            if scene.contains("-cd") {
                assert_eq!(kept, facet_work(&stderr)[0], "np {np}: {stderr}");
            }
            // Every integrator advances each particle on its owner.
            let path = "distributed: owner-computes: each rank advances the particles it owns and exchanges its halo";
            assert!(stderr.contains(path), "np {np}: {stderr}");
            assert!(
                stderr.contains("distributed: rank 0 resident memory at the end of the time loop"),
                "np {np}: {stderr}"
            );
        }
        // One summary, from rank 0.
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert_eq!(stdout.matches("status: Completed").count(), 1, "{stdout}");
        let h = std::fs::read_to_string(out.join("history.csv")).unwrap();
        assert!(
            h == reference,
            "np {np}: history.csv differs from one process"
        );
    }
    reference
}

/// From a distributed run's report: the facets rank 0 keeps and the facets of the model.
fn facets_kept(stderr: &str) -> (u64, u64) {
    let key = "distributed: rank 0 keeps the facets of its chunks: ";
    let at = stderr.find(key).expect("the report of the facets kept") + key.len();
    let words: Vec<&str> = stderr[at..].split_whitespace().take(3).collect();
    assert_eq!(words[1], "of", "{stderr}");
    (words[0].parse().unwrap(), words[2].parse().unwrap())
}

/// From a distributed run's report: every rank's facet work per coarse step.
fn facet_work(stderr: &str) -> Vec<u64> {
    let key = "facet work per coarse step [";
    let at = stderr.find(key).expect("the partition's report") + key.len();
    let end = at + stderr[at..].find(']').unwrap();
    stderr[at..end]
        .split(", ")
        .map(|w| w.parse().unwrap())
        .collect()
}

/// The last value of column `name` of a history.
fn last(history: &str, name: &str) -> f64 {
    let mut lines = history.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = head.iter().position(|h| *h == name).unwrap();
    lines
        .last()
        .unwrap()
        .split(',')
        .nth(col)
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn dogbone_central_difference_identical_on_1_2_3_ranks() {
    identical_on_1_2_3_ranks("dogbone-cd.ron");
}

#[test]
fn dogbone_gravouil_combescure_identical_on_1_2_3_ranks() {
    identical_on_1_2_3_ranks("dogbone-gc.ron");
}

#[test]
fn bimaterial_bar_prakash_hjelmstad_identical_on_1_2_3_ranks() {
    identical_on_1_2_3_ranks("bimaterial-ph.ron");
}

#[test]
fn prism_between_friction_platens_central_difference_identical_on_1_2_3_ranks() {
    let h = identical_on_1_2_3_ranks("prism-platens-cd.ron");
    // Squeezed: the top reaction pushes back (compression), and the facets crack.
    assert!(last(&h, "F_top") < -1e4, "{h}");
    assert!(last(&h, "dissipated") > 0.1, "{h}");
}

/// `LDPM_DIST_REPLICATED=1` (read on rank 0): central difference on the replicated path, every
/// rank advancing every particle, with the single-process history too.
#[test]
fn central_difference_on_the_replicated_path_when_asked() {
    let dir = scratch("replicated");
    let path = data("prism-crack-cd.ron");
    let scene = path.to_str().unwrap();
    let single = dir.join("single");
    self::single(&["run", scene, "--out", single.to_str().unwrap()], 0);
    let out = dir.join("np2");
    let o = mpirun(2, &["run", scene, "--out", out.to_str().unwrap()])
        .env("LDPM_DIST_REPLICATED", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("distributed: every rank advances every particle (LDPM_DIST_REPLICATED=1)"),
        "{stderr}"
    );
    let read = |d: &Path| std::fs::read_to_string(d.join("history.csv")).unwrap();
    assert!(
        read(&single) == read(&out),
        "history.csv differs from one process"
    );
}

#[test]
fn cracking_prism_central_difference_identical_on_1_2_3_ranks() {
    let h = identical_on_1_2_3_ranks("prism-crack-cd.ron");
    // It cracks: energy dissipated by the facets, above G_t A of the ligament (6.79e-3 J).
    assert!(last(&h, "dissipated") > 6.79e-3, "{h}");
}

#[test]
fn cracking_prism_gravouil_combescure_identical_on_1_2_3_ranks() {
    let h = identical_on_1_2_3_ranks("prism-crack-gc.ron");
    assert!(last(&h, "dissipated") > 6.79e-3, "{h}");
}

/// PrakashHjelmstad on the cracking prism: its chord iterations roll back and redo the
/// material history of cracking facets, on the rank that owns them.
#[test]
fn cracking_prism_prakash_hjelmstad_identical_on_1_2_3_ranks() {
    let h = identical_on_1_2_3_ranks("prism-crack-ph.ron");
    assert!(last(&h, "dissipated") > 6.79e-3, "{h}");
}

/// Polymer (a law with a volumetric stress): its tet forces need the A ℓ t_V of every facet,
/// which the ranks exchange with the slot forces; the Elastic caps' chunks send none.
#[test]
fn polymer_prism_central_difference_identical_on_1_2_3_ranks() {
    let h = identical_on_1_2_3_ranks("polymer-cd.ron");
    // Struck hard enough that the Polymer facets yield: energy is dissipated.
    assert!(last(&h, "dissipated") > 0.0, "{h}");
}

#[test]
fn polymer_prism_gravouil_combescure_identical_on_1_2_3_ranks() {
    let h = identical_on_1_2_3_ranks("polymer-gc.ron");
    assert!(last(&h, "dissipated") > 0.0, "{h}");
}

/// Run `ldpm ARGS` as one plain process; assert it exits with `code`.
fn single(args: &[&str], code: i32) -> Output {
    let o = Command::new(LDPM).args(args).output().unwrap();
    assert_eq!(o.status.code(), Some(code), "{}", text(&o));
    o
}

/// `mpirun -np N ldpm ARGS`; assert it exits with `code`.
fn ranks(np: usize, args: &[&str], code: i32) -> Output {
    let o = mpirun(np, args).output().unwrap();
    assert_eq!(o.status.code(), Some(code), "np {np}: {}", text(&o));
    o
}

/// The files in a run folder's `checkpoint.pieces/`, sorted by name, with their sizes [B].
fn piece_files(folder: &Path) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = std::fs::read_dir(folder.join("checkpoint.pieces"))
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let n = e.file_name().to_string_lossy().into_owned();
            (n, e.metadata().unwrap().len())
        })
        .collect();
    v.sort();
    v
}

/// Copy a run's output folder (its files and its checkpoint's pieces, if any) to `to`.
fn copy_folder(from: &Path, to: &Path) {
    for sub in ["", "checkpoint.pieces"] {
        if !from.join(sub).is_dir() {
            continue;
        }
        std::fs::create_dir_all(to.join(sub)).unwrap();
        for e in std::fs::read_dir(from.join(sub)).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_file() {
                std::fs::copy(e.path(), to.join(sub).join(e.file_name())).unwrap();
            }
        }
    }
}

/// The pieces each rank of a restart from the 2-rank checkpoint of `step` read, from rank 0's
/// line `distributed: restart from step S: pieces read per rank [a, b, …] of the checkpoint's
/// 2 (…)`.
fn pieces_read(stderr: &str, step: u64) -> Vec<usize> {
    let head = format!("distributed: restart from step {step}: pieces read per rank [");
    let line = stderr
        .lines()
        .find(|l| l.starts_with(&head))
        .unwrap_or_else(|| panic!("no line {head:?} in {stderr}"));
    let (list, rest) = line[head.len()..].split_once(']').unwrap();
    assert!(rest.starts_with(" of the checkpoint's 2 ("), "{line}");
    list.split(", ").map(|x| x.parse().unwrap()).collect()
}

/// Checkpoints and restarts of `scene` on N ranks:
/// * with `output.checkpoint_every`, a 2-rank run ends with a main file and the two pieces of
///   its last step (those of the earlier checkpoints removed), the facet state in the pieces
///   only: the main file is smaller than one process's by at least the facet state's bytes;
/// * a run stopped after step k (`--stop-after`, status interrupted, exit 128) on 2 and on 3
///   ranks writes a checkpoint that one process, restarted from it and stopped at once (after
///   the same step k), writes again as the single-process checkpoint of step k, byte for byte;
/// * the restart of the 2-rank checkpoint on 2 and on 3 ranks, and of the 3-rank one on one
///   process, ends with the history.csv of the straight single-process run, byte for byte.
fn checkpoints_and_restarts_are_the_single_process_ones(scene: &str) {
    let dir = scratch(&format!("ck-{scene}"));
    let every = variant(scene, &[CHECKPOINT_EVERY_250], dir.join("every.ron"));
    let ck = |out: &Path| std::fs::read(out.join("checkpoint.ldpmck")).unwrap();
    let run = |np: usize, scene: &Path, out: &Path, extra: &[&str], code: i32| {
        let mut a = vec![
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        if np == 0 {
            single(&a, code)
        } else {
            ranks(np, &a, code)
        }
    };
    // The straight run, its final checkpoint; the 2-rank one.
    let straight = dir.join("straight");
    run(0, &every, &straight, &[], 0);
    let reference = std::fs::read_to_string(straight.join("history.csv")).unwrap();
    let n = last(&reference, "step") as u64;
    assert!(n > 20, "{reference}");
    let two = dir.join("every2");
    run(2, &every, &two, &[], 0);
    let last_pieces = piece_files(&two);
    assert_eq!(last_pieces.len(), 2, "{last_pieces:?}");
    for (r, (name, _)) in last_pieces.iter().enumerate() {
        assert!(
            name.starts_with(&format!("step-{n:012}.rank-{r}-of-2.")) && name.ends_with(".ldpmck"),
            "the pieces of the last checkpoint only: {last_pieces:?}"
        );
    }
    // The facet state (history, tractions) and the particles' state are in the pieces: what
    // the main file lacks, and the pieces hold besides only their headers and tables of
    // contents (8 B per chunk) and, twice, the DOFs two ranks advance (rank 0 the tail of its
    // last DOF chunk, fewer than 512 DOFs × 7 arrays × 8 B in each of at most 3 parts).
    let in_pieces: u64 = last_pieces.iter().map(|(_, b)| b).sum();
    let (whole, main) = (ck(&straight).len() as u64, ck(&two).len() as u64);
    let tails = 3 * 511 * 7 * 8;
    assert!(
        main < whole && whole - main < in_pieces && in_pieces - (whole - main) < 8192 + tails,
        "main file {main} B, one process's {whole} B, pieces {in_pieces} B"
    );
    // Stopped half-way.
    let k = (n / 2).to_string();
    let stop = ["--stop-after", k.as_str()];
    let path = data(scene);
    let half = dir.join("half1");
    let o = run(0, &path, &half, &stop, 128);
    let msg = format!(
        "interrupted by the requested stop (--stop-after, RunOptions::stop_after) after step {k}"
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains(&msg),
        "{}",
        self::text(&o)
    );
    let reference_ck = ck(&half);
    for np in [2, 3] {
        let out = dir.join(format!("half{np}"));
        let o = run(np, &path, &out, &stop, 128);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(stderr.matches(&msg).count(), 1, "np {np}: {stderr}");
        assert!(
            stderr.contains("checkpoint written to"),
            "np {np}: {stderr}"
        );
        assert_eq!(piece_files(&out).len(), np, "np {np}: one piece per rank");
        // One process restarted from it and stopped at once writes the whole state in one
        // file: the single-process checkpoint.
        let merged = dir.join(format!("merged{np}"));
        copy_folder(&out, &merged);
        let c = merged.join("checkpoint.ldpmck");
        let mut again = vec!["--restart", c.to_str().unwrap()];
        again.extend_from_slice(&stop);
        run(0, &path, &merged, &again, 128);
        assert!(
            ck(&merged) == reference_ck,
            "np {np}: the checkpoint of step {k}, merged on one process, differs from one process's"
        );
    }
    // Restarts: 3 and 2 ranks from the 2-rank checkpoint (copied: the restarted run writes its
    // own checkpoints into its folder), one process from the 3-rank one.
    copy_folder(&dir.join("half2"), &dir.join("half2-on-3"));
    for (np, folder) in [(3, "half2-on-3"), (2, "half2"), (0, "half3")] {
        let out = dir.join(folder);
        let c = out.join("checkpoint.ldpmck");
        let o = run(np, &path, &out, &["--restart", c.to_str().unwrap()], 0);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert_eq!(stdout.matches("status: Completed").count(), 1, "{stdout}");
        // Each rank reads the pieces of its share (after rebalancing, those of the chunks
        // that moved too: `a_restart_reads_the_pieces_of_its_share_once` without).
        if np > 0 {
            let read = pieces_read(&String::from_utf8_lossy(&o.stderr), k.parse().unwrap());
            assert_eq!(read.len(), np, "{read:?}");
            assert!(read.iter().all(|&r| r == 1 || r == 2), "{folder}: {read:?}");
        }
        let h = std::fs::read_to_string(out.join("history.csv")).unwrap();
        assert!(
            h == reference,
            "{folder} restarted on {np} ranks: history.csv differs from the straight run"
        );
    }
}

#[test]
fn cracking_prism_central_difference_checkpoints_and_restarts_on_n_ranks() {
    checkpoints_and_restarts_are_the_single_process_ones("prism-crack-cd.ron");
}

#[test]
fn cracking_prism_gravouil_combescure_checkpoints_and_restarts_on_n_ranks() {
    checkpoints_and_restarts_are_the_single_process_ones("prism-crack-gc.ron");
}

/// PrakashHjelmstad's checkpoint carries the interface state (Λ, the accelerator's memory) that
/// every rank holds alike, beside both sides' gathered state.
#[test]
fn cracking_prism_prakash_hjelmstad_checkpoints_and_restarts_on_n_ranks() {
    checkpoints_and_restarts_are_the_single_process_ones("prism-crack-ph.ron");
}

/// Friction platens: the contacts' forces are in f_ext, current only on the rank that
/// advances the contact's particle, so f_ext too goes to the pieces.
#[test]
fn prism_between_friction_platens_checkpoints_and_restarts_on_n_ranks() {
    checkpoints_and_restarts_are_the_single_process_ones("prism-platens-cd.ron");
}

#[test]
fn polymer_prism_gravouil_combescure_checkpoints_and_restarts_on_n_ranks() {
    checkpoints_and_restarts_are_the_single_process_ones("polymer-gc.ron");
}

/// A long run of the prism (to be stopped): the cracking prism for 20 000 steps.
fn long_prism(dir: &Path) -> PathBuf {
    variant(
        "prism-crack-cd.ron",
        &[
            ("duration: 1.8e-4,", "duration: 6e-3,"),
            ("history_every: 10", "history_every: 20"),
        ],
        dir.join("long.ron"),
    )
}

/// The ldpm processes started by `mpirun` (its children), by pid.
fn ranks_of(mpirun: u32) -> Vec<u32> {
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // "pid (comm) state ppid ..."
        let Some(close) = stat.rfind(')') else {
            continue;
        };
        let comm = &stat[stat.find('(').unwrap() + 1..close];
        let ppid: u32 = stat[close + 2..]
            .split(' ')
            .nth(1)
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        if ppid == mpirun && comm == "ldpm" {
            pids.push(pid);
        }
    }
    pids.sort_unstable();
    pids
}

/// Start the long prism on 2 ranks; wait until its history has `rows` data rows; return the
/// job, its two rank pids and the history path.
fn start_long(name: &str, rows: usize) -> (std::process::Child, Vec<u32>, PathBuf) {
    let dir = scratch(name);
    let scene = long_prism(&dir);
    let out = dir.join("out");
    let child = mpirun(
        2,
        &[
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let history = out.join("history.csv");
    let t0 = Instant::now();
    loop {
        let n = std::fs::read_to_string(&history).map_or(0, |h| h.lines().count());
        if n > rows {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "no history rows");
        std::thread::sleep(Duration::from_millis(50));
    }
    let ranks = ranks_of(child.id());
    assert_eq!(ranks.len(), 2, "two rank processes under mpirun");
    (child, ranks, history)
}

fn kill(pid: u32, sig: &str) {
    let s = Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap();
    assert!(s.success());
}

#[test]
fn sigterm_to_one_rank_stops_every_rank_at_one_step_and_keeps_the_history() {
    let (child, ranks, history) = start_long("sigterm", 5);
    // The rank that is not rank 0 (either of the two: both agree).
    kill(ranks[1], "-TERM");
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(143), "{t}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    let at = stderr
        .find("interrupted by SIGTERM after step ")
        .unwrap_or_else(|| panic!("{t}"));
    let step: u64 = stderr[at + "interrupted by SIGTERM after step ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(stderr.contains("checkpoint written to"), "{t}");
    assert!(step > 0 && step < 20_000, "{t}");
    // The history ends at the state reached: its last row is that step.
    let h = std::fs::read_to_string(&history).unwrap();
    assert_eq!(last(&h, "step") as u64, step, "{h}");
}

#[test]
fn sigkill_of_one_rank_ends_the_job_and_keeps_the_rows_written() {
    let (child, ranks, history) = start_long("sigkill", 5);
    let before = std::fs::read_to_string(&history).unwrap().lines().count();
    kill(ranks[1], "-KILL");
    let t0 = Instant::now();
    let o = child.wait_with_output().unwrap();
    assert!(t0.elapsed() < Duration::from_secs(60));
    let t = text(&o);
    assert!(!o.status.success(), "{t}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("signal 9"),
        "mpirun names the killed rank: {t}"
    );
    let h = std::fs::read_to_string(&history).unwrap();
    assert!(h.lines().count() >= before, "{h}");
    // Every kept row is whole (flushed row by row).
    let width = h.lines().next().unwrap().split(',').count();
    assert!(h.lines().all(|l| l.split(',').count() == width), "{h}");
}

/// Every array of the .vtu `files`, read by meshio (tests/tools/vtu_arrays.py: floats as
/// their bit patterns); `None` (skipped) when meshio is not available, unless
/// `LDPM_REQUIRE_VTK_READER` is set.
fn vtu_arrays(files: &[PathBuf]) -> Option<serde_json::Value> {
    let python = std::env::var("LDPM_PYTHON").unwrap_or_else(|_| "python3".into());
    let o = Command::new(&python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/tools/vtu_arrays.py"))
        .args(files)
        .output()
        .unwrap_or_else(|e| panic!("cannot start {python}: {e}"));
    if o.status.code() == Some(3) {
        assert!(
            std::env::var_os("LDPM_REQUIRE_VTK_READER").is_none(),
            "LDPM_REQUIRE_VTK_READER is set but meshio cannot be imported"
        );
        eprintln!("SKIPPED: no meshio (python3 -m pip install meshio)");
        return None;
    }
    assert!(o.status.success(), "{}", text(&o));
    Some(serde_json::from_slice(&o.stdout).unwrap())
}

/// The `file` attributes of a `.pvd` series, and their times.
fn pvd(path: &Path) -> Vec<(String, String)> {
    let t = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&t).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("DataSet"))
        .map(|n| {
            (
                n.attribute("timestep").unwrap().to_string(),
                n.attribute("file").unwrap().to_string(),
            )
        })
        .collect()
}

/// A `.pvtu`: its pieces' sources, and the names of the arrays its `data` section declares.
fn pvtu(path: &Path, data: &str) -> (Vec<String>, Vec<String>) {
    let t = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&t).unwrap();
    let root = doc.root_element();
    assert_eq!(root.attribute("type"), Some("PUnstructuredGrid"), "{t}");
    let pieces = root
        .descendants()
        .filter(|n| n.has_tag_name("Piece"))
        .map(|n| n.attribute("Source").unwrap().to_string())
        .collect();
    let section = root
        .descendants()
        .find(|n| n.has_tag_name(data))
        .unwrap_or_else(|| panic!("no {data} in {t}"));
    let arrays = section
        .children()
        .filter(|n| n.has_tag_name("PDataArray"))
        .map(|n| n.attribute("Name").unwrap().to_string())
        .collect();
    (pieces, arrays)
}

/// The rows of one snapshot file, keyed by model id: for facets (`cells`) each cell's vertex
/// coordinates and cell values, for particles each point's position and point values (the
/// `id` array names the model ids; without it the row index is the id). Also the array names.
fn rows(f: &serde_json::Value, cells: bool, id: &str) -> (Vec<(u64, String)>, Vec<String>) {
    let data = &f[if cells { "cell_data" } else { "point_data" }];
    let mut names: Vec<String> = data.as_object().unwrap().keys().cloned().collect();
    names.retain(|n| n != id);
    names.sort();
    let n = if cells {
        f["cells"].as_array().unwrap().len()
    } else {
        f["points"].as_array().unwrap().len()
    };
    let ids: Vec<u64> = match data.get(id) {
        Some(v) => v
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap())
            .collect(),
        None => (0..n as u64).collect(),
    };
    let out = (0..n)
        .map(|r| {
            let geometry = if cells {
                let ps: Vec<&serde_json::Value> = f["cells"][r]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| &f["points"][p.as_u64().unwrap() as usize])
                    .collect();
                serde_json::to_string(&ps).unwrap()
            } else {
                f["points"][r].to_string()
            };
            let values: Vec<String> = names.iter().map(|a| data[a][r].to_string()).collect();
            (ids[r], format!("{geometry} {}", values.join(" ")))
        })
        .collect();
    (out, names)
}

/// Snapshots on N ranks (parallel VTU): every rank writes a piece of each snapshot with the
/// facets of its chunks and the particles it owns, rank 0 the `.pvtu` naming every piece and
/// the `.pvd` series of the `.pvtu` files. On 2 and 3 ranks: the series has the single
/// process's times, each `.pvtu` lists exactly the pieces written (and nothing else is in the
/// folder) and declares the pieces' arrays, and the union of the pieces is the single-process
/// snapshot — every facet and particle exactly once, every value (geometry included) the
/// same bits. The prism with GC (two levels, triangles, cracking).
#[test]
fn snapshots_on_2_and_3_ranks_are_pieces_whose_union_is_the_single_process_snapshot() {
    let dir = scratch("snapshots");
    let scene = variant("prism-crack-gc.ron", &[SNAPSHOTS_3], dir.join("snaps.ron"));
    let arg = scene.to_str().unwrap();
    let one = dir.join("single");
    single(&["run", arg, "--out", one.to_str().unwrap()], 0);
    let history = std::fs::read_to_string(one.join("history.csv")).unwrap();
    for np in [2, 3] {
        let out = dir.join(format!("np{np}"));
        ranks(np, &["run", arg, "--out", out.to_str().unwrap()], 0);
        let h = std::fs::read_to_string(out.join("history.csv")).unwrap();
        assert!(h == history, "np {np}: history.csv differs");
        let Some(mut expected_files) = snapshot_pieces_are_the_single_process_rows(&one, &out, np)
        else {
            return;
        };
        let mut listed: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| !n.starts_with('.'))
            .collect();
        listed.sort();
        expected_files.sort();
        assert_eq!(
            listed, expected_files,
            "np {np}: the folder holds exactly these"
        );
    }
    // A 2-rank run stopped after step 200 (one snapshot written) and restarted on 2 ranks
    // ends with the files of the straight 2-rank run, byte for byte.
    let straight = dir.join("np2");
    let out = dir.join("restarted");
    let o = out.to_str().unwrap();
    ranks(2, &["run", arg, "--out", o, "--stop-after", "200"], 128);
    assert!(out.join("facets_0000_r1.vtu").exists());
    assert!(!out.join("facets_0001.pvtu").exists());
    let ck = out.join("checkpoint.ldpmck");
    // (A copy, restarted on one process: the series lists the earlier snapshot's .pvtu, then
    // the single process's .vtu files, and the history is the straight run's.)
    let plain = dir.join("restarted-plain");
    copy_folder(&out, &plain);
    let pc = plain.join("checkpoint.ldpmck");
    let p = plain.to_str().unwrap();
    single(
        &["run", arg, "--out", p, "--restart", pc.to_str().unwrap()],
        0,
    );
    let listed: Vec<String> = pvd(&plain.join("facets.pvd"))
        .into_iter()
        .map(|e| e.1)
        .collect();
    assert_eq!(
        listed,
        ["facets_0000.pvtu", "facets_0001.vtu", "facets_0002.vtu"],
        "the restarted series"
    );
    assert!(std::fs::read_to_string(plain.join("history.csv")).unwrap() == history);
    ranks(
        2,
        &["run", arg, "--out", o, "--restart", ck.to_str().unwrap()],
        0,
    );
    for e in std::fs::read_dir(&straight).unwrap() {
        let name = e.unwrap().file_name();
        if name.to_string_lossy().starts_with('.') {
            continue;
        }
        let a = std::fs::read(straight.join(&name)).unwrap();
        let b = std::fs::read(out.join(&name)).unwrap();
        assert!(a == b, "{name:?} differs after the restart");
    }
}

/// The snapshots of a distributed run of `np` ranks in `out` against the single process's in
/// `one`: three of each series, each a `.pvtu` naming the `np` pieces, whose rows hold every
/// facet (particle) exactly once with the single-process values (read with meshio; skipped
/// when it is missing). Returns the files the folder should hold besides its checkpoint.
fn snapshot_pieces_are_the_single_process_rows(
    one: &Path,
    out: &Path,
    np: usize,
) -> Option<Vec<String>> {
    let mut expected_files = vec![
        "facets.pvd".to_string(),
        "history.csv".into(),
        "history.json".into(),
        "particles.pvd".into(),
    ];
    for (series, cells, id, data) in [
        ("facets", true, "facet_id", "PCellData"),
        ("particles", false, "particle_id", "PPointData"),
    ] {
        let reference = pvd(&one.join(format!("{series}.pvd")));
        let series_n = pvd(&out.join(format!("{series}.pvd")));
        assert_eq!(reference.len(), 3, "{reference:?}");
        assert_eq!(series_n.len(), 3, "np {np}: {series_n:?}");
        for (k, ((t1, f1), (tn, fnn))) in reference.iter().zip(&series_n).enumerate() {
            assert_eq!(t1, tn, "np {np}: {series} {k}: time");
            assert_eq!(f1, &format!("{series}_{k:04}.vtu"));
            assert_eq!(fnn, &format!("{series}_{k:04}.pvtu"), "np {np}");
            let (pieces, declared) = pvtu(&out.join(fnn), data);
            let names: Vec<String> = (0..np)
                .map(|r| format!("{series}_{k:04}_r{r}.vtu"))
                .collect();
            assert_eq!(pieces, names, "np {np}: {fnn}");
            expected_files.push(fnn.clone());
            expected_files.extend(names.iter().cloned());
            let mut files = vec![one.join(f1)];
            files.extend(names.iter().map(|n| out.join(n)));
            let a = vtu_arrays(&files)?;
            let key = |p: &PathBuf| p.display().to_string();
            let (whole, whole_names) = rows(&a[key(&files[0])], cells, id);
            assert!(whole.len() > 100, "{series} {k}: {} rows", whole.len());
            assert!(whole_names.len() >= 4, "{series}: {whole_names:?}");
            let mut seen: Vec<Option<String>> = vec![None; whole.len()];
            for piece in &files[1..] {
                let (r, piece_names) = rows(&a[key(piece)], cells, id);
                assert_eq!(piece_names, whole_names, "np {np}: {}", key(piece));
                assert!(!r.is_empty(), "np {np}: {} is empty", key(piece));
                for (m, v) in r {
                    let slot = &mut seen[m as usize];
                    assert!(slot.is_none(), "np {np}: {series} {m} in two pieces");
                    *slot = Some(v);
                }
            }
            for (m, v) in &whole {
                let got = seen[*m as usize].as_ref();
                assert!(got.is_some(), "np {np}: {series} {m} in no piece");
                assert!(
                    got == Some(v),
                    "np {np}: {series} {m} of snapshot {k} differs"
                );
            }
            // The .pvtu declares the pieces' arrays (the single file's and the id).
            let mut declared = declared;
            declared.sort();
            let mut want = whole_names.clone();
            want.push(id.to_string());
            want.sort();
            assert_eq!(declared, want, "np {np}: {fnn}");
        }
    }
    Some(expected_files)
}

/// A checkpoint that cannot be used (here not one) is refused before the time loop on every
/// rank: the single process's reason, printed once, exit 1.
#[test]
fn a_bad_checkpoint_is_refused_on_every_rank_with_one_message() {
    let dir = scratch("bad-checkpoint");
    let bad = dir.join("bad.ldpmck");
    std::fs::write(&bad, b"not a checkpoint").unwrap();
    let path = data("prism-crack-cd.ron");
    let args = |out: &str| {
        [
            "run".to_string(),
            path.display().to_string(),
            "--out".into(),
            dir.join(out).display().to_string(),
            "--restart".into(),
            bad.display().to_string(),
        ]
    };
    let a1 = args("single");
    let a1: Vec<&str> = a1.iter().map(|s| s.as_str()).collect();
    let o = single(&a1, 1);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    let reason = stderr
        .lines()
        .find(|l| l.starts_with("status: Error — checkpoint "))
        .unwrap_or_else(|| panic!("{stderr}"))
        .to_string();
    assert!(reason.contains("bad.ldpmck"), "{reason}");
    let a2 = args("np2");
    let a2: Vec<&str> = a2.iter().map(|s| s.as_str()).collect();
    let o = ranks(2, &a2, 1);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(stderr.matches(&reason).count(), 1, "{stderr}");
    assert_eq!(stderr.matches("status: ").count(), 1, "{stderr}");
}

/// A restart reads each piece at most once per rank, and only the pieces of the rank's share:
/// from a 2-rank checkpoint (no rebalancing: the cut that wrote it), on 2 ranks each rank its
/// own piece, on 3 ranks no rank both, on one process both; the restarted histories are the
/// straight run's. A piece damaged where only one rank reads it ends the job with that rank's
/// message.
#[test]
fn a_restart_reads_the_pieces_of_its_share_once() {
    let dir = scratch("share-of-pieces");
    let scene = data("prism-crack-cd.ron");
    let scene = scene.to_str().unwrap();
    let fixed = ["--rebalance-every", "0"];
    let args = |out: &Path, extra: &[&str]| {
        let mut a = vec![
            "run".to_string(),
            scene.to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let straight = dir.join("straight");
    let a = args(&straight, &[]);
    single(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>(), 0);
    let reference = std::fs::read(straight.join("history.csv")).unwrap();
    let first = dir.join("first");
    let mut extra = vec!["--stop-after", "100"];
    extra.extend_from_slice(&fixed);
    let a = args(&first, &extra);
    ranks(2, &a.iter().map(|s| s.as_str()).collect::<Vec<_>>(), 128);
    for np in [2, 3, 1] {
        let out = dir.join(format!("on{np}"));
        copy_folder(&first, &out);
        let ck = out.join("checkpoint.ldpmck");
        let mut extra = vec!["--restart", ck.to_str().unwrap()];
        if np > 1 {
            extra.extend_from_slice(&fixed);
        }
        let a = args(&out, &extra);
        let a: Vec<&str> = a.iter().map(|s| s.as_str()).collect();
        if np == 1 {
            single(&a, 0);
        } else {
            let o = ranks(np, &a, 0);
            let read = pieces_read(&String::from_utf8_lossy(&o.stderr), 100);
            if np == 2 {
                assert_eq!(read, [1, 1]);
            } else {
                assert_eq!(read.len(), 3);
                assert!(read.iter().all(|&r| r == 1 || r == 2), "{read:?}");
                assert!(read.iter().sum::<usize>() < 6, "{read:?}");
            }
        }
        assert!(
            std::fs::read(out.join("history.csv")).unwrap() == reference,
            "restarted on {np}: history.csv differs from the straight run"
        );
    }
    // A value damaged in rank 1's piece (its header and table of contents intact): only rank 1
    // reads it, and the job ends on both ranks with rank 1's message, once, before any step.
    let damaged = dir.join("damaged");
    copy_folder(&first, &damaged);
    let (name, len) = piece_files(&damaged)
        .into_iter()
        .find(|(n, _)| n.contains(".rank-1-of-2."))
        .unwrap();
    let path = damaged.join("checkpoint.pieces").join(&name);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[len as usize / 2] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let ck = damaged.join("checkpoint.ldpmck");
    let mut extra = vec!["--restart", ck.to_str().unwrap()];
    extra.extend_from_slice(&fixed);
    let summary = dir.join("damaged.json");
    extra.extend_from_slice(&["--summary", summary.to_str().unwrap()]);
    let a = args(&damaged, &extra);
    let o = ranks(2, &a.iter().map(|s| s.as_str()).collect::<Vec<_>>(), 1);
    // Rank 0, which read its own piece, writes the summary: which rank failed.
    let json = std::fs::read_to_string(&summary).unwrap();
    assert!(json.contains("\"status\": \"error\""), "{json}");
    assert!(
        json.contains("rank(s) [1] could not restore their share of it"),
        "{json}"
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    let want = format!(
        "rank 1: status: Error — checkpoint {}: piece checkpoint.pieces/{name}: corrupted checkpoint: checksum ",
        ck.display()
    );
    assert_eq!(stderr.matches(&want).count(), 1, "{stderr}");
    assert_eq!(stderr.matches("status: ").count(), 1, "{stderr}");
    assert!(!stderr.contains("pieces read per rank"), "{stderr}");
}

/// A restart from the checkpoint of a run's last step takes no step; its summary's energies
/// are still the straight run's (each rank restored only what it advances, so the state is
/// gathered before the summary's stored energy is computed).
#[test]
fn a_restart_at_the_last_step_reports_the_straight_runs_energies() {
    let dir = scratch("restart-at-the-end");
    let scene = variant(
        "prism-crack-cd.ron",
        &[CHECKPOINT_EVERY_250],
        dir.join("every.ron"),
    );
    let scene = scene.to_str().unwrap();
    let energies = |summary: &Path| {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
        v["energies"].to_string()
    };
    let (straight, two) = (dir.join("straight"), dir.join("two"));
    let (s1, s2) = (dir.join("straight.json"), dir.join("restarted.json"));
    let out = |p: &Path| p.to_str().unwrap().to_string();
    single(
        &[
            "run",
            scene,
            "--out",
            &out(&straight),
            "--summary",
            &out(&s1),
        ],
        0,
    );
    ranks(2, &["run", scene, "--out", &out(&two)], 0);
    let ck = two.join("checkpoint.ldpmck");
    let o = ranks(
        2,
        &[
            "run",
            scene,
            "--out",
            &out(&two),
            "--restart",
            &out(&ck),
            "--summary",
            &out(&s2),
        ],
        0,
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("distributed: restart from step 600:"),
        "{}",
        text(&o)
    );
    assert_eq!(energies(&s2), energies(&s1));
}

/// A distributed checkpoint whose piece is missing, or is the piece of another checkpoint, is
/// refused with its name and the reason, on one process and (once) on 2 ranks; the previous
/// checkpoint's pieces are removed once the next main file is written.
#[test]
fn a_missing_or_foreign_piece_is_refused_with_its_name() {
    let dir = scratch("bad-pieces");
    let scene = data("prism-crack-cd.ron");
    let scene = scene.to_str().unwrap();
    let stop = |k: &str, out: &Path| {
        ranks(
            2,
            &[
                "run",
                scene,
                "--out",
                out.to_str().unwrap(),
                "--stop-after",
                k,
            ],
            128,
        );
    };
    let (a, b) = (dir.join("a"), dir.join("b"));
    stop("100", &a);
    stop("50", &b);
    // The piece of rank r at a step in a folder (its name ends with its checksum).
    let name = |folder: &Path, step: u64, r: usize| {
        let head = format!("step-{step:012}.rank-{r}-of-2.");
        let found: Vec<String> = piece_files(folder)
            .into_iter()
            .map(|(n, _)| n)
            .filter(|n| n.starts_with(&head))
            .collect();
        assert_eq!(found.len(), 1, "{head}: {found:?}");
        found[0].clone()
    };
    let restart = |folder: &Path, np: usize| {
        let out = folder.to_str().unwrap().to_string();
        let ck = folder.join("checkpoint.ldpmck");
        let args = [
            "run",
            scene,
            "--out",
            &out,
            "--restart",
            ck.to_str().unwrap(),
        ];
        let o = if np == 0 {
            single(&args, 1)
        } else {
            ranks(np, &args, 1)
        };
        (ck, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    // Missing.
    let missing = dir.join("missing");
    copy_folder(&a, &missing);
    let gone = name(&a, 100, 1);
    std::fs::remove_file(missing.join("checkpoint.pieces").join(&gone)).unwrap();
    for np in [0, 2] {
        let (ck, stderr) = restart(&missing, np);
        let want = format!(
            "status: Error — checkpoint {}: piece checkpoint.pieces/{gone}: cannot read: No such file or directory (os error 2)",
            ck.display(),
        );
        assert_eq!(stderr.matches(&want).count(), 1, "np {np}: {stderr}");
    }
    // Another checkpoint's piece under the listed name.
    let foreign = dir.join("foreign");
    copy_folder(&a, &foreign);
    std::fs::copy(
        b.join("checkpoint.pieces").join(name(&b, 50, 1)),
        foreign.join("checkpoint.pieces").join(&gone),
    )
    .unwrap();
    let (ck, stderr) = restart(&foreign, 0);
    let want = format!(
        "status: Error — checkpoint {}: piece checkpoint.pieces/{gone}: its contents' checksum is ",
        ck.display(),
    );
    assert!(stderr.contains(&want), "{stderr}");
    assert!(
        stderr.contains(": a piece of another checkpoint"),
        "{stderr}"
    );
    // A checkpoint written again at the same step (a restart stopped at once, on 3 ranks
    // here: other pieces) keeps a usable checkpoint in the folder; a later checkpoint in the
    // same folder removes the earlier pieces: run on from a's checkpoint (step 100) to step
    // 150 on 2 ranks.
    let ck = a.join("checkpoint.ldpmck");
    let (out, ck) = (a.to_str().unwrap(), ck.to_str().unwrap());
    let run_on = |np: usize, stop: &str| {
        let args = [
            "run",
            scene,
            "--out",
            out,
            "--restart",
            ck,
            "--stop-after",
            stop,
        ];
        ranks(np, &args, 128);
    };
    let listing = |folder: &Path| -> Vec<String> {
        piece_files(folder).into_iter().map(|(n, _)| n).collect()
    };
    run_on(3, "100");
    let three = listing(&a);
    assert_eq!(three.len(), 3, "{three:?}");
    assert!(
        three.iter().all(|n| n.starts_with("step-000000000100.")),
        "{three:?}"
    );
    run_on(2, "150");
    assert_eq!(listing(&a), [name(&a, 150, 0), name(&a, 150, 1)]);
}

/// `mpirun` of two programs (MPMD: `-np 1 A : -np 1 B`), one rank each, under a timeout: a
/// failure on one rank only must end the job, never hang it. Returns the output.
fn two_programs(a: &[&str], b: &[&str], timeout: Duration) -> Output {
    let mut c = mpirun(1, a);
    c.arg(":").args(["-np", "1", LDPM]).args(b);
    within(c, timeout)
}

/// The output of `c`, which must end within `timeout` (else the test fails: a hung job).
fn within(mut c: Command, timeout: Duration) -> Output {
    let mut child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > timeout {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!("the job hung for {timeout:?}: {}", text(&o));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// A scene file only rank 1 cannot read (rank 0's is good): the job ends with exit 1 and rank
/// 1's single-process text once, and rank 0's `--summary` says which rank could not load it.
#[test]
fn a_scene_unreadable_on_one_rank_only_ends_the_job_and_the_summary_names_it() {
    let dir = scratch("bad-scene-one-rank");
    let scene = data("prism-crack-cd.ron");
    let summary = dir.join("summary.json");
    let missing = dir.join("no-such-scene.ron");
    let out = dir.join("o");
    let (out, summary_s) = (out.to_str().unwrap(), summary.to_str().unwrap());
    let a = [
        "run",
        scene.to_str().unwrap(),
        "--out",
        out,
        "--summary",
        summary_s,
    ];
    let b = ["run", missing.to_str().unwrap(), "--out", out];
    let o = two_programs(&a, &b, Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        stderr.matches("rank 1: status: Error — ").count(),
        1,
        "{stderr}"
    );
    assert!(stderr.contains("cannot read scene file"), "{stderr}");
    let json = std::fs::read_to_string(&summary).unwrap();
    assert!(json.contains("\"status\": \"error\""), "{json}");
    assert!(
        json.contains(
            "rank(s) [1] could not load the scene (their messages are on standard error)"
        ),
        "{json}"
    );
}

/// A restart whose checkpoint only rank 1 cannot read (rank 0's is good): the job ends (no
/// rank waits for the other in a collective) with exit 1 and rank 1's single-process text,
/// once.
#[test]
fn a_checkpoint_bad_on_one_rank_only_ends_the_job_with_its_message() {
    let dir = scratch("bad-checkpoint-one-rank");
    let scene = data("prism-crack-cd.ron");
    let scene = scene.to_str().unwrap();
    let first = dir.join("first");
    single(
        &[
            "run",
            scene,
            "--out",
            first.to_str().unwrap(),
            "--stop-after",
            "100",
        ],
        128,
    );
    let good = first.join("checkpoint.ldpmck");
    let bad = dir.join("bad.ldpmck");
    std::fs::write(&bad, b"not a checkpoint").unwrap();
    let out = dir.join("o");
    let run = |ck: &Path| {
        [
            "run".to_string(),
            scene.to_string(),
            "--out".into(),
            out.display().to_string(),
            "--restart".into(),
            ck.display().to_string(),
        ]
    };
    let (a, b) = (run(&good), run(&bad));
    let a: Vec<&str> = a.iter().map(|s| s.as_str()).collect();
    let b: Vec<&str> = b.iter().map(|s| s.as_str()).collect();
    let o = two_programs(&a, &b, Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        stderr
            .matches("rank 1: status: Error — checkpoint ")
            .count(),
        1,
        "{stderr}"
    );
    assert!(stderr.contains("bad.ldpmck"), "{stderr}");
    assert_eq!(stderr.matches("status: ").count(), 1, "{stderr}");
}

/// A snapshot piece that only rank 1 cannot write (a folder in its place, rank 1 running in a
/// folder of its own): rank 1 reports the failed file and the job ends — under CD and under GC
/// (whose levels exchange on communicators of their own), where a rank leaving the time loop
/// alone would leave the other waiting.
#[test]
fn an_output_error_on_one_rank_only_ends_the_job_with_its_message() {
    for scene in ["prism-crack-cd.ron", "prism-crack-gc.ron"] {
        let dir = scratch(&format!("output-error-{scene}"));
        let text = std::fs::read_to_string(data(scene))
            .unwrap()
            .replace("history_every: 10", "history_every: 1000, snapshots: 3");
        assert!(text.contains("snapshots: 3"), "{scene}");
        let (wa, wb) = (dir.join("a"), dir.join("b"));
        for w in [&wa, &wb] {
            std::fs::create_dir_all(w.join("out")).unwrap();
            std::fs::write(w.join("snap.ron"), &text).unwrap();
        }
        std::fs::create_dir_all(wb.join("out/facets_0001_r1.vtu")).unwrap();
        let args = |w: &Path| {
            [
                "-wdir".to_string(),
                w.display().to_string(),
                LDPM.to_string(),
                "run".into(),
                "snap.ron".into(),
                "--out".into(),
                "out".into(),
            ]
        };
        let mut c = Command::new("mpirun");
        c.args(["--oversubscribe", "-np", "1"])
            .args(args(&wa))
            .args([":", "-np", "1"])
            .args(args(&wb))
            .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
            .stdin(Stdio::null());
        let o = within(c, Duration::from_secs(60));
        assert_ne!(o.status.code(), Some(0), "{scene}: {}", self::text(&o));
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            stderr.matches("error: rank 1: ").count(),
            1,
            "{scene}: {stderr}"
        );
        assert!(stderr.contains("facets_0001_r1.vtu"), "{scene}: {stderr}");
    }
}

/// A scene error (here a field the scene format does not know) is the same on every rank: the
/// job prints the single-process text once (`status: Error — file:line:col: …`) and exits with
/// its code, on 2 and 3 ranks alike
/// (rank 0 prints before any rank exits, so `mpirun` cannot cut it short).
#[test]
fn a_bad_scene_gives_the_single_process_message_once() {
    let dir = scratch("bad-scene");
    let p = variant(
        "prism-crack-cd.ron",
        &[("history_every: 10", "history_every: 10, snapshot_evry: 2")],
        dir.join("bad.ron"),
    );
    let args = ["run", p.to_str().unwrap(), "--out"];
    let o = Command::new(LDPM)
        .args(args)
        .arg(dir.join("single"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", self::text(&o));
    let single = String::from_utf8_lossy(&o.stderr).into_owned();
    let msg = single
        .lines()
        .find(|l| l.starts_with("status: Error"))
        .unwrap();
    assert!(msg.contains("no field `snapshot_evry`"), "{single}");
    for np in [2, 3] {
        let out = dir.join(format!("np{np}"));
        let mut a = args.to_vec();
        a.push(out.to_str().unwrap());
        let o = mpirun(np, &a).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "np {np}: {}", self::text(&o));
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(stderr.matches(msg).count(), 1, "np {np}: {stderr}");
        assert_eq!(stderr.matches("status: ").count(), 1, "np {np}: {stderr}");
    }
}

/// The line `distributed: rebalancing …` of a distributed run's rank 0.
fn rebalancing_line(stderr: &str) -> &str {
    stderr
        .lines()
        .find(|l| l.starts_with("distributed: rebalancing every"))
        .unwrap_or_else(|| panic!("no rebalancing line: {stderr}"))
}

/// The new cuts a distributed run's rank 0 reports (`distributed: rebalancing …`).
fn new_cuts(stderr: &str) -> u64 {
    let (before, _) = rebalancing_line(stderr).split_once(" new cuts").unwrap();
    before.rsplit(' ').next().unwrap().parse().unwrap()
}

/// Rebalancing moves chunks between ranks during the run (here every chunk, to the next rank,
/// every 3 macro steps: `LDPM_REBALANCE_ROTATE=1`, the migration's worst case, with the
/// history and tractions of every chunk sent each time), and the outputs stay the
/// single-process ones: history.csv on 2 and 3 ranks for GC on two levels (the cracking prism,
/// with snapshots whose pieces, those of the first partition, still hold every facet once with
/// the single-process values), PH and the Polymer prism with GC (volumetric stresses; the
/// needed tets follow the chunks); the checkpoint of a 3-rank Polymer run stopped after 40
/// steps is the single-process file byte for byte. Without the rotation, the measured-cost
/// rebalancing of a default run is covered by every other test here (`--rebalance-every 5`).
#[test]
fn chunks_moved_between_ranks_during_the_run_keep_the_single_process_outputs() {
    let dir = scratch("rebalance");
    let snaps = variant("prism-crack-gc.ron", &[SNAPSHOTS_3], dir.join("snaps.ron"));
    let rotated = |np: usize, args: &[&str], code: i32| {
        let o = mpirun(np, args)
            .env("LDPM_REBALANCE_ROTATE", "1")
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(code), "np {np}: {}", text(&o));
        let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(new_cuts(&stderr) >= 5, "np {np}: {stderr}");
        o
    };
    for (name, scene) in [
        ("gc", snaps.clone()),
        ("ph", data("prism-crack-ph.ron")),
        ("polymer", data("polymer-gc.ron")),
    ] {
        let arg = scene.to_str().unwrap();
        let one = dir.join(format!("{name}-single"));
        single(&["run", arg, "--out", one.to_str().unwrap()], 0);
        let history = std::fs::read_to_string(one.join("history.csv")).unwrap();
        for np in [2, 3] {
            let out = dir.join(format!("{name}-np{np}"));
            let o = out.to_str().unwrap();
            rotated(np, &["run", arg, "--out", o, "--rebalance-every", "3"], 0);
            let h = std::fs::read_to_string(out.join("history.csv")).unwrap();
            assert!(h == history, "{name}, np {np}: history.csv differs");
            if name == "gc" {
                snapshot_pieces_are_the_single_process_rows(&one, &out, np);
            }
        }
    }
    let arg = data("polymer-gc.ron");
    let arg = arg.to_str().unwrap();
    let ck = |out: &Path| std::fs::read(out.join("checkpoint.ldpmck")).unwrap();
    let one = dir.join("stop-single");
    single(
        &[
            "run",
            arg,
            "--out",
            one.to_str().unwrap(),
            "--stop-after",
            "40",
        ],
        128,
    );
    let three = dir.join("stop-np3");
    let args = [
        "run",
        arg,
        "--out",
        three.to_str().unwrap(),
        "--stop-after",
        "40",
        "--rebalance-every",
        "3",
    ];
    rotated(3, &args, 128);
    // Its pieces, written by the chunks' owners after the moves, merged on one process (a
    // restart stopped at once): the single-process file.
    let merged = dir.join("stop-np3-merged");
    copy_folder(&three, &merged);
    let c = merged.join("checkpoint.ldpmck");
    let out = merged.to_str().unwrap();
    let again = [
        "run",
        arg,
        "--out",
        out,
        "--restart",
        c.to_str().unwrap(),
        "--stop-after",
        "40",
    ];
    single(&again, 128);
    assert!(
        ck(&one) == ck(&merged),
        "the checkpoint after chunks moved differs from one process's"
    );
}

/// The largest measured imbalance [%] a distributed run's rank 0 reports.
fn max_imbalance(stderr: &str) -> f64 {
    let (_, after) = rebalancing_line(stderr).split_once("at most ").unwrap();
    after.trim_end_matches(" %").parse().unwrap()
}

/// A cut taken by the measured times themselves (no rotation): the Polymer prism with its
/// lower half Elastic (a cheaper law per facet; the partition balances facets, so the rank with
/// more Polymer has more work) on 2 ranks, deciding every 2 macro steps: rank 0 reports a
/// measured imbalance above 20 % and at least one new cut, and history.csv is the
/// single-process file; `LDPM_REBALANCE_TRACE=1` prints each decision's times, whose largest
/// imbalance is the one reported.
#[test]
fn a_measured_imbalance_between_two_laws_is_cut_away_with_the_single_process_history() {
    let dir = scratch("measured-cut");
    let scene = variant(
        "polymer-cd.ron",
        &[("max: (1, 1, 0.006)", "max: (1, 1, 0.04)")],
        dir.join("half-elastic.ron"),
    );
    let arg = scene.to_str().unwrap();
    let one = dir.join("single");
    single(&["run", arg, "--out", one.to_str().unwrap()], 0);
    let out = dir.join("np2");
    let o = out.to_str().unwrap();
    // LDPM_REBALANCE_TRACE=1: rank 0's line per decision, per rank and per tenth of the
    // chunks; the largest imbalance of its per-rank times is the one rank 0 reports.
    let run = mpirun(2, &["run", arg, "--out", o, "--rebalance-every", "2"])
        .env("LDPM_REBALANCE_TRACE", "1")
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(max_imbalance(&stderr) > 20.0, "{stderr}");
    assert!(new_cuts(&stderr) >= 1, "{stderr}");
    let head = "rebalance: chunk time since the last decision per rank [";
    let mut traced = 0.0f64;
    let mut lines = 0;
    for line in stderr.lines().filter(|l| l.starts_with(head)) {
        let list = |s: &str| -> Vec<f64> { s.split(", ").map(|x| x.parse().unwrap()).collect() };
        let (ranks_ms, rest) = line[head.len()..]
            .split_once("] ms, per tenth of the chunks along the Morton order [")
            .unwrap();
        let (per_rank, tenths) = (list(ranks_ms), list(rest.strip_suffix("] ms").unwrap()));
        assert_eq!((per_rank.len(), tenths.len()), (2, 10), "{line}");
        let total: f64 = per_rank.iter().sum();
        assert!((tenths.iter().sum::<f64>() - total).abs() < 0.02, "{line}");
        traced = traced.max(100.0 * (per_rank[0].max(per_rank[1]) * 2.0 / total - 1.0));
        lines += 1;
    }
    assert!(lines >= 2, "{stderr}");
    assert!(
        (traced - max_imbalance(&stderr)).abs() < 0.5,
        "traced {traced} %: {stderr}"
    );
    let h = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(
        h == std::fs::read_to_string(one.join("history.csv")).unwrap(),
        "history.csv differs from one process after measured cuts"
    );
}
