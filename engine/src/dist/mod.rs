//! Domain decomposition for distributed runs (issue 14; DESIGN §11). No MPI here: this module
//! decides who computes what, and the transport (the root crate's `mpi` feature) moves the
//! data it names.
//!
//! **The unit of work is an assembly chunk.** A domain's facets are sorted along the Morton
//! curve inside each material range and cut into chunks ([`crate::model::Assembly`]); a
//! particle's internal force is the sum of its chunk *slots* in chunk order, each slot the sum
//! of the chunk's facets on that particle in facet order. Giving every chunk one owner rank,
//! which evaluates all its facets (and keeps their material history), keeps every slot value
//! bit for bit; the owner of a particle then adds the slots it receives in the same global
//! order, so any rank count gives the single-process bits. A partition of single facets (a
//! graph partitioner's, or facets by the owner of their first particle) splits chunks, and the
//! floating-point sums of a split slot differ in the last bits.
//!
//! **Partition.** Recursive bisection of the Morton order ([`partition`]): every chunk of every
//! level is a unit weighted by its facets × the evaluations of its level per coarse step (a
//! facet of a level m times finer costs m times as much), keyed by the Morton key of its facets'
//! mean centroid (in the cube of the particles' keys, [`Domain::particle_cube`]); the units,
//! sorted by key, are cut recursively where the cumulative weight splits the ranks' shares
//! (⌊N/2⌋ : ⌈N/2⌉), so every rank has the same work per coarse step up to one chunk. The
//! particles are owned by ranges of their Morton key ([`Decomposition::particle_cuts`]), each
//! cut moved from the chunk cut to where the fewest particles are owned by a rank that does not
//! touch them: since every domain numbers its particles along those keys, a rank owns one
//! contiguous range of every level's particles (whole subtrees of the per-DOF sums' fixed
//! tree, [`crate::explicit::chunk_tree`], but at its ends), the ground for owner-computes
//! integration. A particle no level holds is rank 0's.
//!
//! **Rebalancing** ([`rebalance`]): the owners of a run's chunks may change between macro steps,
//! by measured chunk times; a chunk's results do not depend on its owner, so neither do the bits.
//!
//! **Halos** ([`Halo`]): the particles a rank's chunks touch but another rank owns are its
//! ghosts; each step their displacements and rotations come from their owners (`recv`, sent by
//! the owner's matching `send`), and the slot forces a rank computed for them go back to their
//! owners.

use crate::model::assembly::MortonCube;
use crate::model::facets::{FacetSet, MaterialRange};
use crate::model::{Assembly, Domain};
use glam::DVec3;
use std::ops::Range;

pub mod forces;
pub mod owner;
pub mod quality;
pub mod rebalance;
pub mod sums;

pub use forces::ForcePlan;
pub use owner::{rank_maxima, share_owned, Advance, OwnerPlan, Reads};
pub use rebalance::{ChunkMove, Owners, Rebalance};

/// A distributed run's exchange of chunk results, set on each rank's domains
/// ([`Domain::set_exchange`]). Every rank holds the state of every particle (and, unless the
/// domain keeps only its own chunks' facets, [`Domain::keep_own_chunks`], every facet); a force
/// evaluation evaluates only the chunks the rank owns, then calls [`ChunkExchange::exchange`] (a
/// collective call: every rank makes it at the same point of the same step), which fills in the
/// other chunks' slot forces and energy partials from their owners; the per-particle sums that
/// follow are then the single-process sums, in the single-process order.
pub trait ChunkExchange: Send + Sync {
    /// Whether this rank evaluates chunk `chunk` of the domain.
    fn owns(&self, chunk: usize) -> bool;
    /// Complete the results of the chunks this rank does not own: the slot forces in
    /// `slot_forces` (the assembly's buffer, spans [`Assembly::chunk_force_span`]; `None` after a
    /// stored-energy pass, which computes no forces), the per-facet A ℓ t_V [N·m] of the
    /// laws with a volumetric stress in `facet_tv` (the domain's buffer, one value per facet,
    /// spans [`Domain::chunk_tv_spans`]; empty when the domain has no such law, and after a
    /// stored-energy pass) and, when `with_energy`, the per-chunk stored-energy partials in
    /// `energy`.
    fn exchange(
        &self,
        slot_forces: Option<&mut [f64]>,
        facet_tv: &mut [f64],
        energy: &mut [f64],
        with_energy: bool,
    );

    /// Complete the per-facet state of the chunks this rank does not own from their owners:
    /// chunk c's values are `data[spans[c]]` (spans ascending and disjoint, one per chunk,
    /// e.g. [`Domain::chunk_history_spans`]), current only on the chunk's owner. A collective
    /// (every rank calls it at the same point with the same spans), used when a checkpoint
    /// without pieces is written (and for each tet's ε_V of every checkpoint,
    /// [`Domain::volumetric_strain_state`]): afterwards `data` holds every chunk's values on the rank that writes it
    /// (rank 0), the single-process array; another rank's `data` may keep stale values of
    /// the chunks it does not own. The default does nothing (a process that owns every
    /// chunk).
    fn gather_chunks(&self, data: &mut [f64], spans: &[Range<usize>]) {
        let _ = (data, spans);
    }

    /// The owners of a transport that rebalances ([`rebalance`]): the domain then times the
    /// chunks it evaluates, makes the moves decided at an exchange between the next two macro
    /// steps ([`Domain::between_macro_steps`]: [`ChunkExchange::send_chunks`],
    /// [`ChunkExchange::commit_moves`]) and gets its snapshot pieces' state from their current
    /// owners. `None` (the default): the owners never change.
    fn owners(&self) -> Option<&Owners> {
        None
    }

    /// A collective: for each of `moves` (the same list on every rank), rank `from` sends its
    /// values `data[spans[chunk]]` and rank `to` receives them. The spans' positions may
    /// differ between ranks (each rank's are in its own `data`) but their lengths must agree:
    /// a receiver sizes what it receives from its own. Returns the values this rank
    /// received, move after move in the order of `moves`. The default (no rebalancing) has
    /// nothing to move.
    fn send_chunks(&self, data: &[f64], spans: &[Range<usize>], moves: &[ChunkMove]) -> Vec<f64> {
        let _ = (data, spans);
        assert!(
            moves.is_empty(),
            "a transport without owners moves no chunks"
        );
        Vec::new()
    }

    /// Switch to the owners decided at an earlier exchange ([`Owners::commit`]) once their
    /// chunks' state has moved, and rebuild what depends on them. The default does nothing.
    fn commit_moves(&self) {}

    /// Owner-computes integration ([`owner`]): what this rank advances of the domain. `None`
    /// (the default): the rank advances every particle and [`ChunkExchange::exchange`] gives
    /// it every chunk's slot forces. `Some`: the integrator's per-DOF passes run over
    /// [`Advance::advanced`] only, [`ChunkExchange::halo`] comes before every force
    /// evaluation, [`ChunkExchange::exchange`] completes only the slots of the particles the
    /// rank advances, and every per-DOF sum goes through [`ChunkExchange::reduce`] (or
    /// [`ChunkExchange::reduce_sets`], several sums in one collective).
    fn advance(&self) -> Option<&Advance> {
        None
    }

    /// Owner-computes, a collective: write into `u` the u, θ of the particles this rank's
    /// chunks touch but it does not advance, from their owners ([`OwnerPlan::recv_u`]).
    fn halo(&self, u: &mut [f64]) {
        let _ = u;
        unreachable!("halo exchange of a transport without owner-computes");
    }

    /// Owner-computes, a collective: the tree sum over `total` DOF chunks from every rank's
    /// `pieces` (its pieces of [`Advance::chunks`], [`sums::pieces`]): the one-process bits.
    /// [`ChunkExchange::reduce_sets`] of one set.
    fn reduce(&self, total: usize, pieces: &[sums::TreePiece<3>]) -> [f64; 3] {
        self.reduce_sets(total, &[pieces])[0]
    }

    /// Owner-computes, a collective: [`ChunkExchange::reduce`] of several sets of pieces over
    /// the same `total` chunks (each rank gives the same number of sets), in one
    /// [`ChunkExchange::all_gather_fixed`] (kind: the number of sets): each set as its count
    /// and 5 values per piece.
    fn reduce_sets(&self, total: usize, sets: &[&[sums::TreePiece<3>]]) -> Vec<[f64; 3]> {
        let mut mine = Vec::new();
        for set in sets {
            mine.push(set.len() as f64);
            mine.extend(set.iter().flat_map(sums::TreePiece::values));
        }
        let all = self.all_gather_fixed(&mine, sets.len());
        let mut pieces: Vec<Vec<sums::TreePiece<3>>> = vec![Vec::new(); sets.len()];
        let mut at = 0;
        while at < all.len() {
            for set in &mut pieces {
                let n = all[at] as usize;
                let values = &all[at + 1..at + 1 + 5 * n];
                set.extend(values.chunks_exact(5).map(sums::TreePiece::from_values));
                at += 1 + 5 * n;
            }
        }
        pieces
            .iter()
            .map(|set| sums::from_pieces(total, set))
            .collect()
    }

    /// A collective: every rank's `mine`, concatenated in rank order (owner-computes: the
    /// tree pieces of [`ChunkExchange::reduce`], the friction contacts' work terms,
    /// [`crate::explicit`]; every distributed run: the checksums of a checkpoint's pieces,
    /// [`crate::checkpoint`]). The default (a transport of neither) is unreachable.
    fn all_gather(&self, mine: &[f64]) -> Vec<f64> {
        let _ = mine;
        unreachable!("all-gather of a transport without owner-computes");
    }

    /// Owner-computes, a collective: [`ChunkExchange::all_gather`] of values whose count on
    /// each rank is the same at every call of the same `kind` (tree pieces: the chunks whose
    /// sums a rank gives are fixed for the run, [`Advance::chunks`]), so that a transport may
    /// exchange the counts once ([`ChunkExchange::reduce_sets`] of n sets is kind n). The default: [`ChunkExchange::all_gather`].
    fn all_gather_fixed(&self, mine: &[f64], kind: usize) -> Vec<f64> {
        let _ = kind;
        self.all_gather(mine)
    }

    /// Owner-computes, a collective: every rank's rows of `width` values (`mine` holds this
    /// rank's, one after another), whose first value is a key (an index, exact in f64),
    /// gathered and sorted by it, flat: the one-process order of per-item values computed by
    /// their owners (an interface's multipliers). A rank gives the same number of rows at every
    /// call of a `width` on this exchange (the multipliers it owns: fixed for the run), so this
    /// is [`ChunkExchange::all_gather_fixed`] of kind 1000 + `width`; values whose count varies
    /// go through [`ChunkExchange::all_gather`].
    fn all_gather_rows(&self, mine: &[f64], width: usize) -> Vec<f64> {
        assert!(
            width > 0 && mine.len().is_multiple_of(width),
            "whole rows of {width}"
        );
        let all = self.all_gather_fixed(mine, 1000 + width);
        let mut order: Vec<usize> = (0..all.len() / width).collect();
        order.sort_by(|&a, &b| all[a * width].total_cmp(&all[b * width]));
        order
            .iter()
            .flat_map(|&r| all[r * width..(r + 1) * width].iter().copied())
            .collect()
    }

    /// Owner-computes, a collective: complete each of `arrays` (per-DOF arrays of the domain)
    /// with every rank's values of its owned DOFs ([`Advance::owned_dofs`]), so every rank
    /// holds the single-process arrays (before a snapshot or a stop's message); with `only`
    /// (ascending DOFs, the same on every rank), at those DOFs only (before a history row:
    /// the DOFs its monitors read); with `to_root`, to rank 0 alone (the others' arrays
    /// stay as they are).
    fn gather_owned(&self, arrays: &mut [&mut [f64]], only: Option<&[u32]>, to_root: bool) {
        let _ = (arrays, only, to_root);
        unreachable!("state gather of a transport without owner-computes");
    }
}

/// Per rank below `ranks`: the chunks `owners` (per chunk, its owner) give it, ascending.
pub fn chunks_by_rank(owners: &[u32], ranks: usize) -> Vec<Vec<usize>> {
    let mut chunks = vec![Vec::new(); ranks];
    for (c, &o) in owners.iter().enumerate() {
        chunks[o as usize].push(c);
    }
    chunks
}

/// One level of a run as the partition sees it: a domain's facets and assembly layout, and how
/// many times per coarse step its forces are evaluated.
#[derive(Clone, Copy, Debug)]
pub struct LevelView<'a> {
    /// The level's facets (local particle ids).
    pub facets: &'a FacetSet,
    /// Local particle → model particle.
    pub global: &'a [u32],
    /// Reference positions of the local particles [m].
    pub x0: &'a [DVec3],
    /// Material ranges over `facets`.
    pub ranges: &'a [MaterialRange],
    /// The level's assembly layout (its chunks).
    pub assembly: &'a Assembly,
    /// Force evaluations of this level per coarse step (the coarsest step's multiple over this
    /// level's step: 1 for the coarsest level or central difference).
    pub evaluations: u32,
    /// The cube of the particles' Morton keys ([`Domain::particle_cube`]: around every model
    /// particle, the same for every level of a model). The local particles are in ascending
    /// key.
    pub cube: MortonCube,
}

impl<'a> LevelView<'a> {
    /// The centroid of facet `k` [m], x_i + r_i (a domain keeps no centroids: only the
    /// Morton keys of the partition read it, so the rounding of the sum does not matter).
    pub fn centroid(&self, k: usize) -> DVec3 {
        self.x0[self.facets.i[k] as usize] + self.facets.ri[k]
    }

    /// The view of `domain` evaluated `evaluations` times per coarse step: of a domain that
    /// stores every chunk (before a distributed run's [`Domain::keep_own_chunks`]).
    pub fn of(domain: &'a Domain, evaluations: u32) -> Self {
        assert_eq!(
            domain.n_stored_facets(),
            domain.n_facets(),
            "a level view of a domain that stores every chunk"
        );
        LevelView {
            facets: &domain.facets,
            global: &domain.global,
            x0: &domain.x0,
            ranges: &domain.ranges,
            assembly: &domain.assembly,
            evaluations,
            cube: domain.particle_cube(),
        }
    }

    /// The facet ranges of the level's chunks, in chunk order.
    pub fn chunk_facets(&self) -> Vec<Range<usize>> {
        let chunk = self.assembly.chunk;
        let mut out = Vec::with_capacity(self.assembly.n_chunks());
        for (r, rc) in self.ranges.iter().zip(&self.assembly.ranges) {
            for c in 0..rc.chunks {
                let a = r.start + c * chunk;
                out.push(a..(a + chunk).min(r.end));
            }
        }
        out
    }
}

/// Who owns what in a run on `ranks` ranks.
#[derive(Clone, Debug, PartialEq)]
pub struct Decomposition {
    /// Number of ranks.
    pub ranks: usize,
    /// Per level, per chunk: its owner rank (which evaluates all its facets).
    pub chunk_owner: Vec<Vec<u32>>,
    /// Per level, per chunk: its facet range in the level's facet order.
    pub chunk_facets: Vec<Vec<Range<usize>>>,
    /// Per model particle: its owner rank. From [`partition`] particles are owned by ranges
    /// of their Morton key ([`Decomposition::particle_cuts`]), so a rank owns one contiguous
    /// range of the local particles of every level's domain (their numbering runs along the
    /// same keys).
    pub particle_owner: Vec<u32>,
    /// When the particles are owned by key ranges: the Morton keys (in the levels'
    /// [`LevelView::cube`]) where the ranges of ranks 1, 2, … begin (nondecreasing; `ranks −
    /// 1` of them): rank r owns the particles with `particle_cuts[r − 1] ≤ key <
    /// particle_cuts[r]`; a particle no level holds is rank 0's. `None` for the owners of
    /// [`Decomposition::from_chunk_owners`].
    pub particle_cuts: Option<Vec<u64>>,
    /// Per rank: its work per coarse step, Σ facets × evaluations of its chunks [facet updates].
    pub work: Vec<u64>,
}

/// One unit of the bisection: a chunk with its Morton key and weight.
#[derive(Clone, Copy, Debug)]
struct Unit {
    key: u64,
    level: u32,
    chunk: u32,
    weight: u64,
}

/// Partition the chunks of `levels` (finest first) over `ranks` ranks by recursive bisection of
/// the Morton order, and give every one of the model's `n_particles` particles an owner (see
/// the module docs). Deterministic: a function of the levels and `ranks` alone.
pub fn partition(levels: &[LevelView<'_>], n_particles: usize, ranks: usize) -> Decomposition {
    assert!(ranks >= 1, "at least one rank");
    let cube = particle_cube(levels);
    let chunk_facets: Vec<Vec<Range<usize>>> = levels.iter().map(|l| l.chunk_facets()).collect();
    let mut units = Vec::new();
    for (li, (l, cf)) in levels.iter().zip(&chunk_facets).enumerate() {
        for (c, r) in cf.iter().enumerate() {
            let n = r.len().max(1) as f64;
            let mean = r.clone().fold(DVec3::ZERO, |s, k| s + l.centroid(k)) / n;
            units.push(Unit {
                key: cube.key(mean),
                level: li as u32,
                chunk: c as u32,
                weight: r.len() as u64 * u64::from(l.evaluations.max(1)),
            });
        }
    }
    units.sort_by_key(|u| (u.key, u.level, u.chunk));
    let weights: Vec<u64> = units.iter().map(|u| u.weight).collect();
    let mut owner_of_unit = vec![0u32; units.len()];
    quality::bisect_weights(&weights, 0, ranks, &mut owner_of_unit);
    let mut chunk_owner: Vec<Vec<u32>> = chunk_facets.iter().map(|c| vec![0; c.len()]).collect();
    for (u, &o) in units.iter().zip(&owner_of_unit) {
        chunk_owner[u.level as usize][u.chunk as usize] = o;
    }
    // The particles are cut near where the chunks are (rank r's first unit's key; the units'
    // owners ascend along their keys), each cut moved to where the fewest particles are owned
    // by a rank whose chunks do not touch them (each such particle is a ghost on every rank
    // that touches it, and its owner reads nothing of it).
    let firsts: Vec<(u64, u32)> = units.iter().map(|u| u.key).zip(owner_of_unit).collect();
    let cuts = cuts_along(&firsts, ranks);
    let cuts = aligned_cuts(levels, n_particles, &chunk_owner, &cuts);
    Decomposition::with_particle_cuts(levels, n_particles, ranks, chunk_owner, cuts)
}

/// The particle cuts near `rough` (one key per rank boundary) that own the fewest particles by
/// a rank whose chunks (`chunk_owner`) do not touch them. Boundary r (between ranks r − 1 and
/// r) moves within the particles (in key order) from the previous boundary's cut to the
/// rough cut of the next: among those, the cut index c minimises the particles before c that
/// rank r − 1 does not touch plus those from c on that rank r does not touch (ties: the
/// nearest to the rough cut, then the first).
fn aligned_cuts(
    levels: &[LevelView<'_>],
    n_particles: usize,
    chunk_owner: &[Vec<u32>],
    rough: &[u64],
) -> Vec<u64> {
    let keys = particle_keys(levels, n_particles);
    let mut order: Vec<(u64, u32)> = (0..n_particles as u32)
        .filter_map(|g| keys[g as usize].map(|k| (k, g)))
        .collect();
    order.sort_unstable();
    // Per model particle, the ranks whose chunks touch it (CSR, each rank once, ascending).
    let mut touch: Vec<Vec<u32>> = vec![Vec::new(); n_particles];
    for (l, owners) in levels.iter().zip(chunk_owner) {
        for (r, &o) in l.chunk_facets().iter().zip(owners) {
            for k in r.clone() {
                for p in [l.facets.i[k], l.facets.j[k]] {
                    let t = &mut touch[l.global[p as usize] as usize];
                    if let Err(at) = t.binary_search(&o) {
                        t.insert(at, o);
                    }
                }
            }
        }
    }
    let index_of = |key: u64| order.partition_point(|&(k, _)| k < key);
    let mut cuts = Vec::with_capacity(rough.len());
    let mut start = 0;
    for (b, &key) in rough.iter().enumerate() {
        let (left, right) = (b as u32, b as u32 + 1);
        let target = index_of(key).max(start);
        let end = rough
            .get(b + 1)
            .map_or(order.len(), |&k| index_of(k))
            .max(target);
        // cost(c) = #{p in [start, c): left ∉ t(p)} + #{p in [c, end): right ∉ t(p)}.
        let mut cost: i64 = order[start..end]
            .iter()
            .filter(|&&(_, g)| touch[g as usize].binary_search(&right).is_err())
            .count() as i64;
        let (mut best, mut best_cost) = (start, cost);
        for c in start..end {
            let t = &touch[order[c].1 as usize];
            cost += i64::from(t.binary_search(&left).is_err());
            cost -= i64::from(t.binary_search(&right).is_err());
            let c1 = c + 1;
            // A cut is a key: it falls only between two different keys (`start` is one).
            let at_key = c1 == order.len() || order[c1].0 != order[c].0;
            if at_key
                && (cost < best_cost
                    || (cost == best_cost && c1.abs_diff(target) < best.abs_diff(target)))
            {
                best = c1;
                best_cost = cost;
            }
        }
        cuts.push(order.get(best).map_or(u64::MAX, |&(k, _)| k));
        start = best;
    }
    cuts
}

/// The particles' key cube of `levels` (the same in every level of a model).
fn particle_cube(levels: &[LevelView<'_>]) -> MortonCube {
    let cube = levels.first().map_or(MortonCube::default(), |l| l.cube);
    assert!(
        levels.iter().all(|l| l.cube == cube),
        "the levels of one model share their particle key cube"
    );
    cube
}

/// The cut keys of items (key, rank) sorted by key with ranks ascending along them: the key
/// of the first item of rank ≥ r, for r = 1 … ranks − 1 (`u64::MAX` when there is none).
fn cuts_along(items: &[(u64, u32)], ranks: usize) -> Vec<u64> {
    (1..ranks as u32)
        .map(|r| {
            let first = items.partition_point(|&(_, o)| o < r);
            items.get(first).map_or(u64::MAX, |&(k, _)| k)
        })
        .collect()
}

impl Decomposition {
    /// The decomposition that gives the chunks of `levels` (finest first) the owners
    /// `chunk_owner` (per level, per chunk, a rank below `ranks`: from any partitioner of whole
    /// chunks, which keeps the one-process bits), with every particle owned by the rank of the
    /// first chunk that touches it (finest level first, then chunk order; rank 0 for a
    /// particle no facet touches; such owners are not key ranges: no
    /// [`Decomposition::particle_cuts`]) and every rank's work counted. [`partition`] cuts the
    /// particles into key ranges near where it cuts the chunks instead.
    pub fn from_chunk_owners(
        levels: &[LevelView<'_>],
        n_particles: usize,
        ranks: usize,
        chunk_owner: Vec<Vec<u32>>,
    ) -> Self {
        let (chunk_facets, work) = Self::work_of(levels, ranks, &chunk_owner);
        let mut particle_owner = vec![u32::MAX; n_particles];
        for ((l, cf), owners) in levels.iter().zip(&chunk_facets).zip(&chunk_owner) {
            for (r, &o) in cf.iter().zip(owners) {
                for k in r.clone() {
                    for p in [l.facets.i[k], l.facets.j[k]] {
                        let g = &mut particle_owner[l.global[p as usize] as usize];
                        if *g == u32::MAX {
                            *g = o;
                        }
                    }
                }
            }
        }
        for g in &mut particle_owner {
            if *g == u32::MAX {
                *g = 0;
            }
        }
        Decomposition {
            ranks,
            chunk_owner,
            chunk_facets,
            particle_owner,
            particle_cuts: None,
            work,
        }
    }

    /// Per level, per chunk, its facets; and per rank its work (Σ facets × evaluations of its
    /// chunks), checking that `chunk_owner` has an owner below `ranks` for every chunk.
    fn work_of(
        levels: &[LevelView<'_>],
        ranks: usize,
        chunk_owner: &[Vec<u32>],
    ) -> (Vec<Vec<Range<usize>>>, Vec<u64>) {
        let chunk_facets: Vec<Vec<Range<usize>>> =
            levels.iter().map(|l| l.chunk_facets()).collect();
        assert_eq!(chunk_owner.len(), levels.len(), "owners for every level");
        let mut work = vec![0u64; ranks];
        for ((l, cf), owners) in levels.iter().zip(&chunk_facets).zip(chunk_owner) {
            assert_eq!(owners.len(), cf.len(), "an owner for every chunk");
            for (r, &o) in cf.iter().zip(owners) {
                assert!((o as usize) < ranks, "owner {o} of {ranks} ranks");
                work[o as usize] += r.len() as u64 * u64::from(l.evaluations.max(1));
            }
        }
        (chunk_facets, work)
    }

    /// The decomposition with chunk owners `chunk_owner` and the particles owned by the key
    /// ranges `particle_cuts` ([`Decomposition::particle_cuts`]).
    pub fn with_particle_cuts(
        levels: &[LevelView<'_>],
        n_particles: usize,
        ranks: usize,
        chunk_owner: Vec<Vec<u32>>,
        particle_cuts: Vec<u64>,
    ) -> Self {
        assert!(ranks >= 1, "at least one rank");
        assert_eq!(
            particle_cuts.len(),
            ranks - 1,
            "a cut between every two ranks"
        );
        assert!(
            particle_cuts.windows(2).all(|w| w[0] <= w[1]),
            "cuts nondecreasing"
        );
        let (chunk_facets, work) = Self::work_of(levels, ranks, &chunk_owner);
        let keys = particle_keys(levels, n_particles);
        let particle_owner = keys
            .iter()
            .map(|k| k.map_or(0, |k| particle_cuts.partition_point(|&c| c <= k) as u32))
            .collect();
        Decomposition {
            ranks,
            chunk_owner,
            chunk_facets,
            particle_owner,
            particle_cuts: Some(particle_cuts),
            work,
        }
    }
}

/// The communication lists of one rank of a [`Decomposition`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Halo {
    /// This rank.
    pub rank: u32,
    /// Per level: the chunks this rank evaluates, ascending.
    pub chunks: Vec<Vec<u32>>,
    /// Model particles this rank owns, ascending.
    pub owned: Vec<u32>,
    /// Model particles its chunks touch that other ranks own (ghosts), ascending.
    pub ghosts: Vec<u32>,
    /// Per other rank s (ascending, only those with something): the particles this rank owns
    /// that are ghosts on s, ascending (their u, θ go to s every step).
    pub send: Vec<(u32, Vec<u32>)>,
    /// Per other rank s: the ghosts owned by s, ascending (their u, θ come from s; the slot
    /// forces this rank computes for them go back to s).
    pub recv: Vec<(u32, Vec<u32>)>,
}

impl Decomposition {
    /// The lists of `rank` (see [`Halo`]).
    pub fn halo(&self, levels: &[LevelView<'_>], rank: u32) -> Halo {
        let np = self.particle_owner.len();
        let chunks: Vec<Vec<u32>> = self
            .chunk_owner
            .iter()
            .map(|o| {
                (0..o.len() as u32)
                    .filter(|&c| o[c as usize] == rank)
                    .collect()
            })
            .collect();
        let touched = self.touched(levels, rank);
        let owned: Vec<u32> = (0..np as u32)
            .filter(|&p| self.particle_owner[p as usize] == rank)
            .collect();
        let ghosts: Vec<u32> = (0..np as u32)
            .filter(|&p| touched[p as usize] && self.particle_owner[p as usize] != rank)
            .collect();
        let mut recv = Vec::new();
        let mut send = Vec::new();
        for s in 0..self.ranks as u32 {
            if s == rank {
                continue;
            }
            let from_s: Vec<u32> = ghosts
                .iter()
                .copied()
                .filter(|&p| self.particle_owner[p as usize] == s)
                .collect();
            if !from_s.is_empty() {
                recv.push((s, from_s));
            }
            let on_s = self.touched(levels, s);
            let to_s: Vec<u32> = owned
                .iter()
                .copied()
                .filter(|&p| on_s[p as usize])
                .collect();
            if !to_s.is_empty() {
                send.push((s, to_s));
            }
        }
        Halo {
            rank,
            chunks,
            owned,
            ghosts,
            send,
            recv,
        }
    }

    /// Per model particle: whether a chunk of `rank` touches it.
    fn touched(&self, levels: &[LevelView<'_>], rank: u32) -> Vec<bool> {
        let mut t = vec![false; self.particle_owner.len()];
        for ((l, cf), owners) in levels.iter().zip(&self.chunk_facets).zip(&self.chunk_owner) {
            for (r, &o) in cf.iter().zip(owners) {
                if o != rank {
                    continue;
                }
                for k in r.clone() {
                    t[l.global[l.facets.i[k] as usize] as usize] = true;
                    t[l.global[l.facets.j[k] as usize] as usize] = true;
                }
            }
        }
        t
    }

    /// The local particles of `level` that `rank` owns, when the particles are owned by key
    /// ranges ([`Decomposition::particle_cuts`]; `None` otherwise): one contiguous range,
    /// since the level's particles are in ascending key. The ranges of the ranks tile the
    /// level's particles in rank order.
    pub fn owned_range(&self, level: &LevelView<'_>, rank: u32) -> Option<Range<usize>> {
        self.particle_cuts.as_ref()?;
        assert!(
            (rank as usize) < self.ranks,
            "rank {rank} of {} ranks",
            self.ranks
        );
        // With key cuts the owners ascend along the level's numbering.
        let owner = |&g: &u32| self.particle_owner[g as usize];
        let start = level.global.partition_point(|g| owner(g) < rank);
        let end = level.global.partition_point(|g| owner(g) <= rank);
        Some(start..end)
    }

    /// Per level, per facet: the rank that evaluates it (its chunk's owner).
    pub fn facet_owner(&self) -> Vec<Vec<u32>> {
        self.chunk_facets
            .iter()
            .zip(&self.chunk_owner)
            .map(|(cf, owners)| {
                let n = cf.last().map_or(0, |r| r.end);
                let mut f = vec![u32::MAX; n];
                for (r, &o) in cf.iter().zip(owners) {
                    f[r.clone()].fill(o);
                }
                f
            })
            .collect()
    }

    /// Load imbalance: the largest rank's work over the mean, minus 1 (0 = perfect).
    pub fn imbalance(&self) -> f64 {
        let work: Vec<u128> = self.work.iter().map(|&w| u128::from(w)).collect();
        rebalance::max_over_mean(&work)
    }
}

/// Per model particle: its Morton key in the levels' particle cube (`None` if no level holds
/// it).
fn particle_keys(levels: &[LevelView<'_>], n_particles: usize) -> Vec<Option<u64>> {
    let cube = particle_cube(levels);
    let mut keys = vec![None; n_particles];
    for l in levels {
        for (p, &g) in l.global.iter().enumerate() {
            keys[g as usize].get_or_insert_with(|| cube.key(l.x0[p]));
        }
    }
    keys
}
