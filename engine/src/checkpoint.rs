//! Checkpoints: the whole state of a run in one versioned binary file, from which
//! `ldpm run SCENE --restart FILE` continues bit for bit as if the run had never stopped.
//!
//! # File format (version 4)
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
//! checkpoint) is written either inline (tag [`INLINE`], then three lists: history,
//! tractions, every tet's ε_V) or, in a distributed run, in the ranks' **pieces** (tag
//! [`IN_PIECES`], then the lengths of the whole domain's history and facets, u64 each): each
//! rank writes the state of the chunks it owns, with the ε_V of the tets their facets read, to
//! its own file, `checkpoint.pieces/step-S.rank-R-of-N.SUM.ldpmck` beside the main file
//! ([`piece_name`]: SUM the checksum of its payload), and no
//! rank gathers the facet state of another. So, under owner-computes, is a part's kinematic
//! state ([`save_state`]: tag [`IN_PIECES`] and the number of DOFs (u64) in the main file; u,
//! v, a, du, f_int, f_ext and the reactions of the DOFs each rank advances in the pieces: its
//! owned DOFs and the tail of its last DOF chunk, which the next rank writes too). A piece has the header
//! above; its payload is the rank (u32), the number of ranks (u32), the macro step (u64), then
//! the values of each record saved with tag [`IN_PIECES`], in the order of the main file (for
//! a domain's facet state its chunks' history and tractions values, chunk after chunk, and the
//! ε_V of the tets their facets read, ascending: three lists of f64; for a kinematic state the
//! seven lists of the DOFs it advances), then its **table of
//! contents**: the number of records (u32), per record what it holds ([`Extent`]: tag u8 0,
//! the count (u64) and indices (u64 each, domain chunk order) of its chunks; or tag u8 1, its
//! first DOF and its number of DOFs, u64 each) and the offset of its values in the payload
//! (u64), and last the table's length in bytes (u64).
//!
//! A restart opens every piece the main file lists by its header and table of contents alone
//! ([`PieceSet::open`]: a few bytes per chunk, checked against the list's rank, ranks, step and
//! checksum), checks that the pieces cover every chunk exactly once and every DOF, and reads
//! the values of a piece only when one of its records holds a chunk the domain being restored
//! stores or a DOF it needs — then all of the piece, once, checked against its checksum. So a
//! rank of a distributed run, restored after its domains are partitioned, reads the pieces of
//! its own share (on the rank count and partition the checkpoint was written with, its own
//! piece alone), and one process reads them all. It refuses a piece that is missing, damaged
//! or of another checkpoint. A restarted run that stops at once (`--stop-after` its step) on
//! one process writes the whole state into one file again.
//!
//! A file is written to a temporary name in the same folder and renamed, so a run killed while
//! writing leaves the previous checkpoint intact. The pieces are written before the main file
//! (which names them by step) and the pieces of earlier steps removed after it, so that is
//! true of a distributed checkpoint too. A file whose magic, version, length or checksum is
//! wrong is refused ([`CheckpointError`]) before the run takes a step or touches an output
//! (the main file before anything is restored, a piece when it is read).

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
/// list of pieces (module docs). Version 4 (2026-12-25): a piece ends with its table of
/// contents, so a restart reads only the pieces that hold what a rank keeps.
pub const VERSION: u32 = 4;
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
    /// writes the facet state of the rank's chunks to a record of it, and [`save_state`]
    /// (owner-computes) the kinematic state of the DOFs it advances (module docs, "Pieces").
    pub piece: Option<Box<PieceWriter>>,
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
    /// The pieces of a distributed checkpoint ([`restore_domain`] and [`restore_state`] read
    /// the records of a state written in pieces from them).
    pieces: Option<&'a PieceSet>,
}

impl<'a> Reader<'a> {
    /// A reader of `payload` from its start.
    pub fn new(payload: &'a [u8]) -> Self {
        Reader {
            buf: payload,
            pos: 0,
            pieces: None,
        }
    }
    /// This reader with the pieces of its checkpoint.
    pub fn with_pieces(mut self, pieces: &'a PieceSet) -> Self {
        self.pieces = Some(pieces);
        self
    }
    /// Fail unless every piece holds exactly the records restored.
    pub fn finish_pieces(&self) -> Result<(), CheckpointError> {
        self.pieces.map_or(Ok(()), PieceSet::finish)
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

/// What one record of a piece holds (its entry in the piece's table of contents).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Extent {
    /// A domain's facet state: these chunks (domain chunk order), their history then their
    /// tractions (chunk after chunk), and the ε_V of the tets their facets read (ascending):
    /// three lists of f64.
    Chunks(Vec<u64>),
    /// A part's kinematic state: the DOFs `start..start + len`, seven lists of `len` f64 (u,
    /// v, a, du, f_int, f_ext, reactions).
    Dofs {
        /// The first DOF.
        start: u64,
        /// How many.
        len: u64,
    },
}

/// Tag of [`Extent::Chunks`] in a table of contents.
const EXTENT_CHUNKS: u8 = 0;
/// Tag of [`Extent::Dofs`] in a table of contents.
const EXTENT_DOFS: u8 = 1;

/// A rank's piece of a distributed checkpoint while it is written (module docs, "Pieces"):
/// the header, then the values of each record, then the table of contents (each record's
/// [`Extent`] and the offset of its values).
#[derive(Clone, Debug)]
pub struct PieceWriter {
    /// The payload so far: the header, then the records' values.
    values: Writer,
    /// Per record: what it holds and the offset of its values in the payload.
    toc: Vec<(Extent, u64)>,
}

impl PieceWriter {
    /// The piece of rank `rank` of `ranks` at the end of macro step `step`.
    pub fn new(rank: usize, ranks: usize, step: u64) -> Self {
        let mut values = Writer::new();
        values.u32(rank as u32);
        values.u32(ranks as u32);
        values.u64(step);
        PieceWriter {
            values,
            toc: Vec::new(),
        }
    }
    /// Start a record holding `extent`: its values go to the writer returned.
    pub fn record(&mut self, extent: Extent) -> &mut Writer {
        self.toc.push((extent, self.values.buf.len() as u64));
        &mut self.values
    }
    /// The piece's payload: header, values, table of contents, and the table's length in
    /// bytes (u64) last, so a reader finds the table from the end of the file.
    pub fn finish(self) -> Writer {
        let mut toc = Writer::new();
        toc.u32(self.toc.len() as u32);
        for (extent, at) in &self.toc {
            match extent {
                Extent::Chunks(chunks) => {
                    toc.u8(EXTENT_CHUNKS);
                    toc.u64(chunks.len() as u64);
                    for &c in chunks {
                        toc.u64(c);
                    }
                }
                Extent::Dofs { start, len } => {
                    toc.u8(EXTENT_DOFS);
                    toc.u64(*start);
                    toc.u64(*len);
                }
            }
            toc.u64(*at);
        }
        let mut w = self.values;
        w.buf.extend_from_slice(&toc.buf);
        w.u64(toc.buf.len() as u64);
        w
    }
}

/// Bytes of a piece's header in its payload: rank (u32), ranks (u32), step (u64).
const PIECE_HEAD_BYTES: u64 = 16;

/// One piece as its table of contents describes it, before (or without) reading its values.
#[derive(Clone, Debug)]
struct PieceToc {
    /// Its records: what each holds and where its values are in the payload (`start..end`).
    records: Vec<(Extent, std::ops::Range<usize>)>,
}

/// What a restart read of a checkpoint's pieces ([`PieceSet::reads`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PieceReads {
    /// The pieces the checkpoint lists (0: a checkpoint of one process).
    pub listed: usize,
    /// How many of them were read (their values, not only their tables of contents).
    pub read: usize,
    /// Their payload bytes.
    pub bytes: u64,
}

/// The pieces a checkpoint lists, opened for a restart: every piece's table of contents is
/// read (a few bytes per chunk) when the set is opened, and a piece's values only when a
/// record of it holds what the domain or state being restored keeps ([`restore_domain`],
/// [`restore_state`]), so a rank of a distributed run reads the pieces that hold its chunks
/// and DOFs, each once, and one process reads them all.
#[derive(Debug)]
pub struct PieceSet {
    /// The folder the names are relative to (the checkpoint's).
    dir: std::path::PathBuf,
    /// Per piece (rank order): its name, as the checkpoint lists it, and its checksum.
    listed: Vec<(String, u64)>,
    /// Per piece: its table of contents.
    tocs: Vec<PieceToc>,
    /// Per piece: its payload, once read.
    loaded: Vec<std::cell::OnceCell<Vec<u8>>>,
    /// The next record to restore (the records of every piece follow the main file's order).
    next: std::cell::Cell<usize>,
}

impl PieceSet {
    /// Open the pieces `listed` (name relative to `dir`, checksum) of the checkpoint of macro
    /// step `step`: read each one's header and table of contents, and check them against its
    /// place in the list (rank, number of ranks, step, checksum).
    pub fn open(
        dir: &Path,
        listed: &[(String, u64)],
        step: u64,
    ) -> Result<PieceSet, CheckpointError> {
        let mut tocs = Vec::with_capacity(listed.len());
        for (rank, (name, sum)) in listed.iter().enumerate() {
            let piece = |why: String| CheckpointError::Piece {
                name: name.clone(),
                why,
            };
            let toc =
                read_toc(&dir.join(name), (rank, listed.len(), step), *sum).map_err(
                    |e| match e {
                        CheckpointError::Piece { why, .. } => piece(why),
                        e => piece(e.to_string()),
                    },
                )?;
            tocs.push(toc);
        }
        Ok(PieceSet {
            dir: dir.to_path_buf(),
            listed: listed.to_vec(),
            loaded: (0..tocs.len())
                .map(|_| std::cell::OnceCell::new())
                .collect(),
            tocs,
            next: std::cell::Cell::new(0),
        })
    }

    /// How many pieces there are, and how many of them were read so far.
    pub fn reads(&self) -> PieceReads {
        let read: Vec<u64> = self
            .loaded
            .iter()
            .filter_map(|l| l.get().map(|p| p.len() as u64))
            .collect();
        PieceReads {
            listed: self.listed.len(),
            read: read.len(),
            bytes: read.iter().sum(),
        }
    }

    /// The record restored next: its index, and each piece's extent of it.
    fn next_record(&self) -> Result<(usize, Vec<&Extent>), CheckpointError> {
        let k = self.next.get();
        self.next.set(k + 1);
        let mut extents = Vec::with_capacity(self.tocs.len());
        for (rank, t) in self.tocs.iter().enumerate() {
            match t.records.get(k) {
                Some((e, _)) => extents.push(e),
                None => {
                    return Err(self.piece_error(
                        rank,
                        format!("it holds {} records, the checkpoint more", t.records.len()),
                    ))
                }
            }
        }
        Ok((k, extents))
    }

    /// A reader of the values of record `k` of piece `rank`, its payload read (once) and
    /// checked against its checksum.
    fn values(&self, rank: usize, k: usize) -> Result<Reader<'_>, CheckpointError> {
        let payload = self.load(rank)?;
        let at = self.tocs[rank].records[k].1.clone();
        Ok(Reader::new(&payload[at]))
    }

    /// The payload of piece `rank`, read (once) and checked against its checksum and the
    /// table of contents read when the set was opened.
    fn load(&self, rank: usize) -> Result<&[u8], CheckpointError> {
        let cell = &self.loaded[rank];
        let payload = match cell.get() {
            Some(p) => p,
            None => {
                let (name, sum) = &self.listed[rank];
                let p = read_file(&self.dir.join(name))
                    .map_err(|e| self.piece_error(rank, e.to_string()))?;
                let found = fnv1a(&p);
                if found != *sum {
                    return Err(self.piece_error(rank, other_checkpoint(found, *sum)));
                }
                // The table read first must be this payload's.
                let toc = parse_toc(&p).map_err(|e| self.piece_error(rank, e.to_string()))?;
                if toc.records != self.tocs[rank].records {
                    return Err(self.piece_error(
                        rank,
                        "its table of contents changed while it was read".into(),
                    ));
                }
                let _ = cell.set(p);
                cell.get().expect("just set")
            }
        };
        Ok(payload)
    }

    /// Fail unless every piece holds exactly the records restored.
    fn finish(&self) -> Result<(), CheckpointError> {
        let n = self.next.get();
        for (rank, t) in self.tocs.iter().enumerate() {
            if t.records.len() != n {
                return Err(self.blame(self.piece_error(
                    rank,
                    format!("it holds {} records, the checkpoint {n}", t.records.len()),
                )));
            }
        }
        Ok(())
    }

    /// `e`, a refusal found in the pieces' headers or tables of contents (read before their
    /// checksums are checked) — or, when a piece fails its checksum, that: a damaged table
    /// says it is damaged, not that the checkpoint does not fit. Reads every piece not yet
    /// read (on the way to a refusal only).
    fn blame(&self, e: CheckpointError) -> CheckpointError {
        for rank in 0..self.listed.len() {
            if let Err(damaged) = self.load(rank) {
                return damaged;
            }
        }
        e
    }

    fn piece_error(&self, rank: usize, why: String) -> CheckpointError {
        CheckpointError::Piece {
            name: self.listed[rank].0.clone(),
            why,
        }
    }
}

/// Why a piece whose checksum is `found` is not the one a checkpoint lists with `listed`.
fn other_checkpoint(found: u64, listed: u64) -> String {
    format!(
        "its contents' checksum is {found:016x}, the checkpoint lists {listed:016x}: a piece of another checkpoint"
    )
}

/// Read a piece file's header and table of contents only, and check the header against the
/// piece's place (rank, ranks, step) and its checksum against `sum`.
fn read_toc(
    path: &Path,
    place: (usize, usize, u64),
    sum: u64,
) -> Result<PieceToc, CheckpointError> {
    use std::io::{Read, Seek, SeekFrom};
    let io = |e: std::io::Error| CheckpointError::Io(format!("cannot read: {e}"));
    let mut f = std::fs::File::open(path).map_err(io)?;
    let file_len = f.metadata().map_err(io)?.len();
    let mut head = [0u8; HEADER_BYTES + PIECE_HEAD_BYTES as usize];
    if file_len < head.len() as u64 {
        // Too short for a header: the whole file's checks say why.
        return Err(payload_of(std::fs::read(path).map_err(io)?)
            .err()
            .unwrap_or(CheckpointError::Short("a piece's header")));
    }
    f.read_exact(&mut head).map_err(io)?;
    if head[..8] != MAGIC {
        return Err(CheckpointError::Magic);
    }
    let word = |a: usize, b: usize| {
        let mut x = [0u8; 8];
        x[..b - a].copy_from_slice(&head[a..b]);
        u64::from_le_bytes(x)
    };
    let version = word(8, 12) as u32;
    if version != VERSION {
        return Err(CheckpointError::Version {
            found: version,
            expected: VERSION,
        });
    }
    let len = word(12, 20);
    if len.saturating_add(HEADER_BYTES as u64) != file_len {
        return Err(CheckpointError::Length {
            found: file_len,
            expected: len.saturating_add(HEADER_BYTES as u64),
        });
    }
    let stored = word(20, 28);
    if stored != sum {
        return Err(CheckpointError::Piece {
            name: String::new(),
            why: other_checkpoint(stored, sum),
        });
    }
    let h = HEADER_BYTES;
    let found = (
        word(h, h + 4) as usize,
        word(h + 4, h + 8) as usize,
        word(h + 8, h + 16),
    );
    if found != place {
        return Err(CheckpointError::Piece {
            name: String::new(),
            why: format!(
                "it is rank {} of {} at step {}, listed as rank {} of {} at step {}",
                found.0, found.1, found.2, place.0, place.1, place.2
            ),
        });
    }
    // The table's length is the payload's last 8 bytes, the table before it.
    if len < PIECE_HEAD_BYTES + 8 {
        return Err(CheckpointError::Short("a piece's table of contents"));
    }
    f.seek(SeekFrom::End(-8)).map_err(io)?;
    let mut n = [0u8; 8];
    f.read_exact(&mut n).map_err(io)?;
    let toc_len = u64::from_le_bytes(n);
    if toc_len > len - PIECE_HEAD_BYTES - 8 {
        return Err(CheckpointError::Short("a piece's table of contents"));
    }
    let mut tail = vec![0u8; toc_len as usize + 8];
    f.seek(SeekFrom::End(-(toc_len as i64) - 8)).map_err(io)?;
    f.read_exact(&mut tail).map_err(io)?;
    parse_toc_tail(&tail, len)
}

/// The table of contents of a piece's whole `payload`.
fn parse_toc(payload: &[u8]) -> Result<PieceToc, CheckpointError> {
    let short = CheckpointError::Short("a piece's table of contents");
    let len = payload.len() as u64;
    if len < PIECE_HEAD_BYTES + 8 {
        return Err(short);
    }
    let n = u64::from_le_bytes(payload[payload.len() - 8..].try_into().expect("8 bytes"));
    let toc_len = usize::try_from(n)
        .ok()
        .filter(|&t| t as u64 <= len - PIECE_HEAD_BYTES - 8)
        .ok_or(short)?;
    parse_toc_tail(&payload[payload.len() - 8 - toc_len..], len)
}

/// The table of contents from the last bytes of a piece's payload of `len` bytes: the table
/// and its length.
fn parse_toc_tail(tail: &[u8], len: u64) -> Result<PieceToc, CheckpointError> {
    let what = "a piece's table of contents";
    let mut r = Reader::new(&tail[..tail.len() - 8]);
    let n = r.u32(what)? as usize;
    let values_end = len - tail.len() as u64;
    let mut entries: Vec<(Extent, u64)> = Vec::with_capacity(n.min(1 << 16));
    for _ in 0..n {
        let extent = match r.u8(what)? {
            EXTENT_CHUNKS => {
                let k = r.u64(what)?;
                if k > r.remaining() as u64 / 8 {
                    return Err(CheckpointError::Short(what));
                }
                Extent::Chunks((0..k).map(|_| r.u64(what)).collect::<Result<_, _>>()?)
            }
            EXTENT_DOFS => Extent::Dofs {
                start: r.u64(what)?,
                len: r.u64(what)?,
            },
            _ => return Err(CheckpointError::Short(what)),
        };
        entries.push((extent, r.u64(what)?));
    }
    r.finish(what)?;
    // Each record's values run to the next record's (the last to the table).
    let mut records = Vec::with_capacity(entries.len());
    for (k, (e, at)) in entries.iter().enumerate() {
        let end = entries.get(k + 1).map_or(values_end, |n| n.1);
        if *at < PIECE_HEAD_BYTES || end < *at || end > values_end {
            return Err(CheckpointError::Short(what));
        }
        records.push((e.clone(), *at as usize..end as usize));
    }
    Ok(PieceToc { records })
}

/// Save the kinematic state of a part: u, v, a, du, f_int, f_ext, reactions, the ledger and
/// the step. With `advanced` (a distributed owner-computes run writing pieces: the DOFs this
/// rank advances, [`crate::dist::Advance::advanced_dofs`]), u, v, a, du, f_int, f_ext and the
/// reactions go to a record of the rank's piece ([`Extent::Dofs`]), those DOFs only (no rank
/// gathers another's: f_ext too is current only where a rank advances, at the DOFs of
/// friction contacts), and the main file says how many DOFs there are.
pub fn save_state(w: &mut Writer, s: &State, advanced: Option<std::ops::Range<usize>>) {
    match (advanced, w.piece.is_some()) {
        (Some(dofs), true) => {
            w.u8(IN_PIECES);
            w.u64(s.u.len() as u64);
            let piece = w.piece.as_mut().expect("checked");
            let values = piece.record(Extent::Dofs {
                start: dofs.start as u64,
                len: dofs.len() as u64,
            });
            for v in s.per_dof() {
                values.f64s(&v[dofs.clone()]);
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

/// Restore what [`save_state`] wrote into `s` (of the same size). A state in pieces
/// ([`Reader::with_pieces`]) must cover every DOF (at least once); only the values of the DOFs
/// `needed` are read (the pieces that hold none of them are not), the others are left as they
/// are.
pub fn restore_state(
    r: &mut Reader<'_>,
    s: &mut State,
    needed: std::ops::Range<usize>,
) -> Result<(), CheckpointError> {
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
            state_from_pieces(r.pieces, s, needed)?;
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
/// the displacement of the last force evaluation). In a distributed run without a piece to
/// write, each tet's ε_V is gathered from a rank that computes it
/// ([`Domain::volumetric_strain_state`], a collective every rank joins: a rank computes only
/// the tets its chunks read) and so is the facet state of every chunk from its owner
/// ([`Domain::facet_state`]), so the bytes are those of one process.
///
/// With a piece to write ([`Writer::piece`], a distributed run's rank), the facet state goes
/// to a record of it instead ([`Extent::Chunks`]), the chunks this rank owns only
/// ([`Domain::owned_facet_state`]), with the ε_V of the tets their facets read (ascending; a
/// tet that facets of two ranks' chunks read is in both pieces, with the same bits): no rank
/// gathers another's facets or tets (module docs, "Pieces").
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
        let eps: Vec<f64> = d
            .tets_of_chunks(&chunks)
            .iter()
            .map(|&t| d.eps_v[t as usize])
            .collect();
        let values = piece.record(Extent::Chunks(chunks.iter().map(|&c| c as u64).collect()));
        values.f64s(&history);
        values.f64s(&sigma);
        values.f64s(&eps);
    } else {
        let (history, sigma) = d.facet_state();
        w.u8(INLINE);
        w.f64s(&history);
        w.f64s(&sigma);
        w.f64s(&d.volumetric_strain_state());
    }
}

/// Restore what [`save_domain`] wrote into `d` (built from the same model and plan). A facet
/// state in pieces ([`Reader::with_pieces`]) is read from the pieces that hold a chunk `d`
/// stores ([`Domain::stored_places`]), straight into its stored arrays.
pub fn restore_domain(r: &mut Reader<'_>, d: &mut Domain) -> Result<(), CheckpointError> {
    let (nh, nf) = d.facet_state_len();
    match r.u8("the facet state")? {
        INLINE => {
            // The whole domain's values (a rank that keeps only its chunks' facets keeps
            // theirs).
            let mut history = vec![0.0; nh];
            let mut sigma = vec![0.0; 3 * nf];
            r.f64s_into("facet history", &mut history)?;
            r.f64s_into("facet tractions", &mut sigma)?;
            d.set_facet_state(&history, &sigma);
            r.f64s_into("tet volumetric strains", &mut d.eps_v)?;
        }
        IN_PIECES => {
            let (h, f) = (r.u64("the facet state")?, r.u64("the facet state")?);
            if (h, f) != (nh as u64, nf as u64) {
                return Err(CheckpointError::Mismatch(format!(
                    "facet state: {h} history values and {f} facets saved, {nh} and {nf} here"
                )));
            }
            let places = d.stored_places();
            let (history_spans, sigma_spans) = (d.chunk_history_spans(), d.chunk_sigma_spans());
            let mut eps = Vec::new();
            {
                let (history, sigma) = (&mut d.history, d.sigma.as_flattened_mut());
                from_pieces(
                    r.pieces,
                    &history_spans,
                    &sigma_spans,
                    &mut |c, h, s| {
                        if let Some((f, hs)) = &places[c] {
                            history[hs.clone()].copy_from_slice(h);
                            sigma[3 * f.start..3 * f.end].copy_from_slice(s);
                        }
                    },
                    &|c| places[c].is_some(),
                    &mut |rank, chunks, e| eps.push((rank, chunks.to_vec(), e)),
                )?;
            }
            // ε_V of the tets each piece read holds (those its chunks' facets read).
            for (rank, chunks, e) in eps {
                let tets = d.tets_of_chunks(&chunks);
                if tets.len() != e.len() {
                    return Err(CheckpointError::Mismatch(format!(
                        "the piece of rank {rank} holds {} volumetric strains for chunks whose facets read {} tets",
                        e.len(),
                        tets.len()
                    )));
                }
                for (&t, v) in tets.iter().zip(e) {
                    d.eps_v[t as usize] = v;
                }
            }
        }
        tag => {
            return Err(CheckpointError::Mismatch(format!(
                "facet state: tag {tag}, neither {INLINE} (inline) nor {IN_PIECES} (in pieces)"
            )))
        }
    }
    Ok(())
}

/// The next record of the pieces (a `what`: "facet state", "kinematic state"): the set, the
/// record's index and each piece's extent of it; refused when there are no pieces, or when a
/// piece's table lacks the record (blamed on a damaged piece first: [`PieceSet::blame`]).
fn next_record_of<'s>(
    pieces: Option<&'s PieceSet>,
    what: &str,
) -> Result<(&'s PieceSet, usize, Vec<&'s Extent>), CheckpointError> {
    let none = || {
        CheckpointError::Mismatch(format!(
            "the {what} is in the ranks' pieces, and the checkpoint lists none"
        ))
    };
    let set = pieces.filter(|s| !s.listed.is_empty()).ok_or_else(none)?;
    let (k, extents) = set.next_record().map_err(|e| set.blame(e))?;
    Ok((set, k, extents))
}

/// Where [`from_pieces`] puts a chunk's values: `(chunk, its history, its tractions)`.
type PutChunk<'a> = dyn FnMut(usize, &[f64], &[f64]) + 'a;
/// Where [`from_pieces`] puts a piece's tet strains: `(its rank, its chunks, their tets' ε_V)`.
type PutTets<'a> = dyn FnMut(usize, &[usize], Vec<f64>) + 'a;

/// One domain's facet state from the next record of the pieces: every chunk must be in
/// exactly one piece's record. The record of each piece that holds a chunk `wanted` is read
/// and must hold exactly its chunks' values (chunk `c` has `history_spans[c].len()` history
/// values and `sigma_spans[c].len()` tractions), then the volumetric strains of the tets
/// they read; `put(c, history, tractions)` gets each of its chunks' values, and
/// `put_tets(the piece's rank, its chunks, their tets' ε_V)` the record's strains.
fn from_pieces(
    pieces: Option<&PieceSet>,
    history_spans: &[std::ops::Range<usize>],
    sigma_spans: &[std::ops::Range<usize>],
    put: &mut PutChunk<'_>,
    wanted: &dyn Fn(usize) -> bool,
    put_tets: &mut PutTets<'_>,
) -> Result<(), CheckpointError> {
    let (set, k, extents) = next_record_of(pieces, "facet state")?;
    let bad = |m: String| Err(set.blame(CheckpointError::Mismatch(m)));
    let n = history_spans.len();
    let mut seen = vec![false; n];
    let mut chunks_of = Vec::with_capacity(extents.len());
    for (rank, e) in extents.iter().enumerate() {
        let Extent::Chunks(chunks) = e else {
            return bad(format!(
                "the piece of rank {rank} holds a kinematic state where the checkpoint has a facet state"
            ));
        };
        let mut mine = Vec::with_capacity(chunks.len());
        for &c in chunks {
            let Some(c) = usize::try_from(c).ok().filter(|&c| c < n) else {
                return bad(format!(
                    "the piece of rank {rank} holds chunk {c}; the domain has {n} chunks"
                ));
            };
            if std::mem::replace(&mut seen[c], true) {
                return bad(format!("chunk {c} of a domain is in two pieces"));
            }
            mine.push(c);
        }
        chunks_of.push(mine);
    }
    if let Some(c) = seen.iter().position(|&s| !s) {
        return bad(format!("chunk {c} of a domain is in no piece"));
    }
    for (rank, chunks) in chunks_of.iter().enumerate() {
        if !chunks.iter().any(|&c| wanted(c)) {
            continue;
        }
        let mut v = set.values(rank, k)?;
        let h = v.f64s("a piece's facet history")?;
        let s = v.f64s("a piece's facet tractions")?;
        let e = v.f64s("a piece's tet volumetric strains")?;
        v.finish("a piece's facet state")?;
        let nh: usize = chunks.iter().map(|&c| history_spans[c].len()).sum();
        let ns: usize = chunks.iter().map(|&c| sigma_spans[c].len()).sum();
        if (h.len(), s.len()) != (nh, ns) {
            return bad(format!(
                "the piece of rank {rank} holds {} history values and {} tractions for chunks with {nh} and {ns}",
                h.len(),
                s.len()
            ));
        }
        let (mut at_h, mut at_s) = (0, 0);
        for &c in chunks {
            let (lh, ls) = (history_spans[c].len(), sigma_spans[c].len());
            put(c, &h[at_h..at_h + lh], &s[at_s..at_s + ls]);
            at_h += lh;
            at_s += ls;
        }
        put_tets(rank, chunks, e);
    }
    Ok(())
}

/// One part's u, v, a, du, f_int, f_ext and reactions from the next record of the pieces
/// (each its DOFs `start..start + len` and seven lists): every DOF in at least one piece (the
/// DOFs two ranks advance are in both, with the same values). The DOFs `needed` are read from
/// as few pieces as cover them (each step the piece that holds the first DOF not yet read and
/// reaches furthest), and only they are set.
fn state_from_pieces(
    pieces: Option<&PieceSet>,
    s: &mut State,
    needed: std::ops::Range<usize>,
) -> Result<(), CheckpointError> {
    let (set, k, extents) = next_record_of(pieces, "kinematic state")?;
    let bad = |m: String| Err(set.blame(CheckpointError::Mismatch(m)));
    let n = s.u.len();
    let mut seen = vec![false; n];
    let mut spans = Vec::with_capacity(extents.len());
    for (rank, e) in extents.iter().enumerate() {
        let &&Extent::Dofs { start, len } = e else {
            return bad(format!(
                "the piece of rank {rank} holds a facet state where the checkpoint has a kinematic state"
            ));
        };
        let span = usize::try_from(start)
            .ok()
            .zip(usize::try_from(len).ok())
            .and_then(|(b, l)| Some(b..b.checked_add(l)?))
            .filter(|r| r.end <= n);
        let Some(span) = span else {
            return bad(format!(
                "the piece of rank {rank} holds {len} values of the kinematic state from DOF {start}; the part has {n} DOFs"
            ));
        };
        seen[span.clone()].fill(true);
        spans.push(span);
    }
    if let Some(k) = seen.iter().position(|&x| !x) {
        return bad(format!("DOF {k} of a part is in no piece"));
    }
    let mut next = needed.start;
    while next < needed.end {
        let (rank, span) = spans
            .iter()
            .enumerate()
            .filter(|(_, r)| r.contains(&next))
            .max_by_key(|(rank, r)| (r.end, std::cmp::Reverse(*rank)))
            .map(|(rank, r)| (rank, r.clone()))
            .expect("every DOF is in a piece");
        let (a, b) = (next, span.end.min(needed.end));
        let mut v = set.values(rank, k)?;
        for (arr, what) in s.per_dof_mut().into_iter().zip(State::PER_DOF_NAMES) {
            let x = v.f64s(what)?;
            if x.len() != span.len() {
                return bad(format!(
                    "the piece of rank {rank} holds {} values of {what} for {} DOFs",
                    x.len(),
                    span.len()
                ));
            }
            arr[a..b].copy_from_slice(&x[a - span.start..b - span.start]);
        }
        v.finish("a piece's kinematic state")?;
        next = b;
    }
    Ok(())
}

/// Save one part: [`save_domain`] then [`save_state`] (the DOFs the rank advances in its piece
/// when the domain runs owner-computes and `w` has a piece: its owned DOFs and the tail of its
/// last DOF chunk, [`crate::dist::Advance::advanced`], which the next rank owns and writes
/// too, with the same bits).
pub fn save_part(w: &mut Writer, d: &Domain, s: &State) {
    save_domain(w, d);
    let advanced = d.owner_computes().map(|(_, a)| a.advanced_dofs(d.ndof));
    save_state(w, s, advanced);
}

/// Restore one part written by [`save_part`]. From pieces, a domain that stores only some
/// chunks (a rank of a distributed run) reads the pieces that hold them, and under
/// owner-computes the state of the DOFs it advances only (the others are its halo, which the
/// next force evaluation brings, or another rank's).
pub fn restore_part(
    r: &mut Reader<'_>,
    d: &mut Domain,
    s: &mut State,
) -> Result<(), CheckpointError> {
    restore_domain(r, d)?;
    let needed = d
        .owner_computes()
        .map_or(0..s.u.len(), |(_, a)| a.advanced_dofs(d.ndof));
    restore_state(r, s, needed)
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

    /// A piece's records: what each holds and its lists of values.
    type Records = Vec<(Extent, Vec<Vec<f64>>)>;

    /// Pieces written to a fresh folder (rank order: each `(chunks or DOFs, values)` record
    /// list), opened as a checkpoint of step 7 lists them.
    fn piece_set(name: &str, pieces: &[Records]) -> PieceSet {
        let dir = std::env::temp_dir().join(format!("ldpm-pieces-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut listed = Vec::new();
        for (rank, records) in pieces.iter().enumerate() {
            let mut p = PieceWriter::new(rank, pieces.len(), 7);
            for (extent, lists) in records {
                let w = p.record(extent.clone());
                for l in lists {
                    w.f64s(l);
                }
            }
            let w = p.finish();
            let name = format!("p{rank}");
            write_file(&dir.join(&name), &w).unwrap();
            listed.push((name, fnv1a(&w.buf)));
        }
        PieceSet::open(&dir, &listed, 7).unwrap()
    }

    /// A domain's facet state from pieces: placed chunk by chunk; only the pieces that hold a
    /// wanted chunk are read; a chunk in two pieces or in none, a chunk past the domain's, a
    /// record of the wrong kind or size, and no pieces at all are refused.
    #[test]
    fn facet_state_from_pieces_covers_every_chunk_once() {
        // Three chunks: history spans of 2, 1, 2 values; tractions 3 values per facet.
        let hs = [0..2, 2..3, 3..5];
        let ss = [0..6, 6..9, 9..15];
        let sig = |c: f64| [c; 3];
        let s2 = [sig(2.0), sig(2.5)].concat();
        let s0 = [sig(0.0), sig(0.5)].concat();
        let s1 = sig(1.0).to_vec();
        // Each record's third list: its tets' ε_V (here one value per chunk, 100 + chunk).
        let chunks = |c: &[u64], h: &[f64], s: &[f64]| {
            let e = c.iter().map(|&c| 100.0 + c as f64).collect();
            vec![(Extent::Chunks(c.to_vec()), vec![h.to_vec(), s.to_vec(), e])]
        };
        type Got = Result<(Vec<f64>, Vec<f64>, usize), CheckpointError>;
        let run = |set: &PieceSet, wanted: &dyn Fn(usize) -> bool| -> Got {
            let (mut h, mut s) = (vec![f64::NAN; 5], vec![f64::NAN; 15]);
            let mut eps = Vec::new();
            from_pieces(
                Some(set),
                &hs,
                &ss,
                &mut |c, hv, sv| {
                    h[hs[c].clone()].copy_from_slice(hv);
                    s[ss[c].clone()].copy_from_slice(sv);
                },
                wanted,
                &mut |_, c, e| eps.push((c.to_vec(), e)),
            )?;
            // Each piece read hands its chunks' strains on.
            for (c, e) in &eps {
                let want: Vec<f64> = c.iter().map(|&c| 100.0 + c as f64).collect();
                assert_eq!(e, &want);
            }
            Ok((h, s, set.reads().read)).inspect(|g| assert_eq!(g.2, eps.len()))
        };
        // Rank 0 holds chunks 2 and 0 (any order), rank 1 chunk 1.
        let a = chunks(
            &[2, 0],
            &[20.0, 21.0, 0.0, 1.0],
            &[s2.clone(), s0.clone()].concat(),
        );
        let b = chunks(&[1], &[10.0], &s1);
        let (h, s, read) = run(&piece_set("ab", &[a.clone(), b.clone()]), &|_| true).unwrap();
        assert_eq!(h, [0.0, 1.0, 10.0, 20.0, 21.0]);
        assert_eq!(s, [s0.clone(), s1.clone(), s2.clone()].concat());
        assert_eq!(read, 2);
        // Chunk 1 alone: rank 1's piece is read, rank 0's is not.
        let (h, _, read) = run(&piece_set("b-only", &[a.clone(), b.clone()]), &|c| c == 1).unwrap();
        assert_eq!(read, 1);
        assert_eq!(h[2], 10.0);
        assert!(h[0].is_nan() && h[4].is_nan());
        // A damaged table (rank 1's chunk 1 turned into chunk 0, its checksum unchanged): the
        // refusal says the piece is damaged, not that chunk 0 is in two pieces.
        let set = piece_set("damaged-toc", &[a.clone(), b.clone()]);
        let p1 = set.dir.join("p1");
        let mut bytes = std::fs::read(&p1).unwrap();
        let at = bytes.len() - 24;
        bytes[at..at + 8].copy_from_slice(&0u64.to_le_bytes());
        std::fs::write(&p1, &bytes).unwrap();
        let set = PieceSet::open(&set.dir, &set.listed, 7).unwrap();
        match run(&set, &|_| true) {
            Err(CheckpointError::Piece { name, why }) => {
                assert_eq!(name, "p1");
                assert!(why.starts_with("corrupted checkpoint: checksum "), "{why}");
            }
            other => panic!("{other:?}"),
        }
        let err = |m: &str| Err(CheckpointError::Mismatch(m.into()));
        let all = |name: &str, p: &[Records]| run(&piece_set(name, p), &|_| true);
        assert_eq!(
            all("a", std::slice::from_ref(&a)),
            err("chunk 1 of a domain is in no piece")
        );
        assert_eq!(
            all("abb", &[a.clone(), b.clone(), b.clone()]),
            err("chunk 1 of a domain is in two pieces")
        );
        assert_eq!(
            all("ac", &[a.clone(), chunks(&[1], &[10.0, 11.0], &s1)]),
            err("the piece of rank 1 holds 2 history values and 3 tractions for chunks with 1 and 3")
        );
        assert_eq!(
            all("ad", &[a.clone(), chunks(&[7], &[], &[])]),
            err("the piece of rank 1 holds chunk 7; the domain has 3 chunks")
        );
        let dofs = vec![(Extent::Dofs { start: 0, len: 0 }, vec![])];
        assert_eq!(
            all("ae", &[a, dofs]),
            err("the piece of rank 1 holds a kinematic state where the checkpoint has a facet state")
        );
        assert_eq!(
            from_pieces(
                None,
                &hs,
                &ss,
                &mut |_, _, _| {},
                &|_| true,
                &mut |_, _, _| {}
            ),
            Err(CheckpointError::Mismatch(
                "the facet state is in the ranks' pieces, and the checkpoint lists none".into()
            ))
        );
    }

    /// A part's kinematic state from pieces: each piece's DOFs placed, only those needed and
    /// only from as few pieces as hold them; a DOF in no piece, and values past the part's
    /// DOFs, are refused.
    #[test]
    fn kinematic_state_from_pieces_covers_every_dof_once() {
        let piece = |start: u64, vals: &[f64]| {
            let lists = (0..7)
                .map(|k| vals.iter().map(|x| x + 10.0 * k as f64).collect())
                .collect();
            vec![(
                Extent::Dofs {
                    start,
                    len: vals.len() as u64,
                },
                lists,
            )]
        };
        let run = |name: &str, p: &[Records], needed: std::ops::Range<usize>| {
            let set = piece_set(&format!("dofs-{name}"), p);
            let mut s = State::zeros(5, 1e-6);
            state_from_pieces(Some(&set), &mut s, needed).map(|()| (s, set.reads().read))
        };
        let (a, b) = (piece(0, &[1.0, 2.0]), piece(2, &[3.0, 4.0, 5.0]));
        let (s, read) = run("ab", &[a.clone(), b.clone()], 0..5).unwrap();
        assert_eq!(s.u, [1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(s.f_ext, [51.0, 52.0, 53.0, 54.0, 55.0]);
        assert_eq!(s.reaction, [61.0, 62.0, 63.0, 64.0, 65.0]);
        assert_eq!(read, 2);
        // DOFs 3 and 4 only: rank 1's piece, and the other DOFs left as they were.
        let (s, read) = run("b-only", &[a.clone(), b.clone()], 3..5).unwrap();
        assert_eq!((s.u, read), (vec![0.0, 0.0, 0.0, 4.0, 5.0], 1));
        let err = |m: &str| Err(CheckpointError::Mismatch(m.into()));
        let got = |r: Result<(State, usize), CheckpointError>| r.map(|(s, _)| s.u);
        assert_eq!(
            got(run("a", std::slice::from_ref(&a), 0..5)),
            err("DOF 2 of a part is in no piece")
        );
        // DOFs in two pieces (those two ranks advance): read from as few as cover them.
        let c = piece(1, &[2.0, 3.0, 4.0, 5.0]);
        let (s, read) = run("ac", &[a.clone(), c.clone()], 0..5).unwrap();
        assert_eq!((s.u, read), (vec![1.0, 2.0, 3.0, 4.0, 5.0], 2));
        let (s, read) = run("ac-tail", &[a.clone(), c], 1..5).unwrap();
        assert_eq!((s.u, read), (vec![0.0, 2.0, 3.0, 4.0, 5.0], 1));
        assert_eq!(
            got(run("ad", &[a, piece(2, &[3.0, 4.0, 5.0, 6.0])], 0..5)),
            err("the piece of rank 1 holds 4 values of the kinematic state from DOF 2; the part has 5 DOFs")
        );
    }

    /// Opening a checkpoint's pieces reads their tables of contents only, and refuses a piece
    /// with another checksum than the list's, in another place than its header's, or cut
    /// short; a piece that changed after it was opened is refused when its values are read.
    #[test]
    fn pieces_are_opened_by_their_tables_of_contents() {
        let dir = std::env::temp_dir().join(format!("ldpm-pieces-open-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut p = PieceWriter::new(0, 1, 3);
        p.record(Extent::Chunks(vec![0])).f64s(&[1.0; 1000]);
        let w = p.finish();
        let sum = fnv1a(&w.buf);
        write_file(&dir.join("p"), &w).unwrap();
        let listed = |s: u64| vec![("p".to_string(), s)];
        let set = PieceSet::open(&dir, &listed(sum), 3).unwrap();
        assert_eq!(
            set.reads(),
            PieceReads {
                listed: 1,
                read: 0,
                bytes: 0
            }
        );
        let why = |r: Result<PieceSet, CheckpointError>| match r {
            Err(CheckpointError::Piece { name, why }) => format!("{name}: {why}"),
            other => panic!("{other:?}"),
        };
        assert_eq!(
            why(PieceSet::open(&dir, &listed(7), 3)),
            format!("p: its contents' checksum is {sum:016x}, the checkpoint lists 0000000000000007: a piece of another checkpoint")
        );
        assert_eq!(
            why(PieceSet::open(&dir, &listed(sum), 4)),
            "p: it is rank 0 of 1 at step 3, listed as rank 0 of 1 at step 4"
        );
        // Read its values: once, all of its payload.
        let (_, mut found) = set.next_record().unwrap();
        assert_eq!(found.pop(), Some(&Extent::Chunks(vec![0])));
        assert_eq!(set.values(0, 0).unwrap().f64s("x").unwrap(), [1.0; 1000]);
        assert_eq!(
            set.reads(),
            PieceReads {
                listed: 1,
                read: 1,
                bytes: w.buf.len() as u64
            }
        );
        assert!(set.finish().is_ok());
        // Changed after it was opened: a damaged value.
        let set = PieceSet::open(&dir, &listed(sum), 3).unwrap();
        let mut bytes = std::fs::read(dir.join("p")).unwrap();
        bytes[HEADER_BYTES + 40] ^= 1;
        std::fs::write(dir.join("p"), &bytes).unwrap();
        let _ = set.next_record().unwrap();
        match set.values(0, 0) {
            Err(CheckpointError::Piece { why, .. }) => {
                assert!(why.starts_with("corrupted checkpoint: checksum "), "{why}")
            }
            other => panic!("{other:?}"),
        }
        // Cut short.
        std::fs::write(dir.join("p"), &bytes[..bytes.len() - 9]).unwrap();
        assert_eq!(
            why(PieceSet::open(&dir, &listed(sum), 3)),
            format!(
                "p: truncated checkpoint: {} bytes, the header announces {}",
                bytes.len() - 9,
                bytes.len()
            )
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
