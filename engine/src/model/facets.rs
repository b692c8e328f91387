//! Facet geometry: the structure-of-arrays [`FacetSet`], its borrowed view [`FacetSlice`]
//! (what kinematics and the material kernels read), and the [`MaterialRange`]s that cut it
//! by material.
//!
//! A leaf module: it depends on glam only, so kinematics and materials can import it without
//! importing the model.

use glam::DVec3;

/// Facet geometry in structure-of-arrays form.
#[derive(Clone, Debug, Default)]
pub struct FacetSet {
    /// First particle (local ids in a [`Domain`], model ids in a [`Model`]).
    pub i: Vec<u32>,
    /// Second particle.
    pub j: Vec<u32>,
    /// Unit normal along the edge i→j.
    pub n: Vec<DVec3>,
    /// First unit tangent. The second, l = n × m, is not stored: every reader computes it
    /// from n and m (the bits of the frame [`crate::kinematics::facet_frame`] builds, 24 bytes
    /// per facet saved).
    pub m: Vec<DVec3>,
    /// Projected area A [m²].
    pub area: Vec<f64>,
    /// Edge length ℓ [m].
    pub length: Vec<f64>,
    /// Lever arm r_i = x_c − x_i [m].
    pub ri: Vec<DVec3>,
    /// Lever arm r_j = x_c − x_j [m].
    pub rj: Vec<DVec3>,
    /// Centroid x_c [m], in a [`Model`]'s set (splitters, Morton order, outputs read it
    /// there). A [`Domain`]'s copy ([`FacetSet::with_capacity`], [`FacetSet::push_from`])
    /// leaves it empty: nothing in a domain reads it, and 24 bytes per facet are saved.
    pub centroid: Vec<DVec3>,
    /// Tet id (local in a domain) or [`NO_TET`].
    pub tet: Vec<u32>,
    /// Index of the facet in the model's facet order.
    pub model_id: Vec<u32>,
}

/// A borrowed view of a contiguous range of a [`FacetSet`].
#[derive(Clone, Copy, Debug)]
pub struct FacetSlice<'a> {
    /// See [`FacetSet::i`].
    pub i: &'a [u32],
    /// See [`FacetSet::j`].
    pub j: &'a [u32],
    /// See [`FacetSet::n`].
    pub n: &'a [DVec3],
    /// See [`FacetSet::m`].
    pub m: &'a [DVec3],
    /// See [`FacetSet::area`].
    pub area: &'a [f64],
    /// See [`FacetSet::length`].
    pub length: &'a [f64],
    /// See [`FacetSet::ri`].
    pub ri: &'a [DVec3],
    /// See [`FacetSet::rj`].
    pub rj: &'a [DVec3],
    /// See [`FacetSet::tet`].
    pub tet: &'a [u32],
}

impl FacetSlice<'_> {
    /// Number of facets in the view.
    pub fn len(&self) -> usize {
        self.i.len()
    }
    /// True when the view is empty.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }
}

impl FacetSet {
    /// Number of facets.
    pub fn len(&self) -> usize {
        self.i.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }
    /// View of facets `a..b`.
    pub fn slice(&self, a: usize, b: usize) -> FacetSlice<'_> {
        FacetSlice {
            i: &self.i[a..b],
            j: &self.j[a..b],
            n: &self.n[a..b],
            m: &self.m[a..b],
            area: &self.area[a..b],
            length: &self.length[a..b],
            ri: &self.ri[a..b],
            rj: &self.rj[a..b],
            tet: &self.tet[a..b],
        }
    }
    /// An empty set with room for `n` facets in every array.
    pub(crate) fn with_capacity(n: usize) -> Self {
        FacetSet {
            i: Vec::with_capacity(n),
            j: Vec::with_capacity(n),
            n: Vec::with_capacity(n),
            m: Vec::with_capacity(n),
            area: Vec::with_capacity(n),
            length: Vec::with_capacity(n),
            ri: Vec::with_capacity(n),
            rj: Vec::with_capacity(n),
            centroid: Vec::new(),
            tet: Vec::with_capacity(n),
            model_id: Vec::with_capacity(n),
        }
    }
    /// Give back the capacity of every array beyond its length.
    pub(crate) fn shrink_to_fit(&mut self) {
        self.i.shrink_to_fit();
        self.j.shrink_to_fit();
        self.n.shrink_to_fit();
        self.m.shrink_to_fit();
        self.area.shrink_to_fit();
        self.length.shrink_to_fit();
        self.ri.shrink_to_fit();
        self.rj.shrink_to_fit();
        self.centroid.shrink_to_fit();
        self.tet.shrink_to_fit();
        self.model_id.shrink_to_fit();
    }

    /// Heap bytes held by the arrays.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        (self.i.capacity() + self.j.capacity() + self.tet.capacity() + self.model_id.capacity())
            * size_of::<u32>()
            + (self.area.capacity() + self.length.capacity()) * size_of::<f64>()
            + (self.n.capacity()
                + self.m.capacity()
                + self.ri.capacity()
                + self.rj.capacity()
                + self.centroid.capacity())
                * size_of::<DVec3>()
    }
    /// Facets `rows` as [`ROW_VALUES`] values each (ids as exact `f64`s; the layout of
    /// [`row`]), appended to `out`: what a rank sends when a chunk it gives away moves to a
    /// rank that does not hold its facets (which reads them back bit for bit).
    pub(crate) fn encode_rows(&self, rows: std::ops::Range<usize>, out: &mut Vec<f64>) {
        out.reserve(ROW_VALUES * rows.len());
        for k in rows {
            let [n, m, ri, rj] = [self.n[k], self.m[k], self.ri[k], self.rj[k]];
            out.extend_from_slice(&[
                self.i[k] as f64,
                self.j[k] as f64,
                self.tet[k] as f64,
                self.model_id[k] as f64,
                self.area[k],
                self.length[k],
                n.x,
                n.y,
                n.z,
                m.x,
                m.y,
                m.z,
                ri.x,
                ri.y,
                ri.z,
                rj.x,
                rj.y,
                rj.z,
            ]);
        }
    }

    /// Append facet `k` of `other`, with particle and tet ids mapped.
    pub(crate) fn push_from(&mut self, other: &FacetSet, k: usize, i: u32, j: u32, tet: u32) {
        self.i.push(i);
        self.j.push(j);
        self.n.push(other.n[k]);
        self.m.push(other.m[k]);
        self.area.push(other.area[k]);
        self.length.push(other.length[k]);
        self.ri.push(other.ri[k]);
        self.rj.push(other.rj[k]);
        self.tet.push(tet);
        self.model_id.push(other.model_id[k]);
    }
}

/// Values per facet of [`FacetSet::encode_rows`]: four ids, area, length and four vectors.
pub(crate) const ROW_VALUES: usize = 18;

/// Where each array of a [`FacetSet`] is in a row of [`FacetSet::encode_rows`].
pub(crate) mod row {
    /// `i`.
    pub const I: usize = 0;
    /// `j`.
    pub const J: usize = 1;
    /// `tet`.
    pub const TET: usize = 2;
    /// `model_id`.
    pub const MODEL_ID: usize = 3;
    /// `area`.
    pub const AREA: usize = 4;
    /// `length`.
    pub const LENGTH: usize = 5;
    /// `n` (3 values).
    pub const N: usize = 6;
    /// `m` (3 values).
    pub const M: usize = 9;
    /// `ri` (3 values).
    pub const RI: usize = 12;
    /// `rj` (3 values).
    pub const RJ: usize = 15;
}

/// A contiguous range of facets sharing one material.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MaterialRange {
    /// Index into the materials list.
    pub material: usize,
    /// First facet.
    pub start: usize,
    /// One past the last facet.
    pub end: usize,
    /// Offset of the range's history in the history array (of the whole domain, for a
    /// domain's [`crate::model::Domain::ranges`]).
    pub history_offset: usize,
}
