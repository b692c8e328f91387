//! Checkpoints: the whole state of a run in one versioned binary file, from which
//! `ldpm run SCENE --restart FILE` continues bit for bit as if the run had never stopped.
//!
//! # File format (version 2)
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
//!    integrator's own state (multipliers, interpolation state, accelerator memory...).
//!
//! A file is written to a temporary name in the same folder and renamed, so a run killed while
//! writing leaves the previous checkpoint intact. A file whose magic, version, length or
//! checksum is wrong is refused ([`CheckpointError`]) before anything is restored.

use crate::integrator::{Ledger, State};
use crate::model::Domain;
use std::path::Path;

/// The magic bytes a checkpoint starts with.
pub const MAGIC: [u8; 8] = *b"LDPMCKPT";
/// The format version this build writes and reads. Version 2 (2026-12-25): a domain's state
/// arrays are in its particles' Morton order ([`Domain::local_particle`]), no longer in
/// ascending model id, so a version 1 file would restore the right sizes onto the wrong
/// particles and is refused.
pub const VERSION: u32 = 2;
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
        let mut out = Vec::with_capacity(HEADER_BYTES + self.buf.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(self.buf.len() as u64).to_le_bytes());
        out.extend_from_slice(&fnv1a(&self.buf).to_le_bytes());
        out.extend_from_slice(&self.buf);
        out
    }
}

/// Reads the fields of a payload in the order they were written.
#[derive(Clone, Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader of `payload` from its start.
    pub fn new(payload: &'a [u8]) -> Self {
        Reader {
            buf: payload,
            pos: 0,
        }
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
/// the step.
pub fn save_state(w: &mut Writer, s: &State) {
    for v in [&s.u, &s.v, &s.a, &s.du, &s.f_int, &s.f_ext, &s.reaction] {
        w.f64s(v);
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

/// Restore what [`save_state`] wrote into `s` (of the same size).
pub fn restore_state(r: &mut Reader<'_>, s: &mut State) -> Result<(), CheckpointError> {
    r.f64s_into("displacements", &mut s.u)?;
    r.f64s_into("velocities", &mut s.v)?;
    r.f64s_into("accelerations", &mut s.a)?;
    r.f64s_into("displacement increments", &mut s.du)?;
    r.f64s_into("internal forces", &mut s.f_int)?;
    r.f64s_into("external forces", &mut s.f_ext)?;
    r.f64s_into("reactions", &mut s.reaction)?;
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
/// the displacement of the last force evaluation). In a distributed run the facet state of
/// every chunk is gathered from its owner first ([`Domain::facet_state`], a collective every
/// rank joins), and so is each tet's ε_V from a rank that computes it
/// ([`Domain::volumetric_strain_state`]: a rank computes only the tets its chunks read), so
/// the bytes are those of one process.
pub fn save_domain(w: &mut Writer, d: &Domain) {
    if d.exchange().is_some() {
        let (history, sigma) = d.facet_state();
        w.f64s(&history);
        w.f64s(&sigma);
        w.f64s(&d.volumetric_strain_state());
    } else {
        // A domain without an exchange stores every chunk: its arrays are the whole domain's.
        w.f64s(&d.history);
        w.f64s(d.sigma.as_flattened());
        w.f64s(&d.eps_v);
    }
}

/// Restore what [`save_domain`] wrote into `d` (built from the same model and plan).
pub fn restore_domain(r: &mut Reader<'_>, d: &mut Domain) -> Result<(), CheckpointError> {
    // The whole domain's values (a rank that keeps only its chunks' facets keeps theirs).
    let (nh, nf) = d.facet_state_len();
    let mut history = vec![0.0; nh];
    r.f64s_into("facet history", &mut history)?;
    let mut sigma = vec![0.0; 3 * nf];
    r.f64s_into("facet tractions", &mut sigma)?;
    d.set_facet_state(&history, &sigma);
    r.f64s_into("tet volumetric strains", &mut d.eps_v)?;
    Ok(())
}

/// Save one part: [`save_domain`] then [`save_state`].
pub fn save_part(w: &mut Writer, d: &Domain, s: &State) {
    save_domain(w, d);
    save_state(w, s);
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
                expected: 2
            })
        );
        assert_eq!(
            payload_of(b"LDPMCKPX".to_vec()),
            Err(CheckpointError::Magic)
        );
    }
}
