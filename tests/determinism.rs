//! Parallel force assembly is deterministic and the step loop does not allocate.
//!
//! * Thread count: the same scene (an LDPM mesh with DamageLattice facets that crack, rotations,
//!   tets, every domain large enough for the parallel path) run with 1, 2 and 3 worker
//!   threads gives bit-identical kept history rows and final displacement fields, with
//!   CentralDifference and with GravouilCombescure.
//! * Allocation: after warm-up, N integrator steps (`integrator.advance(t)`) make zero heap
//!   allocations, for CentralDifference and GravouilCombescure, on the calling thread's
//!   global pool and inside an explicit pool. This test binary installs a counting global
//!   allocator; the tests of this file take a lock so none allocates while another counts.
//! * Memory: `Domain::bytes` (what `ldpm check` reports per facet and per particle) equals the
//!   heap a domain holds, measured by the same allocator.

use ldpm_engine::exec::Exec;
use ldpm_engine::model::PARALLEL_MIN_FACETS;
use ldpm_engine::run::{self, Prepared, RunOptions, Status, Summary};
use ldpm_engine::scenario::Scene;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

struct CountingAlloc;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
/// Bytes currently allocated (requested sizes).
static LIVE: AtomicI64 = AtomicI64::new(0);

thread_local! {
    /// Whether this thread's allocations are counted in [`ALLOCATIONS`] and [`LIVE`]: the test
    /// threads (from [`serial`]) and the workers of the pools the tests step on, not the
    /// harness's own threads, which start the next test (and allocate) at any moment, nor
    /// other threads the engine may start (the snapshot writer: these tests write none).
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

/// Whether this thread counts (a const-initialised `Cell` has no destructor, so it is
/// readable even while the thread exits).
fn counted() -> bool {
    COUNTED.try_with(Cell::get).unwrap_or(false)
}

// SAFETY: forwards every call to the system allocator unchanged; only counts, and only on
// the threads that count (`LIVE` too: the harness's threads would disturb it as much).
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counted() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
            LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if counted() {
            LIVE.fetch_sub(layout.size() as i64, Ordering::Relaxed);
        }
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if counted() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
            LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        }
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counted() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
            LIVE.fetch_add(new_size as i64 - layout.size() as i64, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// The 2-thread pool of the allocation tests, built once and never dropped: the threads of a
/// dropped pool exit after its test has released [`SERIAL`], and what they free and allocate
/// then would be counted by the next test.
fn pool2() -> &'static rayon::ThreadPool {
    static POOL: std::sync::OnceLock<rayon::ThreadPool> = std::sync::OnceLock::new();
    POOL.get_or_init(|| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .start_handler(|_| COUNTED.set(true))
            .build()
            .unwrap()
    })
}

/// Held by every test of this file: counting needs no other test allocating meanwhile.
static SERIAL: Mutex<()> = Mutex::new(());

/// A test's hold of [`SERIAL`]; while it is held the test thread counts.
struct Serial(#[allow(dead_code)] MutexGuard<'static, ()>);

impl Drop for Serial {
    /// The thread stops counting before the lock is released (the harness's work on it after
    /// the test, or its unwinding, must not land in the next test's count).
    fn drop(&mut self) {
        COUNTED.set(false);
    }
}

/// Takes [`SERIAL`] for a test and makes the test thread and every worker of the global pool
/// count (whoever built that pool; the tests' own pools mark theirs at start).
fn serial() -> Serial {
    let g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    rayon::broadcast(|_| COUNTED.set(true));
    COUNTED.set(true);
    Serial(g)
}

/// An LDPM prism (about 2·10³ particles, 10⁵ facets, 9·10³ tets) pulled at the top at 2 m/s:
/// the facets near the top crack within the first steps. GC: the middle slab is S (about a
/// third of the facets), ratio 2.
fn scene_text(integrator: &str, duration: f64) -> String {
    format!(
        r#"(
    mesh: Ldpm(shape: Box(size: (0.025, 0.025, 0.05)), d_min: 0.002, d_max: 0.004, seed: 3),
    materials: [(law: DamageLattice(sigma_t: 1e6))],
    sets: {{
        "bottom": Box(min: (-1, -1, -1), max: (1, 1, 0.0005)),
        "top": Box(min: (-1, -1, 0.0495), max: (1, 1, 1)),
    }},
    boundary: [
        Fixed(set: "bottom", dofs: [X, Y, Z, RX, RY, RZ]),
        Velocity(set: "top", dof: Z, value: 2.0, ramp: 0),
    ],
    integrator: {integrator},
    splitter: Region(shape: Box(min: (-1, -1, 0.017), max: (1, 1, 0.033))),
    duration: {duration:e},
    monitors: [
        Reaction(name: "F_bottom", set: "bottom", dof: Z),
        Reaction(name: "F_top", set: "top", dof: Z),
        Displacement(name: "u_mid", set: "top", dof: Z),
    ],
    output: (history_every: 2),
)"#
    )
}

const CD: &str = "CentralDifference(dt: 5e-8)";
const GC: &str = "GravouilCombescure(dt: 5e-8, ratio: 2)";

fn prepared(integrator: &str, duration: f64) -> Prepared {
    let text = scene_text(integrator, duration);
    let reg = ldpm::registry().unwrap();
    let file = Scene::parse(&text, "<determinism>", &reg).unwrap_or_else(|e| panic!("{e}"));
    let scene = Scene::compile(
        file,
        &text,
        "<determinism>",
        Path::new("determinism.ron"),
        Path::new("tests"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let p = run::prepare(scene, &Exec::Current).unwrap_or_else(|e| panic!("{e}"));
    assert!(p.refusal().is_none(), "{:?}", p.refusal());
    p
}

fn run_with_threads(integrator: &str, threads: usize) -> Summary {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let p = prepared(integrator, 3e-6);
        // Every domain takes the parallel path.
        for part in p.stepper.parts() {
            assert!(
                part.domain.facets.len() >= PARALLEL_MIN_FACETS,
                "{integrator}: part {} has {} facets, below the parallel threshold {}",
                part.name,
                part.domain.facets.len(),
                PARALLEL_MIN_FACETS
            );
            assert!(part.domain.assembly.n_chunks() >= 4);
        }
        let s = run::run(
            p,
            &RunOptions {
                no_files: true,
                keep_history: true,
                ..Default::default()
            },
            &Exec::Current,
        );
        assert_eq!(s.status, Status::Completed, "{integrator}: {}", s.message);
        s
    })
}

fn same_bits(a: &[f64], b: &[f64]) -> Option<usize> {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .position(|(x, y)| x.to_bits() != y.to_bits())
}

/// Panics unless the kept histories and final displacements of `a` and `b` are the same bits.
fn assert_same_bits(integrator: &str, a: &Summary, b: &Summary, what: &str) {
    let (ha, hb) = (a.history.as_ref().unwrap(), b.history.as_ref().unwrap());
    assert_eq!(ha.columns, hb.columns);
    assert_eq!(ha.rows.len(), hb.rows.len());
    for (k, (r1, r2)) in ha.rows.iter().zip(&hb.rows).enumerate() {
        if let Some(c) = same_bits(r1, r2) {
            panic!(
                "{integrator}: history row {k} column {}: {:e} vs {:e} ({what})",
                ha.columns[c], r1[c], r2[c]
            );
        }
    }
    if let Some(k) = same_bits(&a.final_displacement, &b.final_displacement) {
        panic!(
            "{integrator}: final displacement {k}: {:e} vs {:e} ({what})",
            a.final_displacement[k], b.final_displacement[k]
        );
    }
}

fn check_thread_counts(integrator: &str) {
    let one = run_with_threads(integrator, 1);
    let two = run_with_threads(integrator, 2);
    // More threads than cores: other splits of the chunks over threads, the same sums.
    let three = run_with_threads(integrator, 3);
    assert_same_bits(integrator, &one, &two, "1 and 2 threads");
    assert_same_bits(integrator, &one, &three, "1 and 3 threads");
    let h1 = one.history.as_ref().unwrap();
    assert!(h1.rows.len() >= 10, "{} rows", h1.rows.len());
    // The run did something: forces, motion and cracking (dissipation).
    let last = h1.rows.last().unwrap();
    let col = |name: &str| last[h1.column(name).unwrap()];
    assert!(col("F_top").abs() > 0.0 && col("u_mid") > 0.0);
    assert!(col("dissipated") > 0.0, "no facet cracked");
    assert!(one.final_displacement.iter().any(|&u| u != 0.0));
    println!(
        "{integrator}: {} history rows x {} columns and {} final displacements: same bits with 1, 2 and 3 threads (dissipated {:.3e} J)",
        h1.rows.len(),
        h1.columns.len(),
        one.final_displacement.len(),
        col("dissipated")
    );
}

#[test]
fn central_difference_same_bits_for_1_and_2_threads() {
    let _g = serial();
    check_thread_counts(CD);
}

#[test]
fn gravouil_combescure_same_bits_for_1_and_2_threads() {
    let _g = serial();
    check_thread_counts(GC);
}

/// Allocations made by `n` steps after `warm` warm-up steps.
fn allocations_in_steps(p: &mut Prepared, warm: u64, n: u64) -> u64 {
    let h = p.stepper.macro_step();
    for k in 0..warm {
        p.stepper.advance(k as f64 * h);
    }
    let a0 = ALLOCATIONS.load(Ordering::SeqCst);
    for k in warm..warm + n {
        p.stepper.advance(k as f64 * h);
    }
    ALLOCATIONS.load(Ordering::SeqCst) - a0
}

#[test]
fn integrator_steps_do_not_allocate() {
    let _g = serial();
    let pool = pool2();
    for (integrator, evals_per_step) in [(CD, 1), (GC, 3)] {
        // Inside an explicit 2-thread pool (as `ldpm bench` runs).
        let mut p = prepared(integrator, 1e-5);
        let n = pool.install(|| allocations_in_steps(&mut p, 3, 20));
        assert_eq!(
            n, 0,
            "{integrator}: {n} allocations in 20 steps (2-thread pool)"
        );
        // On the global pool, the step loop running on a worker (`rayon::scope`).
        let mut p = prepared(integrator, 1e-5);
        let n = rayon::scope(|_| allocations_in_steps(&mut p, 3, 20));
        assert_eq!(
            n, 0,
            "{integrator}: {n} allocations in 20 steps (global pool)"
        );
        // Called from a thread outside every pool, each force evaluation is one job injected
        // into the pool's queue, and rayon's injector (a crossbeam list of 63-slot blocks)
        // allocates one block per 63 injected jobs: nothing else allocates.
        let mut p = prepared(integrator, 1e-5);
        let steps = 40;
        let n = allocations_in_steps(&mut p, 3, steps);
        let bound = (steps * evals_per_step).div_ceil(63);
        assert!(
            n <= bound,
            "{integrator}: {n} allocations in {steps} steps from outside the pool (at most {bound} injector blocks expected)"
        );
        println!(
            "{integrator}: 0 allocations in 20 steps after 3 warm-up steps (inside a 2-thread pool, and on the global pool); {n} in {steps} steps from outside the pool ({bound} injector blocks at most)"
        );
    }
}

/// Heap allocations of a whole `run::run` (preparation excluded) of `duration` seconds,
/// called from this test thread (outside every pool), with the history written to a CSV
/// file every step.
fn allocations_of_run(integrator: &str, duration: f64, dir: &Path) -> (u64, u64) {
    let text = scene_text(integrator, duration).replace("history_every: 2", "history_every: 1");
    let reg = ldpm::registry().unwrap();
    let file = Scene::parse(&text, "<alloc>", &reg).unwrap_or_else(|e| panic!("{e}"));
    let scene = Scene::compile(
        file,
        &text,
        "<alloc>",
        Path::new("alloc.ron"),
        Path::new("tests"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let p = run::prepare(scene, &Exec::Current).unwrap_or_else(|e| panic!("{e}"));
    let opts = RunOptions {
        out_dir: Some(dir.to_path_buf()),
        ..Default::default()
    };
    let a0 = ALLOCATIONS.load(Ordering::SeqCst);
    let s = run::run(p, &opts, &Exec::Current);
    let n = ALLOCATIONS.load(Ordering::SeqCst) - a0;
    assert_eq!(s.status, Status::Completed, "{integrator}: {}", s.message);
    let csv = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    assert_eq!(
        csv.lines().count() as u64,
        s.steps + 2,
        "header, row 0, a row per step"
    );
    (n, s.steps)
}

#[test]
fn run_loop_does_not_allocate_per_step() {
    let _g = serial();
    let dir = std::env::temp_dir().join(format!("ldpm-alloc-{}", std::process::id()));
    for integrator in [CD, GC] {
        // Warm-up: the global pool starts and its threads set up their locals.
        allocations_of_run(integrator, 1e-6, &dir);
        // The test harness may allocate meanwhile (it starts the thread of the next test,
        // which then waits for the lock): that only adds, so the fewest of three runs counts.
        let fewest = |duration: f64| {
            let runs = [0; 3].map(|_| allocations_of_run(integrator, duration, &dir));
            (runs.iter().map(|r| r.0).min().unwrap(), runs[0].1)
        };
        let (a_short, n_short) = fewest(1e-6);
        let (a_long, n_long) = fewest(3e-6);
        assert!(n_long > n_short + 5);
        let extra = a_long as i64 - a_short as i64;
        println!(
            "{integrator}: run of {n_short} steps {a_short} allocations, of {n_long} steps {a_long}: {extra} for the {} extra steps",
            n_long - n_short
        );
        assert_eq!(
            extra,
            0,
            "{integrator}: the {} extra steps of the run loop (CSV row each step) allocated {extra} times",
            n_long - n_short
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn serial_path_steps_do_not_allocate() {
    let _g = serial();
    let reg = ldpm::registry().unwrap();
    // Every part below the parallel threshold: two GC levels on a chain.
    let mut p = ldpm::prepare(
        Path::new("scenarios/bimaterial-bar.ron"),
        &reg,
        &Exec::Current,
    )
    .unwrap_or_else(|e| panic!("{}", e.1));
    assert_eq!(p.stepper.parts().len(), 2);
    for part in p.stepper.parts() {
        assert!(part.domain.facets.len() < PARALLEL_MIN_FACETS);
    }
    let n = allocations_in_steps(&mut p, 3, 50);
    assert_eq!(
        n, 0,
        "bimaterial-bar (GC, serial path): {n} allocations in 50 steps"
    );
}

#[test]
fn three_level_steps_do_not_allocate() {
    let _g = serial();
    // Nested subcycling on the notched beam's three levels, inside a 2-thread pool.
    let pool = pool2();
    let mut p = ldpm::prepare(
        Path::new("scenarios/notched-beam.ron"),
        &ldpm::registry().unwrap(),
        &Exec::Current,
    )
    .unwrap_or_else(|e| panic!("{}", e.1));
    assert_eq!(p.stepper.parts().len(), 3);
    let n = pool.install(|| allocations_in_steps(&mut p, 3, 20));
    assert_eq!(
        n, 0,
        "notched-beam (GC, 3 levels): {n} allocations in 20 steps"
    );
}

#[test]
fn domain_bytes_match_the_heap_it_holds() {
    let _g = serial();
    let p = prepared(GC, 1e-6);
    let model = &p.scene.model;
    for (what, ids) in [
        ("whole", (0..model.facets.len() as u32).collect::<Vec<_>>()),
        (
            "S",
            (0..model.facets.len() as u32)
                .filter(|&k| p.plan.facet_level[k as usize] == 0)
                .collect(),
        ),
    ] {
        let before = LIVE.load(Ordering::SeqCst);
        let d = ldpm_engine::model::Domain::subset(model, &ids, &[], &|_| 1.0);
        let held = LIVE.load(Ordering::SeqCst) - before;
        let (fb, pb) = d.bytes();
        let reported = (fb + pb) as i64;
        assert_eq!(
            held, reported,
            "{what}: the domain holds {held} heap bytes, Domain::bytes reports {reported}"
        );
        println!(
            "{what}: {} facets, {} particles: {held} heap bytes held, {reported} reported ({:.0} B/facet, {:.0} B/particle)",
            d.facets.len(),
            d.n_particles(),
            fb as f64 / d.facets.len() as f64,
            pb as f64 / d.n_particles() as f64
        );
        drop(d);
    }
}
