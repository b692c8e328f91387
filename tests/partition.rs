//! Domain decomposition of distributed runs (issue 14, `ldpm_engine::dist`), no MPI needed:
//!
//! * on a 10⁵-particle box (CubicLattice 47³, 103 823 particles, 304 842 facets): every facet
//!   is computed by exactly one rank, every particle has exactly one owner, the load imbalance
//!   is at most 10 % for 2 to 8 ranks, the halo lists are consistent (what r sends to s is what
//!   s expects from r, every ghost comes from its owner exactly once), no assembly chunk is
//!   split over ranks;
//! * on the dog-bone with its two GC levels (fine neck at 4 evaluations per coarse step): the
//!   work of a rank counts a fine facet 4 times, and every rank has the same work per coarse
//!   step within 10 %;
//! * owner-computes plans (`OwnerPlan`) on the box: what r sends s is what s expects from r
//!   (u, θ and slot forces, in the same order), every ghost is a particle r's chunks touch
//!   and r does not advance, received from its owner, every slot a rank needs for a particle
//!   it advances comes from the rank whose chunk holds it, and a rank sends its halo only
//!   (far fewer values per step than the replicated exchange's);
//! * the alternative partition (particles by bisection of their Morton order, facets by the
//!   owner of their particle i) balances as well but splits chunks; both are measured (edge cut,
//!   imbalance, bytes per rank per step; printed with `--nocapture`).

mod common;

use ldpm_engine::dist::quality::{measure, particle_bisection};
use ldpm_engine::dist::{partition, Decomposition, ForcePlan, LevelView, OwnerPlan, Reads};
use ldpm_engine::integrator::Part;
use ldpm_engine::model::Domain;
use ldpm_engine::run::Prepared;

const BOX: &str = r#"(
    mesh: CubicLattice(n: (47, 47, 47), spacing: 0.01),
    materials: [(law: Elastic(e0: 30e9, density: 2400))],
    integrator: CentralDifference(dt: 1e-7),
    duration: 1e-7,
    output: (history: false),
)"#;

/// The particles of a decomposition with key cuts (from `partition`): owned by ranges of
/// the Morton key, so along every level's local numbering (ascending key) the owners never
/// decrease (each rank owns one contiguous range of every domain's particles, the ranks in
/// order), and each owner is the range of the cuts its key falls in.
fn check_particle_ranges(d: &Decomposition, levels: &[LevelView<'_>]) {
    let cuts = d
        .particle_cuts
        .as_ref()
        .expect("the bisection cuts the particles by key");
    for (li, l) in levels.iter().enumerate() {
        let own: Vec<u32> = l
            .global
            .iter()
            .map(|&g| d.particle_owner[g as usize])
            .collect();
        assert!(
            own.windows(2).all(|w| w[0] <= w[1]),
            "level {li}: the owned particles of a rank are not one contiguous range"
        );
        for (p, &g) in l.global.iter().enumerate() {
            let key = l.cube.key(l.x0[p]);
            let r = d.particle_owner[g as usize] as usize;
            assert!(r == 0 || cuts[r - 1] <= key);
            assert!(r + 1 == d.ranks || key < cuts[r]);
        }
        // `owned_range` gives those ranges, tiling the level in rank order.
        let mut next = 0;
        for r in 0..d.ranks as u32 {
            let range = d.owned_range(l, r).unwrap();
            assert_eq!(range.start, next, "level {li}, rank {r}");
            assert!(own[range.clone()].iter().all(|&o| o == r));
            next = range.end;
        }
        assert_eq!(next, l.global.len());
    }
}

/// The kinetic energies of the dog-bone's GC levels (a state with every velocity and
/// acceleration set), assembled from the tree pieces of 1, 2, 3 and 5 ranks, each rank summing
/// the chunks that start in its owned DOFs (`owned_range` × DOFs per particle): the
/// one-process bits of `State::kinetic_energies`.
#[test]
fn kinetic_energies_from_the_pieces_of_owned_dof_ranges_are_the_one_process_bits() {
    use ldpm_engine::dist::sums::{chunks_starting_in, from_pieces, n_chunks, pieces};
    use ldpm_engine::explicit::DOF_CHUNK;
    let prep = dogbone();
    let parts = prep.stepper.parts();
    let levels = levels_of(&prep, &parts);
    let np = prep.scene.model.x0.len();
    for part in parts.iter() {
        let mut s = part.state.clone();
        for k in 0..s.v.len() {
            let x = k as f64;
            s.v[k] = (0.37 * x).sin() * 10f64.powi((k % 11) as i32 - 5);
            s.a[k] = (0.11 * x).cos() * 3e4;
        }
        let mass = &part.domain.mass;
        let whole = s.kinetic_energies(mass);
        let n = mass.len();
        let nd = part.domain.ndof;
        let level = LevelView::of(part.domain, 1);
        for ranks in [1usize, 2, 3, 5] {
            let d = partition(&levels, np, ranks);
            let mut all = Vec::new();
            for r in 0..ranks as u32 {
                let owned = d.owned_range(&level, r).unwrap();
                let mine = chunks_starting_in(owned.start * nd..owned.end * nd, n);
                all.extend(pieces(n_chunks(n), mine, &mut |c| {
                    s.kinetic_chunk(mass, c * DOF_CHUNK..((c + 1) * DOF_CHUNK).min(n))
                }));
            }
            let [plain, half, shadow] = from_pieces(n_chunks(n), &all);
            assert_eq!(
                (0.5 * plain).to_bits(),
                whole.plain.to_bits(),
                "{ranks} ranks"
            );
            assert_eq!((0.5 * half).to_bits(), whole.half_step.to_bits());
            assert_eq!(shadow.to_bits(), whole.shadow.to_bits());
        }
    }
}

/// The main job's dog-bone with its GC levels (S at dt, L at 4 dt), prepared.
fn dogbone() -> Prepared {
    common::prepared(&std::fs::read_to_string("scenarios/dogbone.ron").unwrap())
}

/// The level views of `parts` of `prep`, each evaluated (macro step / its step) times per
/// coarse step.
fn levels_of<'a>(prep: &Prepared, parts: &[Part<'a>]) -> Vec<LevelView<'a>> {
    let h = prep.stepper.macro_step();
    parts
        .iter()
        .map(|p| LevelView::of(p.domain, (h / p.state.dt).round() as u32))
        .collect()
}

/// Check every invariant of `d` on `levels` and return the halos.
fn check_invariants(d: &Decomposition, levels: &[LevelView<'_>], n_particles: usize) {
    let ranks = d.ranks;
    let halos: Vec<_> = (0..ranks as u32).map(|r| d.halo(levels, r)).collect();
    // Every chunk, and so every facet, is evaluated by exactly one rank.
    for (li, l) in levels.iter().enumerate() {
        let mut count = vec![0u32; l.facets.len()];
        for h in &halos {
            for &c in &h.chunks[li] {
                for k in d.chunk_facets[li][c as usize].clone() {
                    count[k] += 1;
                }
            }
        }
        assert!(
            count.iter().all(|&c| c == 1),
            "level {li}: facets computed {} / {} times",
            count.iter().min().unwrap(),
            count.iter().max().unwrap()
        );
    }
    // Every particle has exactly one owner.
    let mut owners = vec![0u32; n_particles];
    for h in &halos {
        for &p in &h.owned {
            owners[p as usize] += 1;
        }
    }
    assert!(
        owners.iter().all(|&c| c == 1),
        "a particle without or with two owners"
    );
    // Halos: r's recv from s is s's send to r; ghosts = the union of recv lists, each once,
    // never owned by the rank itself; every particle a rank's facets touch is owned or a ghost.
    for h in &halos {
        let mut from: Vec<u32> = h.recv.iter().flat_map(|(_, l)| l.clone()).collect();
        from.sort_unstable();
        assert_eq!(from, h.ghosts, "rank {}: ghosts are the recv lists", h.rank);
        for (s, list) in &h.recv {
            assert_ne!(*s, h.rank);
            assert!(list.iter().all(|&p| d.particle_owner[p as usize] == *s));
            let back = halos[*s as usize]
                .send
                .iter()
                .find(|(t, _)| *t == h.rank)
                .map(|(_, l)| l);
            assert_eq!(back, Some(list), "rank {} from {s}", h.rank);
        }
        for (s, list) in &h.send {
            let there = halos[*s as usize]
                .recv
                .iter()
                .find(|(t, _)| *t == h.rank)
                .map(|(_, l)| l);
            assert_eq!(there, Some(list), "rank {} to {s}", h.rank);
        }
        for (li, l) in levels.iter().enumerate() {
            for &c in &h.chunks[li] {
                for k in d.chunk_facets[li][c as usize].clone() {
                    for p in [l.facets.i[k], l.facets.j[k]] {
                        let g = l.global[p as usize];
                        assert!(
                            h.owned.binary_search(&g).is_ok() || h.ghosts.binary_search(&g).is_ok()
                        );
                    }
                }
            }
        }
    }
    // Work: Σ facets × evaluations.
    let total: u64 = levels
        .iter()
        .map(|l| l.facets.len() as u64 * u64::from(l.evaluations))
        .sum();
    assert_eq!(d.work.iter().sum::<u64>(), total);
}

/// The owner-computes plans of every rank of `d` on the one level `level` of `domain`.
fn check_owner_plans(d: &Decomposition, level: &LevelView<'_>, domain: &Domain, ranks: usize) {
    let a = &domain.assembly;
    let owned: Vec<_> = (0..ranks as u32)
        .map(|r| d.owned_range(level, r).unwrap())
        .collect();
    let owners = &d.chunk_owner[0];
    let plans: Vec<OwnerPlan> = (0..ranks as u32)
        .map(|r| OwnerPlan::new(a, owners, &Reads::default(), &owned, domain.ndof, r))
        .collect();
    // Per slot, the owner of its chunk.
    let mut slot_rank = vec![u32::MAX; a.slot_particles().len()];
    for (c, &o) in owners.iter().enumerate() {
        slot_rank[a.chunk_force_span(c, 1)].fill(o);
    }
    let replicated = ForcePlan::new(a, owners, ranks, domain.ndof);
    for (r, p) in plans.iter().enumerate() {
        for (q, pq) in plans.iter().enumerate() {
            assert_eq!(p.send_u[q], pq.recv_u[r], "u from {r} to {q}");
            assert_eq!(p.send_slots[q], pq.recv_slots[r], "slots from {r} to {q}");
            for &g in &p.recv_u[q] {
                assert!(
                    q != r && owned[q].contains(&(g as usize)),
                    "ghost {g} of {r} from {q}"
                );
                assert!(!p.advance.advanced.contains(&(g as usize)));
            }
            for &s in &p.recv_slots[q] {
                assert_eq!(slot_rank[s as usize], q as u32, "slot {s} of {r} from {q}");
                let particle = a.slot_particles()[s as usize] as usize;
                assert!(p.advance.advanced.contains(&particle));
            }
        }
        // Every particle r's chunks touch is advanced by r or received, once.
        let mut touched: Vec<u32> = (0..owners.len())
            .filter(|&c| owners[c] as usize == r)
            .flat_map(|c| a.slot_particles()[a.chunk_force_span(c, 1)].iter().copied())
            .filter(|&q| q != u32::MAX && !p.advance.advanced.contains(&(q as usize)))
            .collect();
        touched.sort_unstable();
        touched.dedup();
        let mut received: Vec<u32> = p.recv_u.iter().flatten().copied().collect();
        received.sort_unstable();
        assert_eq!(touched, received, "rank {r}'s ghosts");
        // The halo: far less than the replicated exchange, where a rank receives every
        // other rank's values.
        let others: usize = (0..ranks)
            .filter(|&q| q != r)
            .map(|q| replicated.len(q))
            .sum();
        let received_values: usize = (0..ranks)
            .map(|q| (p.recv_u[q].len() + p.recv_slots[q].len()) * domain.ndof)
            .sum();
        println!(
            "box {ranks} ranks, rank {r}: owner-computes sends {} and receives {received_values} values per step (replicated: receives {others})",
            p.values_sent()
        );
        if ranks > 1 {
            assert!(received_values > 0);
            assert!(
                4 * received_values < others,
                "rank {r} of {ranks}: {received_values} vs {others}"
            );
        }
    }
}

#[test]
fn box_of_1e5_particles_every_facet_once_one_owner_balanced_halos_consistent() {
    let scene = common::scene(BOX);
    let model = &scene.model;
    assert_eq!(model.x0.len(), 103_823);
    let domain = Domain::whole(model);
    let levels = [LevelView::of(&domain, 1)];
    for ranks in [1, 2, 3, 4, 5, 8] {
        let d = partition(&levels, model.x0.len(), ranks);
        check_invariants(&d, &levels, model.x0.len());
        check_particle_ranges(&d, &levels);
        let q = d.quality(&levels, domain.ndof);
        assert_eq!(q.split_chunks, 0, "{ranks} ranks: a chunk is split");
        assert!(
            d.imbalance() <= 0.10,
            "{ranks} ranks: imbalance {:.3}",
            d.imbalance()
        );
        assert!((q.imbalance - d.imbalance()).abs() < 1e-12);
        if ranks == 1 {
            assert_eq!(q.edge_cut, 0);
            assert!(q.bytes_sent.iter().all(|&b| b == 0));
        } else {
            assert!(q.edge_cut > 0 && q.edge_cut < q.facets / 2);
        }
        check_owner_plans(&d, &levels[0], &domain, ranks);
        let (fo, po) = particle_bisection(&levels, model.x0.len(), ranks);
        let alt = measure(&levels, &fo, &po, ranks, domain.ndof);
        println!(
            "box {ranks} ranks: chunks: cut {} / {} facets, imbalance {:.4}, max bytes/step {}; \
             particles: cut {}, imbalance {:.4}, max bytes/step {}, split chunks {}",
            q.edge_cut,
            q.facets,
            q.imbalance,
            q.bytes_sent.iter().max().unwrap(),
            alt.edge_cut,
            alt.imbalance,
            alt.bytes_sent.iter().max().unwrap(),
            alt.split_chunks
        );
        if ranks > 1 {
            assert!(alt.split_chunks > 0, "the particle partition splits chunks");
        }
    }
}

#[test]
fn dogbone_levels_weighted_by_their_evaluations_per_coarse_step() {
    let prep = dogbone();
    let parts = prep.stepper.parts();
    assert_eq!(parts.len(), 2, "S and L");
    let levels = levels_of(&prep, &parts);
    assert_eq!(levels[0].evaluations, 4, "S at dt, L at 4 dt");
    assert_eq!(levels[1].evaluations, 1);
    let np = prep.scene.model.x0.len();
    for ranks in [1, 2, 3] {
        let d = partition(&levels, np, ranks);
        check_invariants(&d, &levels, np);
        check_particle_ranges(&d, &levels);
        assert!(
            d.imbalance() <= 0.10,
            "{ranks} ranks: imbalance {:.3}",
            d.imbalance()
        );
        // A fine facet counts 4 times: the rank work recomputed from the facet owners.
        let fo = d.facet_owner();
        let mut work = vec![0u64; ranks];
        for (l, o) in levels.iter().zip(&fo) {
            for &r in o {
                work[r as usize] += u64::from(l.evaluations);
            }
        }
        assert_eq!(work, d.work);
        let q = d.quality(&levels, parts[0].domain.ndof);
        println!(
            "dogbone {ranks} ranks: work {:?}, imbalance {:.4}, cut {} / {}, bytes/step {:?}",
            d.work, q.imbalance, q.edge_cut, q.facets, q.bytes_sent
        );
    }
}

/// `Decomposition::from_chunk_owners` with owners from elsewhere (here chunk c to rank
/// c mod 3, as another partitioner of whole chunks might give): the invariants hold, every
/// rank's work is the facets of its chunks, and a particle belongs to the first chunk that
/// touches it (no key cuts); `partition` is the bisection's owners with its own particle
/// cuts through `with_particle_cuts`, the particles in key ranges.
#[test]
fn decomposition_from_any_chunk_owners() {
    let prep = dogbone();
    let parts = prep.stepper.parts();
    let levels = levels_of(&prep, &parts);
    let np = prep.scene.model.x0.len();
    let ranks = 3;
    let owners: Vec<Vec<u32>> = levels
        .iter()
        .map(|l| (0..l.chunk_facets().len() as u32).map(|c| c % 3).collect())
        .collect();
    let d = Decomposition::from_chunk_owners(&levels, np, ranks, owners.clone());
    check_invariants(&d, &levels, np);
    let mut work = vec![0u64; ranks];
    let mut first = vec![u32::MAX; np];
    for (l, o) in levels.iter().zip(&owners) {
        for (c, r) in l.chunk_facets().into_iter().enumerate() {
            work[o[c] as usize] += r.len() as u64 * u64::from(l.evaluations);
            for k in r {
                for p in [l.facets.i[k], l.facets.j[k]] {
                    let g = l.global[p as usize] as usize;
                    if first[g] == u32::MAX {
                        first[g] = o[c];
                    }
                }
            }
        }
    }
    assert_eq!(d.work, work);
    for (g, f) in first.iter().enumerate() {
        assert_eq!(d.particle_owner[g], if *f == u32::MAX { 0 } else { *f });
    }
    assert_eq!(d.particle_cuts, None);
    let b = partition(&levels, np, ranks);
    assert_eq!(
        Decomposition::with_particle_cuts(
            &levels,
            np,
            ranks,
            b.chunk_owner.clone(),
            b.particle_cuts.clone().unwrap()
        ),
        b
    );
    check_invariants(&b, &levels, np);
    check_particle_ranges(&b, &levels);
}
