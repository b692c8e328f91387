//! Checkpoints of a run and restarts from them (file format: [`crate::checkpoint`]).
//!
//! A checkpoint holds, besides the stepper's state, what the time loop carries: the step, the
//! health accumulators, the recorder's row count and monitor statistics and the snapshot
//! times. It also holds a hash of every scene section that affects the state; a restart
//! recomputes them from the scene given and refuses, naming the sections, when one differs.
//! The sections hashed: `mesh`, `materials`, `sets`, `boundary`, `initial`, `integrator`,
//! `splitter`, `duration`, `monitors` (the history's columns). Each hash covers the section's
//! text in the scene file without whitespace and comments (when the file can be read) and what
//! the engine built from it (particles and facets, masses, constraints and loads, the parts
//! and their steps, the split plan, the history columns). `title`, `output`
//! (folder, history interval, snapshots, checkpoint interval), `health` and `compare` may
//! change.

use super::health::Health;
use super::recorder::Recorder;
use crate::checkpoint::{
    self, CheckpointError, Fnv, PieceReads, PieceSet, PieceWriter, Reader, Writer,
};
use crate::integrator::Stepper;
use crate::plan::SplitPlan;
use crate::scenario::Scene;
use crate::span::{self, Step};
use std::path::Path;

/// File name of the checkpoint in the output folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.ldpmck";

/// The sections of a scene that affect the state, with their hashes.
pub(crate) type Hashes = Vec<(&'static str, u64)>;

/// What a restart continues from, besides the stepper's state.
pub(crate) struct Resume {
    /// The macro step reached.
    pub step: u64,
    /// History rows written up to it.
    pub rows: u64,
    /// Times of the snapshots written up to it [s].
    pub snapshot_times: Vec<f64>,
    /// What this process read of the checkpoint's pieces: see [`resume`].
    pub pieces: PieceReads,
}

/// The hash of every section of `scene` that affects the state (see the module docs).
pub(crate) fn section_hashes(
    scene: &Scene,
    stepper: &dyn Stepper,
    plan: &SplitPlan,
    columns: &[String],
) -> Hashes {
    let text = std::fs::read_to_string(&scene.path).ok();
    let model = &scene.model;
    let section = |name: &'static str, built: &dyn Fn(&mut Fnv)| {
        let mut h = Fnv::new();
        if let Some(t) = &text {
            match span::find(t, &[Step::Field(name)]) {
                Some(s) => h.write(normalized(&t[s]).as_bytes()),
                None => h.write(b"(default)"),
            }
        }
        built(&mut h);
        (name, h.finish())
    };
    let debug = |h: &mut Fnv, v: &dyn std::fmt::Debug| h.write(format!("{v:?}").as_bytes());
    let vec3s = |h: &mut Fnv, v: &[glam::DVec3]| {
        for x in v {
            h.f64s(&x.to_array());
        }
    };
    vec![
        section("mesh", &|h| {
            h.u64(model.ndof() as u64);
            vec3s(h, &model.x0);
            h.f64s(&model.radius);
            let f = &model.facets;
            for ids in [&f.i, &f.j, &f.tet] {
                for x in ids.iter() {
                    h.write(&x.to_le_bytes());
                }
            }
            h.f64s(&f.area);
            h.f64s(&f.length);
            vec3s(h, &f.centroid);
            vec3s(h, &f.n);
            for t in &model.tets {
                for x in t {
                    h.write(&x.to_le_bytes());
                }
            }
            h.f64s(&model.tet_volume);
        }),
        section("materials", &|h| {
            debug(h, &model.material_names);
            for r in &model.ranges {
                debug(h, &(r.material, r.start, r.end));
            }
            h.f64s(&model.mass);
            vec3s(h, &model.inertia);
        }),
        section("sets", &|_| {}),
        section("boundary", &|h| {
            debug(h, &model.constraints);
            debug(h, &model.loads);
        }),
        section("initial", &|h| debug(h, &model.initial_velocity)),
        section("integrator", &|h| {
            debug(h, &scene.file.integrator.name);
            h.f64s(&[stepper.macro_step()]);
            for p in stepper.parts() {
                debug(
                    h,
                    &(p.name, p.level, p.domain.n_dofs(), p.domain.n_facets()),
                );
                h.f64s(&[p.state.dt]);
            }
        }),
        section("splitter", &|h| {
            debug(h, &scene.file.splitter.as_ref().map(|s| &s.name));
            h.u64(plan.n_levels as u64);
            h.write(&plan.facet_level);
        }),
        section("duration", &|h| h.f64s(&[scene.file.duration.0])),
        section("monitors", &|h| debug(h, &columns)),
    ]
}

/// RON text without whitespace and comments outside strings (a reformatted or commented
/// section hashes the same).
fn normalized(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut k = 0;
    while k < b.len() {
        match b[k] {
            b'"' => {
                // A string, escapes included, as it is.
                out.push(b'"');
                k += 1;
                while k < b.len() && b[k] != b'"' {
                    if b[k] == b'\\' && k + 1 < b.len() {
                        out.push(b[k]);
                        k += 1;
                    }
                    out.push(b[k]);
                    k += 1;
                }
                if k < b.len() {
                    out.push(b'"');
                    k += 1;
                }
            }
            b'/' if b.get(k + 1) == Some(&b'/') => {
                while k < b.len() && b[k] != b'\n' {
                    k += 1;
                }
            }
            b'/' if b.get(k + 1) == Some(&b'*') => {
                // Block comments nest in RON.
                let mut depth = 0usize;
                while k < b.len() {
                    if b[k] == b'/' && b.get(k + 1) == Some(&b'*') {
                        depth += 1;
                        k += 2;
                    } else if b[k] == b'*' && b.get(k + 1) == Some(&b'/') {
                        depth -= 1;
                        k += 2;
                        if depth == 0 {
                            break;
                        }
                    } else {
                        k += 1;
                    }
                }
            }
            c if c.is_ascii_whitespace() => k += 1,
            c => {
                out.push(c);
                k += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Everything a run carries at the end of macro step `step` (see [`crate::checkpoint`]) but the
/// list of pieces ([`list_pieces`]). With `piece` (a distributed run's rank: its header
/// written), the domains' facet state goes to it, which is returned beside the main payload.
pub(crate) fn payload(
    hashes: &Hashes,
    step: u64,
    stepper: &dyn Stepper,
    health: &Health,
    rec: &Recorder,
    snapshot_times: &[f64],
    piece: Option<PieceWriter>,
) -> Result<(Writer, Option<PieceWriter>), CheckpointError> {
    let mut w = Writer::new();
    w.u32(hashes.len() as u32);
    for (name, h) in hashes {
        w.str(name);
        w.u64(*h);
    }
    w.u64(step);
    health.save(&mut w);
    rec.save(&mut w);
    w.f64s(snapshot_times);
    let mut inner = Writer::new();
    inner.piece = piece.map(Box::new);
    stepper.save(&mut inner)?;
    // Room for the block and the list of pieces ([`list_pieces`]): no copy of the block when
    // the list is added.
    w.buf.reserve(8 + inner.buf.len() + 4096);
    w.block(&inner.buf);
    Ok((w, inner.piece.map(|p| *p)))
}

/// End a checkpoint's payload with the list of its pieces: file name (in the checkpoint's
/// folder) and payload checksum of each, rank order (none for a checkpoint of one process).
pub(crate) fn list_pieces(w: &mut Writer, pieces: &[(String, u64)]) {
    w.u32(pieces.len() as u32);
    for (name, sum) in pieces {
        w.str(name);
        w.u64(*sum);
    }
}

/// Remove the pieces in `dir` ([`checkpoint::PIECES_DIR`]) of checkpoints of steps up to
/// `step` that `keep` does not name: those of earlier checkpoints, once the main file of a
/// later one is written. (Pieces of later steps may be another rank's next checkpoint.)
pub(crate) fn remove_old_pieces(dir: &Path, step: u64, keep: &[(String, u64)]) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let old = checkpoint::piece_step(&name).is_some_and(|s| s <= step);
        if old && !keep.iter().any(|(k, _)| k.ends_with(&name)) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Read the checkpoint `path`, check it against the scene's `hashes`, and restore the
/// stepper, health and recorder from it. A distributed checkpoint's pieces are opened (their
/// tables of contents read and checked against the list), and the stepper's restore reads the
/// values of those that hold the chunks and DOFs its domains keep ([`PieceSet`]): on a rank of
/// a distributed run restored after its domains are partitioned, the pieces of its share.
/// `stepper: None` (its state restored already, from this checkpoint): the rest only, and no
/// piece is opened.
pub(crate) fn resume(
    path: &Path,
    hashes: &Hashes,
    stepper: Option<&mut dyn Stepper>,
    health: &mut Health,
    rec: &mut Recorder,
) -> Result<Resume, CheckpointError> {
    let payload = checkpoint::read_file(path)?;
    let mut r = Reader::new(&payload);
    let n = r.u32("the scene hashes")?;
    let mut changed = Vec::new();
    let mut seen = Vec::new();
    for _ in 0..n {
        let name = r.str("the scene hashes")?;
        let h = r.u64("the scene hashes")?;
        match hashes.iter().find(|(s, _)| *s == name) {
            Some((_, mine)) if *mine == h => {}
            _ => changed.push(name.clone()),
        }
        seen.push(name);
    }
    for (name, _) in hashes {
        if !seen.iter().any(|s| s == name) {
            changed.push(name.to_string());
        }
    }
    if !changed.is_empty() {
        return Err(CheckpointError::SceneChanged(changed));
    }
    let step = r.u64("the step")?;
    health.restore(&mut r)?;
    let rows = rec.restore(&mut r)?;
    let snapshot_times = r.f64s("the snapshot times")?;
    let block = r.block("the integrator state")?;
    let n = r.u32("the list of pieces")?;
    let mut listed = Vec::with_capacity(n as usize);
    for _ in 0..n {
        let name = r.str("the list of pieces")?;
        listed.push((name, r.u64("the list of pieces")?));
    }
    r.finish("the checkpoint")?;
    let mut pieces = PieceReads {
        listed: listed.len(),
        ..PieceReads::default()
    };
    if let Some(stepper) = stepper {
        let dir = path.parent().unwrap_or(Path::new("."));
        let set = PieceSet::open(dir, &listed, step)?;
        let mut inner = Reader::new(block).with_pieces(&set);
        stepper.restore(&mut inner)?;
        inner.finish("the integrator state")?;
        inner.finish_pieces()?;
        pieces = set.reads();
    }
    Ok(Resume {
        step,
        rows,
        snapshot_times,
        pieces,
    })
}

#[cfg(test)]
mod tests {
    use super::normalized;

    #[test]
    fn whitespace_and_comments_do_not_count_but_strings_do() {
        let a = normalized("Chain( n: 11, // eleven\n length: 1.0 /* m /* nested */ */ )");
        assert_eq!(a, "Chain(n:11,length:1.0)");
        assert_eq!(normalized("(set: \"a b // c\")"), "(set:\"a b // c\")");
    }
}
