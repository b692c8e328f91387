//! The engine side of distributed runs without MPI (`Domain::set_exchange`,
//! `ldpm_engine::dist::ChunkExchange`): two domains of one model play two ranks in one process.
//! "Rank 1" evaluates the odd chunks and records its slot forces and energy partials; "rank 0"
//! evaluates the even chunks and completes the odd ones from that record. Rank 0's internal
//! forces and stored energy are then the bits of a domain that evaluated everything, and the
//! chunks it does not own were really skipped (their tractions stay untouched). With Polymer
//! (a law with a volumetric stress) the facets' A ℓ t_V ride with the slot forces; and the
//! facet state a checkpoint saves is gathered from the owners (`ChunkExchange::gather_chunks`),
//! so rank 0's `save_domain` writes the one-domain bytes. With the partition of a distributed
//! run, the reduced exchange of `ForcePlan` (boundary slots and interior particles' finished
//! sums) gives every rank the one-domain forces bit for bit. A rank computes the volumetric
//! strains ε_V of only the tets its chunks' facets read (`Domain::needed_tets`): threads that
//! play 2 and 3 ranks of the Polymer prisms of tests/data/mpi (CD, and GC on two levels)
//! through a real all-gather step for step as one process does, and rank 0 writes the
//! one-process checkpoint (each tet's ε_V gathered from a rank that computes it).

mod common;

use ldpm_engine::dist::{ChunkExchange, ChunkMove, ForcePlan, LevelView, Owners, Rebalance};
use ldpm_engine::exec::Exec;
use ldpm_engine::mesh::NO_TET;
use ldpm_engine::model::Domain;
use std::ops::Range;
use std::sync::{Arc, Barrier, Mutex};

const POLYMER: &str = r#"(
    mesh: Ldpm(shape: Box(size: (0.04, 0.04, 0.08)), d_min: 0.005, d_max: 0.010, seed: 1),
    materials: [(law: Polymer(e: 3e9, nu: 0.35))],
    integrator: CentralDifference(dt: 1e-7),
    duration: 1e-7,
    output: (history: false),
)"#;

const SCENE: &str = r#"(
    mesh: CubicLattice(n: (20, 20, 20), spacing: 0.01),
    materials: [(law: DamageLattice())],
    integrator: CentralDifference(dt: 1e-7),
    duration: 1e-7,
    output: (history: false),
)"#;

/// What "rank 1" hands to "rank 0": the slot-force buffer, the A ℓ t_V buffer, the energy
/// partials and the arrays of its `gather_chunks` calls.
#[derive(Default)]
struct Record {
    forces: Vec<f64>,
    tv: Vec<f64>,
    energy: Vec<f64>,
    gathered: Vec<Vec<f64>>,
}

/// A fake rank: owns the chunks of one parity; either records its results or completes the
/// other parity's from the record.
struct Fake {
    parity: usize,
    record: Arc<Mutex<Record>>,
    spans: Vec<std::ops::Range<usize>>,
    tv_spans: Vec<std::ops::Range<usize>>,
    calls: Mutex<u32>,
}

impl ChunkExchange for Fake {
    fn owns(&self, chunk: usize) -> bool {
        chunk % 2 == self.parity
    }
    fn exchange(
        &self,
        slot_forces: Option<&mut [f64]>,
        facet_tv: &mut [f64],
        energy: &mut [f64],
        with_energy: bool,
    ) {
        *self.calls.lock().unwrap() += 1;
        let mut r = self.record.lock().unwrap();
        if self.parity == 1 {
            if let Some(sf) = slot_forces {
                r.forces = sf.to_vec();
                r.tv = facet_tv.to_vec();
            }
            if with_energy {
                r.energy = energy.to_vec();
            }
            return;
        }
        let mut slot_forces = slot_forces;
        for (c, span) in self.spans.iter().enumerate() {
            if self.owns(c) {
                continue;
            }
            if let Some(sf) = slot_forces.as_deref_mut() {
                sf[span.clone()].copy_from_slice(&r.forces[span.clone()]);
                let tv = self.tv_spans[c].clone();
                if !tv.is_empty() {
                    facet_tv[tv.clone()].copy_from_slice(&r.tv[tv]);
                }
            }
            if with_energy {
                energy[c] = r.energy[c];
            }
        }
    }
    fn gather_chunks(&self, data: &mut [f64], spans: &[std::ops::Range<usize>]) {
        let mut r = self.record.lock().unwrap();
        if self.parity == 1 {
            r.gathered.push(data.to_vec());
            return;
        }
        let theirs = r.gathered.remove(0);
        for (c, s) in spans.iter().enumerate() {
            if !self.owns(c) {
                data[s.clone()].copy_from_slice(&theirs[s.clone()]);
            }
        }
    }
}

#[test]
fn two_fake_ranks_give_the_forces_and_energy_of_one_domain_bit_for_bit() {
    two_fake_ranks(SCENE);
}

#[test]
fn two_fake_ranks_give_the_polymer_forces_with_volumetric_stresses_bit_for_bit() {
    two_fake_ranks(POLYMER);
}

fn two_fake_ranks(text: &str) {
    let scene = common::scene(text);
    let model = &scene.model;
    let mut reference = Domain::whole(model);
    let mut rank0 = Domain::whole(model);
    let mut rank1 = Domain::whole(model);
    let chunks = reference.assembly.n_chunks();
    assert!(chunks >= 8, "{chunks} chunks");
    let spans: Vec<_> = (0..chunks)
        .map(|c| reference.assembly.chunk_force_span(c, reference.ndof))
        .collect();
    let record = Arc::new(Mutex::new(Record::default()));
    let fake = |parity| {
        Arc::new(Fake {
            parity,
            record: record.clone(),
            spans: spans.clone(),
            tv_spans: reference.chunk_tv_spans(),
            calls: Mutex::new(0),
        })
    };
    let (f0, f1) = (fake(0), fake(1));
    assert!(rank0.set_exchange(f0.clone()).is_ok());
    assert!(rank1.set_exchange(f1.clone()).is_ok());
    assert!(
        rank0.set_exchange(fake(0)).is_err(),
        "an exchange is set once"
    );
    let u = cracking_field(&reference);
    let n = u.len();
    let (mut fr, mut f0v, mut f1v) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for d in [&reference, &rank0, &rank1] {
        d.want_stored_energy(true);
    }
    reference.internal_forces(&u, 1e-7, &mut fr);
    rank1.internal_forces(&u, 1e-7, &mut f1v);
    rank0.internal_forces(&u, 1e-7, &mut f0v);
    assert!(fr.iter().any(|&f| f != 0.0));
    assert_eq!(
        fr.iter().map(|f| f.to_bits()).collect::<Vec<_>>(),
        f0v.iter().map(|f| f.to_bits()).collect::<Vec<_>>(),
        "rank 0's forces are the one-domain bits"
    );
    assert_ne!(fr, f1v, "rank 1 alone has only half the chunks");
    let e = reference.stored_energy(&u);
    assert!(e > 0.0);
    assert_eq!(e.to_bits(), rank0.stored_energy(&u).to_bits());
    // The chunks rank 0 does not own were skipped: their tractions are still zero, the owned
    // ones are the reference's.
    let chunk_facets = ldpm_engine::dist::LevelView::of(&reference, 1).chunk_facets();
    for (c, r) in chunk_facets.iter().enumerate() {
        let mine = rank0.sigma[r.clone()] == reference.sigma[r.clone()];
        if c % 2 == 0 {
            assert!(mine, "chunk {c}: owned, evaluated");
        } else {
            assert!(
                rank0.sigma[r.clone()].iter().all(|s| *s == [0.0; 3]),
                "chunk {c}: not owned, skipped"
            );
        }
    }
    // A stored-energy pass of its own exchanges energies only (both ranks, in turn).
    rank1.stored_energy_pass(&u);
    assert_eq!(
        rank0.stored_energy_pass(&u).to_bits(),
        reference.stored_energy_pass(&u).to_bits()
    );
    assert_eq!(*f0.calls.lock().unwrap(), 2);
    assert_eq!(*f1.calls.lock().unwrap(), 2);
    // The facet state a checkpoint saves: not current on rank 0 for the chunks of rank 1, it
    // is gathered (rank 1 hands its arrays over first), and rank 0 writes the one-domain bytes.
    assert_ne!(rank0.sigma, reference.sigma);
    let save = |d: &Domain| {
        let mut w = ldpm_engine::checkpoint::Writer::new();
        ldpm_engine::checkpoint::save_domain(&mut w, d);
        w.buf
    };
    save(&rank1);
    assert!(
        save(&rank0) == save(&reference),
        "rank 0's checkpoint bytes"
    );
    // Polymer's volumetric stresses were exchanged (its tet forces are in the bits above).
    let tv_values: usize = reference.chunk_tv_spans().iter().map(|s| s.len()).sum();
    let volumetric = reference.has_volumetric_stress();
    assert_eq!(volumetric, tv_values == reference.facets.len());
    assert_eq!(volumetric, text == POLYMER);
}

/// A displacement field that cracks some facets: a stretch along x with a twist.
fn cracking_field(d: &Domain) -> Vec<f64> {
    (0..d.n_dofs())
        .map(|k| {
            let x = d.x0[k / 6];
            match k % 6 {
                0 => 4e-4 * x.x + 1e-5 * (x.y * 97.0).sin(),
                1 => 1e-5 * (x.z * 53.0).cos(),
                5 => 1e-3 * x.x,
                _ => 0.0,
            }
        })
        .collect()
}

/// A fake rank of a real partition that exchanges what [`ForcePlan`] says: it posts its own
/// packed values to the board, and completes the other ranks' from theirs.
struct PlanRank {
    rank: usize,
    owners: Vec<u32>,
    plan: Arc<ForcePlan>,
    board: Arc<Mutex<Vec<Vec<f64>>>>,
}

impl ChunkExchange for PlanRank {
    fn owns(&self, chunk: usize) -> bool {
        self.owners[chunk] as usize == self.rank
    }
    fn exchange(
        &self,
        slot_forces: Option<&mut [f64]>,
        _facet_tv: &mut [f64],
        _energy: &mut [f64],
        _with_energy: bool,
    ) {
        let Some(sf) = slot_forces else { return };
        let mut board = self.board.lock().unwrap();
        let mut mine = Vec::new();
        self.plan.pack(self.rank, sf, &mut mine);
        assert_eq!(mine.len(), self.plan.len(self.rank));
        board[self.rank] = mine;
        for (r, data) in board.iter().enumerate() {
            if r != self.rank && data.len() == self.plan.len(r) {
                self.plan.unpack(r, data, sf);
            }
        }
    }
}

/// With the partition a distributed run uses (2, 3 and 5 ranks), every rank that receives the
/// others' boundary slots and interior particles' finished sums ([`ForcePlan`]) gets the
/// one-domain forces bit for bit; the ranks send between one force per particle and all their
/// slots.
#[test]
fn boundary_slots_and_interior_sums_give_the_one_domain_forces_bit_for_bit() {
    let scene = common::scene(SCENE);
    let model = &scene.model;
    let mut reference = Domain::whole(model);
    let u = cracking_field(&reference);
    // Every domain first evaluates a half-way field on its own, so that the slots of the
    // chunks a rank does not own hold stale forces when it exchanges (what `unpack` must
    // overwrite or zero), and the material history is the reference's.
    let half: Vec<f64> = u.iter().map(|x| 0.5 * x).collect();
    let mut fr = vec![0.0; u.len()];
    reference.internal_forces(&half, 1e-7, &mut fr);
    reference.internal_forces(&u, 1e-7, &mut fr);
    assert!(fr.iter().any(|&f| f != 0.0));
    let bits = |f: &[f64]| f.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let slot_values = reference.assembly.n_slots() * reference.ndof;
    for ranks in [2usize, 3, 5] {
        let level = ldpm_engine::dist::LevelView::of(&reference, 1);
        let d = ldpm_engine::dist::partition(&[level], model.x0.len(), ranks);
        let owners = d.chunk_owner[0].clone();
        let plan = Arc::new(ForcePlan::new(&reference.assembly, &owners, ranks, 6));
        let sent: usize = (0..ranks).map(|r| plan.len(r)).sum();
        // Each particle's force reaches the others once (a sum) or as its ≥ 2 split slots.
        let np = model.x0.len();
        assert!(
            6 * np <= sent && sent < slot_values,
            "{ranks} ranks send {sent} values: {np} particles, {slot_values} slot values"
        );
        let interior: usize = (0..ranks).map(|r| plan.interior(r)).sum();
        assert!(interior > 0 && interior < model.x0.len());
        // Each rank in turn is the last to exchange (so it sees everyone's values).
        for last in 0..ranks {
            let board = Arc::new(Mutex::new(vec![Vec::new(); ranks]));
            let mut forces = vec![0.0; u.len()];
            for r in (0..ranks).filter(|&r| r != last).chain([last]) {
                let mut dom = Domain::whole(model);
                dom.internal_forces(&half, 1e-7, &mut forces);
                let x = PlanRank {
                    rank: r,
                    owners: owners.clone(),
                    plan: plan.clone(),
                    board: board.clone(),
                };
                assert!(dom.set_exchange(Arc::new(x)).is_ok());
                dom.internal_forces(&u, 1e-7, &mut forces);
            }
            let differ = bits(&fr)
                .iter()
                .zip(bits(&forces))
                .filter(|(a, b)| **a != *b)
                .count();
            assert_eq!(
                differ, 0,
                "{ranks} ranks: rank {last}'s forces differ from the one-domain bits"
            );
        }
    }
}

/// An all-gather among threads that play ranks: each posts its values, all wait, each reads
/// everyone's (a collective: every rank calls it at the same point).
struct Board {
    posts: Mutex<Vec<Vec<f64>>>,
    barrier: Barrier,
}

impl Board {
    fn new(ranks: usize) -> Self {
        Board {
            posts: Mutex::new(vec![Vec::new(); ranks]),
            barrier: Barrier::new(ranks),
        }
    }

    fn all_gather(&self, rank: usize, mine: Vec<f64>) -> Vec<Vec<f64>> {
        self.posts.lock().unwrap()[rank] = mine;
        self.barrier.wait();
        let all = self.posts.lock().unwrap().clone();
        self.barrier.wait();
        all
    }
}

/// One rank of a thread-played distributed run, exchanging what the MPI transport does (the
/// `ForcePlan` values, the A ℓ t_V of its chunks, its energy partials; a checkpoint's gather
/// to rank 0 only), through a [`Board`].
struct ThreadRank {
    rank: usize,
    ranks: usize,
    /// The chunk owners, their lists and plan (replaced when chunks move).
    layout: Mutex<Layout>,
    /// With rebalancing: the owners that move (rotated every few evaluations).
    moving: Option<Owners>,
    assembly: ldpm_engine::model::Assembly,
    ndof: usize,
    tv_spans: Vec<Range<usize>>,
    board: Arc<Board>,
}

/// What goes where under one set of owners.
struct Layout {
    owners: Vec<u32>,
    /// Per rank: its chunks, ascending.
    chunks: Vec<Vec<usize>>,
    plan: ForcePlan,
}

impl Layout {
    fn new(
        assembly: &ldpm_engine::model::Assembly,
        ndof: usize,
        owners: &[u32],
        ranks: usize,
    ) -> Self {
        Layout {
            owners: owners.to_vec(),
            chunks: ldpm_engine::dist::chunks_by_rank(owners, ranks),
            plan: ForcePlan::new(assembly, owners, ranks, ndof),
        }
    }
}

impl ThreadRank {
    fn new(rank: usize, ranks: usize, domain: &Domain, owners: &[u32], board: Arc<Board>) -> Self {
        ThreadRank {
            rank,
            ranks,
            layout: Mutex::new(Layout::new(&domain.assembly, domain.ndof, owners, ranks)),
            moving: None,
            assembly: domain.assembly.layout_only(),
            ndof: domain.ndof,
            tv_spans: domain.chunk_tv_spans(),
            board,
        }
    }

    /// The same rank with every chunk given to the next rank every `every` macro steps
    /// (`Rebalance::rotate`).
    fn rotating(mut self, every: u64) -> Self {
        let owners = self.layout.lock().unwrap().owners.clone();
        let n = owners.len() as u32;
        let params = Rebalance {
            every,
            rotate: true,
            ..Rebalance::default()
        };
        self.moving = Some(Owners::new(
            self.rank as u32,
            self.ranks,
            &owners,
            (0..n).collect(),
            params,
        ));
        self
    }
}

impl ChunkExchange for ThreadRank {
    fn owns(&self, chunk: usize) -> bool {
        match &self.moving {
            Some(o) => o.owns(chunk),
            None => self.layout.lock().unwrap().owners[chunk] as usize == self.rank,
        }
    }
    fn owners(&self) -> Option<&Owners> {
        self.moving.as_ref()
    }
    fn send_chunks(&self, data: &[f64], spans: &[Range<usize>], moves: &[ChunkMove]) -> Vec<f64> {
        let me = self.rank as u32;
        let mine: Vec<f64> = moves
            .iter()
            .filter(|m| m.from == me)
            .flat_map(|m| data[spans[m.chunk as usize].clone()].iter().copied())
            .collect();
        let all = self.board.all_gather(self.rank, mine);
        let mut pos = vec![0usize; self.ranks];
        let mut out = Vec::new();
        for m in moves {
            let n = spans[m.chunk as usize].len();
            let p = &mut pos[m.from as usize];
            if m.to == me {
                out.extend_from_slice(&all[m.from as usize][*p..*p + n]);
            }
            *p += n;
        }
        out
    }
    fn commit_moves(&self) {
        if let Some(new) = self.moving.as_ref().and_then(Owners::commit) {
            *self.layout.lock().unwrap() = Layout::new(&self.assembly, self.ndof, &new, self.ranks);
        }
    }
    fn exchange(
        &self,
        slot_forces: Option<&mut [f64]>,
        facet_tv: &mut [f64],
        energy: &mut [f64],
        with_energy: bool,
    ) {
        if let Some(o) = self.moving.as_ref().filter(|_| slot_forces.is_some()) {
            if o.due() {
                // Rotation ignores the times.
                o.decide(&vec![0; o.len()]);
            }
        }
        let layout = self.layout.lock().unwrap();
        let (chunks, plan) = (&layout.chunks, &layout.plan);
        let tv = slot_forces.is_some() && !facet_tv.is_empty();
        let mut mine = Vec::new();
        if let Some(sf) = &slot_forces {
            plan.pack(self.rank, sf, &mut mine);
        }
        if tv {
            for &c in &chunks[self.rank] {
                mine.extend_from_slice(&facet_tv[self.tv_spans[c].clone()]);
            }
        }
        if with_energy {
            mine.extend(chunks[self.rank].iter().map(|&c| energy[c]));
        }
        let all = self.board.all_gather(self.rank, mine);
        let mut slot_forces = slot_forces;
        for (r, data) in all.iter().enumerate().filter(|(r, _)| *r != self.rank) {
            let mut pos = 0;
            if let Some(sf) = slot_forces.as_deref_mut() {
                pos = plan.len(r);
                plan.unpack(r, &data[..pos], sf);
            }
            if tv {
                for &c in &chunks[r] {
                    let span = self.tv_spans[c].clone();
                    let n = span.len();
                    facet_tv[span].copy_from_slice(&data[pos..pos + n]);
                    pos += n;
                }
            }
            if with_energy {
                for &c in &chunks[r] {
                    energy[c] = data[pos];
                    pos += 1;
                }
            }
            assert_eq!(pos, data.len(), "all of rank {r}'s values read");
        }
    }
    fn gather_chunks(&self, data: &mut [f64], spans: &[Range<usize>]) {
        let layout = self.layout.lock().unwrap();
        let chunks = &layout.chunks;
        let mine: Vec<f64> = chunks[self.rank]
            .iter()
            .flat_map(|&c| data[spans[c].clone()].iter().copied())
            .collect();
        let all = self.board.all_gather(self.rank, mine);
        if self.rank != 0 {
            return;
        }
        for (r, theirs) in all.iter().enumerate().skip(1) {
            let mut pos = 0;
            for &c in &chunks[r] {
                let n = spans[c].len();
                data[spans[c].clone()].copy_from_slice(&theirs[pos..pos + n]);
                pos += n;
            }
        }
    }
}

/// A scene of tests/data/mpi with its exchanges set as a distributed run sets them on `rank`
/// of `ranks` (the same partition: `dist::partition` of every part's chunks, weighted by
/// evaluations per coarse step); `boards` one per part, shared by the ranks. Also per part,
/// per chunk: whether the rank owns it. With `keep_own`, each rank keeps only its own chunks'
/// facets, as a distributed run does (`Domain::keep_own_chunks`); without, every facet.
fn rank_of(
    text: &str,
    rank: usize,
    ranks: usize,
    boards: &[Arc<Board>],
    rotate_every: Option<u64>,
    keep_own: bool,
) -> (ldpm_engine::run::Prepared, Vec<Vec<bool>>) {
    let prep = common::prepared(text);
    let d;
    {
        let h = prep.stepper.macro_step();
        let parts = prep.stepper.parts();
        let levels: Vec<LevelView<'_>> = parts
            .iter()
            .map(|p| LevelView::of(p.domain, (h / p.state.dt).round().max(1.0) as u32))
            .collect();
        d = ldpm_engine::dist::partition(&levels, prep.scene.model.x0.len(), ranks);
        assert_eq!(boards.len(), parts.len());
        for ((p, owners), board) in parts.iter().zip(&d.chunk_owner).zip(boards) {
            let mut x = ThreadRank::new(rank, ranks, p.domain, owners, board.clone());
            if let Some(every) = rotate_every {
                x = x.rotating(every);
            }
            assert!(p.domain.set_exchange(Arc::new(x)).is_ok());
        }
    }
    let mut prep = prep;
    if keep_own {
        prep.stepper.each_domain_mut(&mut |d| d.keep_own_chunks());
    }
    let mine = d
        .chunk_owner
        .iter()
        .map(|o| o.iter().map(|&r| r as usize == rank).collect())
        .collect();
    (prep, mine)
}

/// Run `rank_run(rank)` for every rank below `ranks` on a thread of its own, each in a pool
/// of its own (1 or 2 threads: the bits do not depend on it), and collect what they return in
/// rank order.
fn play_ranks<T: Send>(ranks: usize, rank_run: impl Fn(usize) -> T + Sync) -> Vec<T> {
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..ranks)
            .map(|rank| {
                let rank_run = &rank_run;
                s.spawn(move || {
                    let exec = Exec::with_threads(1 + rank % 2).unwrap();
                    exec.install(|| rank_run(rank))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

/// What a run leaves to compare: per part u, v, the stored energy, every tet's ε_V, the
/// needed tets and the tets the rank's chunks read; and the checkpoint block of the stepper.
struct Outcome {
    parts: Vec<PartOutcome>,
    checkpoint: Vec<u8>,
}

struct PartOutcome {
    /// Per facet: damage, crack opening and tractions of the snapshot (`Domain::facet_snapshot`).
    fields: Vec<[u64; 5]>,
    u: Vec<u64>,
    v: Vec<u64>,
    energy: u64,
    eps_v: Vec<f64>,
    needed: Option<Vec<u32>>,
    read: Vec<u32>,
    /// Per chunk: whether the domain stores its facets, and whether the rank owns it now.
    stored: Vec<bool>,
    owned: Vec<bool>,
}

/// Advance `prep` by `steps` macro steps (the stored energy computed with the forces on every
/// other step, as a run's recorded steps do), then save its checkpoint block; `mine`: per
/// part, per chunk, whether this rank owns it (`None`: one process, every chunk).
fn advance(
    prep: &mut ldpm_engine::run::Prepared,
    mine: Option<&[Vec<bool>]>,
    steps: usize,
) -> Outcome {
    let h = prep.stepper.macro_step();
    for n in 0..steps {
        // As the run loop does between macro steps: chunks decided to move, move.
        prep.stepper
            .each_domain_mut(&mut |d| d.between_macro_steps((steps - n) as u64));
        for p in prep.stepper.parts() {
            p.domain.want_stored_energy(n % 2 == 1 || n + 1 == steps);
        }
        prep.stepper.advance(n as f64 * h);
    }
    let parts = prep
        .stepper
        .parts()
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let d = p.domain;
            // The tets the facets of this rank's chunks read (all of them on one process).
            let mut read: Vec<u32> = d
                .chunk_facets()
                .iter()
                .enumerate()
                .filter(|(c, _)| mine.is_none_or(|m| m[k][*c]))
                .flat_map(|(_, r)| d.facet_tets()[r.clone()].iter().copied())
                .filter(|&t| t != NO_TET)
                .collect();
            read.sort_unstable();
            read.dedup();
            let (f, sigma) = d.facet_snapshot(&p.state.u);
            let fields = f
                .iter()
                .zip(&sigma)
                .map(|(f, s)| {
                    [
                        f.damage.to_bits(),
                        f.crack_opening.to_bits(),
                        s[0].to_bits(),
                        s[1].to_bits(),
                        s[2].to_bits(),
                    ]
                })
                .collect();
            PartOutcome {
                fields,
                u: p.state.u.iter().map(|x| x.to_bits()).collect(),
                v: p.state.v.iter().map(|x| x.to_bits()).collect(),
                energy: d.stored_energy(&p.state.u).to_bits(),
                eps_v: d.volumetric_strains().to_vec(),
                needed: d.needed_tets().map(<[u32]>::to_vec),
                read,
                stored: d.stored_chunks(),
                owned: (0..d.assembly.n_chunks())
                    .map(|c| d.exchange().is_none_or(|x| x.owns(c)))
                    .collect(),
            }
        })
        .collect();
    let mut w = ldpm_engine::checkpoint::Writer::new();
    prep.stepper.save(&mut w).unwrap();
    Outcome {
        parts,
        checkpoint: w.buf,
    }
}

/// The Polymer prisms of tests/data/mpi (CD; GC on two levels, the Elastic caps in the mix)
/// played on 2 and 3 ranks by threads: each rank's needed tets are exactly the tets its
/// chunks' facets read, it computes their ε_V with the one-process bits (a tet it skipped or
/// computed wrongly would change its facets' stresses, so every rank's u and v, which are
/// compared bit for bit after every run), the tets it does not need were really skipped, and
/// rank 0's checkpoint (ε_V of every tet gathered from a rank that computes it) is the
/// one-process block byte for byte.
#[test]
fn ranks_compute_the_volumetric_strains_of_their_tets_only_with_the_one_process_bits() {
    const STEPS: usize = 30;
    for (name, text) in [
        ("polymer-cd", include_str!("data/mpi/polymer-cd.ron")),
        ("polymer-gc", include_str!("data/mpi/polymer-gc.ron")),
    ] {
        let reference = advance(&mut common::prepared(text), None, STEPS);
        let nparts = reference.parts.len();
        for p in &reference.parts {
            assert_eq!(p.needed, None, "{name}: one process computes every tet");
            assert!(
                p.eps_v.iter().any(|&e| e != 0.0),
                "{name}: the prism is strained"
            );
            assert_eq!(p.read.len(), p.eps_v.len(), "{name}: every tet is read");
        }
        for ranks in [2usize, 3] {
            let boards: Vec<Arc<Board>> =
                (0..nparts).map(|_| Arc::new(Board::new(ranks))).collect();
            let outcomes: Vec<Outcome> = play_ranks(ranks, |rank| {
                let (mut prep, mine) = rank_of(text, rank, ranks, &boards, None, true);
                advance(&mut prep, Some(&mine), STEPS)
            });
            let mut skipped = 0;
            for (rank, o) in outcomes.iter().enumerate() {
                for (k, (p, r)) in o.parts.iter().zip(&reference.parts).enumerate() {
                    let what = format!("{name}, rank {rank} of {ranks}, part {k}");
                    let needed = p.needed.as_ref().expect("an exchange is set");
                    assert_eq!(
                        needed, &p.read,
                        "{what}: the needed tets are those its chunks read"
                    );
                    eprintln!("{what}: ε_V of {} of {} tets", needed.len(), r.eps_v.len());
                    for &t in needed {
                        assert_eq!(
                            p.eps_v[t as usize].to_bits(),
                            r.eps_v[t as usize].to_bits(),
                            "{what}: ε_V of needed tet {t}"
                        );
                    }
                    skipped += (0..r.eps_v.len())
                        .filter(|&t| p.eps_v[t] != r.eps_v[t])
                        .count();
                    assert!(
                        p.u == r.u && p.v == r.v,
                        "{what}: u and v are the one-process bits"
                    );
                    assert_eq!(p.energy, r.energy, "{what}: stored energy");
                    // It holds the facets of its own chunks only.
                    assert_eq!(
                        p.stored, p.owned,
                        "{what}: the chunks whose facets it stores"
                    );
                }
            }
            assert!(
                skipped > 0,
                "{name}, {ranks} ranks: the tets a rank does not need are skipped"
            );
            // Every chunk's facets are stored on one rank exactly.
            for (k, r) in reference.parts.iter().enumerate() {
                for c in 0..r.stored.len() {
                    let on = outcomes.iter().filter(|o| o.parts[k].stored[c]).count();
                    assert_eq!(on, 1, "{name}, {ranks} ranks, part {k}: chunk {c} stored");
                }
            }
            // Every tet is needed by some rank.
            for (k, r) in reference.parts.iter().enumerate() {
                let mut all: Vec<u32> = outcomes
                    .iter()
                    .flat_map(|o| o.parts[k].needed.clone().unwrap())
                    .collect();
                all.sort_unstable();
                all.dedup();
                assert_eq!(all.len(), r.eps_v.len(), "{name}, {ranks} ranks, part {k}");
            }
            assert!(
                outcomes[0].checkpoint == reference.checkpoint,
                "{name}, {ranks} ranks: rank 0's checkpoint is the one-process block"
            );
        }
    }
}

/// Chunks moved between ranks during a run: threads play 2 and 3 ranks of the Polymer prisms
/// (CD; GC on two levels) whose chunks all go to the next rank every 4 macro steps
/// (`Rebalance::rotate`), the moves made between macro steps as the run loop makes them
/// (`Stepper::each_domain_mut`, `Domain::between_macro_steps`: history and tractions sent from
/// the old owners through a real all-gather, `ChunkExchange::send_chunks`). Every rank's u, v
/// and stored energy stay the one-process bits, rank 0's checkpoint is the one-process block,
/// and each rank's snapshot fields (`Domain::facet_snapshot`) of its piece — the chunks of the
/// first partition, which other ranks evaluate by then — are the one-process values, the
/// facets of other pieces left zero.
#[test]
fn chunks_moved_between_ranks_between_steps_keep_the_one_process_bits() {
    const STEPS: usize = 30;
    for (name, text) in [
        ("polymer-cd", include_str!("data/mpi/polymer-cd.ron")),
        ("polymer-gc", include_str!("data/mpi/polymer-gc.ron")),
    ] {
        let reference = advance(&mut common::prepared(text), None, STEPS);
        let nparts = reference.parts.len();
        // Ranks that keep only their chunks' facets (a distributed run), and ranks that keep
        // every facet and move only the state.
        for (ranks, keep_own) in [(2usize, true), (3, true), (2, false), (3, false)] {
            let boards: Vec<Arc<Board>> =
                (0..nparts).map(|_| Arc::new(Board::new(ranks))).collect();
            let outcomes: Vec<(Outcome, Vec<Vec<bool>>, Vec<u64>)> = play_ranks(ranks, |rank| {
                let (mut prep, mine) = rank_of(text, rank, ranks, &boards, Some(4), keep_own);
                let o = advance(&mut prep, Some(&mine), STEPS);
                let moved = prep
                    .stepper
                    .parts()
                    .iter()
                    .map(|p| {
                        let x = p.domain.exchange().unwrap();
                        x.owners().unwrap().stats().chunks_moved
                    })
                    .collect();
                (o, mine, moved)
            });
            for (rank, (o, piece, moved)) in outcomes.iter().enumerate() {
                for (k, (p, r)) in o.parts.iter().zip(&reference.parts).enumerate() {
                    let what =
                        format!("{name}, rank {rank} of {ranks}, part {k}, own only {keep_own}");
                    // 30 steps, a rotation every 4: 7 times every chunk.
                    assert_eq!(moved[k], 7 * piece[k].len() as u64, "{what}: chunks moved");
                    // The rank holds the facets of the chunks it owns now and of its piece (or
                    // every chunk's).
                    for (c, &s) in p.stored.iter().enumerate() {
                        let held = !keep_own || p.owned[c] || piece[k][c];
                        assert_eq!(s, held, "{what}: chunk {c} stored");
                    }
                    assert!(p.u == r.u && p.v == r.v, "{what}: u and v");
                    assert_eq!(p.energy, r.energy, "{what}: stored energy");
                    let chunks = piece_facets(text, k, &piece[k]);
                    let zero = [0u64; 5];
                    for (f, (got, want)) in p.fields.iter().zip(&r.fields).enumerate() {
                        if chunks[f] {
                            assert_eq!(got, want, "{what}: snapshot of facet {f} of its piece");
                        } else {
                            assert_eq!(got, &zero, "{what}: facet {f} is another piece's");
                        }
                    }
                }
            }
            assert!(
                outcomes[0].0.checkpoint == reference.checkpoint,
                "{name}, {ranks} ranks, own only {keep_own}: rank 0's checkpoint after the moves"
            );
        }
    }
}

/// Per facet of part `k` of the scene: whether it lies in one of the chunks `piece` marks.
fn piece_facets(text: &str, k: usize, piece: &[bool]) -> Vec<bool> {
    let prep = common::prepared(text);
    let parts = prep.stepper.parts();
    let view = LevelView::of(parts[k].domain, 1);
    let mut out = vec![false; parts[k].domain.n_facets()];
    for (c, r) in view.chunk_facets().into_iter().enumerate() {
        if piece[c] {
            out[r].fill(true);
        }
    }
    out
}
