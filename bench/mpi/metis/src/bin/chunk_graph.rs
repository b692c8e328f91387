//! METIS k-way on the graph of assembly *chunks* (the unit a distributed run gives to a rank,
//! so any partition of it keeps the one-process bits) against ldpm's chunk bisection
//! (`ldpm_engine::dist::partition`): edge cut, facet-work imbalance and bytes per rank per
//! coarse step (`Decomposition::quality`), for each scene given (default: the box of
//! tests/partition.rs and the dog-bone with its GC levels).
//!
//! Graph: one vertex per chunk of every level, weighted by its facets × the level's
//! evaluations per coarse step; an edge between two chunks that touch a common model particle,
//! weighted by the number of such particles (the slots one would send the other).
//! `cargo run --release --manifest-path bench/mpi/metis/Cargo.toml --bin chunk_graph [SCENE…]`
//! from the project root.
use ldpm_engine::dist::{partition, Decomposition, LevelView};
use ldpm_engine::exec::Exec;
use ldpm_engine::run;
use ldpm_engine::scenario::Scene;
use std::collections::HashMap;
use std::path::Path;

const BOX: &str = r#"(
    mesh: CubicLattice(n: (47, 47, 47), spacing: 0.01),
    materials: [(law: Elastic(e0: 30e9, density: 2400))],
    integrator: CentralDifference(dt: 1e-7),
    duration: 1e-7,
    output: (history: false),
)"#;

fn main() {
    let reg = ldpm::registry().expect("registry");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scenes: Vec<(String, Scene)> = if args.is_empty() {
        let file = Scene::parse(BOX, "box", &reg).expect("box");
        let b = Scene::compile(file, BOX, "box", Path::new("box.ron"), Path::new(".")).expect("box");
        let d = Scene::load(Path::new("scenarios/dogbone.ron"), &reg).expect("scenarios/dogbone.ron");
        vec![("CubicLattice 47^3".into(), b), ("dog-bone, GC levels".into(), d)]
    } else {
        args.iter()
            .map(|a| (a.clone(), Scene::load(Path::new(a), &reg).expect("scene")))
            .collect()
    };
    for (name, scene) in scenes {
        let n_particles = scene.model.x0.len();
        let prep = run::prepare(scene, &Exec::Current).expect("prepare");
        let h = prep.stepper.macro_step();
        let parts = prep.stepper.parts();
        let ndof = parts[0].domain.ndof;
        let levels: Vec<LevelView<'_>> = parts
            .iter()
            .map(|p| LevelView::of(p.domain, (h / p.state.dt).round().max(1.0) as u32))
            .collect();
        // Vertices: (level, chunk) in level order.
        let mut first = vec![0usize];
        let mut vwgt = Vec::new();
        let mut touching: HashMap<u32, Vec<i32>> = HashMap::new();
        for l in &levels {
            for r in l.chunk_facets() {
                let v = vwgt.len() as i32;
                vwgt.push((r.len() as u32 * l.evaluations.max(1)) as i32);
                for k in r {
                    for p in [l.facets.i[k], l.facets.j[k]] {
                        let e = touching.entry(l.global[p as usize]).or_default();
                        if e.last() != Some(&v) {
                            e.push(v);
                        }
                    }
                }
            }
            first.push(vwgt.len());
        }
        let nv = vwgt.len();
        let mut shared: HashMap<(i32, i32), i32> = HashMap::new();
        for vs in touching.values() {
            let mut vs = vs.clone();
            vs.sort_unstable();
            vs.dedup();
            for (a, &u) in vs.iter().enumerate() {
                for &w in &vs[a + 1..] {
                    *shared.entry((u, w)).or_default() += 1;
                }
            }
        }
        let mut adj: Vec<Vec<(i32, i32)>> = vec![Vec::new(); nv];
        for (&(u, w), &c) in &shared {
            adj[u as usize].push((w, c));
            adj[w as usize].push((u, c));
        }
        let (mut xadj, mut adjncy, mut adjwgt) = (vec![0i32], Vec::new(), Vec::new());
        for a in &mut adj {
            a.sort_unstable();
            for &(w, c) in a.iter() {
                adjncy.push(w);
                adjwgt.push(c);
            }
            xadj.push(adjncy.len() as i32);
        }
        println!("{name}: {n_particles} particles, {} levels, {nv} chunks, {} chunk-graph edges", levels.len(), shared.len());
        for ranks in [2usize, 3, 4, 5, 8] {
            let bis = partition(&levels, n_particles, ranks).quality(&levels, ndof);
            let mut part = vec![0i32; nv];
            let t = std::time::Instant::now();
            metis::Graph::new(1, ranks as i32, &xadj, &adjncy)
                .expect("graph")
                .set_vwgt(&vwgt)
                .set_adjwgt(&adjwgt)
                .part_kway(&mut part)
                .expect("part_kway");
            let secs = t.elapsed().as_secs_f64();
            let owners: Vec<Vec<u32>> = (0..levels.len())
                .map(|li| part[first[li]..first[li + 1]].iter().map(|&o| o as u32).collect())
                .collect();
            let met = Decomposition::from_chunk_owners(&levels, n_particles, ranks, owners)
                .quality(&levels, ndof);
            let mb = |q: &ldpm_engine::dist::quality::Quality| {
                *q.bytes_sent.iter().max().unwrap() as f64 / 1e6
            };
            println!(
                "  {ranks} ranks: bisection cut {} imbalance {:.1} % max sent {:.2} MB | METIS on chunks cut {} imbalance {:.1} % max sent {:.2} MB split {} ({:.3} s)",
                bis.edge_cut, 100.0 * bis.imbalance, mb(&bis), met.edge_cut, 100.0 * met.imbalance, mb(&met), met.split_chunks, secs
            );
        }
    }
}
