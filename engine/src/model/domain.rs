//! A computational subdomain ([`Domain`]): built from a [`Model`] as a subset of its facets,
//! it holds what an integrator advances and evaluates the internal forces, the stored energy
//! and the facet output fields.

use super::assembly::{Assembly, ForceInput, MortonCube, NOT_STORED, PARALLEL_MIN_FACETS};
use super::boundary::{FrictionDof, LoadedDof, PrescribedDof, Ramp};
use super::facets::{row, FacetSet, MaterialRange, ROW_VALUES};
use super::Model;
use crate::material::{FacetFields, MaterialKernel};
use crate::mesh::NO_TET;
use glam::DVec3;
use rayon::prelude::*;
use std::ops::Range;
use std::sync::Arc;

/// Counters of [`Domain::internal_forces`] (for `ldpm bench`: where the time of a step goes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceStats {
    /// Evaluations.
    pub evaluations: u64,
    /// Wall time spent in them [s].
    pub seconds: f64,
}

/// One computational subdomain.
pub struct Domain {
    /// DOFs per particle.
    pub ndof: usize,
    /// Local particle → model particle. The local particles run along the Morton curve of
    /// their reference positions (ties in model order), so a contiguous range of local
    /// particles is a compact piece of the specimen; [`Domain::local_particle`] finds a model
    /// particle.
    pub global: Vec<u32>,
    /// The local particles in ascending model id ([`Domain::local_particle`]).
    by_model: Vec<u32>,
    /// The cube of the particles' Morton keys: around every particle of the model, so the
    /// same in every domain of a model ([`Domain::particle_cube`]).
    particle_cube: MortonCube,
    /// Reference positions of the local particles [m].
    pub x0: Vec<DVec3>,
    /// Lumped mass of every DOF [kg, kg·m²] (length ndof × particles).
    pub mass: Vec<f64>,
    /// 1 / `mass` of every DOF, for the integrators' per-DOF loops.
    pub(crate) inv_mass: Vec<f64>,
    /// The stored facets, with local particle ids, sorted by material: every facet of the
    /// domain in domain order, except on a rank of a distributed run that keeps only the
    /// facets of its own chunks ([`Domain::keep_own_chunks`]; then the stored chunks one after
    /// the other in chunk order). `sigma`, `history` and the assembly's slot numbers follow
    /// the same order.
    pub facets: FacetSet,
    /// Material ranges of the domain's facets (domain order; [`Domain::n_facets`] in all): their
    /// `start`, `end` and `history_offset` are those of the whole domain (and of a
    /// checkpoint), which are positions in `facets`, `sigma` and `history` only while every
    /// chunk is stored.
    pub ranges: Vec<MaterialRange>,
    /// Where each chunk's facets are stored.
    store: Store,
    /// Materials, shared with the model.
    pub materials: Vec<Arc<dyn MaterialKernel>>,
    /// Material history of the facets that need it (others carry none).
    pub history: Vec<f64>,
    /// Tets with local ids (only when a material reads ε_V).
    pub(crate) tets: Vec<[u32; 4]>,
    /// Reference volumes of `tets` [m³].
    pub(crate) tet_volume: Vec<f64>,
    /// Volumetric strain ε_V [-] per tet at the displacement of the last force evaluation (in
    /// a distributed run current only for the tets of [`Domain::needed_tets`]).
    pub(crate) eps_v: Vec<f64>,
    /// Per tet: S_t = Σ_f A_f ℓ_f t_V,f [N·m] of the last force evaluation, the resultant of
    /// the volumetric stresses of its facets (empty unless a material of the domain has
    /// [`crate::material::Material::has_volumetric_stress`] and the domain has tets).
    pub(crate) tet_sum: Vec<f64>,
    /// Per facet: A ℓ t_V [N·m] of the last force evaluation, written by the kernel of a law
    /// with a volumetric stress (empty when `tet_sum` is).
    pub(crate) facet_tv: Vec<f64>,
    /// The chunked force-assembly layout and its scratch buffers.
    pub assembly: Assembly,
    /// Internal-force evaluations so far and their wall time.
    pub force_stats: ForceStats,
    /// Per-chunk partial sums of [`Domain::stored_energy`].
    energy_scratch: std::sync::Mutex<Vec<f64>>,
    /// Whether the next force evaluations compute the stored energy in the same pass
    /// ([`Domain::want_stored_energy`]).
    energy_wanted: std::sync::atomic::AtomicBool,
    /// Whether `energy_scratch` holds the stored energy of the last force evaluation.
    energy_fresh: bool,
    /// Facet tractions [σ_N, σ_M, σ_L] [Pa] at the last force evaluation (zero before the
    /// first). Part of the facets' state, like `history`: the next evaluation hands them to
    /// the law as [`crate::material::FacetPoint::previous_stress`], so whatever saves and
    /// restores `history` must restore `sigma` with it.
    pub sigma: Vec<[f64; 3]>,
    /// Prescribed DOFs, in ascending DOF order, each DOF once.
    pub prescribed: Vec<PrescribedDof>,
    /// Loaded DOFs, in ascending DOF order (a DOF may carry several loads).
    pub(crate) loads: Vec<LoadedDof>,
    /// Initial velocities: (flat DOF, value).
    pub(crate) initial_velocity: Vec<(usize, f64)>,
    /// Coulomb friction of sliding platens on the domain's particles (model order).
    pub friction: Vec<FrictionDof>,
    /// A distributed run's exchange of chunk results and this rank's share of the tets
    /// ([`Domain::set_exchange`]).
    share: std::sync::OnceLock<RankShare>,
}

/// Where a domain's chunks are in its stored facet arrays ([`Domain::facets`], `sigma`,
/// `history`, the assembly's slot numbers).
#[derive(Clone, Debug, Default)]
struct Store {
    /// Per chunk: the position of its first facet in the stored arrays, [`NOT_STORED`] for a
    /// chunk whose facets this domain does not hold.
    at: Vec<usize>,
    /// Per material range: `start..end` and `history_offset` of its stored chunks in the
    /// stored arrays (the range itself while every chunk is stored).
    local: Vec<MaterialRange>,
    /// Facets of the domain, stored or not.
    n_facets: usize,
    /// Per facet of the domain (domain order), once it stores only some chunks: its model
    /// facet and its tet (empty while every chunk is stored: `facets` has them).
    model_id: Vec<u32>,
    /// See `model_id`.
    tet: Vec<u32>,
    /// Whether the domain went through [`Domain::keep_own_chunks`]: `model_id` and `tet` then
    /// hold every facet's, and the chunks stored are those of [`Domain::stored_chunks`] (all
    /// of them on a rank that owns every chunk).
    partial: bool,
}

impl Store {
    /// Every chunk of `assembly` (cut along `ranges`) stored in place.
    fn whole(assembly: &Assembly, ranges: &[MaterialRange], n_facets: usize) -> Store {
        let mut at = Vec::with_capacity(assembly.n_chunks());
        for (r, rc) in ranges.iter().zip(&assembly.ranges) {
            at.extend((0..rc.chunks).map(|c| r.start + c * assembly.chunk));
        }
        Store {
            at,
            local: ranges.to_vec(),
            n_facets,
            model_id: Vec::new(),
            tet: Vec::new(),
            partial: false,
        }
    }
}

/// One chunk of a domain: its material range, its facets in domain order, and where they
/// are stored ([`Domain::chunks`]).
#[derive(Clone, Debug)]
struct ChunkPlace {
    /// Its material range (index into the domain's ranges).
    range: usize,
    /// Its facets, domain numbers.
    facets: Range<usize>,
    /// Its facets in the stored arrays, `None` when not stored.
    stored: Option<Range<usize>>,
    /// Its history values in the domain's history layout (that of a domain storing every
    /// chunk: a checkpoint's).
    history: Range<usize>,
    /// Its history values in the stored history, when stored.
    stored_history: Option<Range<usize>>,
}

/// What a domain of one rank of a distributed run keeps besides the full model: its exchange
/// and which tets' ε_V it computes (those its own chunks' facets read).
struct RankShare {
    /// The exchange of chunk results.
    exchange: Arc<dyn crate::dist::ChunkExchange>,
    /// The tets whose ε_V this rank computes at each force evaluation, ascending, each once:
    /// every tet a facet of a chunk it owns reads (and any tet no facet reads).
    needed_tets: Vec<u32>,
    /// Every tet once, chunk by chunk: under the first chunk (chunk order) whose facets read
    /// it, so the chunk's owner computes it (a tet no facet reads, which every rank computes,
    /// under no chunk). The layout of the checkpoint's gather of ε_V.
    tet_order: Vec<u32>,
    /// Per chunk: its tets' positions in `tet_order` (ascending, disjoint).
    tet_spans: Vec<Range<usize>>,
}

impl Domain {
    /// The domain of the whole model (central difference).
    pub fn whole(model: &Model) -> Domain {
        let all: Vec<u32> = (0..model.facets.len() as u32).collect();
        Domain::subset(model, &all, &[], &|_| 1.0)
    }

    /// A domain of the model facets `facet_ids` (model order, any order given), the particles
    /// they touch plus `extra_particles` (model ids of particles with no facet here), with each
    /// particle's mass, inertia and loads scaled by `share(model particle)`. Every constraint of
    /// a particle in the domain is kept.
    pub fn subset(
        model: &Model,
        facet_ids: &[u32],
        extra_particles: &[u32],
        share: &dyn Fn(u32) -> f64,
    ) -> Domain {
        let ndof = model.ndof();
        let mut ids = facet_ids.to_vec();
        ids.sort_unstable();
        ids.dedup();
        let numbering = Numbering::new(model, &ids, extra_particles);
        let mut tets = LocalTets::new(model);
        let (facets, ranges) = gather_facets(model, &ids, &numbering, &mut tets);
        let history = initial_history(model, &facets, &ranges);
        let mass = lumped_masses(model, &numbering.global, share);
        let inv_mass = mass.iter().map(|&m| 1.0 / m).collect();
        let assembly = Assembly::build(numbering.global.len(), ndof, &facets, &ranges);
        let n_chunks = assembly.n_chunks();
        let nf = facets.len();
        let ntets = tets.tets.len();
        let volumetric_forces = ranges
            .iter()
            .any(|r| model.materials[r.material].has_volumetric_stress());
        let n_sums = if volumetric_forces { ntets } else { 0 };
        let store = Store::whole(&assembly, &ranges, nf);
        Domain {
            ndof,
            x0: numbering
                .global
                .iter()
                .map(|&p| model.x0[p as usize])
                .collect(),
            mass,
            inv_mass,
            facets,
            ranges,
            store,
            materials: model.materials.clone(),
            history,
            tets: tets.tets,
            tet_volume: tets.volume,
            eps_v: vec![0.0; ntets],
            tet_sum: vec![0.0; n_sums],
            facet_tv: vec![0.0; if n_sums > 0 { nf } else { 0 }],
            assembly,
            force_stats: ForceStats::default(),
            energy_scratch: std::sync::Mutex::new(vec![0.0; n_chunks]),
            energy_wanted: std::sync::atomic::AtomicBool::new(false),
            energy_fresh: false,
            sigma: vec![[0.0; 3]; nf],
            prescribed: prescribed_dofs(model, &numbering),
            loads: loaded_dofs(model, &numbering, share),
            initial_velocity: initial_velocities(model, &numbering),
            friction: friction_dofs(model, &numbering),
            by_model: numbering.by_model(),
            particle_cube: numbering.cube,
            global: numbering.global,
            share: std::sync::OnceLock::new(),
        }
    }

    /// Make this domain one rank's share of a distributed run: from now on its force
    /// evaluations and stored-energy passes evaluate only the chunks `x` says this rank owns
    /// and get the other chunks' slot forces and energy partials from `x` (a collective call on
    /// every rank). It also computes the volumetric strains ε_V of only the tets its own
    /// chunks' facets read ([`Domain::needed_tets`], listed here once); the others' stay as
    /// they were, and a checkpoint gathers them from the ranks that compute them
    /// ([`Domain::volumetric_strain_state`]). Returns `x` back if an exchange was set already.
    pub fn set_exchange(
        &self,
        x: Arc<dyn crate::dist::ChunkExchange>,
    ) -> Result<(), Arc<dyn crate::dist::ChunkExchange>> {
        if self.share.get().is_some() {
            return Err(x);
        }
        let share = self.rank_share(x);
        self.share.set(share).map_err(|s| s.exchange)
    }

    /// The share of the tets of the rank that `x` describes (see [`RankShare`]).
    fn rank_share(&self, x: Arc<dyn crate::dist::ChunkExchange>) -> RankShare {
        let nt = self.tets.len();
        let chunks = self.chunk_spans(|_, a, b| a..b);
        let mut needed = vec![false; nt];
        let mut first = vec![u32::MAX; nt];
        // A rank that rebalances also keeps the tets of its snapshot pieces' chunks current
        // (a law's crack opening may read ε_V: `FacetPoint::volumetric_strain`; none of the
        // built-in laws' does, so no test here tells), wherever those chunks are evaluated now.
        let owners = x.owners();
        for (c, r) in chunks.iter().enumerate() {
            let mine = x.owns(c) || owners.is_some_and(|o| o.in_piece(c));
            for &t in &self.facet_tets()[r.clone()] {
                if t == NO_TET || t as usize >= nt {
                    continue;
                }
                needed[t as usize] |= mine;
                if first[t as usize] == u32::MAX {
                    first[t as usize] = c as u32;
                }
            }
        }
        // A tet no facet reads (the domain's tets are those of its facets: none) is computed
        // by every rank, so every rank has the single-process value without a gather.
        let needed_tets: Vec<u32> = (0..nt as u32)
            .filter(|&t| needed[t as usize] || first[t as usize] == u32::MAX)
            .collect();
        // Counting sort of the tets by their first chunk (ascending tets within a chunk).
        let mut start = vec![0usize; chunks.len() + 1];
        for &c in first.iter().filter(|&&c| c != u32::MAX) {
            start[c as usize + 1] += 1;
        }
        for c in 0..chunks.len() {
            start[c + 1] += start[c];
        }
        let tet_spans: Vec<Range<usize>> = start.windows(2).map(|w| w[0]..w[1]).collect();
        let mut at = start;
        let mut tet_order = vec![0u32; at[chunks.len()]];
        for (t, &c) in first.iter().enumerate() {
            if c != u32::MAX {
                tet_order[at[c as usize]] = t as u32;
                at[c as usize] += 1;
            }
        }
        RankShare {
            exchange: x,
            needed_tets,
            tet_order,
            tet_spans,
        }
    }

    /// In a distributed run ([`Domain::set_exchange`]): the tets whose volumetric strain ε_V
    /// this rank computes at each force evaluation, ascending, each once — every tet that a
    /// facet of a chunk this rank owns reads ([`Domain::facet_tets`]), and when the run rebalances
    /// ([`crate::dist::ChunkExchange::owners`]) also those of its snapshot pieces' chunks.
    /// `None` for a single process, which computes every tet's.
    pub fn needed_tets(&self) -> Option<&[u32]> {
        self.share.get().map(|s| &s.needed_tets[..])
    }

    /// The volumetric strain ε_V [-] of every tet at the displacement of the last force
    /// evaluation (zero before the first), indexed by the facets' `tet`. In a distributed run
    /// only the values of [`Domain::needed_tets`] are current on this rank (the others keep
    /// what they had: zero, or a restored checkpoint's).
    pub fn volumetric_strains(&self) -> &[f64] {
        &self.eps_v
    }

    /// The volumetric strains ε_V [-] a checkpoint holds ([`crate::checkpoint::save_domain`]):
    /// every tet's at the last force evaluation — in a distributed run gathered from the
    /// ranks that compute them (each tet from the owner of the first chunk whose facets read
    /// it, [`crate::dist::ChunkExchange::gather_chunks`], a collective every rank joins), so
    /// that the rank that writes the checkpoint (rank 0) has the single-process array (the
    /// other ranks' copies may hold stale values).
    pub fn volumetric_strain_state(&self) -> Vec<f64> {
        let Some(s) = self.share.get() else {
            return self.eps_v.clone();
        };
        let mut packed: Vec<f64> = s
            .tet_order
            .iter()
            .map(|&t| self.eps_v[t as usize])
            .collect();
        s.exchange.gather_chunks(&mut packed, &s.tet_spans);
        let mut out = self.eps_v.clone();
        for (&t, &e) in s.tet_order.iter().zip(&packed) {
            out[t as usize] = e;
        }
        out
    }

    /// Set the initial velocities of this domain in `v` (prescribed DOFs are set afterwards
    /// by their motion).
    pub(crate) fn apply_initial_velocity(&self, v: &mut [f64]) {
        for &(d, val) in &self.initial_velocity {
            v[d] = val;
        }
    }

    /// Number of local particles.
    pub fn n_particles(&self) -> usize {
        self.global.len()
    }

    /// The local id of model particle `p`, if the domain holds it (a binary search).
    pub fn local_particle(&self, p: u32) -> Option<usize> {
        self.by_model
            .binary_search_by_key(&p, |&l| self.global[l as usize])
            .ok()
            .map(|k| self.by_model[k] as usize)
    }

    /// The cube of the particles' Morton keys, around every particle of the model: the local
    /// particles are in ascending (`particle_cube().key(x0[p])`, model id).
    pub fn particle_cube(&self) -> MortonCube {
        self.particle_cube
    }

    /// Number of DOFs.
    pub fn n_dofs(&self) -> usize {
        self.mass.len()
    }

    /// Internal forces f_int(u) [N, N·m] into `f_int`; updates material history and `sigma`.
    /// Deterministic: the same bits for any number of threads (see [`Assembly`]). Allocates
    /// nothing.
    pub fn internal_forces(&mut self, u: &[f64], dt: f64, f_int: &mut [f64]) {
        assert_eq!(u.len(), self.n_dofs());
        assert_eq!(f_int.len(), self.n_dofs());
        let t0 = std::time::Instant::now();
        let parallel = self.n_facets() >= PARALLEL_MIN_FACETS;
        if parallel && rayon::current_thread_index().is_none() {
            // Called from outside the pool: hand the whole evaluation to one worker, so the
            // parallel loops inside run on the workers' own queues (one cross-thread job per
            // evaluation instead of one per loop).
            rayon::scope(|_| self.assemble(u, dt, f_int, true));
        } else {
            self.assemble(u, dt, f_int, parallel);
        }
        self.force_stats.evaluations += 1;
        self.force_stats.seconds += t0.elapsed().as_secs_f64();
    }

    /// The body of [`Domain::internal_forces`]: `parallel` selects rayon loops over the
    /// chunks (the chunks, and so the bits, are the same either way).
    fn assemble(&mut self, u: &[f64], dt: f64, f_int: &mut [f64], parallel: bool) {
        self.update_volumetric_strains(u, parallel);
        let input = ForceInput {
            facets: &self.facets,
            u,
            eps_v: &self.eps_v,
            dt,
            ndof: self.ndof,
            parallel,
            owner: self.share.get().map(|s| &*s.exchange),
        };
        let want = *self.energy_wanted.get_mut();
        let partial = self
            .energy_scratch
            .get_mut()
            .unwrap_or_else(|e| e.into_inner());
        for (index, (r, l)) in self.ranges.iter().zip(&self.store.local).enumerate() {
            let mat = &*self.materials[r.material];
            let h = mat.history_len();
            let sigma = &mut self.sigma[l.start..l.end];
            let history =
                &mut self.history[l.history_offset..l.history_offset + h * (l.end - l.start)];
            let rc = self.assembly.ranges[index];
            let chunks = rc.first_chunk..rc.first_chunk + rc.chunks;
            let energy = &mut partial[chunks.clone()];
            let tv: &mut [f64] = if mat.has_volumetric_stress() && !self.facet_tv.is_empty() {
                &mut self.facet_tv[r.start..r.end]
            } else {
                &mut []
            };
            let at = &self.store.at[chunks];
            self.assembly.range_forces(
                index, r, at, l.start, mat, &input, sigma, history, tv, energy, want,
            );
        }
        self.energy_fresh = want;
        if let Some(s) = self.share.get() {
            s.exchange.exchange(
                Some(self.assembly.slot_forces_mut()),
                &mut self.facet_tv,
                partial,
                want,
            );
        }
        match self.advance().map(|a| a.advanced.clone()) {
            // Owner-computes: the slots of the particles this rank advances are complete.
            Some(particles) => self.assembly.sum_forces_of(self.ndof, f_int, particles),
            None => self.assembly.sum_forces(self.ndof, f_int, parallel),
        }
        self.add_volumetric_forces(f_int);
    }

    /// In an owner-computes distributed run ([`crate::dist::owner`]): the particles this rank
    /// advances and the per-DOF chunks it sums. `None`: it advances every particle.
    pub fn advance(&self) -> Option<&crate::dist::Advance> {
        self.exchange().and_then(|x| x.advance())
    }

    /// In an owner-computes distributed run: the exchange and what this rank advances.
    pub fn owner_computes(
        &self,
    ) -> Option<(&dyn crate::dist::ChunkExchange, &crate::dist::Advance)> {
        self.exchange().and_then(|x| Some((x, x.advance()?)))
    }

    /// Before a force evaluation at `u`: in an owner-computes run, the u, θ of the particles
    /// this rank's chunks touch but it does not advance, from their owners (a collective);
    /// otherwise nothing (every particle is advanced here).
    pub fn halo(&self, u: &mut [f64]) {
        if let Some((x, _)) = self.owner_computes() {
            x.halo(u);
        }
    }

    /// The kinetic energies of `s`, this domain's state ([`State::kinetic_energies`]): in an
    /// owner-computes run, the tree sum of every rank's pieces of its chunks (a collective),
    /// the same bits.
    ///
    /// [`State::kinetic_energies`]: crate::integrator::State::kinetic_energies
    pub fn kinetic_energies(
        &self,
        s: &crate::integrator::State,
    ) -> crate::integrator::KineticEnergies {
        let Some((x, a)) = self.owner_computes() else {
            return s.kinetic_energies(&self.mass);
        };
        let n = self.n_dofs();
        let chunk = crate::explicit::DOF_CHUNK;
        let total = crate::dist::sums::n_chunks(n);
        let pieces = crate::dist::sums::pieces(total, a.chunks.clone(), &mut |c| {
            s.kinetic_chunk(&self.mass, c * chunk..((c + 1) * chunk).min(n))
        });
        crate::integrator::KineticEnergies::from_sums(x.reduce(total, &pieces))
    }

    /// In an owner-computes run, a collective: complete the state `s` with every rank's
    /// owned DOFs, so that this rank holds the single-process state, and compute the
    /// volumetric strains ε_V of its tets again from it (the same bits for the tets its
    /// chunks read; current now also for those of its snapshot pieces, whose vertices its
    /// halo need not hold). With `only` (ascending DOFs): u, v and the reactions at those
    /// DOFs only (what a history row's monitors read). `to_root`: to rank 0 alone (the other
    /// ranks' arrays, and rank 0's ε_V, stay as they are). Otherwise nothing.
    pub fn gather_state(
        &mut self,
        s: &mut crate::integrator::State,
        only: Option<&[u32]>,
        to_root: bool,
    ) {
        let Some((x, _)) = self.owner_computes() else {
            return;
        };
        if only.is_some() {
            x.gather_owned(&mut [&mut s.u, &mut s.v, &mut s.reaction], only, to_root);
            return;
        }
        // Every per-DOF array (f_ext too: current only where a rank advances, at the DOFs of
        // friction contacts).
        x.gather_owned(&mut s.per_dof_mut().map(Vec::as_mut_slice), None, to_root);
        if !to_root {
            self.update_volumetric_strains(&s.u, false);
        }
    }

    /// Called by the run loop between two macro steps ([`crate::integrator::Stepper::each_domain_mut`],
    /// where no stepper holds a saved copy of the facet state it would later restore). In a
    /// distributed run that rebalances ([`crate::dist::rebalance`]): if new chunk owners were
    /// decided at an exchange of the last macro step, move the material history and tractions
    /// of the chunks that change hands from their old owners to the new ones, with their
    /// facets when the new owner does not hold them (a collective every rank joins between
    /// the same two macro steps: the decision is the same on every rank), switch to the new
    /// owners, rebuild the stored facets in place (a rank that keeps only its own chunks':
    /// [`Domain::keep_own_chunks`]) and list this rank's needed tets again; then count the
    /// macro step ([`crate::dist::Owners::macro_step`]), with `macro_steps_left` the macro
    /// steps the run has left (what a new cut may save is counted over them:
    /// [`crate::dist::Rebalance::move_cost`]; `u64::MAX` if not known). Nothing otherwise (an atomic load or
    /// two; nothing at all on one process).
    pub fn between_macro_steps(&mut self, macro_steps_left: u64) {
        let Some(x) = self.share.get().map(|s| s.exchange.clone()) else {
            return;
        };
        let Some(o) = x.owners() else {
            return;
        };
        o.set_steps_left(macro_steps_left);
        o.macro_step();
        if !o.has_pending() {
            return;
        }
        let t0 = std::time::Instant::now();
        let moves = o.pending_moves();
        let rank = o.rank();
        let partial = self.store.partial;
        // A rank that keeps only its chunks' facets receives a moved chunk's facets too; one
        // that holds every chunk keeps them all and takes the moved chunks' state.
        let got = self.send_facet_state(x.as_ref(), &moves, partial);
        x.commit_moves();
        let keep = |c| !partial || keeps(x.as_ref(), c);
        self.rebuild_store(&keep, Some((&moves, rank, &got)));
        let share = self.rank_share(x.clone());
        if let Some(s) = self.share.get_mut() {
            *s = share;
        }
        if let Some(o) = x.owners() {
            o.add_move_time(t0.elapsed().as_secs_f64());
        }
    }

    /// The facet state (material history, tractions) of the chunks `moves` name, and with
    /// `with_rows` their facets ([`ROW_LEN`] values each), sent from each move's `from` rank
    /// to its `to` rank (two or three collectives,
    /// [`crate::dist::ChunkExchange::send_chunks`], whose spans are those of the stored
    /// history and tractions; a chunk not stored here has a span of its length at 0, of which
    /// only the length is read): what this rank received ([`arrivals`] places it).
    fn send_facet_state(
        &self,
        x: &dyn crate::dist::ChunkExchange,
        moves: &[crate::dist::ChunkMove],
        with_rows: bool,
    ) -> ReceivedState {
        let places = self.chunks();
        let (history_spans, sigma_spans): (Vec<_>, Vec<_>) = places
            .iter()
            .map(|p| match (&p.stored, &p.stored_history) {
                (Some(f), Some(h)) => (h.clone(), 3 * f.start..3 * f.end),
                _ => (0..p.history.len(), 0..3 * p.facets.len()),
            })
            .unzip();
        let rows = match (with_rows, x.owners()) {
            (true, Some(o)) => {
                // The facets of the chunks this rank gives away to a rank that does not hold
                // them (it holds those of its snapshot pieces), in `moves` order.
                let mut data = Vec::new();
                let mut spans: Vec<Range<usize>> =
                    places.iter().map(|p| 0..ROW_LEN * p.facets.len()).collect();
                for m in moves {
                    let c = m.chunk as usize;
                    if o.piece_rank(c) == m.to {
                        spans[c] = 0..0;
                    } else if m.from == o.rank() {
                        let f = places[c]
                            .stored
                            .clone()
                            .expect("a rank gives away a chunk it stores");
                        let start = data.len();
                        data.reserve(ROW_LEN * f.len());
                        for k in f {
                            self.facets.encode_rows(k..k + 1, &mut data);
                            let [si, sj] = self.assembly.slots[k];
                            data.extend_from_slice(&[f64::from(si), f64::from(sj)]);
                        }
                        spans[c] = start..data.len();
                    }
                }
                x.send_chunks(&data, &spans, moves)
            }
            _ => Vec::new(),
        };
        ReceivedState {
            history: x.send_chunks(&self.history, &history_spans, moves),
            sigma: x.send_chunks(self.sigma.as_flattened(), &sigma_spans, moves),
            rows,
        }
    }

    /// Keep only the facets of the chunks `keep` names (and their history, tractions and
    /// slot numbers), in chunk order: each from this domain's stored arrays, or, for a chunk
    /// that a move of `got` (moves, this rank, what it received) brought here, its state (and
    /// its facets if this domain did not store them) from what was received. In place, array
    /// by array ([`relocate`]): no array is copied whole, and the memory grows only by what
    /// arrives.
    fn rebuild_store(
        &mut self,
        keep: &dyn Fn(usize) -> bool,
        got: Option<(&[crate::dist::ChunkMove], u32, &ReceivedState)>,
    ) {
        let places = self.chunks();
        let arrived = match got {
            Some((moves, rank, g)) => arrivals(&places, moves, rank, g),
            None => vec![None; places.len()],
        };
        // Per kept chunk, in chunk order: where its facets and its state come from and go.
        let (mut facets_to, mut history_to, mut sigma_to) = (Vec::new(), Vec::new(), Vec::new());
        let mut at = vec![NOT_STORED; places.len()];
        let mut local = self.ranges.clone();
        let (mut n, mut nh) = (0, 0);
        for (c, p) in places.iter().enumerate() {
            if p.facets.start == self.ranges[p.range].start {
                local[p.range].start = n;
                local[p.range].history_offset = nh;
            }
            if keep(c) {
                at[c] = n;
                let (nf, len_h) = (p.facets.len(), p.history.len());
                let stored = p.stored.as_ref().map(|f| f.start);
                let stored_h = p.stored_history.as_ref().map(|h| h.start);
                // Facets arrive only for a chunk this rank did not hold.
                let rows = arrived[c].filter(|_| stored.is_none()).map(|a| a[2]);
                assert!(
                    stored.is_some() || rows.is_some(),
                    "chunk {c} is kept here but neither stored nor received"
                );
                // Facets: the stored ones if any; the state: what arrived if anything.
                facets_to.push(Place::new(stored, rows, n, nf));
                match arrived[c] {
                    Some([h, s, _]) => {
                        history_to.push(Place::new(None, Some(h), nh, len_h));
                        sigma_to.push(Place::new(None, Some(s / 3), n, nf));
                    }
                    None => {
                        history_to.push(Place::new(stored_h, None, nh, len_h));
                        sigma_to.push(Place::new(stored, None, n, nf));
                    }
                }
                n += nf;
                nh += len_h;
            }
            local[p.range].end = n;
        }
        let empty = ReceivedState::default();
        let g = got.map_or(&empty, |g| g.2);
        let rows = &g.rows[..];
        // One array of the facets at a time, from its own values or the rows received.
        fn remake<T: Copy + Default>(
            v: &mut Vec<T>,
            n: usize,
            to: &[Place],
            rows: &[f64],
            decode: impl Fn(&[f64]) -> T,
        ) {
            relocate(v, to, n);
            for p in to {
                if let Some(r) = p.received {
                    let src = &rows[r * ROW_LEN..(r + p.len) * ROW_LEN];
                    for (d, row) in v[p.to..p.to + p.len]
                        .iter_mut()
                        .zip(src.chunks_exact(ROW_LEN))
                    {
                        *d = decode(row);
                    }
                }
            }
        }
        let v3 = |r: &[f64], o: usize| DVec3::new(r[o], r[o + 1], r[o + 2]);
        let f = &mut self.facets;
        remake(&mut f.i, n, &facets_to, rows, |r| r[row::I] as u32);
        remake(&mut f.j, n, &facets_to, rows, |r| r[row::J] as u32);
        remake(&mut f.tet, n, &facets_to, rows, |r| r[row::TET] as u32);
        remake(&mut f.model_id, n, &facets_to, rows, |r| {
            r[row::MODEL_ID] as u32
        });
        remake(&mut f.area, n, &facets_to, rows, |r| r[row::AREA]);
        remake(&mut f.length, n, &facets_to, rows, |r| r[row::LENGTH]);
        remake(&mut f.n, n, &facets_to, rows, |r| v3(r, row::N));
        remake(&mut f.m, n, &facets_to, rows, |r| v3(r, row::M));
        remake(&mut f.ri, n, &facets_to, rows, |r| v3(r, row::RI));
        remake(&mut f.rj, n, &facets_to, rows, |r| v3(r, row::RJ));
        remake(&mut self.assembly.slots, n, &facets_to, rows, |r| {
            [r[ROW_VALUES] as u16, r[ROW_VALUES + 1] as u16]
        });
        // The state: history values and tractions, kept or received.
        relocate(&mut self.history, &history_to, nh);
        for p in &history_to {
            if let Some(r) = p.received {
                self.history[p.to..p.to + p.len].copy_from_slice(&g.history[r..r + p.len]);
            }
        }
        relocate(&mut self.sigma, &sigma_to, n);
        for p in &sigma_to {
            if let Some(r) = p.received {
                let src = &g.sigma[3 * r..3 * (r + p.len)];
                for (d, v) in self.sigma[p.to..p.to + p.len]
                    .iter_mut()
                    .zip(src.chunks_exact(3))
                {
                    *d = [v[0], v[1], v[2]];
                }
            }
        }
        self.store.at = at;
        self.store.local = local;
    }

    /// On a rank of a distributed run ([`Domain::set_exchange`]): drop the facets (geometry,
    /// material history, tractions, slot numbers) of the chunks this rank neither evaluates
    /// nor shows in its snapshot pieces, so that its memory for facets is mostly its share of
    /// the domain's: the ids of every facet (model facet and tet, 8 bytes per facet), the slot
    /// buffers of every chunk, the A ℓ t_V of every facet (laws with a volumetric stress) and
    /// the per-particle arrays stay whole. When the run rebalances, a chunk that moves here later brings its
    /// facets along ([`Domain::between_macro_steps`]). The results are the same bits. Nothing
    /// on a domain without an exchange.
    pub fn keep_own_chunks(&mut self) {
        let Some(x) = self.share.get().map(|s| s.exchange.clone()) else {
            return;
        };
        if !self.store.partial {
            self.store.model_id = self.facets.model_id.clone();
            self.store.tet = self.facets.tet.clone();
            self.store.partial = true;
        }
        self.rebuild_store(&|c| keeps(x.as_ref(), c), None);
        // Give the memory of the dropped chunks back.
        self.facets.shrink_to_fit();
        self.assembly.slots.shrink_to_fit();
        self.history.shrink_to_fit();
        self.sigma.shrink_to_fit();
    }

    /// Facets of the domain (stored or not: [`Domain::keep_own_chunks`]).
    pub fn n_facets(&self) -> usize {
        self.store.n_facets
    }

    /// Facets whose geometry and state this domain holds ([`Domain::facets`]).
    pub fn n_stored_facets(&self) -> usize {
        self.facets.len()
    }

    /// The model facet of every facet of the domain, domain order (stored or not).
    pub fn facet_model_ids(&self) -> &[u32] {
        if self.store.partial {
            &self.store.model_id
        } else {
            &self.facets.model_id
        }
    }

    /// The tet (local id, or [`NO_TET`]) of every facet of the domain, domain order (stored
    /// or not).
    pub fn facet_tets(&self) -> &[u32] {
        if self.store.partial {
            &self.store.tet
        } else {
            &self.facets.tet
        }
    }

    /// Per chunk, in chunk order: the particles (local ids, ascending) of the tets its facets
    /// read their volumetric strain ε_V from. A rank that evaluates the chunk needs their u
    /// current, besides the chunk's slot particles (the halo of owner-computes,
    /// [`crate::dist::OwnerPlan`]).
    pub fn chunk_tet_particles(&self) -> Vec<Vec<u32>> {
        let tets = self.facet_tets();
        self.chunk_facets()
            .into_iter()
            .map(|r| {
                let mut ps: Vec<u32> = tets[r]
                    .iter()
                    .filter(|&&t| t != NO_TET)
                    .flat_map(|&t| self.tets[t as usize])
                    .collect();
                ps.sort_unstable();
                ps.dedup();
                // Kept for the run (a rank rebuilds its plan from it): 4 B per particle, not
                // per facet's tet vertex.
                ps.shrink_to_fit();
                ps
            })
            .collect()
    }

    /// Per facet (domain order): its tet when its law has a volumetric stress (its A ℓ t_V
    /// enters that tet's forces), else [`NO_TET`].
    pub fn volumetric_facet_tets(&self) -> Vec<u32> {
        let tets = self.facet_tets();
        let mut out = vec![NO_TET; tets.len()];
        for r in &self.ranges {
            if self.materials[r.material].has_volumetric_stress() {
                out[r.start..r.end].copy_from_slice(&tets[r.start..r.end]);
            }
        }
        out
    }

    /// The particles of every tet (local ids).
    pub fn tet_vertices(&self) -> &[[u32; 4]] {
        &self.tets
    }

    /// Every chunk of the domain, in chunk order ([`ChunkPlace`]).
    fn chunks(&self) -> Vec<ChunkPlace> {
        let chunk = self.assembly.chunk;
        let mut out = Vec::with_capacity(self.assembly.n_chunks());
        let ranges = self.ranges.iter().zip(&self.store.local);
        for (index, ((r, l), rc)) in ranges.zip(&self.assembly.ranges).enumerate() {
            let h = self.materials[r.material].history_len();
            for c in 0..rc.chunks {
                let a = r.start + c * chunk;
                let b = (a + chunk).min(r.end);
                let at = self.store.at[rc.first_chunk + c];
                let stored = (at != NOT_STORED).then(|| at..at + (b - a));
                let ha = r.history_offset + h * (a - r.start);
                out.push(ChunkPlace {
                    range: index,
                    stored_history: stored.as_ref().map(|f| {
                        let la = l.history_offset + h * (f.start - l.start);
                        la..la + h * (b - a)
                    }),
                    stored,
                    facets: a..b,
                    history: ha..ha + h * (b - a),
                });
            }
        }
        out
    }

    /// Whether a law of this domain has a volumetric stress
    /// ([`crate::material::Material::has_volumetric_stress`]) and the domain has tets: its
    /// forces then need every facet's A ℓ t_V, which a distributed run exchanges with the
    /// slot forces ([`Domain::chunk_tv_spans`]).
    pub fn has_volumetric_stress(&self) -> bool {
        !self.tet_sum.is_empty()
    }

    /// The exchange of a distributed run, if one is set ([`Domain::set_exchange`]).
    pub fn exchange(&self) -> Option<&dyn crate::dist::ChunkExchange> {
        self.share.get().map(|s| &*s.exchange)
    }

    /// Per chunk (chunk order): its facets' values in the per-facet A ℓ t_V buffer that
    /// [`crate::dist::ChunkExchange::exchange`] completes — the chunk's facet range when its
    /// law has a volumetric stress and the domain has tets
    /// ([`Domain::has_volumetric_stress`]), else empty.
    pub fn chunk_tv_spans(&self) -> Vec<Range<usize>> {
        self.chunk_spans(|r, a, b| {
            if self.has_volumetric_stress() && self.materials[r.material].has_volumetric_stress() {
                a..b
            } else {
                a..a
            }
        })
    }

    /// Per chunk (chunk order): its facets, domain numbers.
    pub fn chunk_facets(&self) -> Vec<Range<usize>> {
        self.chunk_spans(|_, a, b| a..b)
    }

    /// Per chunk (chunk order): whether this domain stores its facets (every chunk, but on a
    /// rank that keeps only its own: [`Domain::keep_own_chunks`]).
    pub fn stored_chunks(&self) -> Vec<bool> {
        self.store.at.iter().map(|&a| a != NOT_STORED).collect()
    }

    /// The tets whose volumetric strain ε_V the facets of `chunks` read (ascending, each once;
    /// none when the domain has no tets): what a rank's checkpoint piece holds of ε_V beside
    /// those chunks' facet state ([`crate::checkpoint::save_domain`]).
    pub(crate) fn tets_of_chunks(&self, chunks: &[usize]) -> Vec<u32> {
        let nt = self.tets.len();
        if nt == 0 {
            return Vec::new();
        }
        let spans = self.chunk_facets();
        let tets = self.facet_tets();
        let mut out: Vec<u32> = chunks
            .iter()
            .flat_map(|&c| tets[spans[c].clone()].iter().copied())
            .filter(|&t| t != NO_TET && (t as usize) < nt)
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Per chunk (chunk order): where this domain stores it — its facets in [`Domain::sigma`]
    /// and its values in [`Domain::history`] — or `None` for a chunk it does not store (a
    /// checkpoint's restore writes a chunk's state there: [`crate::checkpoint`]).
    pub(crate) fn stored_places(&self) -> Vec<Option<(Range<usize>, Range<usize>)>> {
        self.chunks()
            .into_iter()
            .map(|p| p.stored.zip(p.stored_history))
            .collect()
    }

    /// Per chunk (chunk order): its facets' values in the history of the whole domain (that
    /// of [`Domain::history`] while every chunk is stored, and of a checkpoint; empty for a
    /// law without history).
    pub fn chunk_history_spans(&self) -> Vec<Range<usize>> {
        self.chunk_spans(|r, a, b| {
            let h = self.materials[r.material].history_len();
            let ha = r.history_offset + h * (a - r.start);
            ha..ha + h * (b - a)
        })
    }

    /// Per chunk (chunk order): its facets' values in the tractions of the whole domain seen as
    /// a flat array (a checkpoint's layout; that of [`Domain::sigma`] while every chunk is
    /// stored)
    /// (3 per facet).
    pub(crate) fn chunk_sigma_spans(&self) -> Vec<Range<usize>> {
        self.chunk_spans(|_, a, b| 3 * a..3 * b)
    }

    /// Per chunk (chunk order): `span(range, first facet, end facet)`.
    fn chunk_spans(
        &self,
        span: impl Fn(&MaterialRange, usize, usize) -> Range<usize>,
    ) -> Vec<Range<usize>> {
        let chunk = self.assembly.chunk;
        let mut out = Vec::with_capacity(self.assembly.n_chunks());
        for (r, rc) in self.ranges.iter().zip(&self.assembly.ranges) {
            for c in 0..rc.chunks {
                let a = r.start + c * chunk;
                out.push(span(r, a, (a + chunk).min(r.end)));
            }
        }
        out
    }

    /// The facet state a checkpoint holds ([`crate::checkpoint::save_domain`]): the
    /// material history and the tractions `sigma` (3 values per facet), of every chunk — in
    /// a distributed run gathered from the chunks' owners
    /// ([`crate::dist::ChunkExchange::gather_chunks`], a collective), so that the rank that
    /// writes the checkpoint (rank 0) has the single-process arrays.
    pub fn facet_state(&self) -> (Vec<f64>, Vec<f64>) {
        let (mut history, mut sigma) = self.whole_facet_state();
        if let Some(x) = self.exchange() {
            x.gather_chunks(&mut history, &self.chunk_history_spans());
            x.gather_chunks(&mut sigma, &self.chunk_sigma_spans());
        }
        (history, sigma)
    }

    /// A rank's part of a checkpoint's facet state ([`crate::checkpoint::save_domain`] with a
    /// piece): the chunks its exchange says it owns (every chunk without an exchange), in
    /// chunk order, and their material history and tractions (3 values per facet), chunk
    /// after chunk. Not a collective: the owner of a chunk stores it and keeps it current.
    pub fn owned_facet_state(&self) -> (Vec<usize>, Vec<f64>, Vec<f64>) {
        let x = self.exchange();
        let (mut chunks, mut history, mut sigma) = (Vec::new(), Vec::new(), Vec::new());
        for (c, p) in self.chunks().into_iter().enumerate() {
            if x.is_some_and(|x| !x.owns(c)) {
                continue;
            }
            let (Some(f), Some(h)) = (p.stored, p.stored_history) else {
                panic!("chunk {c}: a rank stores the chunks it owns");
            };
            chunks.push(c);
            history.extend_from_slice(&self.history[h]);
            sigma.extend_from_slice(self.sigma[f].as_flattened());
        }
        (chunks, history, sigma)
    }

    /// The history and tractions of the whole domain in its order, those of the chunks not
    /// stored here zero.
    fn whole_facet_state(&self) -> (Vec<f64>, Vec<f64>) {
        if !self.store.partial {
            return (self.history.clone(), self.sigma.as_flattened().to_vec());
        }
        let (nh, nf) = self.facet_state_len();
        let (mut history, mut sigma) = (vec![0.0; nh], vec![0.0; 3 * nf]);
        for p in self.chunks() {
            if let (Some(f), Some(h)) = (p.stored, p.stored_history) {
                history[p.history].copy_from_slice(&self.history[h]);
                sigma[3 * p.facets.start..3 * p.facets.end]
                    .copy_from_slice(self.sigma[f].as_flattened());
            }
        }
        (history, sigma)
    }

    /// The lengths of the whole domain's history and tractions (facets) in a checkpoint
    /// ([`Domain::facet_state`]).
    pub(crate) fn facet_state_len(&self) -> (usize, usize) {
        let nh = self
            .ranges
            .iter()
            .map(|r| self.materials[r.material].history_len() * (r.end - r.start))
            .sum();
        (nh, self.n_facets())
    }

    /// Set the history and tractions (3 per facet) of the whole domain, in its order, as a
    /// checkpoint holds them ([`Domain::facet_state`]): of the stored chunks only.
    pub(crate) fn set_facet_state(&mut self, history: &[f64], sigma: &[f64]) {
        assert_eq!((history.len(), sigma.len() / 3), self.facet_state_len());
        for p in self.chunks() {
            if let (Some(f), Some(h)) = (p.stored, p.stored_history) {
                self.history[h].copy_from_slice(&history[p.history]);
                for (d, v) in self.sigma[f]
                    .iter_mut()
                    .zip(sigma[3 * p.facets.start..3 * p.facets.end].chunks_exact(3))
                {
                    *d = [v[0], v[1], v[2]];
                }
            }
        }
    }

    /// The forces of the volumetric stresses (laws with
    /// [`crate::material::Material::has_volumetric_stress`]) added to `f_int`: per tet the
    /// resultant S_t = Σ_f A_f ℓ_f t_V,f of its facets (the kernel's A ℓ t_V per facet, summed
    /// in facet order), then S_t g_a/(3 V0) on each node a (tet order;
    /// [`crate::kinematics::add_volumetric_forces`]). Serial and in a fixed order: the same
    /// bits for any thread count; nothing for a domain without such a law. Allocates nothing.
    fn add_volumetric_forces(&mut self, f_int: &mut [f64]) {
        if self.tet_sum.is_empty() {
            return;
        }
        self.tet_sum.fill(0.0);
        let all = if self.store.partial {
            &self.store.tet
        } else {
            &self.facets.tet
        };
        for r in &self.ranges {
            if !self.materials[r.material].has_volumetric_stress() {
                continue;
            }
            let tets = &all[r.start..r.end];
            for (&t, &tv) in tets.iter().zip(&self.facet_tv[r.start..r.end]) {
                if t != NO_TET {
                    self.tet_sum[t as usize] += tv;
                }
            }
        }
        crate::kinematics::add_volumetric_forces(
            self.ndof,
            &self.x0,
            &self.tets,
            &self.tet_volume,
            &self.tet_sum,
            f_int,
        );
    }

    /// Whether the following force evaluations also compute the stored energy, in the same
    /// pass over the facets (the driver asks before a step whose state it records). Each
    /// evaluation then overwrites it, so [`Domain::stored_energy`] after the step reads the
    /// energy of the step's last evaluation instead of making a pass of its own.
    pub fn want_stored_energy(&self, yes: bool) {
        self.energy_wanted
            .store(yes, std::sync::atomic::Ordering::Relaxed);
    }

    /// ε_V of every tet at displacement `u` (nothing without tets); in a distributed run of
    /// the tets of [`Domain::needed_tets`] only (the same bits for each of them).
    fn update_volumetric_strains(&mut self, u: &[f64], parallel: bool) {
        if self.tets.is_empty() {
            return;
        }
        if let Some(s) = self.share.get() {
            let f = if parallel {
                crate::kinematics::volumetric_strains_of_par
            } else {
                crate::kinematics::volumetric_strains_of
            };
            f(
                self.ndof,
                &self.x0,
                &self.tets,
                &self.tet_volume,
                u,
                &s.needed_tets,
                &mut self.eps_v,
            );
            return;
        }
        let f = if parallel {
            crate::kinematics::volumetric_strains_par
        } else {
            crate::kinematics::volumetric_strains
        };
        f(
            self.ndof,
            &self.x0,
            &self.tets,
            &self.tet_volume,
            u,
            &mut self.eps_v,
        );
    }

    /// External forces at time t [N] into `f_ext` (zero where nothing is applied).
    pub fn external_forces(&self, t: f64, f_ext: &mut [f64]) {
        f_ext.fill(0.0);
        for l in &self.loads {
            f_ext[l.dof] += l.force.at(t);
        }
    }

    /// Stored (recoverable) energy Σ A ℓ ψ [J] at displacement `u`, with the tractions of the
    /// last force evaluation. Summed per assembly chunk (in parallel on large domains), then
    /// over the chunks in order: the same bits for any thread count. Allocates nothing.
    ///
    /// When the last force evaluation computed it ([`Domain::want_stored_energy`]), its
    /// per-chunk sums are summed instead (the same bits: the same terms in the same order; `u`
    /// must be the displacement of that evaluation, as it is after every integrator's step).
    pub fn stored_energy(&self, u: &[f64]) -> f64 {
        if self.energy_fresh {
            let partial = self
                .energy_scratch
                .lock()
                .unwrap_or_else(|e| e.into_inner());
            return partial.iter().sum();
        }
        self.stored_energy_pass(u)
    }

    /// [`Domain::stored_energy`] by a pass of its own over the facets at `u`.
    pub fn stored_energy_pass(&self, u: &[f64]) -> f64 {
        let mut partial = self
            .energy_scratch
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        let chunk = self.assembly.chunk;
        let parallel = self.n_facets() >= PARALLEL_MIN_FACETS;
        let ranges = self.ranges.iter().zip(&self.store.local);
        for ((r, l), rc) in ranges.zip(&self.assembly.ranges) {
            let mat = &*self.materials[r.material];
            let h = mat.history_len();
            let owner = self.exchange();
            let one = |c: usize, e: &mut f64| {
                if owner.is_some_and(|x| !x.owns(rc.first_chunk + c)) {
                    return;
                }
                let n = chunk.min(r.end - r.start - c * chunk);
                let a = self.store.at[rc.first_chunk + c];
                assert_ne!(a, NOT_STORED, "a chunk evaluated here is stored here");
                let b = a + n;
                let ha = l.history_offset + h * (a - l.start);
                *e = mat.stored_energy(
                    self.facets.slice(a, b),
                    self.ndof,
                    u,
                    &self.sigma[a..b],
                    &self.history[ha..ha + h * (b - a)],
                );
            };
            let mine = &mut partial[rc.first_chunk..rc.first_chunk + rc.chunks];
            if parallel {
                mine.par_iter_mut().enumerate().for_each(|(c, e)| one(c, e));
            } else {
                mine.iter_mut().enumerate().for_each(|(c, e)| one(c, e));
            }
        }
        if let Some(x) = self.exchange() {
            x.exchange(None, &mut [], &mut partial, true);
        }
        partial.iter().sum()
    }

    /// Damage and crack opening of every facet (domain order) at displacement `u` (see
    /// [`Domain::facet_snapshot`]).
    pub fn facet_fields(&self, u: &[f64]) -> Vec<FacetFields> {
        self.facet_snapshot(u).0
    }

    /// What a snapshot shows of the facets at displacement `u`: damage and crack opening, and
    /// the tractions `sigma` [Pa], of every facet (domain order). In a distributed run only the
    /// facets of this rank's snapshot pieces are filled (the chunks it owns; when the run
    /// rebalances, the chunks of the first partition, whose state the ranks that own them now
    /// send here first: a collective every rank joins), the others left zero.
    pub fn facet_snapshot(&self, u: &[f64]) -> (Vec<FacetFields>, Vec<[f64; 3]>) {
        let nf = self.n_facets();
        let mut out = vec![FacetFields::default(); nf];
        let mut sigma = vec![[0.0; 3]; nf];
        let x = self.exchange();
        let owners = x.and_then(|x| x.owners());
        // Per chunk: where its state is, if another rank sent it (history, tractions).
        let mut sent = vec![None; self.assembly.n_chunks()];
        let mut got = None;
        if let (Some(x), Some(o)) = (x, owners) {
            let moves = o.piece_moves();
            if !moves.is_empty() {
                let g = self.send_facet_state(x, &moves, false);
                sent = arrivals(&self.chunks(), &moves, o.rank(), &g);
                got = Some(g);
            }
        }
        let writes = |c: usize| match (x, owners) {
            (None, _) => true,
            (Some(_), Some(o)) => o.in_piece(c),
            (Some(x), None) => x.owns(c),
        };
        let chunk = self.assembly.chunk;
        let ranges = self.ranges.iter().zip(&self.store.local);
        for ((r, l), rc) in ranges.zip(&self.assembly.ranges) {
            let mat = &self.materials[r.material];
            let h = mat.history_len();
            out[r.start..r.end]
                .par_chunks_mut(chunk)
                .zip(sigma[r.start..r.end].par_chunks_mut(chunk))
                .enumerate()
                .for_each(|(c, (o, s))| {
                    let cc = rc.first_chunk + c;
                    if !writes(cc) {
                        return;
                    }
                    let a = self.store.at[cc];
                    assert_ne!(
                        a, NOT_STORED,
                        "a chunk of this rank's pieces is stored here"
                    );
                    let b = a + o.len();
                    let ha = l.history_offset + h * (a - l.start);
                    let (hist, sig) = match (sent[cc], &got) {
                        (Some([ph, ps, _]), Some(g)) => (
                            &g.history[ph..ph + h * (b - a)],
                            &g.sigma[ps..ps + 3 * (b - a)],
                        ),
                        _ => (
                            &self.history[ha..ha + h * (b - a)],
                            self.sigma[a..b].as_flattened(),
                        ),
                    };
                    for (d, v) in s.iter_mut().zip(sig.chunks_exact(3)) {
                        d.copy_from_slice(v);
                    }
                    mat.fields(
                        self.facets.slice(a, b),
                        self.ndof,
                        u,
                        &self.eps_v,
                        s,
                        hist,
                        o,
                    );
                });
        }
        (out, sigma)
    }

    /// Heap bytes held by this domain, (attributed to facets, attributed to particles), for
    /// `ldpm check`. Facets: geometry, tractions, history, assembly layout and scratch, tets
    /// (a tet belongs to its 12 facets), a distributed rank's tet lists (its exchange's own
    /// buffers are not counted). Particles: ids, positions, masses and inverse masses,
    /// the particle → slot index, and the boundary lists. The integrator's state vectors are
    /// not included.
    pub fn bytes(&self) -> (usize, usize) {
        use std::mem::size_of;
        let facet_bytes = self.facets.bytes()
            + self.sigma.capacity() * size_of::<[f64; 3]>()
            + self.history.capacity() * size_of::<f64>()
            + self.assembly.bytes()
            - self.assembly.part_offsets.capacity() * size_of::<u32>()
            + self.tets.capacity() * size_of::<[u32; 4]>()
            + (self.tet_volume.capacity()
                + self.eps_v.capacity()
                + self.tet_sum.capacity()
                + self.facet_tv.capacity())
                * size_of::<f64>()
            + self.ranges.capacity() * size_of::<MaterialRange>()
            + self.assembly.n_chunks() * size_of::<f64>()
            + self.materials.capacity() * size_of::<Arc<dyn MaterialKernel>>()
            + self.store.at.capacity() * size_of::<usize>()
            + self.store.local.capacity() * size_of::<MaterialRange>()
            + (self.store.model_id.capacity() + self.store.tet.capacity()) * size_of::<u32>()
            + self.share.get().map_or(0, |s| {
                (s.needed_tets.capacity() + s.tet_order.capacity()) * size_of::<u32>()
                    + s.tet_spans.capacity() * size_of::<Range<usize>>()
            });
        let particle_bytes = (self.global.capacity() + self.by_model.capacity()) * size_of::<u32>()
            + self.x0.capacity() * size_of::<DVec3>()
            + (self.mass.capacity() + self.inv_mass.capacity()) * size_of::<f64>()
            + self.assembly.part_offsets.capacity() * size_of::<u32>()
            + self.prescribed.capacity() * size_of::<PrescribedDof>()
            + self.loads.capacity() * size_of::<LoadedDof>()
            + self.friction.capacity() * size_of::<FrictionDof>()
            + self.initial_velocity.capacity() * size_of::<(usize, f64)>();
        (facet_bytes, particle_bytes)
    }
}

/// Where a kept chunk's values go in one of a domain's stored arrays when it rebuilds its
/// store ([`Domain::rebuild_store`]), and where they come from: the same array (`from`) or
/// what the domain received (`received`: its position there, in the array's units).
#[derive(Clone, Copy, Debug)]
struct Place {
    from: Option<usize>,
    received: Option<usize>,
    to: usize,
    len: usize,
}

impl Place {
    fn new(from: Option<usize>, received: Option<usize>, to: usize, len: usize) -> Place {
        // What was received wins: a chunk's state on its new owner is the one it was sent.
        let from = if received.is_some() { None } else { from };
        Place {
            from,
            received,
            to,
            len,
        }
    }
}

/// Move the values of `places` (ascending `to`, disjoint) within `v` to their new
/// positions, then make `v` `len` long; the places with nothing `from` keep whatever is
/// there (the caller fills them). In place (a value that stays is not touched): first the values that move towards the start,
/// in ascending order, then those that move towards the end, in descending order, so that no
/// value is overwritten before it has moved (the new positions keep the order of the old).
fn relocate<T: Copy + Default>(v: &mut Vec<T>, places: &[Place], len: usize) {
    if v.len() < len {
        v.resize(len, T::default());
    }
    for p in places {
        if let Some(f) = p.from.filter(|&f| p.to < f) {
            v.copy_within(f..f + p.len, p.to);
        }
    }
    for p in places.iter().rev() {
        if let Some(f) = p.from.filter(|&f| p.to > f) {
            v.copy_within(f..f + p.len, p.to);
        }
    }
    v.truncate(len);
}

/// The facet state another rank sent this one ([`Domain::send_facet_state`]).
#[derive(Default)]
struct ReceivedState {
    /// History values received, move after move (the moves whose `to` is this rank).
    history: Vec<f64>,
    /// Traction values received (3 per facet), move after move.
    sigma: Vec<f64>,
    /// Facets received ([`ROW_LEN`] values each), move after move, when asked for.
    rows: Vec<f64>,
}

/// Values per facet of a moved chunk's facets: the facet ([`FacetSet::encode_rows`]) and its
/// two slot numbers.
const ROW_LEN: usize = ROW_VALUES + 2;

/// Whether a rank keeps the facets of chunk `c` (of the domain whose exchange is `x`): those
/// it evaluates and those of its snapshot pieces.
fn keeps(x: &dyn crate::dist::ChunkExchange, c: usize) -> bool {
    x.owns(c) || x.owners().is_some_and(|o| o.in_piece(c))
}

/// Per chunk of `places` that `moves` brought to `rank`: where its values start in what this
/// rank received (`got`, move after move, [`crate::dist::ChunkExchange::send_chunks`]):
/// history values, traction values, facet rows (rows only for a chunk it did not store:
/// [`Domain::send_facet_state`]). Every value received belongs to one of them.
fn arrivals(
    places: &[ChunkPlace],
    moves: &[crate::dist::ChunkMove],
    rank: u32,
    got: &ReceivedState,
) -> Vec<Option<[usize; 3]>> {
    let mut arrived = vec![None; places.len()];
    let mut pos = [0usize; 3];
    for m in moves.iter().filter(|m| m.to == rank) {
        let p = &places[m.chunk as usize];
        arrived[m.chunk as usize] = Some(pos);
        pos[0] += p.history.len();
        pos[1] += 3 * p.facets.len();
        if p.stored.is_none() {
            pos[2] += p.facets.len();
        }
    }
    assert_eq!(
        [pos[0], pos[1], ROW_LEN * pos[2]],
        [got.history.len(), got.sigma.len(), got.rows.len()],
        "every value received is placed"
    );
    arrived
}

/// The local numbering of a subset's particles: the model particles it uses, along the Morton
/// curve of their reference positions.
struct Numbering {
    /// DOFs per particle.
    ndof: usize,
    /// Per model particle: whether the domain holds it.
    used: Vec<bool>,
    /// Model particle → local particle, `u32::MAX` if not in the domain.
    local: Vec<u32>,
    /// Local particle → model particle.
    global: Vec<u32>,
    /// The cube of the Morton keys (around every model particle).
    cube: MortonCube,
}

impl Numbering {
    /// The particles of the model facets `ids` and the `extra` particles.
    fn new(model: &Model, ids: &[u32], extra: &[u32]) -> Self {
        let np = model.n_particles();
        let mut used = vec![false; np];
        for &k in ids {
            used[model.facets.i[k as usize] as usize] = true;
            used[model.facets.j[k as usize] as usize] = true;
        }
        for &p in extra {
            used[p as usize] = true;
        }
        // Along the Morton curve of the reference positions, in the cube around every model
        // particle (the same keys in every domain of the model), ties in model order.
        let cube = MortonCube::around(model.x0.iter().copied());
        let mut order: Vec<(u64, u32)> = (0..np)
            .filter(|&p| used[p])
            .map(|p| (cube.key(model.x0[p]), p as u32))
            .collect();
        order.sort_unstable();
        let global: Vec<u32> = order.iter().map(|&(_, p)| p).collect();
        let mut local = vec![u32::MAX; np];
        for (l, &p) in global.iter().enumerate() {
            local[p as usize] = l as u32;
        }
        Numbering {
            ndof: model.ndof(),
            used,
            local,
            global,
            cube,
        }
    }

    /// The local particles in ascending model id.
    fn by_model(&self) -> Vec<u32> {
        self.local
            .iter()
            .copied()
            .filter(|&l| l != u32::MAX)
            .collect()
    }

    /// Local id of model particle `p`, if the domain holds it.
    fn local(&self, p: u32) -> Option<u32> {
        Some(self.local[p as usize]).filter(|&l| l != u32::MAX)
    }

    /// Flat local index of DOF `d` of model particle `p`, if the domain holds it.
    fn dof(&self, p: u32, d: u8) -> Option<usize> {
        self.local(p).map(|l| l as usize * self.ndof + d as usize)
    }
}

/// The tets of a domain, when a material reads ε_V: the model tets all four of whose nodes
/// are in the domain, numbered in the order their first facet is gathered.
struct LocalTets {
    /// Model tet → local tet, `u32::MAX` if not (yet) in the domain; empty when no material
    /// reads ε_V.
    local: Vec<u32>,
    /// Tets with local node ids.
    tets: Vec<[u32; 4]>,
    /// Reference volumes of `tets` [m³].
    volume: Vec<f64>,
}

impl LocalTets {
    fn new(model: &Model) -> Self {
        let n = if model.needs_volumetric_strain() {
            model.tets.len()
        } else {
            0
        };
        LocalTets {
            local: vec![u32::MAX; n],
            tets: Vec::new(),
            volume: Vec::new(),
        }
    }

    /// Local tet of model facet `k`, adding the facet's tet on first sight; [`NO_TET`] when
    /// ε_V is not needed, the facet has no tet, or a node of its tet is outside the domain.
    fn of_facet(&mut self, model: &Model, k: usize, numbering: &Numbering) -> u32 {
        let mt = model.facets.tet[k];
        if self.local.is_empty() || mt == NO_TET {
            return NO_TET;
        }
        let mt = mt as usize;
        if self.local[mt] == u32::MAX {
            let nodes = model.tets[mt];
            if nodes.iter().all(|&v| numbering.used[v as usize]) {
                self.local[mt] = self.tets.len() as u32;
                self.tets.push(nodes.map(|v| numbering.local[v as usize]));
                self.volume.push(model.tet_volume[mt]);
            }
        }
        match self.local[mt] {
            u32::MAX => NO_TET,
            t => t,
        }
    }
}

/// The facets `ids` with local particle and tet ids, in Morton order of their centroids inside
/// each material range (ties: model order), so that a chunk of consecutive facets is a compact
/// region touching few particles; and the material ranges over them (empty ones dropped),
/// with their history offsets.
fn gather_facets(
    model: &Model,
    ids: &[u32],
    numbering: &Numbering,
    tets: &mut LocalTets,
) -> (FacetSet, Vec<MaterialRange>) {
    let cube = MortonCube::around(ids.iter().map(|&k| model.facets.centroid[k as usize]));
    let mut facets = FacetSet::with_capacity(ids.len());
    let mut ranges = Vec::new();
    let mut history_len = 0;
    let mut order: Vec<(u64, u32)> = Vec::new();
    for r in &model.ranges {
        let start = facets.len();
        cube.sort_range(ids, r, &model.facets.centroid, &mut order);
        for &(_, k) in &order {
            let k = k as usize;
            let t = tets.of_facet(model, k, numbering);
            let (i, j) = (model.facets.i[k], model.facets.j[k]);
            facets.push_from(
                &model.facets,
                k,
                numbering.local[i as usize],
                numbering.local[j as usize],
                t,
            );
        }
        let end = facets.len();
        if end > start {
            ranges.push(MaterialRange {
                material: r.material,
                start,
                end,
                history_offset: history_len,
            });
            history_len += model.materials[r.material].history_len() * (end - start);
        }
    }
    (facets, ranges)
}

/// The material history of every facet, initialised by its law for the facet's length.
fn initial_history(model: &Model, facets: &FacetSet, ranges: &[MaterialRange]) -> Vec<f64> {
    let len: usize = ranges
        .iter()
        .map(|r| model.materials[r.material].history_len() * (r.end - r.start))
        .sum();
    let mut history = vec![0.0; len];
    for r in ranges {
        let mat = &model.materials[r.material];
        let h = mat.history_len();
        for k in r.start..r.end {
            let o = r.history_offset + (k - r.start) * h;
            mat.init_history(facets.length[k], &mut history[o..o + h]);
        }
    }
    history
}

/// Lumped mass of every local DOF: the model particle's mass or inertia times its share.
fn lumped_masses(model: &Model, global: &[u32], share: &dyn Fn(u32) -> f64) -> Vec<f64> {
    let ndof = model.ndof();
    let mut mass = vec![0.0; ndof * global.len()];
    for (lp, &gp) in global.iter().enumerate() {
        let s = share(gp);
        for d in 0..ndof {
            mass[lp * ndof + d] = s * model.dof_mass(gp as usize, d);
        }
    }
    mass
}

/// The constraints on the domain's particles, in ascending DOF order (the integrators'
/// per-DOF loops walk them chunk by chunk); a DOF constrained twice keeps its last constraint.
fn prescribed_dofs(model: &Model, numbering: &Numbering) -> Vec<PrescribedDof> {
    let mut prescribed: Vec<PrescribedDof> = model
        .constraints
        .iter()
        .filter_map(|c| {
            numbering.dof(c.particle, c.dof).map(|dof| PrescribedDof {
                dof,
                motion: c.motion,
            })
        })
        .collect();
    prescribed.reverse();
    prescribed.sort_by_key(|p| p.dof);
    prescribed.dedup_by_key(|p| p.dof);
    prescribed
}

/// The friction contacts of the domain's particles on flat DOF indices (a contact's
/// tangential DOFs are the two translations other than its normal one).
fn friction_dofs(model: &Model, numbering: &Numbering) -> Vec<FrictionDof> {
    model
        .friction
        .iter()
        .filter_map(|c| {
            let t = [(c.normal + 1) % 3, (c.normal + 2) % 3];
            Some(FrictionDof {
                normal: numbering.dof(c.particle, c.normal)?,
                tangential: [
                    numbering.dof(c.particle, t[0])?,
                    numbering.dof(c.particle, t[1])?,
                ],
                mu: c.mu,
                outward: c.outward,
            })
        })
        .collect()
}

/// The loads on the domain's particles, scaled by the particle's share, in ascending DOF
/// order (stable: the loads of one DOF keep their order, so their sum).
fn loaded_dofs(model: &Model, numbering: &Numbering, share: &dyn Fn(u32) -> f64) -> Vec<LoadedDof> {
    let mut loads: Vec<LoadedDof> = model
        .loads
        .iter()
        .filter_map(|l| {
            let dof = numbering.dof(l.particle, l.dof)?;
            let s = share(l.particle);
            Some(LoadedDof {
                dof,
                force: Ramp {
                    value: l.force.value * s,
                    ramp: l.force.ramp,
                },
            })
        })
        .collect();
    loads.sort_by_key(|l| l.dof);
    loads
}

/// The initial velocities of the domain's particles, as (flat local DOF, value).
fn initial_velocities(model: &Model, numbering: &Numbering) -> Vec<(usize, f64)> {
    model
        .initial_velocity
        .iter()
        .filter_map(|&(p, d, v)| numbering.dof(p, d).map(|dof| (dof, v)))
        .collect()
}

/// A copy with the same geometry, state (history, tractions) and counters: what a program
/// examines without touching the running domain (the bench replays a run's state on one). A
/// copy takes part in no distributed run: a copy of a rank's domain that keeps only its own
/// chunks ([`Domain::keep_own_chunks`]) refuses to evaluate the chunks it does not store.
impl Clone for Domain {
    fn clone(&self) -> Domain {
        use std::sync::atomic::Ordering;
        let scratch = self
            .energy_scratch
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone();
        Domain {
            ndof: self.ndof,
            global: self.global.clone(),
            by_model: self.by_model.clone(),
            particle_cube: self.particle_cube,
            x0: self.x0.clone(),
            mass: self.mass.clone(),
            inv_mass: self.inv_mass.clone(),
            facets: self.facets.clone(),
            ranges: self.ranges.clone(),
            store: self.store.clone(),
            materials: self.materials.clone(),
            history: self.history.clone(),
            tets: self.tets.clone(),
            tet_volume: self.tet_volume.clone(),
            eps_v: self.eps_v.clone(),
            tet_sum: self.tet_sum.clone(),
            facet_tv: self.facet_tv.clone(),
            // A copy is examined on its own: it takes part in no distributed run.
            share: std::sync::OnceLock::new(),
            assembly: self.assembly.clone(),
            force_stats: self.force_stats,
            energy_scratch: std::sync::Mutex::new(scratch),
            energy_wanted: std::sync::atomic::AtomicBool::new(
                self.energy_wanted.load(Ordering::Relaxed),
            ),
            energy_fresh: self.energy_fresh,
            sigma: self.sigma.clone(),
            prescribed: self.prescribed.clone(),
            loads: self.loads.clone(),
            initial_velocity: self.initial_velocity.clone(),
            friction: self.friction.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{ElasticModuli, FacetPoint, Material};
    use crate::mesh::DofKind;
    use crate::model::{Constraint, Load, Motion};

    /// A linear law with one history value, initialised to the facet length.
    struct Spring;
    impl Material for Spring {
        fn elastic_moduli(&self) -> ElasticModuli {
            ElasticModuli {
                normal: 1e9,
                tangential: 1e9,
            }
        }
        fn density(&self) -> f64 {
            1.0
        }
        fn history_len(&self) -> usize {
            1
        }
        fn init_history(&self, length: f64, history: &mut [f64]) {
            history[0] = length;
        }
        fn stress(&self, p: &FacetPoint, _h: &mut [f64]) -> [f64; 3] {
            p.strain.map(|e| 1e9 * e)
        }
    }

    /// A chain of 5 particles along x (spacing 1, 2, 3, 4 m), facet k between k and k + 1.
    fn chain() -> Model {
        let x0: Vec<DVec3> = [0.0, 1.0, 3.0, 6.0, 10.0]
            .iter()
            .map(|&x| DVec3::new(x, 0.0, 0.0))
            .collect();
        let mut facets = FacetSet::default();
        for k in 0..4u32 {
            let (a, b) = (x0[k as usize], x0[k as usize + 1]);
            let c = 0.5 * (a + b);
            let (m, _) = crate::kinematics::facet_frame(DVec3::X);
            facets.i.push(k);
            facets.j.push(k + 1);
            facets.n.push(DVec3::X);
            facets.m.push(m);
            facets.area.push(1.0);
            facets.length.push((b - a).length());
            facets.ri.push(c - a);
            facets.rj.push(c - b);
            facets.centroid.push(c);
            facets.tet.push(NO_TET);
            facets.model_id.push(k);
        }
        let ramp = |value| Ramp { value, ramp: 0.0 };
        Model {
            dofs: DofKind::Translational,
            x0,
            radius: vec![0.1; 5],
            mass: vec![1.0, 2.0, 3.0, 4.0, 5.0],
            inertia: vec![DVec3::ZERO; 5],
            facets,
            ranges: vec![MaterialRange {
                material: 0,
                start: 0,
                end: 4,
                history_offset: 0,
            }],
            materials: vec![Arc::new(Spring)],
            material_names: vec!["Spring".into()],
            tets: Vec::new(),
            tet_volume: Vec::new(),
            constraints: vec![
                Constraint {
                    particle: 3,
                    dof: 0,
                    motion: Motion::Fixed,
                },
                Constraint {
                    particle: 0,
                    dof: 1,
                    motion: Motion::Fixed,
                },
                Constraint {
                    particle: 3,
                    dof: 0,
                    motion: Motion::Velocity(ramp(2.0)),
                },
            ],
            loads: vec![
                Load {
                    particle: 2,
                    dof: 2,
                    force: ramp(10.0),
                },
                Load {
                    particle: 2,
                    dof: 0,
                    force: ramp(-4.0),
                },
            ],
            initial_velocity: vec![(2, 1, 0.5), (4, 0, 9.0)],
            friction: Vec::new(),
            sets: Default::default(),
            facet_vertices: None,
            released_facets: None,
        }
    }

    /// `relocate` moves values towards the start and towards the end in one array without
    /// overwriting any before it has moved, and leaves the received places to the caller.
    #[test]
    fn relocate_moves_kept_values_both_ways_in_place() {
        let mut v: Vec<u32> = (0..30).collect();
        let p = |from: Option<usize>, to: usize, len: usize| Place::new(from, None, to, len);
        let r = |to: usize, len: usize| Place::new(Some(99), Some(0), to, len);
        let places = [
            p(Some(0), 0, 4),
            p(Some(10), 4, 3),
            r(7, 5),
            p(Some(13), 12, 3),
            r(15, 10),
            p(Some(20), 25, 5),
            p(Some(26), 30, 4),
        ];
        relocate(&mut v, &places, 34);
        assert_eq!(v.len(), 34);
        let mut want: Vec<Option<u32>> = Vec::new();
        for q in &places {
            for k in 0..q.len {
                want.push(q.from.map(|f| (f + k) as u32));
            }
        }
        for (k, w) in want.iter().enumerate() {
            if let Some(w) = w {
                assert_eq!(v[k], *w, "position {k}");
            }
        }
        assert!(
            places[2].from.is_none(),
            "what was received wins over a stored copy"
        );
    }

    #[test]
    fn subset_renumbers_and_keeps_only_its_particles_boundary() {
        let model = chain();
        // Facets 2 and 1 (given out of order, 1 twice): particles 1, 2, 3; plus particle 0.
        let d = Domain::subset(&model, &[2, 1, 1], &[0], &|p| {
            if p == 2 {
                0.25
            } else {
                1.0
            }
        });
        assert_eq!(d.global, [0, 1, 2, 3]);
        assert_eq!(d.facets.model_id, [1, 2]);
        assert_eq!(d.facets.i, [1, 2]);
        assert_eq!(d.facets.j, [2, 3]);
        assert_eq!(d.ranges, [range(0, 0, 2, 0)]);
        // History initialised per facet to its length.
        assert_eq!(d.history, [2.0, 3.0]);
        // Masses scaled by the share of particle 2 only.
        assert_eq!(
            d.mass,
            [1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 0.75, 0.75, 0.75, 4.0, 4.0, 4.0]
        );
        assert_eq!(d.inv_mass[6], 1.0 / 0.75);
        // DOF 0 of particle 3 is constrained twice: the last constraint wins; ascending DOFs.
        let pd: Vec<(usize, Motion)> = d.prescribed.iter().map(|p| (p.dof, p.motion)).collect();
        assert_eq!(
            pd,
            [
                (1, Motion::Fixed),
                (
                    9,
                    Motion::Velocity(Ramp {
                        value: 2.0,
                        ramp: 0.0
                    })
                )
            ]
        );
        // Loads on particle 2 scaled by its share, in ascending DOF order.
        let ld: Vec<(usize, f64)> = d.loads.iter().map(|l| (l.dof, l.force.value)).collect();
        assert_eq!(ld, [(6, -1.0), (8, 2.5)]);
        // Particle 4 is not in the domain: its initial velocity is dropped.
        assert_eq!(d.initial_velocity, [(7, 0.5)]);
        assert_eq!(d.assembly.n_chunks(), 1);
        assert_eq!(d.sigma.len(), 2);
    }

    #[test]
    fn whole_domain_forces_are_the_spring_forces() {
        let model = chain();
        let mut d = Domain::whole(&model);
        assert_eq!(d.global, [0, 1, 2, 3, 4]);
        // Stretch facet 1 (particles 1–2, length 2 m) by 1 mm: ε_N = 5e-4, σ_N = 5e5 Pa, A = 1.
        let mut u = vec![0.0; 15];
        u[6] = 1e-3;
        let mut f = vec![0.0; 15];
        d.internal_forces(&u, 1e-6, &mut f);
        let mut want = vec![0.0; 15];
        want[3] = -5e5;
        want[6] = 5e5 - 1e9 * (-1e-3 / 3.0);
        want[9] = 1e9 * (-1e-3 / 3.0);
        for (a, b) in f.iter().zip(&want) {
            assert!((a - b).abs() <= 1e-9 * 5e5, "{f:?} vs {want:?}");
        }
        assert_eq!(d.force_stats.evaluations, 1);
        // Stored energy ½ Σ A ℓ σ ε.
        let e = d.stored_energy(&u);
        let want_e = 0.5 * 2.0 * 5e5 * 5e-4 + 0.5 * 3.0 * (1e9 * 1e-3 / 3.0) * (1e-3 / 3.0);
        assert!((e - want_e).abs() <= 1e-12 * want_e, "{e} vs {want_e}");
    }

    fn range(material: usize, start: usize, end: usize, history_offset: usize) -> MaterialRange {
        MaterialRange {
            material,
            start,
            end,
            history_offset,
        }
    }
}
