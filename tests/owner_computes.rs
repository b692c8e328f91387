//! Owner-computes integration without MPI (`ldpm_engine::dist::owner`): threads play the ranks
//! of a distributed central-difference run in which each rank advances only the particles it
//! owns (and the tail of its last 512-DOF chunk), receives the u, θ of its ghosts and the slot
//! forces of other ranks' chunks on its particles, and reduces every per-DOF sum from the
//! ranks' tree pieces. After every step each rank's ledger and kinetic energies are the
//! one-process bits, and once gathered (`Domain::gather_state`) its whole state is too; before
//! the gather, the particles it neither advances nor receives were really left alone.

mod common;

use ldpm_engine::dist::{partition, Advance, ChunkExchange, LevelView, OwnerPlan, Reads};
use ldpm_engine::exec::Exec;
use ldpm_engine::integrator::{KineticEnergies, Ledger};
use std::sync::{Arc, Barrier, Mutex};

/// The cracking prism of tests/data/mpi, with mass-proportional damping (every pass of the
/// integrator: predictor, corrector, damping work), `steps` steps of 0.3 µs.
const PRISM: &str = include_str!("data/mpi/prism-crack-cd.ron");

fn prism(damping: f64, steps: u32) -> String {
    PRISM
        .replace(
            "CentralDifference(dt: 3e-7)",
            &format!("CentralDifference(dt: 3e-7, damping: {damping})"),
        )
        .replace(
            "duration: 1.8e-4",
            &format!("duration: {:e}", 3e-7 * steps as f64),
        )
}

/// The prism squeezed between two platens with Coulomb friction μ = 0.3 (the top one pushed
/// down at 2 m/s): the contacts' work terms go through `ChunkExchange::all_gather`, and the
/// compressed facets read their tets' ε_V.
fn squeezed_prism(steps: u32) -> String {
    let text = prism(0.0, steps);
    let a = text.find("boundary: [").unwrap();
    let b = a + text[a..].find("],").unwrap() + 2;
    format!(
        "{}boundary: [\n        Platen(set: \"bottom\", dof: Z, value: 0.0, friction: 0.3),\n        Platen(set: \"top\", dof: Z, value: -2.0, ramp: 1e-5, friction: 0.3),\n    ],{}",
        &text[..a],
        &text[b..]
    )
}

/// Collectives among threads that play ranks: every rank calls them at the same point.
struct Board {
    posts: Mutex<Vec<Vec<Vec<f64>>>>,
    barrier: Barrier,
}

impl Board {
    fn new(ranks: usize) -> Self {
        Board {
            posts: Mutex::new(vec![vec![Vec::new(); ranks]; ranks]),
            barrier: Barrier::new(ranks),
        }
    }

    /// Rank `rank` sends `to[q]` to each rank q; returns what each rank sent it.
    fn all_to_all(&self, rank: usize, to: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        self.posts.lock().unwrap()[rank] = to;
        self.barrier.wait();
        let got = self
            .posts
            .lock()
            .unwrap()
            .iter()
            .map(|from| from[rank].clone())
            .collect();
        self.barrier.wait();
        got
    }

    fn all_gather(&self, rank: usize, mine: Vec<f64>) -> Vec<Vec<f64>> {
        let ranks = self.posts.lock().unwrap().len();
        self.all_to_all(rank, vec![mine; ranks])
    }
}

/// One rank of an owner-computes run (what the MPI transport does, through a [`Board`]).
struct OwnerRank {
    rank: usize,
    ranks: usize,
    owners: Vec<u32>,
    plan: OwnerPlan,
    board: Arc<Board>,
    /// Per kind of `all_gather_fixed`: this rank's length at its first call, and the calls.
    fixed: Mutex<Vec<(usize, usize, u64)>>,
    /// The calls whose length differed from the kind's first (the MPI transport would have
    /// split every rank's values wrongly); asserted in the main thread.
    changed: Mutex<Vec<String>>,
}

impl ChunkExchange for OwnerRank {
    fn owns(&self, chunk: usize) -> bool {
        self.owners[chunk] as usize == self.rank
    }
    fn advance(&self) -> Option<&Advance> {
        Some(&self.plan.advance)
    }
    fn halo(&self, u: &mut [f64]) {
        let to: Vec<Vec<f64>> = (0..self.ranks)
            .map(|q| {
                let mut out = Vec::new();
                self.plan.pack_u(q, u, &mut out);
                out
            })
            .collect();
        for (q, data) in self.board.all_to_all(self.rank, to).iter().enumerate() {
            self.plan.unpack_u(q, data, u);
        }
    }
    fn exchange(
        &self,
        slot_forces: Option<&mut [f64]>,
        facet_tv: &mut [f64],
        energy: &mut [f64],
        with_energy: bool,
    ) {
        if let Some(sf) = slot_forces {
            let to: Vec<Vec<f64>> = (0..self.ranks)
                .map(|q| {
                    let mut out = Vec::new();
                    self.plan.pack_slots(q, sf, &mut out);
                    self.plan.pack_tv(q, facet_tv, &mut out);
                    out
                })
                .collect();
            for (q, data) in self.board.all_to_all(self.rank, to).iter().enumerate() {
                let (slots, tv) = data.split_at(self.plan.recv_slots[q].len() * self.plan.ndof);
                self.plan.unpack_slots(q, slots, sf);
                self.plan.unpack_tv(q, tv, facet_tv);
            }
        }
        if with_energy {
            let mine: Vec<f64> = (0..energy.len())
                .filter(|&c| self.owns(c))
                .map(|c| energy[c])
                .collect();
            let all = self.board.all_gather(self.rank, mine);
            let mut pos = vec![0; self.ranks];
            for (c, e) in energy.iter_mut().enumerate() {
                let o = self.owners[c] as usize;
                *e = all[o][pos[o]];
                pos[o] += 1;
            }
        }
    }
    fn all_gather(&self, mine: &[f64]) -> Vec<f64> {
        self.board.all_gather(self.rank, mine.to_vec()).concat()
    }
    /// As the MPI transport, which exchanges a kind's lengths only once: the length of a kind
    /// must not change on a rank.
    fn all_gather_fixed(&self, mine: &[f64], kind: usize) -> Vec<f64> {
        let mut fixed = self.fixed.lock().unwrap();
        match fixed.iter_mut().find(|f| f.0 == kind) {
            Some(f) => {
                if f.1 != mine.len() {
                    self.changed.lock().unwrap().push(format!(
                        "kind {kind}: {} values, {} at the first call",
                        mine.len(),
                        f.1
                    ));
                }
                f.2 += 1;
            }
            None => fixed.push((kind, mine.len(), 1)),
        }
        drop(fixed);
        self.all_gather(mine)
    }
    fn gather_owned(&self, arrays: &mut [&mut [f64]], only: Option<&[u32]>, to_root: bool) {
        assert!(
            only.is_none() && !to_root,
            "the test gathers whole arrays to every rank"
        );
        let own = self.plan.advance.owned_dofs(self.plan.ndof);
        for a in arrays.iter_mut() {
            let all = self.board.all_gather(self.rank, a[own.clone()].to_vec());
            let mut at = 0;
            for v in all {
                a[at..at + v.len()].copy_from_slice(&v);
                at += v.len();
            }
            assert_eq!(at, a.len(), "the owned DOFs tile the domain");
        }
    }
}

/// What a rank (or the one process) leaves after each step and at the end, per part.
#[derive(Debug, PartialEq)]
struct Trace {
    /// Per step, per part: the ledger and the kinetic energies, as bits.
    steps: Vec<Vec<[u64; 8]>>,
    /// Per part: the whole state at the end (u, v, a, du, f_int, f_ext, reaction), as bits.
    state: Vec<Vec<Vec<u64>>>,
    /// Per part: the volumetric strains ε_V of the tets the rank's facets read (all on one
    /// process): (tet, bits).
    eps_v: Vec<Vec<(u32, u64)>>,
    /// The integrator's own history columns at the end ([`Stepper::record`]: GC's and PH's
    /// interface energy, jump, drift, PH's stored energy, invariant drift, residual), as bits.
    ///
    /// [`Stepper::record`]: ldpm_engine::integrator::Stepper::record
    row: Vec<u64>,
}

fn bits(l: &Ledger, k: &KineticEnergies) -> [u64; 8] {
    [
        l.internal_work,
        l.external_work,
        l.damping_work,
        l.interface_work,
        l.initial_kinetic,
        k.plain,
        k.half_step,
        k.shadow,
    ]
    .map(f64::to_bits)
}

/// The seven state arrays of a part.
fn arrays(s: &ldpm_engine::integrator::State) -> [&Vec<f64>; 7] {
    s.per_dof()
}

/// Advance `steps` macro steps (the stored energy with the forces every 7th step, as
/// recorded steps have it), tracing every part's ledger and kinetic energies; `before_gather`
/// sees the state before the final gather.
fn advance(
    prep: &mut ldpm_engine::run::Prepared,
    steps: u32,
    before_gather: &mut dyn FnMut(&ldpm_engine::run::Prepared),
) -> Trace {
    let h = prep.stepper.macro_step();
    let mut trace = Vec::new();
    for n in 0..steps {
        for p in prep.stepper.parts() {
            p.domain.want_stored_energy(n % 7 == 6);
        }
        prep.stepper.advance(n as f64 * h);
        let parts = prep.stepper.parts();
        trace.push(
            parts
                .iter()
                .map(|p| bits(&p.state.ledger, &p.domain.kinetic_energies(p.state)))
                .collect(),
        );
    }
    before_gather(prep);
    prep.stepper
        .gather_state(ldpm_engine::integrator::Gather::Everywhere);
    let parts = prep.stepper.parts();
    let state = parts
        .iter()
        .map(|p| {
            arrays(p.state)
                .iter()
                .map(|a| a.iter().map(|x| x.to_bits()).collect())
                .collect()
        })
        .collect();
    let eps_v = parts
        .iter()
        .map(|p| {
            let d = p.domain;
            let eps = d.volumetric_strains();
            let tets: Vec<u32> = match d.needed_tets() {
                Some(t) => t.to_vec(),
                None => (0..eps.len() as u32).collect(),
            };
            tets.iter()
                .map(|&t| (t, eps[t as usize].to_bits()))
                .collect()
        })
        .collect();
    let mut row = Vec::new();
    prep.stepper.record(&mut row);
    Trace {
        steps: trace,
        state,
        eps_v,
        row: row.iter().map(|x| x.to_bits()).collect(),
    }
}

/// Per rank: the trace; per part, the particles it neither advanced nor received whose u was
/// still the initial one before the gather (and how many there were), the first (array, DOF)
/// it advances whose value differed from the one process's before the gather, and how many
/// particles it advanced; per part, the fixed-length all-gathers whose length changed, and
/// how many such calls there were.
struct RankRun {
    trace: Trace,
    untouched: Vec<(usize, usize)>,
    advanced_differs: Vec<Option<(usize, usize)>>,
    advanced: Vec<usize>,
    fixed_changed: Vec<Vec<String>>,
    fixed_calls: Vec<u64>,
}

fn rank_run(text: &str, rank: usize, ranks: usize, boards: &[Arc<Board>], one: &Trace) -> RankRun {
    let steps = one.steps.len() as u32;
    let mut prep = common::prepared(text);
    let mut exchanges: Vec<Arc<OwnerRank>> = Vec::new();
    assert!(prep.stepper.owner_computes());
    let u0: Vec<Vec<f64>> = prep
        .stepper
        .parts()
        .iter()
        .map(|p| p.state.u.clone())
        .collect();
    let plans: Vec<OwnerPlan> = {
        let h = prep.stepper.macro_step();
        let parts = prep.stepper.parts();
        let levels: Vec<LevelView<'_>> = parts
            .iter()
            .map(|p| LevelView::of(p.domain, (h / p.state.dt).round().max(1.0) as u32))
            .collect();
        let dec = partition(&levels, prep.scene.model.x0.len(), ranks);
        parts
            .iter()
            .zip(&levels)
            .enumerate()
            .map(|(k, (p, level))| {
                let d = p.domain;
                let owned: Vec<_> = (0..ranks as u32)
                    .map(|r| dec.owned_range(level, r).expect("key ranges"))
                    .collect();
                let plan = OwnerPlan::new(
                    &d.assembly,
                    &dec.chunk_owner[k],
                    &Reads::of(d),
                    &owned,
                    d.ndof,
                    rank as u32,
                );
                let x = Arc::new(OwnerRank {
                    rank,
                    ranks,
                    owners: dec.chunk_owner[k].clone(),
                    plan: plan.clone(),
                    board: boards[k].clone(),
                    fixed: Mutex::new(Vec::new()),
                    changed: Mutex::new(Vec::new()),
                });
                exchanges.push(x.clone());
                assert!(d.set_exchange(x).is_ok());
                plan
            })
            .collect()
    };
    prep.stepper.each_domain_mut(&mut |d| d.keep_own_chunks());
    let n_parts = plans.len();
    let mut untouched = vec![(0, 0); n_parts];
    let mut advanced_differs = vec![None; n_parts];
    let trace = advance(&mut prep, steps, &mut |prep| {
        for (k, (p, plan)) in prep.stepper.parts().iter().zip(&plans).enumerate() {
            // The particles this rank neither advances nor receives kept their initial u.
            let nd = plan.ndof;
            let received: std::collections::BTreeSet<u32> =
                plan.recv_u.iter().flatten().copied().collect();
            let u = &p.state.u;
            let far: Vec<usize> = (0..u.len() / nd)
                .filter(|&q| !plan.advance.advanced.contains(&q) && !received.contains(&(q as u32)))
                .collect();
            let same = far
                .iter()
                .filter(|&&q| u[q * nd..q * nd + nd] == u0[k][q * nd..q * nd + nd])
                .count();
            untouched[k] = (same, far.len());
            // Every DOF it advances has the one-process bits already (the tail of its last
            // chunk too, which another rank owns).
            let dofs = plan.advance.advanced_dofs(nd);
            for (j, a) in arrays(p.state).iter().enumerate() {
                if let Some(i) = (dofs.clone()).find(|&i| a[i].to_bits() != one.state[k][j][i]) {
                    advanced_differs[k].get_or_insert((j, i));
                }
            }
        }
    });
    RankRun {
        trace,
        untouched,
        advanced_differs,
        advanced: plans.iter().map(|p| p.advance.advanced.len()).collect(),
        fixed_changed: exchanges
            .iter()
            .map(|x| x.changed.lock().unwrap().clone())
            .collect(),
        fixed_calls: exchanges
            .iter()
            .map(|x| x.fixed.lock().unwrap().iter().map(|f| f.2).sum())
            .collect(),
    }
}

fn play(text: &str, ranks: usize, one: &Trace) -> Vec<RankRun> {
    let boards: Vec<Arc<Board>> = (0..one.state.len())
        .map(|_| Arc::new(Board::new(ranks)))
        .collect();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..ranks)
            .map(|rank| {
                let boards = &boards;
                s.spawn(move || {
                    let exec = Exec::with_threads(1 + rank % 2).unwrap();
                    exec.install(|| rank_run(text, rank, ranks, boards, one))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

fn owner_computes_is_the_one_process_run(text: &str) {
    owner_computes_is_the_one_process_run_over(text, 60);
}

/// [`owner_computes_is_the_one_process_run`] over `steps` macro steps.
fn owner_computes_is_the_one_process_run_over(text: &str, steps: u32) {
    let text = text.to_string();
    let one = advance(&mut common::prepared(&text), steps, &mut |_| {});
    for ranks in [2, 3, 5] {
        let runs = play(&text, ranks, &one);
        for (rank, r) in runs.iter().enumerate() {
            assert_eq!(r.trace.steps.len(), one.steps.len());
            for (n, (a, b)) in r.trace.steps.iter().zip(&one.steps).enumerate() {
                assert_eq!(
                    a,
                    b,
                    "{ranks} ranks, rank {rank}: ledgers and kinetic energies after step {}",
                    n + 1
                );
            }
            assert!(
                r.trace.eps_v.iter().any(|e| !e.is_empty()),
                "{ranks} ranks, rank {rank}: its facets read no tet"
            );
            // Some part has particles this rank neither advances nor receives (a small fine
            // side may be all halo on two ranks): the test sees what is left alone.
            assert!(
                r.untouched.iter().any(|&(_, far)| far > 0),
                "{ranks} ranks, rank {rank}: every particle of every part touched"
            );
            for (k, changed) in r.fixed_changed.iter().enumerate() {
                assert!(
                    changed.is_empty(),
                    "{ranks} ranks, rank {rank}, part {k}: fixed-length all-gathers changed length: {changed:?}"
                );
                assert!(r.fixed_calls[k] > 0, "part {k}: no fixed-length all-gather");
            }
            assert_eq!(
                r.trace.row, one.row,
                "{ranks} ranks, rank {rank}: the integrator's columns"
            );
            for (k, part) in r.trace.state.iter().enumerate() {
                for (j, (a, b)) in part.iter().zip(&one.state[k]).enumerate() {
                    let first = a.iter().zip(b).position(|(x, y)| x != y);
                    assert_eq!(
                        first, None,
                        "{ranks} ranks, rank {rank}, part {k}: gathered array {j} differs at DOF {first:?}"
                    );
                }
                // The tets its facets read had the u of all their vertices: the one-process ε_V.
                for &(t, e) in &r.trace.eps_v[k] {
                    assert_eq!(
                        e, one.eps_v[k][t as usize].1,
                        "{ranks} ranks, rank {rank}, part {k}: ε_V of tet {t}"
                    );
                }
                assert_eq!(
                    r.advanced_differs[k], None,
                    "{ranks} ranks, rank {rank}, part {k}: (array, DOF) advanced before the gather"
                );
                let (same, far) = r.untouched[k];
                assert_eq!(same, far, "{ranks} ranks, rank {rank}, part {k}: particles it neither advances nor receives were left at their initial u");
            }
        }
        // Each particle of a part is advanced once, but for the tails of the ranks' last chunks.
        for k in 0..one.state.len() {
            let np = one.state[k][0].len() / 6;
            let advanced: usize = runs.iter().map(|r| r.advanced[k]).sum();
            assert!(
                advanced >= np && advanced <= np + ranks * 86,
                "part {k}: {advanced} advanced of {np}"
            );
        }
    }
}

#[test]
fn owner_computes_on_2_3_5_ranks_gives_the_one_process_ledger_and_state() {
    owner_computes_is_the_one_process_run(&prism(0.0, 60));
}

#[test]
fn owner_computes_with_damping_gives_the_one_process_ledger_and_state() {
    owner_computes_is_the_one_process_run(&prism(200.0, 60));
}

#[test]
fn owner_computes_with_friction_platens_gives_the_one_process_ledger_and_state() {
    let text = squeezed_prism(60);
    // The platens hold the end faces: the scene really has contacts, and they slide.
    let prep = common::prepared(&text);
    assert!(!prep.stepper.parts()[0].domain.friction.is_empty());
    owner_computes_is_the_one_process_run(&text);
}

/// The Polymer prism of tests/data/mpi struck at 40 m/s: a law with a volumetric stress, whose
/// tet forces read the A ℓ t_V of every facet of the tets at a rank's particles (sent by their
/// chunks' owners with the slot forces).
#[test]
fn owner_computes_with_a_volumetric_stress_gives_the_one_process_ledger_and_state() {
    let text = include_str!("data/mpi/polymer-cd.ron");
    assert!(common::prepared(text).stepper.parts()[0]
        .domain
        .has_volumetric_stress());
    owner_computes_is_the_one_process_run(text);
}

/// The dog-bone of tests/data/mpi with GravouilCombescure on two levels (the fine neck S at
/// 1e-7 s, L at 4 times that): the link (multipliers, link accelerations, interface powers,
/// the velocity jump and drift) computed by the owners of the interface particles.
#[test]
fn owner_computes_gravouil_combescure_gives_the_one_process_ledgers_and_states() {
    let text = include_str!("data/mpi/dogbone-gc.ron");
    let prep = common::prepared(text);
    assert_eq!(prep.stepper.parts().len(), 2, "two levels");
    owner_computes_is_the_one_process_run(text);
}

/// The cracking prism of tests/data/mpi with PrakashHjelmstad (S at 2.5e-7 s, L at twice
/// that): the free pass and the chord iterations roll S back (state and material history)
/// and redo it, on every rank alike; the link, the interface powers (added in the
/// one-process order once the pass that stands is known), the residual and C by the owners of
/// the interface particles; the interface problem on every rank.
#[test]
fn owner_computes_prakash_hjelmstad_gives_the_one_process_ledgers_and_states() {
    let text = include_str!("data/mpi/prism-crack-ph.ron");
    assert_ph_iterates(text);
    owner_computes_is_the_one_process_run(text);
}

/// The same with the Linear multiplier (Λ interpolated over the window: every substep's force
/// has both Λ_n and Λ_{n+1}, and only the last substep enters the constraint).
#[test]
fn owner_computes_prakash_hjelmstad_linear_gives_the_one_process_ledgers_and_states() {
    let text = include_str!("data/mpi/prism-crack-ph.ron").replace(
        "PrakashHjelmstad(dt: 2.5e-7, ratio: 2)",
        "PrakashHjelmstad(dt: 2.5e-7, ratio: 2, multiplier: Linear)",
    );
    assert_ph_iterates(&text);
    owner_computes_is_the_one_process_run(&text);
}

/// Within the 60 steps the tests compare, the prism cracks at the interface and PH iterates
/// on the constraint (so the roll-backs are exercised).
fn assert_ph_iterates(text: &str) {
    let mut prep = common::prepared(text);
    assert_eq!(prep.stepper.parts().len(), 2, "two sides");
    let h = prep.stepper.macro_step();
    for n in 0..60 {
        prep.stepper.advance(n as f64 * h);
    }
    let report = prep.stepper.report();
    let iterations = report
        .iter()
        .find(|(k, _)| *k == "interface_iterations")
        .map(|r| r.1)
        .unwrap();
    assert!(iterations > 0.0, "{report:?}");
}

/// The dog-bone with GravouilCombescure on the automatic ladder of levels (`ByStableStep()`:
/// four levels, 1e-7 to 8e-7 s): a middle level's exchange serves two links (the one below
/// it as L, the one above it as S), each with its own interface rows.
#[test]
fn owner_computes_gravouil_combescure_on_four_levels_gives_the_one_process_run() {
    let text = include_str!("data/mpi/dogbone-gc.ron").replace(
        "splitter: ByStableStep(threshold: 4.5e-7)",
        "splitter: ByStableStep()",
    );
    let prep = common::prepared(&text);
    assert_eq!(prep.stepper.parts().len(), 4, "four levels");
    owner_computes_is_the_one_process_run_over(&text, 30);
}
