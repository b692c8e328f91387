//! Robust 3D Delaunay tetrahedralization (Bowyer–Watson with exact predicates).
//!
//! * Predicates are Shewchuk's adaptive exact `orient3d` and `insphere` (crate `robust`), so
//!   every decision is exact for the given `f64` coordinates.
//! * The convex hull is closed by *ghost* tets that share an infinite vertex (no finite
//!   super-tet, so the hull is exactly the convex hull of the points).
//! * Degeneracies (cospherical points, regular grids, coplanar hull faces) are resolved by a
//!   deterministic rule: a tet is in conflict with a new point only if the point lies
//!   **strictly** inside its circumsphere (for a ghost tet: strictly beyond its hull face, or on
//!   the face's plane and strictly inside the circumcircle). The cavity is then strictly
//!   star-shaped from the new point, so no flat tet is ever created, and the result is a
//!   Delaunay triangulation (every circumsphere is empty in the closed sense: no point strictly
//!   inside).
//! * Points are inserted in Morton (Z-curve) order; a visibility walk from the last created tet
//!   locates each point. The result is a pure function of the input coordinates.

use glam::DVec3;
use ldpm_engine::morton::{morton_key, MORTON_MAX};
use ldpm_engine::rng::XorShift64Star;
use robust::Coord3D;

/// The infinite vertex of ghost tets.
const INF: u32 = u32::MAX;
/// Marker of a deleted tet slot.
const DEAD: u32 = u32::MAX - 1;

#[inline(always)]
fn c3(p: &[f64; 3]) -> Coord3D<f64> {
    Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// Exact orientation: positive when `d` lies below the plane of `a, b, c` seen with `a, b, c`
/// counter-clockwise (Shewchuk's convention). A tet `[a, b, c, d]` is *positive* when this is > 0.
#[inline(always)]
pub fn orient(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3], d: &[f64; 3]) -> f64 {
    robust::orient3d(c3(a), c3(b), c3(c), c3(d))
}

/// Exact in-sphere test: positive when `e` lies strictly inside the circumsphere of the
/// positive tet `a, b, c, d`, zero when cospherical.
#[inline(always)]
pub fn insphere(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3], d: &[f64; 3], e: &[f64; 3]) -> f64 {
    robust::insphere(c3(a), c3(b), c3(c), c3(d), c3(e))
}

/// Exact collinearity of three points (all three coordinate projections have zero area).
fn collinear(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3]) -> bool {
    use robust::Coord;
    let proj = |i: usize, j: usize| {
        robust::orient2d(
            Coord { x: a[i], y: a[j] },
            Coord { x: b[i], y: b[j] },
            Coord { x: c[i], y: c[j] },
        )
    };
    proj(0, 1) == 0.0 && proj(1, 2) == 0.0 && proj(0, 2) == 0.0
}

/// Morton (Z-order) insertion order of the points (ties broken by index).
fn morton_order(p: &[[f64; 3]]) -> Vec<u32> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for q in p {
        for k in 0..3 {
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
    }
    let scale: Vec<f64> = (0..3)
        .map(|k| {
            let w = hi[k] - lo[k];
            if w > 0.0 {
                MORTON_MAX as f64 / w
            } else {
                0.0
            }
        })
        .collect();
    let mut keys: Vec<(u64, u32)> = p
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let cell = std::array::from_fn(|k| ((q[k] - lo[k]) * scale[k]) as u64);
            (morton_key(cell), i as u32)
        })
        .collect();
    keys.sort_unstable();
    keys.into_iter().map(|(_, i)| i).collect()
}

/// Working state of the triangulation.
struct Tri<'a> {
    p: &'a [[f64; 3]],
    verts: Vec<[u32; 4]>,
    nbrs: Vec<[u32; 4]>,
    /// Cavity stamp: `in_cavity[t] == point id + 1` while inserting that point.
    in_cavity: Vec<u32>,
    /// Tested-and-not-in-conflict stamp.
    tested: Vec<u32>,
    free: Vec<u32>,
    last: u32,
    /// Varies the walk's face order (deterministic).
    rng: XorShift64Star,
}

impl Tri<'_> {
    #[inline(always)]
    fn pt(&self, v: u32) -> &[f64; 3] {
        &self.p[v as usize]
    }

    /// Orientation of tet `t` with vertex slot `k` replaced by point `q`.
    #[inline(always)]
    fn orient_sub(&self, t: usize, k: usize, q: &[f64; 3]) -> f64 {
        let v = self.verts[t];
        let g = |s: usize| if s == k { q } else { self.pt(v[s]) };
        orient(g(0), g(1), g(2), g(3))
    }

    #[inline(always)]
    fn inf_slot(&self, t: usize) -> Option<usize> {
        self.verts[t].iter().position(|&v| v == INF)
    }

    /// Whether `q` lies strictly inside the circumsphere of the finite tet `t`.
    fn in_circumsphere(&self, t: usize, q: &[f64; 3]) -> bool {
        let v = self.verts[t];
        insphere(
            self.pt(v[0]),
            self.pt(v[1]),
            self.pt(v[2]),
            self.pt(v[3]),
            q,
        ) > 0.0
    }

    /// Strict conflict of tet `t` with point `q`.
    fn conflict(&self, t: usize, q: &[f64; 3]) -> bool {
        match self.inf_slot(t) {
            None => self.in_circumsphere(t, q),
            Some(k) => {
                let s = self.orient_sub(t, k, q);
                if s > 0.0 {
                    true
                } else if s < 0.0 {
                    false
                } else {
                    // On the hull face's plane: in conflict iff strictly inside the face's
                    // circumcircle, i.e. iff the finite tet behind the face is in conflict.
                    self.in_circumsphere(self.nbrs[t][k] as usize, q)
                }
            }
        }
    }

    fn alloc(&mut self, v: [u32; 4]) -> u32 {
        if let Some(t) = self.free.pop() {
            self.verts[t as usize] = v;
            self.nbrs[t as usize] = [DEAD; 4];
            t
        } else {
            self.verts.push(v);
            self.nbrs.push([DEAD; 4]);
            self.in_cavity.push(0);
            self.tested.push(0);
            (self.verts.len() - 1) as u32
        }
    }

    /// Glue the faces of `tets` that are not yet linked, by matching vertex triples.
    fn glue(&mut self, tets: &[u32], keys: &mut Vec<([u32; 3], u32, u8)>) -> Result<(), String> {
        keys.clear();
        for &t in tets {
            for s in 0..4 {
                if self.nbrs[t as usize][s] == DEAD {
                    let v = self.verts[t as usize];
                    let mut f = [0u32; 3];
                    let mut n = 0;
                    for (r, &x) in v.iter().enumerate() {
                        if r != s {
                            f[n] = x;
                            n += 1;
                        }
                    }
                    f.sort_unstable();
                    keys.push((f, t, s as u8));
                }
            }
        }
        keys.sort_unstable();
        if keys.len() & 1 == 1 {
            return Err("delaunay: cavity boundary is not closed".into());
        }
        for pair in keys.chunks_exact(2) {
            if pair[0].0 != pair[1].0 {
                return Err("delaunay: cavity faces do not pair up".into());
            }
            self.nbrs[pair[0].1 as usize][pair[0].2 as usize] = pair[1].1;
            self.nbrs[pair[1].1 as usize][pair[1].2 as usize] = pair[0].1;
        }
        Ok(())
    }

    /// Find a tet in conflict with point `q`: a finite tet containing it, or a ghost tet
    /// whose hull face it lies strictly beyond.
    fn locate(&mut self, q: &[f64; 3]) -> u32 {
        let mut t = self.last as usize;
        if self.verts[t][0] == DEAD {
            t = (0..self.verts.len())
                .find(|&k| self.verts[k][0] != DEAD)
                .unwrap_or(0);
        }
        if self.inf_slot(t).is_some() {
            t = self.nbrs[t][self.inf_slot(t).unwrap_or(0)] as usize;
        }
        let limit = 4 * self.verts.len() + 100;
        'walk: for _ in 0..limit {
            if self.inf_slot(t).is_some() {
                return t as u32;
            }
            let off = (self.rng.next_u64() >> 33) as usize;
            for r in 0..4 {
                let k = (off + r) & 3;
                if self.orient_sub(t, k, q) < 0.0 {
                    t = self.nbrs[t][k] as usize;
                    continue 'walk;
                }
            }
            return t as u32;
        }
        // The walk should always terminate on a Delaunay triangulation; be safe anyway.
        (0..self.verts.len())
            .find(|&k| self.verts[k][0] != DEAD && self.conflict(k, q))
            .unwrap_or(0) as u32
    }
}

/// Statistics of one tetrahedralization.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DelaunayInfo {
    /// Points inserted.
    pub points: usize,
    /// Finite tets in the result.
    pub tets: usize,
    /// Hull faces (ghost tets).
    pub hull_faces: usize,
}

/// Delaunay tetrahedralization of `points` [any length unit].
///
/// Returns the finite tets, each positively oriented in the sense of [`orient`]
/// (`orient(p[a], p[b], p[c], p[d]) > 0`, i.e. `(b−a)·((c−a)×(d−a)) < 0`). Fails on
/// duplicate points, on fewer than four points or when all points are coplanar.
pub fn tetrahedralize(points: &[DVec3]) -> Result<(Vec<[u32; 4]>, DelaunayInfo), String> {
    let p: Vec<[f64; 3]> = points.iter().map(|q| q.to_array()).collect();
    if p.len() < 4 {
        return Err(format!("delaunay: need at least 4 points, got {}", p.len()));
    }
    if p.iter().any(|q| !q.iter().all(|v| v.is_finite())) {
        return Err("delaunay: non-finite coordinate".into());
    }
    let order = morton_order(&p);
    // Initial tet: the first four points of the order in general position.
    let a = order[0];
    let mut pick = vec![a];
    let mut rest: Vec<u32> = Vec::with_capacity(p.len());
    for &i in &order[1..] {
        let ok = match pick.len() {
            1 => p[i as usize] != p[a as usize],
            2 => !collinear(&p[pick[0] as usize], &p[pick[1] as usize], &p[i as usize]),
            3 => {
                orient(
                    &p[pick[0] as usize],
                    &p[pick[1] as usize],
                    &p[pick[2] as usize],
                    &p[i as usize],
                ) != 0.0
            }
            _ => false,
        };
        if ok {
            pick.push(i);
        } else {
            rest.push(i);
        }
    }
    if pick.len() < 4 {
        return Err("delaunay: all points are coplanar (or collinear, or equal)".into());
    }
    let mut t0 = [pick[0], pick[1], pick[2], pick[3]];
    if orient(
        &p[t0[0] as usize],
        &p[t0[1] as usize],
        &p[t0[2] as usize],
        &p[t0[3] as usize],
    ) < 0.0
    {
        t0.swap(0, 1);
    }
    let mut tri = Tri {
        p: &p,
        verts: Vec::with_capacity(7 * p.len() + 16),
        nbrs: Vec::with_capacity(7 * p.len() + 16),
        in_cavity: Vec::with_capacity(7 * p.len() + 16),
        tested: Vec::with_capacity(7 * p.len() + 16),
        free: Vec::new(),
        last: 0,
        rng: XorShift64Star::new(0x9e37_79b9_7f4a_7c15),
    };
    let first = tri.alloc(t0);
    let mut made = vec![first];
    for k in 0..4 {
        // Ghost over face k: replace vertex k by INF and swap two others (odd permutation),
        // so that substituting a point beyond face k for INF gives a positive tet.
        let mut g = t0;
        g[k] = INF;
        let (s1, s2) = match k {
            0 => (1, 2),
            1 => (0, 2),
            2 => (0, 1),
            _ => (0, 1),
        };
        g.swap(s1, s2);
        made.push(tri.alloc(g));
    }
    let mut keys = Vec::new();
    tri.glue(&made, &mut keys)?;
    tri.last = first;

    // Reused buffers.
    let mut stack: Vec<u32> = Vec::new();
    let mut cavity: Vec<u32> = Vec::new();
    let mut boundary: Vec<(u32, u8, u32, u8)> = Vec::new(); // (tet, slot, outer nbr, nbr slot)
    let mut newv: Vec<[u32; 4]> = Vec::new();
    let mut new_ids: Vec<u32> = Vec::new();
    // Sort the deferred points back into Morton order.
    let mut pos_in_order = vec![0u32; p.len()];
    for (k, &i) in order.iter().enumerate() {
        pos_in_order[i as usize] = k as u32;
    }
    rest.sort_unstable_by_key(|&i| pos_in_order[i as usize]);
    let mut seen = std::collections::HashMap::<[u64; 3], u32>::new();
    for &i in &pick {
        seen.insert(p[i as usize].map(f64::to_bits), i);
    }
    for &pi in &rest {
        let q = p[pi as usize];
        let key = q.map(|v| (v + 0.0).to_bits());
        if let Some(&other) = seen.get(&key) {
            return Err(format!(
                "delaunay: points {other} and {pi} coincide at {q:?}"
            ));
        }
        seen.insert(key, pi);
        let stamp = pi + 1;
        let start = tri.locate(&q);
        if !tri.conflict(start as usize, &q) {
            return Err(format!(
                "delaunay: point {pi} at {q:?} is not in conflict with its tet (duplicate?)"
            ));
        }
        // Cavity search.
        stack.clear();
        cavity.clear();
        boundary.clear();
        tri.in_cavity[start as usize] = stamp;
        stack.push(start);
        while let Some(t) = stack.pop() {
            cavity.push(t);
            for s in 0..4 {
                let nb = tri.nbrs[t as usize][s];
                let nbu = nb as usize;
                if tri.in_cavity[nbu] == stamp {
                    continue;
                }
                if tri.tested[nbu] != stamp {
                    if tri.conflict(nbu, &q) {
                        tri.in_cavity[nbu] = stamp;
                        stack.push(nb);
                        continue;
                    }
                    tri.tested[nbu] = stamp;
                }
                let back = tri.nbrs[nbu].iter().position(|&x| x == t).unwrap_or(0) as u8;
                boundary.push((t, s as u8, nb, back));
            }
        }
        // New tets: each boundary face joined to the new point.
        newv.clear();
        for &(t, s, _, _) in &boundary {
            let mut v = tri.verts[t as usize];
            v[s as usize] = pi;
            newv.push(v);
        }
        for &t in &cavity {
            tri.verts[t as usize] = [DEAD; 4];
            tri.free.push(t);
        }
        new_ids.clear();
        for (k, &(_, s, nb, back)) in boundary.iter().enumerate() {
            let n = tri.alloc(newv[k]);
            tri.nbrs[n as usize][s as usize] = nb;
            tri.nbrs[nb as usize][back as usize] = n;
            new_ids.push(n);
            if !newv[k].contains(&INF) {
                tri.last = n;
            }
        }
        tri.glue(&new_ids, &mut keys)?;
    }
    let mut out = Vec::new();
    let mut hull = 0;
    for v in &tri.verts {
        if v[0] == DEAD {
            continue;
        }
        if v.contains(&INF) {
            hull += 1;
        } else {
            out.push(*v);
        }
    }
    let info = DelaunayInfo {
        points: p.len(),
        tets: out.len(),
        hull_faces: hull,
    };
    Ok((out, info))
}
