//! The explicit Newmark (β = 0, γ = ½) step — "central difference" — on one domain, in the
//! three stages every explicit integrator shares:
//!
//! 1. [`predict`]: u_{n+1} = u_n + Δt v_n + ½Δt² a_n, half-step velocity v_n + ½Δt a_n,
//!    prescribed DOFs set from their motion; the first half of the work increments.
//! 2. [`evaluate`]: f_int(u_{n+1}) and f_ext(t_{n+1}).
//! 3. [`correct`]: a_{n+1} = M⁻¹(f_ext − f_int − cMv_{n+1}),
//!    v_{n+1} = v_n + ½Δt (a_n + a_{n+1}) (solved for v with mass-proportional damping c),
//!    reactions at prescribed DOFs, the second half of the work increments.
//!
//! [`predict_gamma`] and [`correct_gamma`] are the same stages for a general Newmark γ (β = 0),
//! as multi-time-step integrators use them; [`correct_gamma`] leaves the damping work to
//! [`damping_work`], so that velocities may still be corrected in between.
//!
//! **Friction** of a sliding platen ([`crate::scenario::Boundary::Platen`] with `friction: μ`)
//! acts on the two free tangential translations of each particle the platen holds by its
//! normal DOF, at the end of [`correct_gamma`], explicitly: with the normal reaction r_n of
//! the step just computed, the contact presses with p = max(0, −s r_n) (s = ±1, the side of
//! the platen) and the tangential force f is bounded by |f| ≤ μ p. The *sticking* force is
//! the one that makes the next predicted displacement increment Δt v + ½Δt² a of the DOF zero
//! (the platen does not move tangentially); if it is within the bound the particle sticks,
//! otherwise it slips with f = μ p times the sticking direction (a radial return onto the
//! Coulomb cone). No iteration: the bound uses this step's reaction. The force is kept in
//! f_ext of those DOFs until the next [`evaluate`] (each such DOF carries a zero load, so the
//! passes read f_ext there), and its work ½ (f_n + f_{n+1}) Δu enters the external work like
//! that of any load: central difference's shadow kinetic energy changes by exactly the work of
//! all forces of the step, whatever force law made them, so the energy balance stays closed;
//! the friction work (negative: dissipated at the platen) is part of `external_work`.
//!
//! Every stage is one pass over the DOFs, cut into chunks of [`DOF_CHUNK`] DOFs (a chunk is
//! gone over once for the state and once, in cache, for each work sum), plus a short loop
//! over the chunk's prescribed DOFs. `f_ext` is zero off the loaded DOFs and the reactions
//! are zero off the prescribed DOFs, so a chunk with neither reads neither and adds no
//! external work. The work sums have a fixed order that depends on the domain only: within a
//! chunk, lane k mod 4 accumulates in ascending k and the lanes are added as (0 + 1) + (2 +
//! 3), then the reaction work of the chunk's prescribed DOFs in ascending order; chunks are
//! added in order within a leaf of at most `LEAF_CHUNKS` chunks, and leaves pairwise along a
//! fixed binary tree. On domains large enough for parallel force assembly
//! ([`PARALLEL_MIN_FACETS`]) the two halves of each tree node run with `rayon::join`: the
//! same bits for any number of threads, and no allocation.

use crate::integrator::State;
use crate::model::{Domain, LoadedDof, PrescribedDof, PARALLEL_MIN_FACETS};

/// DOFs per chunk of the per-DOF passes (a constant: never derived from the thread count).
pub const DOF_CHUNK: usize = 512;
/// Chunks per leaf task of the pass tree.
pub(crate) const LEAF_CHUNKS: usize = 16;
/// Accumulators per work sum inside a chunk.
const LANES: usize = 4;

/// Work increments of one pass: (internal, external + reactions, damping).
type Sums = [f64; 3];

/// Set the initial velocities and the prescribed DOFs at `t`, evaluate forces, and compute
/// the initial accelerations.
pub fn initialize(domain: &mut Domain, s: &mut State, t: f64, damping: f64) {
    domain.apply_initial_velocity(&mut s.v);
    for p in &domain.prescribed {
        let (u, v, _) = p.motion.at(t);
        s.u[p.dof] = u;
        s.v[p.dof] = v;
    }
    domain.internal_forces(&s.u, s.dt, &mut s.f_int);
    domain.external_forces(t, &mut s.f_ext);
    for k in 0..s.a.len() {
        s.a[k] = (s.f_ext[k] - s.f_int[k]) / domain.mass[k] - damping * s.v[k];
    }
    finish_prescribed(domain, s, t, damping);
    s.ledger.initial_kinetic = domain.kinetic_energies(s).shadow;
}

/// Stage 1: displacement predictor and half-step velocity; first half of the work increments.
pub fn predict(domain: &Domain, s: &mut State, t_new: f64, damping: f64) {
    predict_gamma(domain, s, t_new, damping, 0.5);
}

/// Stage 1 with Newmark γ: u += Δt v + ½Δt² a, v += Δt (1 − γ) a, prescribed DOFs moved to
/// their motion at `t_new`; the first half of the internal, external and damping work.
pub fn predict_gamma(domain: &Domain, s: &mut State, t_new: f64, damping: f64, gamma: f64) {
    let dt = s.dt;
    let p = Predictor {
        dt,
        hdt: 0.5 * dt * dt,
        hv: dt * (1.0 - gamma),
        damping,
    };
    let w = if damping == 0.0 {
        pass_pieces(domain, s, &|c: Dofs<'_>| {
            predict_chunk::<false>(c, t_new, p)
        })
    } else {
        pass_pieces(domain, s, &|c: Dofs<'_>| predict_chunk::<true>(c, t_new, p))
    };
    match w {
        Ok(w) => add_predictor_work(s, w),
        // Owner-computes: reduced with the corrector's sums, one collective per step fewer.
        Err(pieces) => s.pending_predictor = Some(pieces),
    }
}

/// The first half of the internal, external and damping work, from the predictor's sums.
fn add_predictor_work(s: &mut State, w: Sums) {
    s.ledger.internal_work += 0.5 * w[0];
    s.ledger.external_work += 0.5 * w[1];
    s.ledger.damping_work += 0.5 * w[2];
}

/// Stage 2: internal and external forces at the predicted state. `s.f_ext` is zero off the
/// loaded DOFs (from `State::zeros`; [`initialize`] fills it with
/// [`Domain::external_forces`]), so only the loaded DOFs are rewritten: the same values as
/// `external_forces`, without clearing the whole vector.
pub fn evaluate(domain: &mut Domain, s: &mut State, t_new: f64) {
    domain.halo(&mut s.u);
    domain.internal_forces(&s.u, s.dt, &mut s.f_int);
    for l in &domain.loads {
        s.f_ext[l.dof] = 0.0;
    }
    for l in &domain.loads {
        s.f_ext[l.dof] += l.force.at(t_new);
    }
}

/// Stage 3: accelerations, velocities, reactions; second half of the work increments.
pub fn correct(domain: &Domain, s: &mut State, t_new: f64, damping: f64) {
    correct_gamma(domain, s, t_new, damping, 0.5);
    damping_work(domain, s, damping);
}

/// Stage 3 with Newmark γ, without the damping work: free acceleration and velocity
/// a_f = M⁻¹(f_ext − f_int), v = (v_pred + Δtγ a_f) / (1 + Δtγc), a = a_f − cv of every free
/// DOF; velocity, acceleration and reaction r = M a + f_int − f_ext + c M v of every
/// prescribed DOF from its motion at `t_new`; the second half of the internal and external
/// work (neither depends on the velocities). [`damping_work`] adds the second half of the
/// damping work once the velocities are final.
pub fn correct_gamma(domain: &Domain, s: &mut State, t_new: f64, damping: f64, gamma: f64) {
    let h = gamma * s.dt;
    let p = Corrector {
        h,
        damping,
        den: 1.0 / (1.0 + h * damping),
        dt: s.dt,
    };
    let w = if damping == 0.0 {
        pass_pieces(domain, s, &|c: Dofs<'_>| {
            correct_chunk::<false>(c, t_new, p)
        })
    } else {
        pass_pieces(domain, s, &|c: Dofs<'_>| correct_chunk::<true>(c, t_new, p))
    };
    let w = match w {
        Ok(w) => w,
        Err(pieces) => {
            let (x, _) = domain.owner_computes().expect("an owner-computes domain");
            let total = crate::dist::sums::n_chunks(domain.n_dofs());
            match s.pending_predictor.take() {
                // The predictor's sums of this step first, as one process adds them.
                Some(pending) => {
                    let [pw, w] = x.reduce_sets(total, &[&pending, &pieces])[..] else {
                        unreachable!("two sets reduced")
                    };
                    add_predictor_work(s, pw);
                    w
                }
                None => x.reduce(total, &pieces),
            }
        }
    };
    s.ledger.internal_work += 0.5 * w[0];
    s.ledger.external_work += 0.5 * w[1];
    if !domain.friction.is_empty() {
        s.ledger.external_work += 0.5 * friction(domain, s, p);
    }
}

/// Coulomb friction of sliding platens (module docs, "Friction"): sets the friction force of
/// every contact's tangential DOFs at the end of the step, corrects their velocity and
/// acceleration, and returns Σ f·Δu, twice the second half of its work, summed term after
/// term in contact order. In an owner-computes run a rank treats the contacts of the
/// particles it advances, and the terms of those it owns go to every rank
/// ([`crate::dist::ChunkExchange::all_gather`], a collective), which sums all in contact
/// order: the one-process bits.
fn friction(domain: &Domain, s: &mut State, p: Corrector) -> f64 {
    let Some((x, a)) = domain.owner_computes() else {
        return contacts(domain, s, p, None, &mut Vec::new());
    };
    let mut mine = Vec::new();
    contacts(domain, s, p, Some(a), &mut mine);
    let mut terms: Vec<[f64; 3]> = x
        .all_gather(&mine)
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect();
    assert_eq!(
        terms.len(),
        domain.friction.len(),
        "every contact's terms once"
    );
    terms.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut w = 0.0;
    for [_, t0, t1] in terms {
        w += t0;
        w += t1;
    }
    w
}

/// The contacts of [`friction`]: all, or (`only`) those of the particles a rank advances,
/// appending (contact, f₀Δu₀, f₁Δu₁) to `terms` for those of the particles it owns; returns
/// Σ f·Δu over the contacts treated.
fn contacts(
    domain: &Domain,
    s: &mut State,
    p: Corrector,
    only: Option<&crate::dist::Advance>,
    terms: &mut Vec<f64>,
) -> f64 {
    // v = (v_pred + h b) den, a = b − c v with b the acceleration before damping; the next
    // predicted increment Δt v + ½Δt² a vanishes for b = −v_pred k / (h k + ½Δt).
    let k = p.den * (1.0 - 0.5 * p.dt * p.damping);
    let stick = k / (p.h * k + 0.5 * p.dt);
    let mut w = 0.0;
    for (index, c) in domain.friction.iter().enumerate() {
        let particle = c.normal / domain.ndof;
        if only.is_some_and(|a| !a.advanced.contains(&particle)) {
            continue;
        }
        let mut t = [0.0; 2];
        let press = (-c.outward * s.reaction[c.normal]).max(0.0);
        let bound = c.mu * press;
        let mut a_free = [0.0; 2];
        let mut v_pred = [0.0; 2];
        let mut f = [0.0; 2];
        for (j, &d) in c.tangential.iter().enumerate() {
            a_free[j] = (s.f_ext[d] - s.f_int[d]) * domain.inv_mass[d];
            v_pred[j] = s.v[d] / p.den - p.h * a_free[j];
            f[j] = domain.mass[d] * (-v_pred[j] * stick - a_free[j]);
        }
        let norm = (f[0] * f[0] + f[1] * f[1]).sqrt();
        if norm > bound {
            // Slip: the largest force the contact carries, against the sticking force.
            let scale = bound / norm;
            f = [f[0] * scale, f[1] * scale];
        }
        for (j, &d) in c.tangential.iter().enumerate() {
            let b = a_free[j] + f[j] * domain.inv_mass[d];
            let v = (v_pred[j] + p.h * b) * p.den;
            s.v[d] = v;
            s.a[d] = b - p.damping * v;
            s.f_ext[d] += f[j];
            t[j] = f[j] * s.du[d];
            w += t[j];
        }
        if only.is_some_and(|a| a.owned.contains(&particle)) {
            terms.extend([index as f64, t[0], t[1]]);
        }
    }
    w
}

/// Second half of the damping work, ½ Σ c m v du with the final velocities (nothing when
/// c = 0).
pub fn damping_work(domain: &Domain, s: &mut State, damping: f64) {
    if damping == 0.0 {
        return;
    }
    let w = pass(domain, s, &|c: Dofs<'_>| damping_chunk(c, damping));
    s.ledger.damping_work += 0.5 * w[2];
}

/// Prescribed DOFs: velocity and acceleration from the motion, and the reaction
/// r = M a + f_int − f_ext + c M v needed to impose them.
pub fn finish_prescribed(domain: &Domain, s: &mut State, t: f64, damping: f64) {
    for p in &domain.prescribed {
        let (_, v, a) = p.motion.at(t);
        let k = p.dof;
        s.v[k] = v;
        s.a[k] = a;
        let m = domain.mass[k];
        s.reaction[k] = m * a + s.f_int[k] - s.f_ext[k] + damping * m * v;
    }
}

/// One full central-difference step of `dt = s.dt` from `t`.
pub fn step(domain: &mut Domain, s: &mut State, t: f64, damping: f64) {
    let t_new = t + s.dt;
    predict(domain, s, t_new, damping);
    evaluate(domain, s, t_new);
    correct(domain, s, t_new, damping);
}

/// Whether the passes over `domain` run their leaves on the rayon pool: on domains of at
/// least [`PARALLEL_MIN_FACETS_PASSES`] facets (a pass costs far less per DOF than the force
/// assembly per facet, so it pays off later), when the caller is a worker of a pool. Called
/// from outside every pool the same tree runs on the calling thread (the same bits), instead
/// of injecting a job into the pool per pass.
fn parallel(domain: &Domain) -> bool {
    domain.n_facets() >= PARALLEL_MIN_FACETS_PASSES && rayon::current_thread_index().is_some()
}

/// Fewest facets of a domain whose per-DOF passes run on the pool (about 3000 DOFs of an LDPM
/// mesh). Never below the force assembly's threshold [`PARALLEL_MIN_FACETS`].
pub const PARALLEL_MIN_FACETS_PASSES: usize = 16 * 1024;
const _: () = assert!(PARALLEL_MIN_FACETS_PASSES >= PARALLEL_MIN_FACETS);

/// A contiguous range of DOFs `k0..k0 + u.len()`: the state vectors (mutable), forces and
/// masses, and the prescribed and loaded DOFs in the range (flat indices of the whole
/// domain).
struct Dofs<'a> {
    k0: usize,
    u: &'a mut [f64],
    v: &'a mut [f64],
    a: &'a mut [f64],
    du: &'a mut [f64],
    reaction: &'a mut [f64],
    f_int: &'a [f64],
    f_ext: &'a [f64],
    mass: &'a [f64],
    inv_mass: &'a [f64],
    prescribed: &'a [PrescribedDof],
    loads: &'a [LoadedDof],
}

fn dofs<'a>(d: &'a Domain, s: &'a mut State) -> Dofs<'a> {
    let n = d.n_dofs();
    Dofs {
        k0: 0,
        u: &mut s.u[..n],
        v: &mut s.v[..n],
        a: &mut s.a[..n],
        du: &mut s.du[..n],
        reaction: &mut s.reaction[..n],
        f_int: &s.f_int[..n],
        f_ext: &s.f_ext[..n],
        mass: &d.mass[..n],
        inv_mass: &d.inv_mass[..n],
        prescribed: &d.prescribed,
        loads: &d.loads,
    }
}

impl<'a> Dofs<'a> {
    fn len(&self) -> usize {
        self.u.len()
    }

    /// No prescribed and no loaded DOF in the range: f_ext and the reactions are zero.
    fn plain(&self) -> bool {
        self.prescribed.is_empty() && self.loads.is_empty()
    }

    /// The first `at` DOFs and the rest.
    fn split(self, at: usize) -> (Dofs<'a>, Dofs<'a>) {
        let (u0, u1) = self.u.split_at_mut(at);
        let (v0, v1) = self.v.split_at_mut(at);
        let (a0, a1) = self.a.split_at_mut(at);
        let (du0, du1) = self.du.split_at_mut(at);
        let (r0, r1) = self.reaction.split_at_mut(at);
        let (fi0, fi1) = self.f_int.split_at(at);
        let (fe0, fe1) = self.f_ext.split_at(at);
        let (m0, m1) = self.mass.split_at(at);
        let (im0, im1) = self.inv_mass.split_at(at);
        let k1 = self.k0 + at;
        let (p0, p1) = self
            .prescribed
            .split_at(self.prescribed.partition_point(|p| p.dof < k1));
        let (l0, l1) = self
            .loads
            .split_at(self.loads.partition_point(|l| l.dof < k1));
        (
            Dofs {
                k0: self.k0,
                u: u0,
                v: v0,
                a: a0,
                du: du0,
                reaction: r0,
                f_int: fi0,
                f_ext: fe0,
                mass: m0,
                inv_mass: im0,
                prescribed: p0,
                loads: l0,
            },
            Dofs {
                k0: k1,
                u: u1,
                v: v1,
                a: a1,
                du: du1,
                reaction: r1,
                f_int: fi1,
                f_ext: fe1,
                mass: m1,
                inv_mass: im1,
                prescribed: p1,
                loads: l1,
            },
        )
    }
}

/// Apply `chunk` to the DOFs of `domain` and return its sums in the tree's order: to every
/// DOF ([`reduce`]), or, in an owner-computes run ([`crate::dist::owner`]), to the DOFs this
/// rank advances, with the sums of the chunks that start in its owned DOFs reduced over the
/// ranks (a collective; the sums of the DOFs before the first and after the last of those
/// chunks are another rank's, and dropped here).
fn pass<F>(domain: &Domain, s: &mut State, chunk: &F) -> Sums
where
    F: Fn(Dofs<'_>) -> Sums + Sync,
{
    match pass_pieces(domain, s, chunk) {
        Ok(sums) => sums,
        Err(pieces) => {
            let (x, _) = domain.owner_computes().expect("an owner-computes domain");
            x.reduce(crate::dist::sums::n_chunks(domain.n_dofs()), &pieces)
        }
    }
}

/// [`pass`] without the collective: `Ok` with the sums outside owner-computes, `Err` with this
/// rank's tree pieces of them in an owner-computes run.
fn pass_pieces<F>(
    domain: &Domain,
    s: &mut State,
    chunk: &F,
) -> Result<Sums, Vec<crate::dist::sums::TreePiece<3>>>
where
    F: Fn(Dofs<'_>) -> Sums + Sync,
{
    let par = parallel(domain);
    let Some((_, a)) = domain.owner_computes() else {
        return Ok(reduce(dofs(domain, s), par, chunk));
    };
    let n = domain.n_dofs();
    let dofs_of = a.advanced_dofs(domain.ndof);
    let (k0, k1) = if a.chunks.is_empty() {
        (dofs_of.end, dofs_of.end)
    } else {
        (
            a.chunks.start * DOF_CHUNK,
            (a.chunks.end * DOF_CHUNK).min(n),
        )
    };
    let (_, rest) = dofs(domain, s).split(dofs_of.start);
    let (head, rest) = rest.split(k0 - dofs_of.start);
    let (mut mine, rest) = rest.split(k1 - k0);
    let (tail, _) = rest.split(dofs_of.end - k1);
    chunk(head);
    chunk(tail);
    let mut sums = Vec::with_capacity(a.chunks.len());
    while mine.len() > 0 {
        let at = mine.len().min(DOF_CHUNK);
        let (c, r) = mine.split(at);
        sums.push(chunk(c));
        mine = r;
    }
    let total = crate::dist::sums::n_chunks(n);
    let c0 = a.chunks.start;
    Err(crate::dist::sums::pieces(
        total,
        a.chunks.clone(),
        &mut |c| sums[c - c0],
    ))
}

/// Apply `chunk` to every chunk of [`DOF_CHUNK`] DOFs of `d` and add up its sums in the fixed
/// order of the module docs; `parallel` runs the two halves of each tree node with
/// `rayon::join` (the same tree, so the same bits).
fn reduce<F>(d: Dofs<'_>, parallel: bool, chunk: &F) -> Sums
where
    F: Fn(Dofs<'_>) -> Sums + Sync,
{
    let chunks = d.len().div_ceil(DOF_CHUNK);
    if chunks <= LEAF_CHUNKS {
        let mut sum = [0.0; 3];
        let mut rest = d;
        while rest.len() > 0 {
            let at = rest.len().min(DOF_CHUNK);
            let (c, r) = rest.split(at);
            let w = chunk(c);
            for (s, w) in sum.iter_mut().zip(w) {
                *s += w;
            }
            rest = r;
        }
        return sum;
    }
    let (l, r) = d.split(chunks / 2 * DOF_CHUNK);
    let (a, b) = if parallel {
        rayon::join(|| reduce(l, true, chunk), || reduce(r, true, chunk))
    } else {
        (reduce(l, false, chunk), reduce(r, false, chunk))
    };
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `K` sums over the DOFs `0..n` in the fixed order of the passes' work sums: `chunk` gives the
/// sums of one chunk of [`DOF_CHUNK`] DOFs (its range), chunks are added in order within a
/// leaf of at most `LEAF_CHUNKS` chunks, and leaves pairwise along the binary tree of the
/// passes (a node of c chunks splits after ⌊c/2⌋ of them): the order depends on `n` alone,
/// so a range of whole subtrees can be summed anywhere. On the calling thread.
pub fn chunk_tree<const K: usize>(
    n: usize,
    chunk: &dyn Fn(std::ops::Range<usize>) -> [f64; K],
) -> [f64; K] {
    let total = n.div_ceil(DOF_CHUNK);
    crate::dist::sums::node(0, total, &mut |c| {
        chunk(c * DOF_CHUNK..((c + 1) * DOF_CHUNK).min(n))
    })
}

/// Σ x_k y_k over a chunk: lane k mod 4 accumulates in ascending k, lanes added as
/// (0 + 1) + (2 + 3).
fn dot(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    let body = n - n % LANES;
    let mut w = [0.0; LANES];
    for (x, y) in x[..body]
        .chunks_exact(LANES)
        .zip(y[..body].chunks_exact(LANES))
    {
        for l in 0..LANES {
            w[l] += x[l] * y[l];
        }
    }
    for k in body..n {
        w[k - body] += x[k] * y[k];
    }
    (w[0] + w[1]) + (w[2] + w[3])
}

/// Σ c m_k v_k du_k over a chunk, in the order of [`dot`].
fn damping_dot(c: f64, m: &[f64], v: &[f64], du: &[f64]) -> f64 {
    let n = m.len().min(v.len()).min(du.len());
    let body = n - n % LANES;
    let mut w = [0.0; LANES];
    for ((m, v), du) in m[..body]
        .chunks_exact(LANES)
        .zip(v[..body].chunks_exact(LANES))
        .zip(du[..body].chunks_exact(LANES))
    {
        for l in 0..LANES {
            w[l] += c * m[l] * v[l] * du[l];
        }
    }
    for k in body..n {
        w[k - body] += c * m[k] * v[k] * du[k];
    }
    (w[0] + w[1]) + (w[2] + w[3])
}

/// Constants of the predictor: Δt, ½Δt², Δt(1 − γ), c.
#[derive(Clone, Copy)]
struct Predictor {
    dt: f64,
    hdt: f64,
    hv: f64,
    damping: f64,
}

/// Predictor on one chunk: du = Δt v + ½Δt² a (prescribed DOFs: to their motion at `t_new`),
/// the work sums, u += du, v += Δt(1 − γ) a. A chunk with no prescribed and no loaded DOF
/// has no external work (f_ext and the reactions are zero there) and is not read for it.
/// `DAMP` adds the damping work c m v du (old velocity).
fn predict_chunk<const DAMP: bool>(c: Dofs<'_>, t_new: f64, p: Predictor) -> Sums {
    let plain = c.plain();
    let Dofs {
        k0,
        u,
        v,
        a,
        du,
        reaction,
        f_int,
        f_ext,
        mass,
        prescribed,
        ..
    } = c;
    if plain && !DAMP {
        // One pass for the state, one (over the chunk, in cache) for the work.
        for (((u, v), &a), du) in u.iter_mut().zip(v.iter_mut()).zip(&*a).zip(du.iter_mut()) {
            let d = p.dt * *v + p.hdt * a;
            *du = d;
            *u += d;
            *v += p.hv * a;
        }
        return [dot(f_int, du), 0.0, 0.0];
    }
    for ((d, &vk), &ak) in du.iter_mut().zip(&*v).zip(&*a) {
        *d = p.dt * vk + p.hdt * ak;
    }
    let mut wr = 0.0;
    for q in prescribed {
        let k = q.dof - k0;
        let (target, _, _) = q.motion.at(t_new);
        du[k] = target - u[k];
        // Twice the first half of the reaction work (see `prescribed_work`).
        wr += prescribed_work(reaction[k], mass[k], v[k], a[k], du[k], p.dt, -1.0);
    }
    let wi = dot(f_int, du);
    let we = if plain { 0.0 } else { dot(f_ext, du) + wr };
    let wd = if DAMP {
        damping_dot(p.damping, mass, v, du)
    } else {
        0.0
    };
    for (((u, v), &a), &d) in u.iter_mut().zip(v.iter_mut()).zip(&*a).zip(&*du) {
        *u += d;
        *v += p.hv * a;
    }
    [wi, we, wd]
}

/// Constants of the corrector: Δtγ, c, 1 / (1 + Δtγc), Δt.
#[derive(Clone, Copy)]
struct Corrector {
    h: f64,
    damping: f64,
    den: f64,
    dt: f64,
}

/// Twice one half of the work of the boundary on a prescribed DOF over a step (the work sums
/// are halved by their callers): at the start of the step (`side` = −1, with r_n, v_n, a_n) and
/// at its end (`side` = +1, with r_{n+1}, v_{n+1}, a_{n+1}), so that over the step
///
/// W_bc = ½ (r_n + r_{n+1} − m (a_n + a_{n+1})) Δu + ΔE*,  E* = ½ m v² − (Δt²/8) m a²,
///
/// where r = m a + f_int − f_ext + c m v. This is the energy the boundary puts into the DOF: its
/// work against the internal, external and damping forces, ½ (r − m a)·Δu at both ends, plus
/// the change of the DOF's own shadow kinetic energy, which the ledger counts. When the motion
/// is one central difference would take (Δu = Δt v_n + ½Δt² a_n, v_{n+1} = v_n + ½Δt (a_n +
/// a_{n+1}): any quadratic motion) it equals the trapezoidal ½ (r_n + r_{n+1}) Δu; at a kink
/// of a prescribed motion (the end of a velocity ramp) the trapezoidal rule misses the kinetic
/// energy the boundary gave the DOF, an error of order Δt / ramp that the ledger reported as
/// energy created (issue 13).
fn prescribed_work(r: f64, m: f64, v: f64, a: f64, du: f64, dt: f64, side: f64) -> f64 {
    let shadow = 0.5 * m * v * v - dt * dt / 8.0 * m * a * a;
    (r - m * a) * du + side * 2.0 * shadow
}

/// Corrector on one chunk: a_f = (f_ext − f_int) / m, v, a of every DOF, then velocity,
/// acceleration and reaction of the prescribed DOFs; the internal and external work sums. A
/// chunk with no prescribed and no loaded DOF does not read f_ext (zero there: the same bits,
/// 0 − f_int).
fn correct_chunk<const DAMP: bool>(c: Dofs<'_>, t_new: f64, p: Corrector) -> Sums {
    let plain = c.plain();
    let Dofs {
        k0,
        v,
        a,
        du,
        reaction,
        f_int,
        f_ext,
        mass,
        inv_mass,
        prescribed,
        ..
    } = c;
    let free = |v: &mut f64, a: &mut f64, fe: f64, fi: f64, im: f64| {
        let a_free = (fe - fi) * im;
        if DAMP {
            let vn = (*v + p.h * a_free) * p.den;
            *v = vn;
            *a = a_free - p.damping * vn;
        } else {
            *v += p.h * a_free;
            *a = a_free;
        }
    };
    let wi = dot(f_int, du);
    if plain {
        for (((v, a), &fi), &im) in v.iter_mut().zip(a.iter_mut()).zip(f_int).zip(inv_mass) {
            free(v, a, 0.0, fi, im);
        }
        return [wi, 0.0, 0.0];
    }
    let we = dot(f_ext, du);
    let vals = f_ext.iter().zip(f_int).zip(inv_mass);
    for ((v, a), ((&fe, &fi), &im)) in v.iter_mut().zip(a.iter_mut()).zip(vals) {
        free(v, a, fe, fi, im);
    }
    let mut wr = 0.0;
    for q in prescribed {
        let k = q.dof - k0;
        let (_, vp, ap) = q.motion.at(t_new);
        v[k] = vp;
        a[k] = ap;
        let m = mass[k];
        reaction[k] = m * ap + f_int[k] - f_ext[k] + p.damping * m * vp;
        wr += prescribed_work(reaction[k], m, vp, ap, du[k], p.dt, 1.0);
    }
    [wi, we + wr, 0.0]
}

/// Damping work c m v du on one chunk.
fn damping_chunk(c: Dofs<'_>, damping: f64) -> Sums {
    [0.0, 0.0, damping_dot(damping, c.mass, c.v, c.du)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Motion, Ramp};

    /// Synthetic DOF data: random state and forces, every 997th DOF prescribed (fixed or
    /// moving), every 1499th loaded (f_ext zero elsewhere).
    struct Data {
        u: Vec<f64>,
        v: Vec<f64>,
        a: Vec<f64>,
        du: Vec<f64>,
        reaction: Vec<f64>,
        f_int: Vec<f64>,
        f_ext: Vec<f64>,
        mass: Vec<f64>,
        inv_mass: Vec<f64>,
        prescribed: Vec<PrescribedDof>,
        loads: Vec<LoadedDof>,
    }

    fn data(n: usize) -> Data {
        let mut rng = crate::rng::SplitMix64::new(0x9e37_79b9_7f4a_7c15);
        let mut r = move || rng.uniform() - 0.5;
        let mut vec = |scale: f64| (0..n).map(|_| scale * r()).collect::<Vec<f64>>();
        let (u, v, a, f_int) = (vec(1e-3), vec(1.0), vec(1e4), vec(1e2));
        let mass: Vec<f64> = vec(1e-3).iter().map(|m| 1e-3 + m.abs()).collect();
        let prescribed: Vec<PrescribedDof> = (0..n)
            .step_by(997)
            .map(|dof| PrescribedDof {
                dof,
                motion: if dof % 2 == 0 {
                    Motion::Fixed
                } else {
                    Motion::Velocity(Ramp {
                        value: 0.5,
                        ramp: 1e-5,
                    })
                },
            })
            .collect();
        let loads: Vec<LoadedDof> = (5..n)
            .step_by(1499)
            .map(|dof| LoadedDof {
                dof,
                force: Ramp {
                    value: 3.0,
                    ramp: 0.0,
                },
            })
            .collect();
        let mut f_ext = vec![0.0; n];
        for l in &loads {
            f_ext[l.dof] = l.force.at(0.0);
        }
        let mut reaction = vec![0.0; n];
        for p in &prescribed {
            reaction[p.dof] = 10.0 * (p.dof as f64).sin();
        }
        Data {
            u,
            v,
            a,
            du: vec![0.0; n],
            reaction,
            f_int,
            f_ext,
            inv_mass: mass.iter().map(|&m| 1.0 / m).collect(),
            mass,
            prescribed,
            loads,
        }
    }

    impl Data {
        fn dofs(&mut self) -> Dofs<'_> {
            Dofs {
                k0: 0,
                u: &mut self.u,
                v: &mut self.v,
                a: &mut self.a,
                du: &mut self.du,
                reaction: &mut self.reaction,
                f_int: &self.f_int,
                f_ext: &self.f_ext,
                mass: &self.mass,
                inv_mass: &self.inv_mass,
                prescribed: &self.prescribed,
                loads: &self.loads,
            }
        }
    }

    const DT: f64 = 1e-7;
    const T: f64 = 3e-6;
    const GAMMA: f64 = 0.6;

    /// Predictor, then corrector and damping work (forces unchanged in between): the three
    /// sums of each pass and the final state.
    fn passes(d: &mut Data, parallel: bool, damping: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
        let p = Predictor {
            dt: DT,
            hdt: 0.5 * DT * DT,
            hv: DT * (1.0 - GAMMA),
            damping,
        };
        let h = GAMMA * DT;
        let q = Corrector {
            h,
            damping,
            den: 1.0 / (1.0 + h * damping),
            dt: DT,
        };
        let (w1, w2) = if damping == 0.0 {
            let w1 = reduce(d.dofs(), parallel, &|c: Dofs<'_>| {
                predict_chunk::<false>(c, T, p)
            });
            let w2 = reduce(d.dofs(), parallel, &|c: Dofs<'_>| {
                correct_chunk::<false>(c, T, q)
            });
            (w1, w2)
        } else {
            let w1 = reduce(d.dofs(), parallel, &|c: Dofs<'_>| {
                predict_chunk::<true>(c, T, p)
            });
            let w2 = reduce(d.dofs(), parallel, &|c: Dofs<'_>| {
                correct_chunk::<true>(c, T, q)
            });
            (w1, w2)
        };
        let w3 = reduce(d.dofs(), parallel, &|c: Dofs<'_>| damping_chunk(c, damping));
        let sums = [w1, w2, w3].concat();
        let state = vec![
            d.u.clone(),
            d.v.clone(),
            d.a.clone(),
            d.du.clone(),
            d.reaction.clone(),
        ];
        (sums, state)
    }

    fn bits(x: &[f64]) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn the_passes_sum_their_chunks_along_chunk_tree() {
        // The passes' reduction and `chunk_tree` (the kinetic energies', the distributed
        // pieces' tree) are one order: predictor sums chunk by chunk, then along the tree.
        let n = 100_003;
        let p = Predictor {
            dt: DT,
            hdt: 0.5 * DT * DT,
            hv: DT * (1.0 - GAMMA),
            damping: 0.0,
        };
        let mut d = data(n);
        let whole = reduce(d.dofs(), false, &|c: Dofs<'_>| {
            predict_chunk::<false>(c, T, p)
        });
        let mut d = data(n);
        let mut per_chunk = Vec::new();
        let mut rest = d.dofs();
        while rest.len() > 0 {
            let at = rest.len().min(DOF_CHUNK);
            let (c, r) = rest.split(at);
            per_chunk.push(predict_chunk::<false>(c, T, p));
            rest = r;
        }
        let tree = chunk_tree(n, &|r: std::ops::Range<usize>| {
            per_chunk[r.start / DOF_CHUNK]
        });
        assert_eq!(whole.map(f64::to_bits), tree.map(f64::to_bits));
        // And the order is seen: the chunks added one after another give other bits.
        let seq = per_chunk.iter().fold(0.0, |s, w| s + w[0]);
        assert_ne!(seq.to_bits(), whole[0].to_bits());
    }

    #[test]
    fn passes_give_the_same_bits_on_the_calling_thread_and_on_1_2_3_threads() {
        // Not a multiple of the chunk, the leaf or the lanes: an uneven tree.
        let n = 300_007;
        for damping in [0.0, 2.5] {
            let (sums, state) = passes(&mut data(n), false, damping);
            for threads in 1..=3 {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let (s, st) = pool.install(|| passes(&mut data(n), true, damping));
                assert_eq!(
                    bits(&s),
                    bits(&sums),
                    "sums, {threads} threads, c = {damping}"
                );
                for (x, y) in st.iter().zip(&state) {
                    assert_eq!(bits(x), bits(y), "state, {threads} threads, c = {damping}");
                }
            }
        }
    }

    #[test]
    fn passes_match_the_per_dof_formulas() {
        let n = 20_011;
        for damping in [0.0, 2.5] {
            let mut d = data(n);
            let (sums, state) = passes(&mut d, false, damping);
            // The stages written DOF by DOF, sums in DOF order.
            let mut r = data(n);
            let mut w = [0.0; 9];
            for k in 0..n {
                r.du[k] = DT * r.v[k] + 0.5 * DT * DT * r.a[k];
            }
            for p in &r.prescribed {
                r.du[p.dof] = p.motion.at(T).0 - r.u[p.dof];
            }
            let mut pres = vec![false; n];
            for p in &r.prescribed {
                pres[p.dof] = true;
            }
            // The boundary's work on a prescribed DOF: its first half at the start of the step.
            let bc = |r: &Data, k: usize, side: f64| {
                prescribed_work(r.reaction[k], r.mass[k], r.v[k], r.a[k], r.du[k], DT, side)
            };
            for k in 0..n {
                let du = r.du[k];
                w[0] += r.f_int[k] * du;
                w[1] += r.f_ext[k] * du + if pres[k] { bc(&r, k, -1.0) } else { 0.0 };
                w[2] += damping * r.mass[k] * r.v[k] * du;
                r.u[k] += du;
                r.v[k] += DT * (1.0 - GAMMA) * r.a[k];
            }
            let h = GAMMA * DT;
            for k in 0..n {
                let a_free = (r.f_ext[k] - r.f_int[k]) * r.inv_mass[k];
                let v = (r.v[k] + h * a_free) / (1.0 + h * damping);
                r.v[k] = v;
                r.a[k] = a_free - damping * v;
            }
            for p in &r.prescribed {
                let (_, v, a) = p.motion.at(T);
                let (k, m) = (p.dof, r.mass[p.dof]);
                r.v[k] = v;
                r.a[k] = a;
                r.reaction[k] = m * a + r.f_int[k] - r.f_ext[k] + damping * m * v;
            }
            for k in 0..n {
                let du = r.du[k];
                w[3] += r.f_int[k] * du;
                w[4] += r.f_ext[k] * du + if pres[k] { bc(&r, k, 1.0) } else { 0.0 };
                w[8] += damping * r.mass[k] * r.v[k] * du;
            }
            for (i, (&x, &y)) in sums.iter().zip(&w).enumerate() {
                assert!(
                    (x - y).abs() <= 1e-12 * y.abs().max(1e-300),
                    "sum {i}, c = {damping}: {x} vs {y}"
                );
            }
            let reference = [&r.u, &r.v, &r.a, &r.du, &r.reaction];
            for (j, (x, y)) in state.iter().zip(reference).enumerate() {
                for k in 0..n {
                    let tol = if damping == 0.0 {
                        0.0
                    } else {
                        1e-15 * y[k].abs()
                    };
                    assert!(
                        (x[k] - y[k]).abs() <= tol,
                        "vector {j}, DOF {k}, c = {damping}"
                    );
                }
            }
        }
    }
}
