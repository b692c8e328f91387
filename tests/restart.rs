//! Checkpoint and restart (issue 13, item 5), and the absolute energy check of the health.
//!
//! * A run stopped at macro step k (`RunOptions::stop_after`, which takes the same path as a
//!   signal: checkpoint, status `interrupted`) and restarted from its checkpoint gives a
//!   `history.csv`, `.pvd` series and last snapshot byte-identical to the straight run, and a
//!   final checkpoint (the whole state: every part's u, v, a, facet history, the integrator's
//!   own state, the ledger, the health and recorder accumulators) byte-identical too: for
//!   central difference, GC on two and on three levels and Prakash–Hjelmstad, on a
//!   DamageLattice box pulled apart that cracks before and after k.
//! * A corrupted checkpoint (a flipped byte, a truncation, another magic or version) is refused
//!   with the exact message, before any output is touched; a scene changed in a section that
//!   affects the state is refused naming the section; a reformatted, retitled scene is not.
//! * A stepper without `save`/`restore` refuses to be checkpointed.
//! * A run whose interface work keeps the ledger balanced while a part's kinetic energy blows
//!   up is stopped (energy growth, naming the part).

use ldpm_engine::checkpoint::{fnv1a, HEADER_BYTES};
use ldpm_engine::exec::Exec;
use ldpm_engine::integrator::{BuildError, IntegratorSpec, Part, Parts, State, StepUse, Stepper};
use ldpm_engine::model::{Domain, Model};
use ldpm_engine::plan::SplitPlan;
use ldpm_engine::run::restart::CHECKPOINT_FILE;
use ldpm_engine::run::{RunOptions, Status, Summary};
use ldpm_test_support::RegistryBuilder;
use std::path::{Path, PathBuf};

/// A DamageLattice box (20 x 20 x 40 mm) held at the bottom and pulled at the top at 2 m/s:
/// facets crack from the first steps on and keep cracking.
fn scene_text(integrator: &str, splitter: &str, duration: f64) -> String {
    format!(
        r#"(
    mesh: Ldpm(shape: Box(size: (0.02, 0.02, 0.04)), d_min: 0.004, d_max: 0.007, seed: 3),
    materials: [(law: DamageLattice(sigma_t: 1e6))],
    sets: {{
        "bottom": Box(min: (-1, -1, -1), max: (1, 1, 0.0005)),
        "top": Box(min: (-1, -1, 0.0395), max: (1, 1, 1)),
    }},
    boundary: [
        Fixed(set: "bottom", dofs: [X, Y, Z, RX, RY, RZ]),
        Velocity(set: "top", dof: Z, value: 2.0, ramp: 0),
    ],
    integrator: {integrator},
    {splitter}
    duration: {duration:e},
    monitors: [
        Reaction(name: "F_bottom", set: "bottom", dof: Z),
        Displacement(name: "u_top", set: "top", dof: Z),
    ],
    output: (history_every: 4, snapshots: 3, checkpoint_every: 1000),
)"#
    )
}

const REGION: &str = "splitter: Region(shape: Box(min: (-1, -1, 0.025), max: (1, 1, 1))),";
const ZONES: &str = "splitter: Zones(zones: [Box(min: (-1, -1, 0.03), max: (1, 1, 1)), Box(min: (-1, -1, 0.015), max: (1, 1, 1))]),";

/// A fresh folder for one test.
fn folder(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("restart")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run the scene file `scene` into `out` with `restart` / `stop_after`.
fn run(scene: &Path, out: &Path, restart: Option<&Path>, stop_after: Option<u64>) -> Summary {
    let reg = ldpm::registry().unwrap();
    let opts = RunOptions {
        out_dir: Some(out.to_path_buf()),
        restart: restart.map(Path::to_path_buf),
        stop_after,
        ..Default::default()
    };
    ldpm::run_file(scene, &reg, &opts, &Exec::Current)
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Column `name` of a history.csv.
fn csv_column(path: &Path, name: &str) -> Vec<f64> {
    let text = String::from_utf8(read(path)).unwrap();
    let mut lines = text.lines();
    let k = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == name)
        .unwrap();
    lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
}

/// The straight run and the run stopped at `k` then restarted give the same bytes.
fn restart_is_bit_for_bit(name: &str, integrator: &str, splitter: &str, duration: f64, k: u64) {
    let dir = folder(name);
    let scene = dir.join("scene.ron");
    std::fs::write(&scene, scene_text(integrator, splitter, duration)).unwrap();
    let (a, b) = (dir.join("straight"), dir.join("restarted"));
    let straight = run(&scene, &a, None, None);
    assert_eq!(straight.status, Status::Completed, "{}", straight.message);
    let n = straight.steps;
    assert!(k < n && !k.is_multiple_of(4), "k = {k} of {n} steps");

    let stopped = run(&scene, &b, None, Some(k));
    assert_eq!(stopped.status, Status::Interrupted, "{}", stopped.message);
    assert_eq!(stopped.steps, k);
    let ck = b.join(CHECKPOINT_FILE);
    assert_eq!(stopped.checkpoint, ck.display().to_string());
    assert!(
        stopped.message.starts_with(&format!(
            "interrupted by the requested stop (--stop-after, RunOptions::stop_after) after step {k} of {n}"
        )),
        "{}",
        stopped.message
    );
    // The interrupted history ends with the row of step k (not a multiple of history_every).
    let steps = csv_column(&b.join("history.csv"), "step");
    assert_eq!(*steps.last().unwrap(), k as f64);
    let d_k = *csv_column(&b.join("history.csv"), "dissipated")
        .last()
        .unwrap();

    let resumed = run(&scene, &b, Some(&ck), None);
    assert_eq!(resumed.status, Status::Completed, "{}", resumed.message);
    assert_eq!(resumed.restarted_from_step, k);
    assert_eq!(resumed.steps, n);
    for f in [
        "history.csv",
        CHECKPOINT_FILE,
        "particles.pvd",
        "facets.pvd",
        "particles_0002.vtu",
        "facets_0002.vtu",
    ] {
        assert!(
            read(&a.join(f)) == read(&b.join(f)),
            "{name}: {f} differs between the straight and the restarted run"
        );
    }
    assert_eq!(
        format!("{:?}", straight.energies),
        format!("{:?}", resumed.energies)
    );
    assert_eq!(
        format!("{:?}", straight.monitors),
        format!("{:?}", resumed.monitors)
    );
    // Damage in progress: facets dissipated energy before k and kept cracking after it.
    let d_end = *csv_column(&a.join("history.csv"), "dissipated")
        .last()
        .unwrap();
    assert!(
        d_k > 0.0 && d_end > 1.2 * d_k,
        "dissipated {d_k} at step {k}, {d_end} at the end"
    );
}

#[test]
fn central_difference_restarts_bit_for_bit_while_cracking() {
    restart_is_bit_for_bit("cd", "CentralDifference(dt: 5e-8)", "", 3e-6, 23);
}

#[test]
fn gc_two_levels_restarts_bit_for_bit_while_cracking() {
    restart_is_bit_for_bit(
        "gc2",
        "GravouilCombescure(dt: 5e-8, ratio: 2)",
        REGION,
        3e-6,
        11,
    );
}

#[test]
fn gc_three_levels_restarts_bit_for_bit_while_cracking() {
    restart_is_bit_for_bit(
        "gc3",
        "GravouilCombescure(dt: 5e-8, ratios: [2, 2])",
        ZONES,
        4e-6,
        7,
    );
}

#[test]
fn prakash_hjelmstad_restarts_bit_for_bit_while_cracking() {
    restart_is_bit_for_bit(
        "ph",
        "PrakashHjelmstad(dt: 5e-8, ratio: 2)",
        REGION,
        3e-6,
        11,
    );
}

/// A CD scene stopped at step 9: (folder, scene file, checkpoint, the history's bytes).
fn stopped_cd(name: &str) -> (PathBuf, PathBuf, PathBuf, Vec<u8>) {
    let dir = folder(name);
    let scene = dir.join("scene.ron");
    std::fs::write(&scene, scene_text("CentralDifference(dt: 5e-8)", "", 1e-6)).unwrap();
    let out = dir.join("out");
    let s = run(&scene, &out, None, Some(9));
    assert_eq!(s.status, Status::Interrupted, "{}", s.message);
    let history = read(&out.join("history.csv"));
    (out.clone(), scene, out.join(CHECKPOINT_FILE), history)
}

#[test]
fn a_corrupted_checkpoint_is_refused_before_any_output_is_touched() {
    let (out, scene, ck, history) = stopped_cd("corrupt");
    let good = read(&ck);
    let p = ck.display();
    let refuse = |bytes: &[u8], expected: String| {
        std::fs::write(&ck, bytes).unwrap();
        let s = run(&scene, &out, Some(&ck), None);
        assert_eq!(s.status, Status::Error);
        assert_eq!(s.message, expected);
        assert!(read(&out.join("history.csv")) == history, "history touched");
    };
    // A flipped byte in the payload.
    let mut flipped = good.clone();
    flipped[HEADER_BYTES + 1000] ^= 0x10;
    let stored = u64::from_le_bytes(good[20..28].try_into().unwrap());
    let computed = fnv1a(&flipped[HEADER_BYTES..]);
    refuse(
        &flipped,
        format!("checkpoint {p}: corrupted checkpoint: checksum {computed:016x} of the contents, {stored:016x} stored"),
    );
    // Truncated (a copy cut short, a full disk).
    let n = good.len();
    refuse(
        &good[..n - 100],
        format!(
            "checkpoint {p}: truncated checkpoint: {} bytes, the header announces {n}",
            n - 100
        ),
    );
    refuse(
        &good[..10],
        format!(
            "checkpoint {p}: truncated checkpoint: 10 bytes, the header announces {HEADER_BYTES}"
        ),
    );
    // Not a checkpoint; another format version.
    refuse(
        b"time,step\n",
        format!("checkpoint {p}: not an ldpm checkpoint (bad magic bytes)"),
    );
    // Version 1 wrote the state in ascending model id (before the Morton numbering); version
    // 2 had no facet-state tags and no list of pieces; version 3's pieces had no table of
    // contents.
    for old in [1u8, 2, 3] {
        let mut v = good.clone();
        v[8] = old;
        refuse(
            &v,
            format!("checkpoint {p}: checkpoint format version {old}, this ldpm reads version 4"),
        );
    }
    // A missing file.
    let missing = out.join("nothing.ldpmck");
    let s = run(&scene, &out, Some(&missing), None);
    assert_eq!(
        s.message,
        format!(
            "checkpoint {}: cannot read: No such file or directory (os error 2)",
            missing.display()
        )
    );
    // The intact file still restarts.
    std::fs::write(&ck, &good).unwrap();
    let s = run(&scene, &out, Some(&ck), None);
    assert_eq!(s.status, Status::Completed, "{}", s.message);
}

#[test]
fn a_scene_changed_in_what_affects_the_state_is_refused_naming_the_section() {
    let (out, scene, ck, history) = stopped_cd("changed");
    let text = std::fs::read_to_string(&scene).unwrap();
    let tail = "; a restart needs the scene the checkpoint was written from (changes to output, health, title and compare are allowed)";
    let p = ck.display();
    for (from, to, sections) in [
        ("dt: 5e-8", "dt: 4e-8", "integrator"),
        ("sigma_t: 1e6", "sigma_t: 2e6", "materials"),
        ("value: 2.0", "value: 1.0", "boundary"),
        (
            "d_max: 0.007",
            "d_max: 0.008",
            "mesh, materials, integrator, splitter",
        ),
        ("duration: 1e-6", "duration: 2e-6", "duration"),
        (
            "Displacement(name: \"u_top\"",
            "Velocity(name: \"u_top\"",
            "monitors",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        std::fs::write(&scene, text.replace(from, to)).unwrap();
        let s = run(&scene, &out, Some(&ck), None);
        assert_eq!(s.status, Status::Error);
        assert_eq!(
            s.message,
            format!("checkpoint {p}: the scene changed since the checkpoint was written, in: {sections}{tail}"),
            "{from} -> {to}"
        );
        assert!(read(&out.join("history.csv")) == history, "history touched");
    }
    // A title, a comment, another layout and other health limits do not affect the state.
    let edited = text
        .replacen("(\n", "(\n    title: \"renamed\", // a comment\n", 1)
        .replace("sigma_t: 1e6", "sigma_t:   1e6 /* MPa */")
        .replace("snapshots: 3", "snapshots: 2")
        .replace("output:", "health: (max_energy_ratio: 1000),\n    output:");
    std::fs::write(&scene, edited).unwrap();
    let s = run(&scene, &out, Some(&ck), None);
    assert_eq!(s.status, Status::Completed, "{}", s.message);
}

#[test]
fn a_stepper_without_save_is_not_checkpointed() {
    let dir = folder("unsupported");
    let scene = dir.join("scene.ron");
    std::fs::write(
        &scene,
        r#"(
    mesh: TestChain(n: 5, spacing: 0.5, area: 2e-4),
    materials: [(law: TestSpring(e_n: 1e9, density: 2000))],
    sets: { "left": Ids([0]) },
    boundary: [Velocity(set: "left", dof: X, value: 1.0)],
    integrator: TestLeapfrog(dt: 1e-5),
    duration: 1e-4,
    output: (checkpoint_every: 3),
)"#,
    )
    .unwrap();
    let reg = ldpm_test_support::test_registry();
    let out = dir.join("out");
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        ..Default::default()
    };
    let s = ldpm::run_file(&scene, &reg, &opts, &Exec::Current);
    assert_eq!(s.status, Status::Error);
    assert_eq!(
        s.message,
        format!(
            "checkpoint {}: this integrator cannot be checkpointed (its stepper does not implement Stepper::save and Stepper::restore)",
            out.join(CHECKPOINT_FILE).display()
        )
    );
    assert_eq!(s.steps, 3);
}

ldpm_engine::plugin_params! {
    /// A stepper that diverges while its interface work keeps the ledger balanced: each step
    /// doubles every velocity and books the kinetic energy gained as interface work.
    #[summary = "test: diverging stepper with a balanced ledger"]
    #[derive(Clone, Debug, PartialEq)]
    pub struct Diverging {
        /// time step
        pub dt: f64, unit "s";
    }
}

struct DivergingStepper {
    domain: Domain,
    state: State,
}

impl IntegratorSpec for Diverging {
    fn fine_step(&self) -> f64 {
        self.dt
    }
    fn build(
        &self,
        model: &Model,
        _plan: &SplitPlan,
        _exec: &Exec,
    ) -> Result<Box<dyn Stepper>, BuildError> {
        let mut domain = Domain::whole(model);
        let mut state = State::zeros(domain.n_dofs(), self.dt);
        ldpm_engine::explicit::initialize(&mut domain, &mut state, 0.0, 0.0);
        Ok(Box::new(DivergingStepper { domain, state }))
    }
}

impl Stepper for DivergingStepper {
    fn macro_step(&self) -> f64 {
        self.state.dt
    }
    fn advance(&mut self, _t: f64) {
        let s = &mut self.state;
        s.v.iter_mut().for_each(|v| *v *= 2.0);
        s.ledger.interface_work = s.shadow_kinetic(&self.domain.mass) - s.ledger.initial_kinetic;
    }
    fn parts(&self) -> Parts<'_> {
        let mut p = Parts::new();
        p.push(Part {
            name: "whole",
            level: 0,
            domain: &self.domain,
            state: &self.state,
        });
        p
    }
    fn step_uses(&self) -> Vec<StepUse> {
        vec![StepUse {
            part: 0,
            dt: self.state.dt,
        }]
    }
}

#[test]
fn a_part_whose_energy_blows_up_behind_a_balanced_ledger_is_stopped() {
    let reg = RegistryBuilder::new()
        .test_plugins()
        .integrator::<Diverging>("TestDiverging")
        .build();
    let text = r#"(
    mesh: TestChain(n: 4, spacing: 0.5, area: 2e-4),
    materials: [(law: TestSpring(e_n: 1e3, density: 2000))],
    sets: { "all": Ids([0, 1, 2, 3]) },
    initial: [(set: "all", dof: X, value: 1.0)],
    integrator: TestDiverging(dt: 1e-6),
    duration: 1e-4,
)"#;
    let scene = ldpm_test_support::scene::scene(&reg, text);
    let prep = ldpm_test_support::run::prepare(scene);
    let s = ldpm_test_support::run::run_kept(prep);
    // v doubles each step: E_kin = 4^k E_kin(0), above 100 E_kin(0) at step 4; the ledger
    // stays closed (the interface work books the gain), the mechanical-energy ratio stays 1.
    assert_eq!(s.status, Status::EnergyGrowth, "{}", s.message);
    assert_eq!(s.steps, 4);
    assert!(s.energy_error_max < 1e-15, "{}", s.energy_error_max);
    let e0 = 0.5 * 2000.0 * 0.5 * 2e-4 * 4.0; // ½ m v² of the four particles, v = 1 m/s
    assert!(
        s.message.starts_with(&format!(
            "energy growth at step 4 (t = 4.000000e-6 s): the kinetic energy of part whole (level 0) {:.4e} J is 2.560e2 times the energy put in by the initial state and the loads ({e0:.4e} J), above max_energy_ratio = 100; the interface work ({:.4e} J) balances the ledger but the run has diverged",
            256.0 * e0,
            255.0 * e0
        )),
        "{}",
        s.message
    );
}
