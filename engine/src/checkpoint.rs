//! Checkpoints: the whole state of a run in one versioned binary file, from which
//! `ldpm run SCENE --restart FILE` continues bit for bit as if the run had never stopped.
//!
//! # File format (version 3)
//!
//! Every number is little-endian; there is no padding.
//!
//! | bytes | content                                                              |
//! |-------|----------------------------------------------------------------------|
//! | 8     | magic `LDPMCKPT`                                                     |
//! | 4     | format version, u32 (= [`VERSION`])                                  |
//! | 8     | payload length in bytes, u64                                         |
//! | 8     | checksum of the payload, u64: 64-bit FNV-1a ([`fnv1a`])              |
//! | n     | payload                                                              |
//!
//! The payload is a sequence of fields written by [`Writer`] and read back in the same order
//! by [`Reader`]: `u8`, `u32`, `u64` and `f64` (its IEEE-754 bits) as themselves; a string as
//! its byte length (u64) then its UTF-8 bytes; a list of f64 as its length (u64) then the
//! values; a nested block (a stepper's own state) as its byte length (u64) then its bytes. A
//! run's payload ([`crate::run`]) is, in order:
//!
//! 1. the scene's section hashes: a count (u32), then per section its name (string) and the
//!    64-bit FNV-1a hash (u64) of what in it affects the state (the section's text without
//!    whitespace and comments, and what the engine built from it);
//! 2. the macro step reached (u64);
//! 3. the health accumulators: largest energy scale, largest energy put in, largest |balance
//!    error|, largest energy put in by the initial state and the loads (4 × f64);
//! 4. the recorder: history rows written (u64), then per monitor max, min, last value, time of
//!    the peak and largest magnitude (5 × f64, count first as u64);
//! 5. the snapshots: their times (list of f64; its length is the snapshot counter);
//! 6. the stepper's block ([`crate::integrator::Stepper::save`]): each part's domain state
//!    ([`save_domain`]: facet history, tractions, tet volumetric strains ε_V of the last force
//!    evaluation) and kinematic state
//!    ([`save_state`]: u, v, a, du, f_int, f_ext, reactions, the ledger, the step), then the
//!    integrator's own state (multipliers, interpolation state, accelerator memory...);
//! 7. the pieces: a count (u32), then per piece its file name (string, relative to the
//!    checkpoint's folder) and the FNV-1a checksum of its payload (u64).
//!
//! # Pieces (distributed runs)
//!
//! A domain's facet state (the material history and tractions of every facet: nearly all of a
//! checkpoint) is written either inline (tag [`INLINE`], then the two lists) or, in a
//! distributed run, in the ranks' **pieces** (tag [`IN_PIECES`], then the lengths of the whole
//! domain's history and facets, u64 each): each rank writes the state of the chunks it owns to
//! its own file, `checkpoint.pieces/step-S.rank-R-of-N.SUM.ldpmck` beside the main file
//! ([`piece_name`]: SUM the checksum of its payload), and no
//! rank gathers the facet state of another. So, under owner-computes, is a part's kinematic
//! state ([`save_state`]: tag [`IN_PIECES`] and the number of DOFs (u64) in the main file; u,
//! v, a, du, f_int, f_ext and the reactions of its owned DOFs in the pieces). A piece has the header
//! above; its payload is the rank (u32), the number of ranks (u32), the macro step (u64), then
//! per record saved with tag [`IN_PIECES`], in the order of the main file: for a domain's
//! facet state its chunks' count (u64), their indices (domain chunk order, u64 each), and
//! their history and tractions values, chunk after chunk (two lists of f64); for a kinematic
//! state its first owned DOF (u64) and the seven lists. A restart on any number of ranks, or
//! on one process, reads every piece the main file lists and refuses a piece that is missing,
//! damaged or of another checkpoint, and pieces that do not cover every chunk and every DOF
//! exactly once. A restarted run that stops at once
//! (`--stop-after` its step) on one process writes the whole state into one file again.
//!
//! A file is written to a temporary name in the same folder and renamed, so a run killed while
//! writing leaves the previous checkpoint intact. The pieces are written before the main file
//! (which names them by step) and the pieces of earlier steps removed after it, so that is
//! true of a distributed checkpoint too. A file whose magic, version, length or checksum is
//! wrong is refused ([`CheckpointError`]) before anything is restored.

use crate::integrator::{Ledger, State};
use crate::model::Domain;
use std::path::Path;

/// The magic bytes a checkpoint starts with.
pub const MAGIC: [u8; 8] = *b"LDPMCKPT";
/// The format version this build writes and reads. Version 2 (2026-12-25): a domain's state
/// arrays are in its particles' Morton order ([`Domain::local_particle`]), no longer in
/// ascending model id, so a version 1 file would restore the right sizes onto the wrong
/// particles and is refused. Version 3 (2026-12-25): a domain's facet state and a part's
/// kinematic state are tagged, inline or in the ranks' pieces, and the payload ends with the
/// list of pieces (module docs).
pub const VERSION: u32 = 3;
/// Tag of a domain's facet state written in the main file.
pub const INLINE: u8 = 0;
/// Tag of a domain's facet state written in the ranks' pieces.
pub const IN_PIECES: u8 = 1;
/// The folder of a distributed checkpoint's pieces, beside its main file.
pub const PIECES_DIR: &str = "checkpoint.pieces";

/// The file name of rank `rank`'s piece (of `ranks`) of the checkpoint of macro step `step`
/// whose payload has the checksum `sum` ([`fnv1a`]), in [`PIECES_DIR`]. The checksum in the
/// name keeps a new piece from replacing one a written main file lists (a checkpoint written
/// again at the same step, after rebalancing, holds other chunks).
pub fn piece_name(step: u64, rank: usize, ranks: usize, sum: u64) -> String {
    format!("step-{step:012}.rank-{rank}-of-{ranks}.{sum:016x}.ldpmck")
}

/// The macro step of a piece's file name ([`piece_name`]), or of the temporary file of one
/// that a killed run left ([`crate::output::write_atomic`]: `.NAME.tmp`); `None` for another
/// name.
pub fn piece_step(name: &str) -> Option<u64> {
    let name = match name.strip_prefix('.') {
        Some(tmp) => tmp.strip_suffix(".tmp")?,
        None => name,
    };
    let rest = name.strip_prefix("step-")?;
    let (step, rest) = rest.split_once(".rank-")?;
    rest.ends_with(".ldpmck").then_some(())?;
    step.parse().ok()
}
/// Bytes before the payload: magic, version, length, checksum.
pub const HEADER_BYTES: usize = 8 + 4 + 8 + 8;

/// Why a checkpoint cannot be written, read or restored.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CheckpointError {
    /// The file cannot be read or written.
    #[error("{0}")]
    Io(String),
    /// The file does not start with the magic bytes.
    #[error("not an ldpm checkpoint (bad magic bytes)")]
    Magic,
    /// The file has another format version.
    #[error("checkpoint format version {found}, this ldpm reads version {expected}")]
    Version {
        /// Version in the file.
        found: u32,
        /// [`VERSION`].
        expected: u32,
    },
    /// The file is shorter or longer than its header says.
    #[error("truncated checkpoint: {found} bytes, the header announces {expected}")]
    Length {
        /// Bytes in the file.
        found: u64,
        /// Bytes announced by the header (header included).
        expected: u64,
    },
    /// The payload does not match its checksum.
    #[error(
        "corrupted checkpoint: checksum {computed:016x} of the contents, {stored:016x} stored"
    )]
    Checksum {
        /// Checksum stored in the header.
        stored: u64,
        /// Checksum of the payload as read.
        computed: u64,
    },
    /// The payload ended before a field could be read.
    #[error("corrupted checkpoint: the contents end inside {0}")]
    Short(&'static str),
    /// The payload does not fit the run being restored (another model or integrator).
    #[error("the checkpoint does not fit this run: {0}")]
    Mismatch(String),
    /// The scene changed since the checkpoint was written, in sections that affect the state.
    #[error("the scene changed since the checkpoint was written, in: {}; a restart needs the scene the checkpoint was written from (changes to output, health, title and compare are allowed)", .0.join(", "))]
    SceneChanged(Vec<String>),
    /// A piece of a distributed checkpoint cannot be used.
    #[error("piece {name}: {why}")]
    Piece {
        /// Its file name, in the checkpoint's folder.
        name: String,
        /// Why.
        why: String,
    },
    /// The integrator's stepper cannot save or restore its state.
    #[error("this integrator cannot be checkpointed (its stepper does not implement Stepper::save and Stepper::restore)")]
    Unsupported,
}

/// 64-bit FNV-1a hash of `bytes` (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = Fnv::new();
    h.write(bytes);
    h.finish()
}

/// An incremental 64-bit FNV-1a hash ([`fnv1a`]).
#[derive(Clone, Copy, Debug)]
pub struct Fnv(u64);

impl Fnv {
    /// The hash of nothing.
    pub fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    /// Add `bytes`.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// Add the bits of `values`.
    pub fn f64s(&mut self, values: &[f64]) {
        for v in values {
            self.write(&v.to_bits().to_le_bytes());
        }
    }
    /// Add a u64.
    pub fn u64(&mut self, v: u64) {
        self.write(&v.to_le_bytes());
    }
    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

impl Default for Fnv {
    fn default() -> Self {
        Fnv::new()
    }
}

/// Writes the fields of a payload (see the module docs for their encoding).
#[derive(Clone, Debug, Default)]
pub struct Writer {
    /// The payload so far.
    pub buf: Vec<u8>,
    /// A rank's piece of a distributed checkpoint, when it writes one: [`save_domain`] then
    /// writes the facet state of the rank's chunks here, and [`save_state`] (owner-computes)
    /// the kinematic state of its owned DOFs (module docs, "Pieces").
    pub piece: Option<Box<Writer>>,
}

impl Writer {
    /// An empty payload.
    pub fn new() -> Self {
        Writer::default()
    }
    /// A byte.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// A u32.
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A u64.
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An f64 (its bits).
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    /// A list of f64: its length, then the values.
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        self.buf.reserve(8 * v.len());
        for x in v {
            self.f64(*x);
        }
    }
    /// A string: its byte length, then its bytes.
    pub fn str(&mut self, s: &str) {
        self.block(s.as_bytes());
    }
    /// A nested block: its byte length, then its bytes.
    pub fn block(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.buf.extend_from_slice(b);
    }
    /// The whole file: header (magic, version, length, checksum) and payload.
    pub fn file_bytes(&self) -> Vec<u8> {
        self.file_bytes_with_checksum(fnv1a(&self.buf))
    }
    /// [`Writer::file_bytes`] with the payload's checksum `sum` ([`fnv1a`] of `buf`) already
    /// computed.
    pub fn file_bytes_with_checksum(&self, sum: u64) -> Vec<u8> {
        debug_assert_eq!(sum, fnv1a(&self.buf), "the payload's checksum");
        let mut out = Vec::with_capacity(HEADER_BYTES + self.buf.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(self.buf.len() as u64).to_le_bytes());
        out.extend_from_slice(&sum.to_le_bytes());
        out.extend_from_slice(&self.buf);
        out
    }
}

/// Reads the fields of a payload in the order they were written.
#[derive(Clone, Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    /// The pieces of a distributed checkpoint, rank by rank, each after its header
    /// ([`restore_domain`] reads a domain's facet state from them).
    pieces: Vec<Reader<'a>>,
}

impl<'a> Reader<'a> {
    /// A reader of `payload` from its start.
    pub fn new(payload: &'a [u8]) -> Self {
        Reader {
            buf: payload,
            pos: 0,
            pieces: Vec::new(),
        }
    }
    /// This reader with the pieces of its checkpoint (rank order, each after its header).
    pub fn with_pieces(mut self, pieces: Vec<Reader<'a>>) -> Self {
        self.pieces = pieces;
        self
    }
    /// Fail unless every byte of every piece was read.
    pub fn finish_pieces(&self) -> Result<(), CheckpointError> {
        for p in &self.pieces {
            p.finish("a piece of the checkpoint")?;
        }
        Ok(())
    }
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CheckpointError> {
        if self.buf.len() - self.pos < n {
            return Err(CheckpointError::Short(what));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    /// A byte (`what` names it in an error).
    pub fn u8(&mut self, what: &'static str) -> Result<u8, CheckpointError> {
        Ok(self.take(1, what)?[0])
    }
    /// A u32.
    pub fn u32(&mut self, what: &'static str) -> Result<u32, CheckpointError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes(b.try_into().expect("4 bytes")))
    }
    /// A u64.
    pub fn u64(&mut self, what: &'static str) -> Result<u64, CheckpointError> {
        let b = self.take(8, what)?;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
    /// An f64.
    pub fn f64(&mut self, what: &'static str) -> Result<f64, CheckpointError> {
        Ok(f64::from_bits(self.u64(what)?))
    }
    /// A list of f64.
    pub fn f64s(&mut self, what: &'static str) -> Result<Vec<f64>, CheckpointError> {
        let n = self.u64(what)?;
        let bytes = self.take(len_bytes(n, 8, what)?, what)?;
        Ok(bytes
            .chunks_exact(8)
            .map(|c| f64::from_bits(u64::from_le_bytes(c.try_into().expect("8 bytes"))))
            .collect())
    }
    /// A list of f64 into `out`, which must have the length written.
    pub fn f64s_into(
        &mut self,
        what: &'static str,
        out: &mut [f64],
    ) -> Result<(), CheckpointError> {
        let n = self.u64(what)?;
        if n != out.len() as u64 {
            return Err(CheckpointError::Mismatch(format!(
                "{what}: {n} values saved, {} here",
                out.len()
            )));
        }
        let bytes = self.take(len_bytes(n, 8, what)?, what)?;
        for (o, c) in out.iter_mut().zip(bytes.chunks_exact(8)) {
            *o = f64::from_bits(u64::from_le_bytes(c.try_into().expect("8 bytes")));
        }
        Ok(())
    }
    /// A string.
    pub fn str(&mut self, what: &'static str) -> Result<String, CheckpointError> {
        let b = self.block(what)?;
        String::from_utf8(b.to_vec()).map_err(|_| CheckpointError::Short(what))
    }
    /// A nested block.
    pub fn block(&mut self, what: &'static str) -> Result<&'a [u8], CheckpointError> {
        let n = self.u64(what)?;
        self.take(len_bytes(n, 1, what)?, what)
    }
    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
    /// Fail unless every byte was read (`what`: the block).
    pub fn finish(&self, what: &'static str) -> Result<(), CheckpointError> {
        if self.remaining() == 0 {
            Ok(())
        } else {
            Err(CheckpointError::Mismatch(format!(
                "{} bytes left over after {what}",
                self.remaining()
            )))
        }
    }
}

fn len_bytes(n: u64, size: u64, what: &'static str) -> Result<usize, CheckpointError> {
    n.checked_mul(size)
        .and_then(|b| usize::try_from(b).ok())
        .ok_or(CheckpointError::Short(what))
}

/// Write a checkpoint file (header and `payload`) through a temporary file and a rename.
pub fn write_file(path: &Path, payload: &Writer) -> Result<(), String> {
    crate::output::write_atomic(path, &payload.file_bytes())
}

/// Read a checkpoint file and check its magic, version, length and checksum; its payload.
pub fn read_file(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    let bytes =
        std::fs::read(path).map_err(|e| CheckpointError::Io(format!("cannot read: {e}")))?;
    payload_of(bytes)
}

/// The payload of the bytes of a checkpoint file, after the checks of [`read_file`].
pub fn payload_of(mut bytes: Vec<u8>) -> Result<Vec<u8>, CheckpointError> {
    if bytes.len() < 8 || bytes[..8] != MAGIC {
        return Err(CheckpointError::Magic);
    }
    if bytes.len() < HEADER_BYTES {
        return Err(CheckpointError::Length {
            found: bytes.len() as u64,
            expected: HEADER_BYTES as u64,
        });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if version != VERSION {
        return Err(CheckpointError::Version {
            found: version,
            expected: VERSION,
        });
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
    let stored = u64::from_le_bytes(bytes[20..28].try_into().expect("8 bytes"));
    let expected = len.saturating_add(HEADER_BYTES as u64);
    if bytes.len() as u64 != expected {
        return Err(CheckpointError::Length {
            found: bytes.len() as u64,
            expected,
        });
    }
    let payload = bytes.split_off(HEADER_BYTES);
    let computed = fnv1a(&payload);
    if computed != stored {
        return Err(CheckpointError::Checksum { stored, computed });
    }
    Ok(payload)
}

/// Save the kinematic state of a part: u, v, a, du, f_int, f_ext, reactions, the ledger and
/// the step. With `owned` (a distributed owner-computes run writing pieces: the DOFs this rank
/// owns, [`crate::dist::Advance::owned_dofs`]), u, v, a, du, f_int, f_ext and the reactions go
/// to the rank's piece, its owned DOFs only (the first DOF, then the seven lists; no rank
/// gathers another's: f_ext too is current only where a rank advances, at the DOFs of friction
/// contacts), and the main file says how many DOFs there are.
pub fn save_state(w: &mut Writer, s: &State, owned: Option<std::ops::Range<usize>>) {
    match (owned, w.piece.is_some()) {
        (Some(dofs), true) => {
            w.u8(IN_PIECES);
            w.u64(s.u.len() as u64);
            let piece = w.piece.as_mut().expect("checked");
            piece.u64(dofs.start as u64);
            for v in s.per_dof() {
                piece.f64s(&v[dofs.clone()]);
            }
        }
        _ => {
            w.u8(INLINE);
            for v in s.per_dof() {
                w.f64s(v);
            }
        }
    }
    let l = &s.ledger;
    for x in [
        l.internal_work,
        l.external_work,
        l.damping_work,
        l.interface_work,
        l.initial_kinetic,
    ] {
        w.f64(x);
    }
    w.f64(s.dt);
}

/// Restore what [`save_state`] wrote into `s` (of the same size); a state in pieces is read
/// from every piece of `r` ([`Reader::with_pieces`]), which must cover every DOF exactly once.
pub fn restore_state(r: &mut Reader<'_>, s: &mut State) -> Result<(), CheckpointError> {
    match r.u8("the kinematic state")? {
        INLINE => {
            for (a, what) in s.per_dof_mut().into_iter().zip(State::PER_DOF_NAMES) {
                r.f64s_into(what, a)?;
            }
        }
        IN_PIECES => {
            let n = r.u64("the kinematic state")?;
            if n != s.u.len() as u64 {
                return Err(CheckpointError::Mismatch(format!(
                    "kinematic state: {n} DOFs saved, {} here",
                    s.u.len()
                )));
            }
            state_from_pieces(&mut r.pieces, s)?;
        }
        tag => {
            return Err(CheckpointError::Mismatch(format!(
                "kinematic state: tag {tag}, neither {INLINE} (inline) nor {IN_PIECES} (in pieces)"
            )))
        }
    }
    s.ledger = Ledger {
        internal_work: r.f64("ledger")?,
        external_work: r.f64("ledger")?,
        damping_work: r.f64("ledger")?,
        interface_work: r.f64("ledger")?,
        initial_kinetic: r.f64("ledger")?,
    };
    let dt = r.f64("step")?;
    if dt.to_bits() != s.dt.to_bits() {
        return Err(CheckpointError::Mismatch(format!(
            "a part's step is {dt:e} s in the checkpoint, {:e} s here",
            s.dt
        )));
    }
    Ok(())
}

/// Save the state a domain carries between steps: the material history of its facets, their
/// tractions of the last force evaluation and the tets' volumetric strains (every tet's, at
/// the displacement of the last force evaluation). In a distributed run each tet's ε_V is
/// gathered from a rank that computes it ([`Domain::volumetric_strain_state`], a collective
/// every rank joins: a rank computes only the tets its chunks read), and without a piece to
/// write so is the facet state of every chunk from its owner ([`Domain::facet_state`]), so
/// the bytes are those of one process.
///
/// With a piece to write ([`Writer::piece`], a distributed run's rank), the facet state goes
/// there instead, the chunks this rank owns only ([`Domain::owned_facet_state`]): no rank
/// gathers another's facets (module docs, "Pieces").
pub fn save_domain(w: &mut Writer, d: &Domain) {
    if d.exchange().is_none() {
        // A domain without an exchange stores every chunk: its arrays are the whole domain's.
        w.u8(INLINE);
        w.f64s(&d.history);
        w.f64s(d.sigma.as_flattened());
        w.f64s(&d.eps_v);
        return;
    }
    if w.piece.is_some() {
        let (nh, nf) = d.facet_state_len();
        w.u8(IN_PIECES);
        w.u64(nh as u64);
        w.u64(nf as u64);
        let piece = w.piece.as_mut().expect("checked");
        let (chunks, history, sigma) = d.owned_facet_state();
        piece.u64(chunks.len() as u64);
        for c in chunks {
            piece.u64(c as u64);
        }
        piece.f64s(&history);
        piece.f64s(&sigma);
    } else {
        let (history, sigma) = d.facet_state();
        w.u8(INLINE);
        w.f64s(&history);
        w.f64s(&sigma);
    }
    w.f64s(&d.volumetric_strain_state());
}

/// Restore what [`save_domain`] wrote into `d` (built from the same model and plan).
/// A facet state in pieces is read from every piece of `r` ([`Reader::with_pieces`]).
pub fn restore_domain(r: &mut Reader<'_>, d: &mut Domain) -> Result<(), CheckpointError> {
    // The whole domain's values (a rank that keeps only its chunks' facets keeps theirs).
    let (nh, nf) = d.facet_state_len();
    let mut history = vec![0.0; nh];
    let mut sigma = vec![0.0; 3 * nf];
    match r.u8("the facet state")? {
        INLINE => {
            r.f64s_into("facet history", &mut history)?;
            r.f64s_into("facet tractions", &mut sigma)?;
        }
        IN_PIECES => {
            let (h, f) = (r.u64("the facet state")?, r.u64("the facet state")?);
            if (h, f) != (nh as u64, nf as u64) {
                return Err(CheckpointError::Mismatch(format!(
                    "facet state: {h} history values and {f} facets saved, {nh} and {nf} here"
                )));
            }
            from_pieces(
                &mut r.pieces,
                &d.chunk_history_spans(),
                &d.chunk_sigma_spans(),
                &mut history,
                &mut sigma,
            )?;
        }
        tag => {
            return Err(CheckpointError::Mismatch(format!(
                "facet state: tag {tag}, neither {INLINE} (inline) nor {IN_PIECES} (in pieces)"
            )))
        }
    }
    d.set_facet_state(&history, &sigma);
    r.f64s_into("tet volumetric strains", &mut d.eps_v)?;
    Ok(())
}

/// One domain's facet state from every piece, into the whole domain's `history` and `sigma`
/// (chunk `c`'s values at `history_spans[c]` and `sigma_spans[c]`): every chunk must come from
/// exactly one piece, and every value of a piece must belong to a chunk.
fn from_pieces(
    pieces: &mut [Reader<'_>],
    history_spans: &[std::ops::Range<usize>],
    sigma_spans: &[std::ops::Range<usize>],
    history: &mut [f64],
    sigma: &mut [f64],
) -> Result<(), CheckpointError> {
    let bad = |m: String| Err(CheckpointError::Mismatch(m));
    if pieces.is_empty() {
        return bad(
            "the facet state is in the ranks' pieces, and the checkpoint lists none".into(),
        );
    }
    let mut seen = vec![false; history_spans.len()];
    for (rank, p) in pieces.iter_mut().enumerate() {
        let n = p.u64("a piece's chunks")?;
        let chunks = (0..n)
            .map(|_| p.u64("a piece's chunks"))
            .collect::<Result<Vec<u64>, _>>()?;
        let h = p.f64s("a piece's facet history")?;
        let s = p.f64s("a piece's facet tractions")?;
        let (mut at_h, mut at_s) = (0, 0);
        for c in chunks {
            let Some(k) = usize::try_from(c).ok().filter(|&k| k < seen.len()) else {
                return bad(format!(
                    "the piece of rank {rank} holds chunk {c}; the domain has {} chunks",
                    seen.len()
                ));
            };
            if std::mem::replace(&mut seen[k], true) {
                return bad(format!("chunk {k} of a domain is in two pieces"));
            }
            let (hs, ss) = (history_spans[k].clone(), sigma_spans[k].clone());
            if at_h + hs.len() > h.len() || at_s + ss.len() > s.len() {
                return bad(format!(
                    "the piece of rank {rank} ends inside the values of chunk {k}"
                ));
            }
            history[hs.clone()].copy_from_slice(&h[at_h..at_h + hs.len()]);
            sigma[ss.clone()].copy_from_slice(&s[at_s..at_s + ss.len()]);
            at_h += hs.len();
            at_s += ss.len();
        }
        if (at_h, at_s) != (h.len(), s.len()) {
            return bad(format!("the piece of rank {rank} holds values of no chunk"));
        }
    }
    match seen.iter().position(|&s| !s) {
        Some(k) => bad(format!("chunk {k} of a domain is in no piece")),
        None => Ok(()),
    }
}

/// One part's u, v, a, du, f_int, f_ext and reactions from every piece (each its first DOF and
/// the seven lists of its owned DOFs): every DOF from exactly one piece.
fn state_from_pieces(pieces: &mut [Reader<'_>], s: &mut State) -> Result<(), CheckpointError> {
    let bad = |m: String| Err(CheckpointError::Mismatch(m));
    let n = s.u.len();
    let mut seen = vec![false; n];
    for (rank, p) in pieces.iter_mut().enumerate() {
        let start = p.u64("a piece's kinematic state")?;
        let mut len = None;
        for a in s.per_dof_mut() {
            let v = p.f64s("a piece's kinematic state")?;
            let end = usize::try_from(start)
                .ok()
                .and_then(|b| b.checked_add(v.len()))
                .filter(|&e| e <= n && len.is_none_or(|l| l == v.len()));
            let Some(end) = end else {
                return bad(format!(
                    "the piece of rank {rank} holds {} values of the kinematic state from DOF {start}; the part has {n} DOFs",
                    v.len()
                ));
            };
            len = Some(v.len());
            a[end - v.len()..end].copy_from_slice(&v);
        }
        let (b, l) = (start as usize, len.unwrap_or(0));
        if let Some(k) = seen[b..b + l].iter().position(|&x| x) {
            return bad(format!("DOF {} of a part is in two pieces", b + k));
        }
        seen[b..b + l].fill(true);
    }
    match seen.iter().position(|&x| !x) {
        Some(k) => bad(format!("DOF {k} of a part is in no piece")),
        None => Ok(()),
    }
}

/// Save one part: [`save_domain`] then [`save_state`] (its owned DOFs in the rank's piece when
/// the domain runs owner-computes and `w` has a piece).
pub fn save_part(w: &mut Writer, d: &Domain, s: &State) {
    save_domain(w, d);
    let owned = d.owner_computes().map(|(_, a)| a.owned_dofs(d.ndof));
    save_state(w, s, owned);
}

/// Restore one part written by [`save_part`].
pub fn restore_part(
    r: &mut Reader<'_>,
    d: &mut Domain,
    s: &mut State,
) -> Result<(), CheckpointError> {
    restore_domain(r, d)?;
    restore_state(r, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_of_known_strings() {
        // Reference values of 64-bit FNV-1a.
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    }

    /// A domain's facet state from pieces: placed chunk by chunk; a chunk in two pieces or in
    /// none, values of no chunk, and no pieces at all are refused.
    #[test]
    fn facet_state_from_pieces_covers_every_chunk_once() {
        // Three chunks: history spans of 2, 1, 2 values; tractions 3 values per facet.
        let hs = [0..2, 2..3, 3..5];
        let ss = [0..6, 6..9, 9..15];
        let piece = |chunks: &[u64], h: &[f64], s: &[f64]| {
            let mut w = Writer::new();
            w.u64(chunks.len() as u64);
            for &c in chunks {
                w.u64(c);
            }
            w.f64s(h);
            w.f64s(s);
            w.buf
        };
        let sig = |c: f64| [c; 3];
        let s2 = [sig(2.0), sig(2.5)].concat();
        let s0 = [sig(0.0), sig(0.5)].concat();
        let s1 = sig(1.0).to_vec();
        let run = |bufs: &[Vec<u8>]| {
            let mut readers: Vec<Reader> = bufs.iter().map(|b| Reader::new(b)).collect();
            let (mut h, mut s) = (vec![f64::NAN; 5], vec![f64::NAN; 15]);
            from_pieces(&mut readers, &hs, &ss, &mut h, &mut s).map(|()| (h, s))
        };
        // Rank 0 holds chunks 2 and 0 (any order), rank 1 chunk 1.
        let a = piece(
            &[2, 0],
            &[20.0, 21.0, 0.0, 1.0],
            &[s2.clone(), s0.clone()].concat(),
        );
        let b = piece(&[1], &[10.0], &s1);
        let (h, s) = run(&[a.clone(), b.clone()]).unwrap();
        assert_eq!(h, [0.0, 1.0, 10.0, 20.0, 21.0]);
        assert_eq!(s, [s0.clone(), s1.clone(), s2.clone()].concat());
        let err = |m: &str| Err(CheckpointError::Mismatch(m.into()));
        assert_eq!(
            run(std::slice::from_ref(&a)),
            err("chunk 1 of a domain is in no piece")
        );
        assert_eq!(
            run(&[a.clone(), b.clone(), b.clone()]),
            err("chunk 1 of a domain is in two pieces")
        );
        let c = piece(&[1], &[10.0, 11.0], &s1);
        assert_eq!(
            run(&[a.clone(), c]),
            err("the piece of rank 1 holds values of no chunk")
        );
        let d = piece(&[7], &[], &[]);
        assert_eq!(
            run(&[a.clone(), d]),
            err("the piece of rank 1 holds chunk 7; the domain has 3 chunks")
        );
        let e = piece(&[1], &[], &[]);
        assert_eq!(
            run(&[a, e]),
            err("the piece of rank 1 ends inside the values of chunk 1")
        );
        assert_eq!(
            run(&[]),
            err("the facet state is in the ranks' pieces, and the checkpoint lists none")
        );
    }

    /// A part's kinematic state from pieces: each piece's owned DOFs placed; a DOF in two
    /// pieces or in none, and values past the part's DOFs, are refused.
    #[test]
    fn kinematic_state_from_pieces_covers_every_dof_once() {
        let piece = |start: u64, vals: &[f64]| {
            let mut w = Writer::new();
            w.u64(start);
            for k in 0..7 {
                let v: Vec<f64> = vals.iter().map(|x| x + 10.0 * k as f64).collect();
                w.f64s(&v);
            }
            w.buf
        };
        let run = |bufs: &[Vec<u8>]| {
            let mut readers: Vec<Reader> = bufs.iter().map(|b| Reader::new(b)).collect();
            let mut s = State::zeros(5, 1e-6);
            state_from_pieces(&mut readers, &mut s).map(|()| s)
        };
        let (a, b) = (piece(0, &[1.0, 2.0]), piece(2, &[3.0, 4.0, 5.0]));
        let s = run(&[a.clone(), b.clone()]).unwrap();
        assert_eq!(s.u, [1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(s.f_ext, [51.0, 52.0, 53.0, 54.0, 55.0]);
        assert_eq!(s.reaction, [61.0, 62.0, 63.0, 64.0, 65.0]);
        let err = |m: &str| Err(CheckpointError::Mismatch(m.into()));
        let got = |r: Result<State, CheckpointError>| r.map(|s| s.u);
        assert_eq!(
            got(run(std::slice::from_ref(&a))),
            err("DOF 2 of a part is in no piece")
        );
        assert_eq!(
            got(run(&[a.clone(), piece(1, &[3.0, 4.0, 5.0, 6.0])])),
            err("DOF 1 of a part is in two pieces")
        );
        assert_eq!(
            got(run(&[a, piece(2, &[3.0, 4.0, 5.0, 6.0])])),
            err("the piece of rank 1 holds 4 values of the kinematic state from DOF 2; the part has 5 DOFs")
        );
    }

    #[test]
    fn piece_names_carry_their_step() {
        let n = piece_name(120, 3, 8, 0xab);
        assert_eq!(n, "step-000000000120.rank-3-of-8.00000000000000ab.ldpmck");
        assert_eq!(piece_step(&n), Some(120));
        assert_eq!(piece_step(&format!(".{n}.tmp")), Some(120));
        assert_eq!(piece_step(&format!(".{n}")), None);
        assert_eq!(piece_step("checkpoint.ldpmck"), None);
    }

    #[test]
    fn fields_round_trip_and_damage_is_refused() {
        let mut w = Writer::new();
        w.u32(7);
        w.f64(-0.0);
        w.f64s(&[1.5, f64::NAN]);
        w.str("level 2");
        let bytes = w.file_bytes();
        let payload = payload_of(bytes.clone()).unwrap();
        let mut r = Reader::new(&payload);
        assert_eq!(r.u32("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap().to_bits(), (-0.0f64).to_bits());
        let v = r.f64s("c").unwrap();
        assert_eq!(v[0], 1.5);
        assert!(v[1].is_nan());
        assert_eq!(r.str("d").unwrap(), "level 2");
        r.finish("all").unwrap();
        assert_eq!(
            r.u8("past the end"),
            Err(CheckpointError::Short("past the end"))
        );
        // A flipped payload byte, a truncation, another version, another magic.
        let mut flipped = bytes.clone();
        *flipped.last_mut().unwrap() ^= 1;
        assert!(matches!(
            payload_of(flipped),
            Err(CheckpointError::Checksum { .. })
        ));
        let n = bytes.len() as u64;
        assert_eq!(
            payload_of(bytes[..bytes.len() - 3].to_vec()),
            Err(CheckpointError::Length {
                found: n - 3,
                expected: n
            })
        );
        let mut v1 = bytes.clone();
        v1[8] = 1;
        assert_eq!(
            payload_of(v1),
            Err(CheckpointError::Version {
                found: 1,
                expected: VERSION
            })
        );
        assert_eq!(
            payload_of(b"LDPMCKPX".to_vec()),
            Err(CheckpointError::Magic)
        );
    }
}
