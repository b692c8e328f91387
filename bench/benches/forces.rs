//! `cargo bench -p ldpm-bench --bench forces [-- MESH_SPEC]`: facet updates per second of
//! `Domain::internal_forces` (the fused strain → law → force chunk kernel and the fixed-order
//! per-particle sum) for Elastic, DamageLattice and Polymer, with 1 and 2 threads, and the
//! check that both give the same bits. A short version of `ldpm-bench --quick` (which also
//! counts allocations and measures the multi-time-step speedup); default mesh: an LDPM box of
//! about 1.4·10⁴ particles and 7.8·10⁵ facets.

use ldpm_engine::build;
use ldpm_engine::material::MaterialKernel;
use ldpm_engine::mesh::{MeshContext, MeshSource};
use ldpm_engine::model::Domain;
use ldpm_engine::scenario::parse_spec;
use std::sync::Arc;
use std::time::Instant;

const MESH: &str =
    "Ldpm(shape: Box(size: (0.07, 0.07, 0.07)), d_min: 0.002, d_max: 0.004, seed: 1)";
const MATERIALS: [&str; 3] = [
    "Elastic(e0: 60e9, alpha: 0.25, density: 2400)",
    "DamageLattice()",
    "Polymer()",
];

fn main() {
    // `cargo bench` passes `--bench`; a positional argument is a mesh spec.
    let spec = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .unwrap_or_else(|| MESH.to_string());
    let reg = ldpm::registry().expect("registry");
    let mesh = parse_spec::<dyn MeshSource>(&reg, &spec)
        .unwrap_or_else(|e| panic!("mesh '{spec}': {e}"))
        .value
        .build(&MeshContext::default())
        .expect("mesh builds");
    println!(
        "{spec}: {} particles, {} facets",
        mesh.particles.len(),
        mesh.facets.len()
    );
    println!("| material | threads | M facet updates/s | speedup | same bits |");
    println!("|---|---|---|---|---|");
    for m in MATERIALS {
        let mat = parse_spec::<dyn MaterialKernel>(&reg, m).expect("material");
        let kernel: Arc<dyn MaterialKernel> = Arc::from(mat.value);
        let model = build::single_material(mesh.clone(), &mat.name, kernel).expect("model");
        let mut first: Option<(f64, Vec<f64>)> = None;
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let mut d = Domain::whole(&model);
            let u: Vec<f64> = (0..d.n_dofs())
                .map(|k| 1e-7 * ((k as f64) * 0.37).sin())
                .collect();
            let mut f = vec![0.0; d.n_dofs()];
            pool.install(|| d.internal_forces(&u, 1e-7, &mut f));
            let forces = f.clone();
            let evals = 10;
            let mut best = 0.0f64;
            for _ in 0..3 {
                let t = Instant::now();
                pool.install(|| {
                    for _ in 0..evals {
                        d.internal_forces(&u, 1e-7, &mut f);
                    }
                });
                best = best.max((d.facets.len() * evals) as f64 / t.elapsed().as_secs_f64());
            }
            let (speedup, same) = match &first {
                None => (1.0, true),
                Some((r, f1)) => (
                    best / r,
                    f1.iter()
                        .zip(&forces)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                ),
            };
            if first.is_none() {
                first = Some((best, forces));
            }
            println!(
                "| {m} | {threads} | {:.2} | {speedup:.2} | {same} |",
                best / 1e6
            );
        }
    }
}
