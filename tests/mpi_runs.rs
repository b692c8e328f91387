//! Distributed runs (feature `mpi`, issue 14): `mpirun --oversubscribe -np N` of the built
//! `ldpm` binary. Run with `cargo test --release --features mpi --test mpi_runs` (needs Open
//! MPI's `mpirun`; `.ci/run` installs it).
//!
//! * The dog-bone (shortened: CD 200 steps, GC 100 coarse steps) and a cracking notched prism
//!   (CD and GC, the ligament cracks: dissipated energy > 0): history.csv on 1, 2 and 3 ranks is
//!   byte-identical to the single-process run's; so is the bimaterial bar with PrakashHjelmstad,
//!   and a struck Polymer prism (a law with a volumetric stress), CD and GC.
//! * Checkpoints (`output.checkpoint_every`, `--stop-after`) of 2 and 3 ranks are the
//!   single-process file byte for byte; a restart on 2 ranks, or on one process from a 3-rank
//!   checkpoint, gives the straight run's history.csv (the prisms CD and GC, Polymer GC).
//! * A SIGTERM to one rank stops every rank at the same step boundary (status `interrupted`,
//!   the history kept and ending at that step, a checkpoint written); a SIGKILL of one rank ends the job (mpirun's
//!   message) and the history rows written so far are kept.
//! * A scene asking for what a distributed run does not write yet (snapshots) is refused on
//!   every rank with one message; so is a bad scene (the single-process message, once).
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

/// Checkpoints and restarts of `scene` on N ranks:
/// * with `output.checkpoint_every`, the checkpoint a 2-rank run writes at the end (its facet
///   state gathered from the chunks' owners) is the single-process file byte for byte;
/// * a run stopped after step k (`--stop-after`, status interrupted, exit 128) on 2 and on 3
///   ranks writes the single-process checkpoint of step k byte for byte;
/// * the restart of the 2-rank checkpoint on 2 ranks, and of the 3-rank one on one process,
///   ends with the history.csv of the straight single-process run, byte for byte.
fn checkpoints_and_restarts_are_the_single_process_ones(scene: &str) {
    let dir = scratch(&format!("ck-{scene}"));
    let every = dir.join("every.ron");
    let text = std::fs::read_to_string(data(scene))
        .unwrap()
        .replace("history_every:", "checkpoint_every: 250, history_every:");
    assert!(text.contains("checkpoint_every: 250"), "{text}");
    std::fs::write(&every, text).unwrap();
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
    assert!(
        ck(&straight) == ck(&two),
        "the 2-rank final checkpoint differs from one process's"
    );
    // Stopped half-way.
    let k = (n / 2).to_string();
    let stop = ["--stop-after", k.as_str()];
    let path = data(scene);
    let half = dir.join("half1");
    let o = run(0, &path, &half, &stop, 128);
    let msg = format!("interrupted by the requested stop (RunOptions::stop_after) after step {k}");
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
        assert!(
            ck(&out) == reference_ck,
            "np {np}: the checkpoint of step {k} differs from one process's"
        );
    }
    // Restarts: 2 ranks from the 2-rank checkpoint, one process from the 3-rank one.
    for (np, folder) in [(2, "half2"), (0, "half3")] {
        let out = dir.join(folder);
        let c = out.join("checkpoint.ldpmck");
        let o = run(np, &path, &out, &["--restart", c.to_str().unwrap()], 0);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert_eq!(stdout.matches("status: Completed").count(), 1, "{stdout}");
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

#[test]
fn polymer_prism_gravouil_combescure_checkpoints_and_restarts_on_n_ranks() {
    checkpoints_and_restarts_are_the_single_process_ones("polymer-gc.ron");
}

/// A long run of the prism (to be stopped): the cracking prism for 20 000 steps.
fn long_prism(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(data("prism-crack-cd.ron"))
        .unwrap()
        .replace("duration: 1.8e-4,", "duration: 6e-3,")
        .replace("history_every: 10", "history_every: 20");
    let p = dir.join("long.ron");
    std::fs::write(&p, text).unwrap();
    p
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

#[test]
fn snapshots_are_refused_on_every_rank_with_one_message() {
    let dir = scratch("refused");
    let text = std::fs::read_to_string(data("prism-crack-cd.ron"))
        .unwrap()
        .replace("history_every: 10", "history_every: 10, snapshots: 2");
    let p = dir.join("snaps.ron");
    std::fs::write(&p, text).unwrap();
    let o = mpirun(
        2,
        &[
            "run",
            p.to_str().unwrap(),
            "--out",
            dir.join("o").to_str().unwrap(),
        ],
    )
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", self::text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    let msg = "error: a distributed run (2 ranks) does not support output.snapshots > 0 \
               (parallel VTU is not built yet; set snapshots: 0); run it on one rank for that";
    assert_eq!(stderr.matches(msg).count(), 1, "{stderr}");
}

/// A scene error (here a field the scene format does not know) is the same on every rank: the
/// job prints the single-process text once (`status: Error — file:line:col: …`) and exits with
/// its code, on 2 and 3 ranks alike
/// (rank 0 prints before any rank exits, so `mpirun` cannot cut it short).
#[test]
fn a_bad_scene_gives_the_single_process_message_once() {
    let dir = scratch("bad-scene");
    let text = std::fs::read_to_string(data("prism-crack-cd.ron"))
        .unwrap()
        .replace("history_every: 10", "history_every: 10, snapshot_evry: 2");
    let p = dir.join("bad.ron");
    std::fs::write(&p, text).unwrap();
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
