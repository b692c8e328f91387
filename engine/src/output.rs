//! Output files: the CSV time history, VTU snapshots (VTK XML, inline base64 binary data in
//! single precision: they are for viewing; the history keeps full precision) with
//! a `.pvd` series for ParaView, and the JSON run summary. Every writer flushes what it has written, so a run that stops keeps
//! its files up to the stop.

use glam::DVec3;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A CSV file written row by row and flushed after each row.
pub struct CsvWriter {
    out: BufWriter<File>,
    /// Path of the file.
    pub path: PathBuf,
}

impl CsvWriter {
    /// Create the file and write the header.
    pub fn create(path: &Path, columns: &[String]) -> Result<Self, String> {
        let f =
            File::create(path).map_err(|e| format!("{}: cannot create: {e}", path.display()))?;
        let mut w = CsvWriter {
            out: BufWriter::new(f),
            path: path.to_path_buf(),
        };
        w.line(&columns.join(","))?;
        Ok(w)
    }
    fn line(&mut self, s: &str) -> Result<(), String> {
        writeln!(self.out, "{s}")
            .and_then(|_| self.out.flush())
            .map_err(|e| format!("{}: write failed: {e}", self.path.display()))
    }
    /// Write one row of numbers (shortest round-trip representation).
    /// Formats straight into the buffered file: no allocation.
    pub fn row(&mut self, values: &[f64]) -> Result<(), String> {
        let mut r = Ok(());
        for (k, v) in values.iter().enumerate() {
            let sep = if k > 0 { "," } else { "" };
            r = r.and_then(|_| write!(self.out, "{sep}{v:e}"));
        }
        r.and_then(|_| writeln!(self.out))
            .and_then(|_| self.out.flush())
            .map_err(|e| format!("{}: write failed: {e}", self.path.display()))
    }
}

/// Particle fields of one snapshot.
pub struct ParticleSnapshot<'a> {
    /// Reference positions [m].
    pub x0: &'a [DVec3],
    /// Displacements [m].
    pub u: &'a [DVec3],
    /// Velocities [m/s].
    pub v: &'a [DVec3],
    /// Rotations [rad] (empty without rotational DOFs).
    pub theta: &'a [DVec3],
    /// Radii [m].
    pub radius: &'a [f64],
}

/// Facet fields of one snapshot (model facet order).
pub struct FacetSnapshot<'a> {
    /// Particle pairs.
    pub pairs: &'a [(u32, u32)],
    /// Facet triangles, if the mesh has them (drawn instead of the edge).
    pub triangles: Option<&'a [[DVec3; 3]]>,
    /// Damage [-].
    pub damage: &'a [f64],
    /// Crack opening [m].
    pub crack_opening: &'a [f64],
    /// Tractions [σ_N, σ_M, σ_L] [Pa].
    pub stress: &'a [[f64; 3]],
}

/// Standard base64 (RFC 4648) of `bytes`, appended to `out`.
fn base64(bytes: &[u8], out: &mut String) {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        out.push(T[(n >> 18) as usize & 63] as char);
        out.push(T[(n >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 {
            T[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if c.len() > 2 {
            T[n as usize & 63] as char
        } else {
            '='
        });
    }
}

/// One inline binary DataArray (VTK XML "binary": base64 of a UInt64 byte count, then the
/// little-endian values).
fn binary_array(s: &mut String, ty: &str, name: &str, comps: usize, raw: &[u8]) {
    let _ = writeln!(
        s,
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"binary\">"
    );
    let mut bytes = Vec::with_capacity(8 + raw.len());
    bytes.extend_from_slice(&(raw.len() as u64).to_le_bytes());
    bytes.extend_from_slice(raw);
    base64(&bytes, s);
    s.push_str("\n</DataArray>\n");
}

/// Snapshot fields are for viewing: single precision halves the files.
fn data_array(s: &mut String, name: &str, comps: usize, values: impl Iterator<Item = f64>) {
    let raw: Vec<u8> = values.flat_map(|v| (v as f32).to_le_bytes()).collect();
    binary_array(s, "Float32", name, comps, &raw);
}

fn vec_array(s: &mut String, name: &str, v: &[DVec3]) {
    data_array(s, name, 3, v.iter().flat_map(|a| a.to_array()));
}

fn cells(s: &mut String, n_points: usize, n_cells: usize, per: usize, ty: u8) {
    s.push_str("<Cells>\n");
    let conn: Vec<u8> = (0..n_points as i64).flat_map(i64::to_le_bytes).collect();
    binary_array(s, "Int64", "connectivity", 1, &conn);
    let off: Vec<u8> = (1..=n_cells as i64)
        .flat_map(|k| (k * per as i64).to_le_bytes())
        .collect();
    binary_array(s, "Int64", "offsets", 1, &off);
    binary_array(s, "UInt8", "types", 1, &vec![ty; n_cells]);
    s.push_str("</Cells>\n");
}

const VTU_HEAD: &str = "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n";
const VTU_TAIL: &str = "</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";

/// Write the particles as a VTU point cloud (binary inline data).
pub fn write_particles_vtu(path: &Path, p: &ParticleSnapshot<'_>) -> Result<(), String> {
    let n = p.x0.len();
    let mut s = String::from(VTU_HEAD);
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">");
    s.push_str("<Points>\n");
    vec_array(&mut s, "position", p.x0);
    s.push_str("</Points>\n");
    cells(&mut s, n, n, 1, 1);
    s.push_str("<PointData Vectors=\"displacement\">\n");
    vec_array(&mut s, "displacement", p.u);
    vec_array(&mut s, "velocity", p.v);
    if !p.theta.is_empty() {
        vec_array(&mut s, "rotation", p.theta);
    }
    data_array(&mut s, "radius", 1, p.radius.iter().copied());
    s.push_str("</PointData>\n");
    s.push_str(VTU_TAIL);
    std::fs::write(path, s).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// Write the facets as a VTU: triangles when the mesh has them, else edges between particles.
pub fn write_facets_vtu(path: &Path, x0: &[DVec3], f: &FacetSnapshot<'_>) -> Result<(), String> {
    let nf = f.pairs.len();
    let mut s = String::from(VTU_HEAD);
    let (points, per): (Vec<DVec3>, usize) = match f.triangles {
        Some(t) => (t.iter().flat_map(|tri| tri.iter().copied()).collect(), 3),
        None => (
            f.pairs
                .iter()
                .flat_map(|&(i, j)| [x0[i as usize], x0[j as usize]])
                .collect(),
            2,
        ),
    };
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{nf}\">",
        points.len()
    );
    s.push_str("<Points>\n");
    vec_array(&mut s, "position", &points);
    s.push_str("</Points>\n");
    cells(&mut s, points.len(), nf, per, if per == 3 { 5 } else { 3 });
    s.push_str("<CellData Scalars=\"damage\">\n");
    data_array(&mut s, "damage", 1, f.damage.iter().copied());
    data_array(&mut s, "crack_opening", 1, f.crack_opening.iter().copied());
    data_array(
        &mut s,
        "stress",
        3,
        f.stress.iter().flat_map(|a| a.iter().copied()),
    );
    s.push_str("</CellData>\n");
    s.push_str(VTU_TAIL);
    std::fs::write(path, s).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// A ParaView `.pvd` collection, rewritten after each added snapshot.
pub struct PvdSeries {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl PvdSeries {
    /// A new, empty series at `path`.
    pub fn new(path: &Path) -> Self {
        PvdSeries {
            path: path.to_path_buf(),
            entries: Vec::new(),
        }
    }
    /// Add a snapshot file (relative to the .pvd's folder) at time `t` and rewrite the file.
    pub fn add(&mut self, t: f64, file: &str) -> Result<(), String> {
        self.entries.push((t, file.to_string()));
        let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n");
        for (t, f) in &self.entries {
            let _ = writeln!(s, "<DataSet timestep=\"{t:e}\" part=\"0\" file=\"{f}\"/>");
        }
        s.push_str("</Collection>\n</VTKFile>\n");
        std::fs::write(&self.path, s)
            .map_err(|e| format!("{}: cannot write: {e}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            let mut s = String::new();
            base64(raw.as_bytes(), &mut s);
            assert_eq!(s, enc);
        }
    }
}
