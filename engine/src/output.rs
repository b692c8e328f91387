//! Output files: the CSV time history, VTU snapshots (VTK XML, inline base64 binary data in
//! single precision, zlib-compressed: they are for viewing; the history keeps full precision) with
//! a `.pvd` series for ParaView, and the JSON run summary. Every writer flushes what it has written, so a run that stops keeps
//! its files up to the stop.

use base64::engine::general_purpose::STANDARD as BASE64;
use base64::Engine as _;
use glam::DVec3;
use std::fmt::Write as _;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A CSV file written row by row (with the `csv` crate) and flushed after each row.
pub struct CsvWriter {
    out: csv::Writer<File>,
    /// One formatted field, reused for every field (capacity for the longest `{:e}` of an
    /// f64, so rows allocate nothing).
    field: Vec<u8>,
    /// Path of the file.
    pub path: PathBuf,
}

impl CsvWriter {
    /// Create the file and write the header.
    pub fn create(path: &Path, columns: &[String]) -> Result<Self, String> {
        let f =
            File::create(path).map_err(|e| format!("{}: cannot create: {e}", path.display()))?;
        let mut w = CsvWriter {
            out: csv_writer(f),
            field: Vec::with_capacity(32),
            path: path.to_path_buf(),
        };
        let r = w.out.write_record(columns);
        w.finish_row(r)?;
        Ok(w)
    }
    /// Continue the history `path` of a restarted run: check its header against `columns`,
    /// keep the header and its first `rows` rows (a row written after the checkpoint is
    /// dropped), and append from there.
    pub fn resume(path: &Path, columns: &[String], rows: u64) -> Result<Self, String> {
        let name = path.display();
        let text =
            std::fs::read(path).map_err(|e| format!("{name}: cannot continue the history: {e}"))?;
        let mut header = csv_writer(Vec::new());
        let head = header
            .write_record(columns)
            .map_err(std::io::Error::from)
            .and_then(|()| header.flush())
            .map_err(|e| format!("{name}: {e}"))
            .map(|()| header.get_ref().clone())?;
        if !text.starts_with(&head) {
            return Err(format!(
                "{name}: cannot continue the history: its header is not this run's columns"
            ));
        }
        let mut end = head.len();
        for k in 0..rows {
            match text[end..].iter().position(|&b| b == b'\n') {
                Some(p) => end += p + 1,
                None => {
                    return Err(format!(
                        "{name}: cannot continue the history: it has {k} complete rows, the checkpoint was written after {rows}"
                    ))
                }
            }
        }
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .and_then(|f| f.set_len(end as u64).map(|()| f))
            .and_then(|mut f| {
                use std::io::Seek as _;
                f.seek(std::io::SeekFrom::End(0)).map(|_| f)
            })
            .map_err(|e| format!("{name}: cannot continue the history: {e}"))?;
        Ok(CsvWriter {
            out: csv_writer(f),
            field: Vec::with_capacity(32),
            path: path.to_path_buf(),
        })
    }
    /// Flush a finished row, naming the file in an error.
    fn finish_row(&mut self, written: csv::Result<()>) -> Result<(), String> {
        written
            .map_err(std::io::Error::from)
            .and_then(|_| self.out.flush())
            .map_err(|e| format!("{}: write failed: {e}", self.path.display()))
    }
    /// Write one row of numbers (shortest round-trip representation, `{:e}`). Each number is
    /// formatted into one reused buffer and handed to the CSV writer as a pre-formatted
    /// field: no allocation.
    pub fn row(&mut self, values: &[f64]) -> Result<(), String> {
        let mut r = Ok(());
        for v in values {
            self.field.clear();
            // Writing into a Vec<u8> cannot fail.
            let _ = write!(self.field, "{v:e}");
            r = r.and_then(|_| self.out.write_field(&self.field));
        }
        let r = r.and_then(|_| self.out.write_record(None::<&[u8]>));
        self.finish_row(r)
    }
}

/// The project's CSV dialect: comma-separated, `\n`-terminated, fields quoted only when they
/// must be.
pub fn csv_writer<W: Write>(w: W) -> csv::Writer<W> {
    csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(w)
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
    /// Model particle id of each point (a distributed run's piece: Int64 point array
    /// `particle_id`); empty: no such array.
    pub ids: &'a [u32],
}

/// Facet fields of one snapshot (model facet order).
pub struct FacetSnapshot<'a> {
    /// Damage [-].
    pub damage: &'a [f64],
    /// Crack opening [m].
    pub crack_opening: &'a [f64],
    /// Tractions [σ_N, σ_M, σ_L] [Pa].
    pub stress: &'a [[f64; 3]],
    /// Time level of each facet as run (0 = finest); empty: no `level` array (a mesh that
    /// is not run).
    pub level: &'a [u32],
    /// Model facet id of each cell (a distributed run's piece: Int64 cell array `facet_id`);
    /// empty: no such array.
    pub ids: &'a [u32],
}

/// Uncompressed bytes per block of a compressed data array (VTK's default block size).
pub const VTU_BLOCK_BYTES: usize = 1 << 15;

/// One inline binary DataArray in VTK XML's compressed form (`compressor="vtkZLibDataCompressor"`,
/// `header_type="UInt64"`): the data is cut into blocks of [`VTU_BLOCK_BYTES`], each compressed
/// with zlib; the header (UInt64: number of blocks, block size, size of the last partial block
/// or 0 when the last block is full, then each block's compressed size) and the concatenated
/// compressed blocks are base64-encoded separately, header first, as VTK and meshio read them.
fn binary_array(s: &mut String, ty: &str, name: &str, comps: usize, raw: &[u8]) {
    use flate2::write::ZlibEncoder;
    let _ = writeln!(
        s,
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"binary\">"
    );
    let blocks: Vec<Vec<u8>> = raw
        .chunks(VTU_BLOCK_BYTES)
        .map(|b| {
            // zlib's fastest level: single-precision fields compress little at any level
            // (level 6, the default, takes about twice as long for files 3 % smaller).
            let mut z = ZlibEncoder::new(
                Vec::with_capacity(b.len() / 2 + 64),
                flate2::Compression::fast(),
            );
            // Writing into a Vec cannot fail.
            let _ = z.write_all(b);
            z.finish().unwrap_or_default()
        })
        .collect();
    let mut header = Vec::with_capacity(8 * (3 + blocks.len()));
    for v in [
        blocks.len() as u64,
        VTU_BLOCK_BYTES as u64,
        (raw.len() % VTU_BLOCK_BYTES) as u64,
    ] {
        header.extend_from_slice(&v.to_le_bytes());
    }
    for b in &blocks {
        header.extend_from_slice(&(b.len() as u64).to_le_bytes());
    }
    BASE64.encode_string(&header, s);
    BASE64.encode_string(blocks.concat(), s);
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

fn int_array(s: &mut String, name: &str, values: impl Iterator<Item = i32>) {
    let raw: Vec<u8> = values.flat_map(i32::to_le_bytes).collect();
    binary_array(s, "Int32", name, 1, &raw);
}

/// Model ids as an Int64 array (a distributed run's pieces: `particle_id`, `facet_id`).
fn id_array(s: &mut String, name: &str, ids: &[u32]) {
    let raw: Vec<u8> = ids
        .iter()
        .flat_map(|&k| i64::from(k).to_le_bytes())
        .collect();
    binary_array(s, "Int64", name, 1, &raw);
}

/// The Cells section: `connectivity` (point ids), `offsets` (end of each cell's ids) and
/// `types` (VTK cell type), `per` points per cell.
fn cells(s: &mut String, connectivity: &[i64], per: usize, ty: u8) {
    let n_cells = connectivity.len() / per.max(1);
    s.push_str("<Cells>\n");
    let conn: Vec<u8> = connectivity.iter().flat_map(|c| c.to_le_bytes()).collect();
    binary_array(s, "Int64", "connectivity", 1, &conn);
    let off: Vec<u8> = (1..=n_cells as i64)
        .flat_map(|k| (k * per as i64).to_le_bytes())
        .collect();
    binary_array(s, "Int64", "offsets", 1, &off);
    binary_array(s, "UInt8", "types", 1, &vec![ty; n_cells]);
    s.push_str("</Cells>\n");
}

const VTU_HEAD: &str = "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\">\n<UnstructuredGrid>\n";
const VTU_TAIL: &str = "</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";

/// Write the particles as a VTU point cloud (one vertex cell per particle).
pub fn write_particles_vtu(path: &Path, p: &ParticleSnapshot<'_>) -> Result<(), String> {
    let n = p.x0.len();
    let mut s = String::from(VTU_HEAD);
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">");
    s.push_str("<Points>\n");
    vec_array(&mut s, "position", p.x0);
    s.push_str("</Points>\n");
    let ids: Vec<i64> = (0..n as i64).collect();
    cells(&mut s, &ids, 1, 1);
    s.push_str("<PointData Vectors=\"displacement\">\n");
    vec_array(&mut s, "displacement", p.u);
    vec_array(&mut s, "velocity", p.v);
    if !p.theta.is_empty() {
        vec_array(&mut s, "rotation", p.theta);
    }
    data_array(&mut s, "radius", 1, p.radius.iter().copied());
    if !p.ids.is_empty() {
        id_array(&mut s, "particle_id", p.ids);
    }
    s.push_str("</PointData>\n");
    s.push_str(VTU_TAIL);
    std::fs::write(path, s).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// The geometry of the facet snapshots, built once per run: the points (facet triangle
/// vertices, each distinct position once, or the particles when the mesh has no triangles),
/// the cells and the facets' material, encoded as they are written.
pub struct FacetMesh {
    /// Number of facets (cells).
    pub n_cells: usize,
    /// Number of distinct points.
    pub n_points: usize,
    /// The `<Points>` and `<Cells>` sections, encoded.
    geometry: String,
    /// The `material` cell array, encoded.
    material: String,
    /// The material names, for a comment in each file.
    names: Vec<String>,
}

impl FacetMesh {
    /// The facet geometry: triangles (`triangles`, model facet order) when the mesh has them,
    /// else an edge between the two particles of each pair (`pairs`, positions `x0`).
    /// Triangle vertices are shared between facets where their positions are the same bits
    /// (the tessellation computes a tet's points once for its 12 facets). `material[k]` is
    /// facet k's index into `names`.
    pub fn new(
        x0: &[DVec3],
        pairs: &[(u32, u32)],
        triangles: Option<&[[DVec3; 3]]>,
        material: &[u32],
        names: &[String],
    ) -> FacetMesh {
        let (points, connectivity, per): (Vec<DVec3>, Vec<i64>, usize) = match triangles {
            Some(t) => {
                let (points, ids) = dedupe(t.iter().flat_map(|tri| tri.iter().copied()));
                (points, ids, 3)
            }
            None => (
                x0.to_vec(),
                pairs
                    .iter()
                    .flat_map(|&(i, j)| [i64::from(i), i64::from(j)])
                    .collect(),
                2,
            ),
        };
        let mut geometry = String::from("<Points>\n");
        vec_array(&mut geometry, "position", &points);
        geometry.push_str("</Points>\n");
        cells(
            &mut geometry,
            &connectivity,
            per,
            if per == 3 { 5 } else { 3 },
        );
        let mut m = String::new();
        int_array(&mut m, "material", material.iter().map(|&k| k as i32));
        FacetMesh {
            n_cells: pairs.len(),
            n_points: points.len(),
            geometry,
            material: m,
            names: names.to_vec(),
        }
    }
}

/// The distinct positions of `points` (first occurrence order, equal when their coordinates
/// are the same bits) and, for each point, its index among them.
fn dedupe(points: impl Iterator<Item = DVec3>) -> (Vec<DVec3>, Vec<i64>) {
    let mut index: std::collections::HashMap<[u64; 3], i64> = std::collections::HashMap::new();
    let mut out = Vec::new();
    let ids = points
        .map(|p| {
            let key = p.to_array().map(f64::to_bits);
            *index.entry(key).or_insert_with(|| {
                out.push(p);
                out.len() as i64 - 1
            })
        })
        .collect();
    (out, ids)
}

/// Write the facets as a VTU: triangles when the mesh has them, else edges between particles;
/// cell arrays `damage` [-], `crack_opening` [m], `sigma_N`, `sigma_M`, `sigma_L` [Pa],
/// `material` (index into the names listed in the file's comment) and `level` (time level as
/// run, 0 = finest; when [`FacetSnapshot::level`] is not empty).
pub fn write_facets_vtu(
    path: &Path,
    mesh: &FacetMesh,
    f: &FacetSnapshot<'_>,
) -> Result<(), String> {
    let mut s = String::from(VTU_HEAD);
    let names: Vec<String> = mesh
        .names
        .iter()
        .enumerate()
        .map(|(k, n)| format!("{k} = {}", n.replace("--", "- -")))
        .collect();
    let _ = writeln!(s, "<!-- material: {} -->", names.join(", "));
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        mesh.n_points, mesh.n_cells
    );
    s.push_str(&mesh.geometry);
    s.push_str("<CellData Scalars=\"damage\">\n");
    data_array(&mut s, "damage", 1, f.damage.iter().copied());
    data_array(&mut s, "crack_opening", 1, f.crack_opening.iter().copied());
    for (c, name) in ["sigma_N", "sigma_M", "sigma_L"].iter().enumerate() {
        data_array(&mut s, name, 1, f.stress.iter().map(|a| a[c]));
    }
    s.push_str(&mesh.material);
    if !f.level.is_empty() {
        int_array(&mut s, "level", f.level.iter().map(|&l| l as i32));
    }
    if !f.ids.is_empty() {
        id_array(&mut s, "facet_id", f.ids);
    }
    s.push_str("</CellData>\n");
    s.push_str(VTU_TAIL);
    std::fs::write(path, s).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// One data array of a `.pvtu`: VTK type, name, components.
pub type PArray = (&'static str, &'static str, usize);

/// The point arrays of a particle piece ([`write_particles_vtu`] with ids), with rotations
/// or not.
pub fn particle_parrays(rotations: bool) -> Vec<PArray> {
    let mut v = vec![("Float32", "displacement", 3), ("Float32", "velocity", 3)];
    if rotations {
        v.push(("Float32", "rotation", 3));
    }
    v.extend([("Float32", "radius", 1), ("Int64", "particle_id", 1)]);
    v
}

/// The cell arrays of a facet piece ([`write_facets_vtu`] with levels and ids).
pub fn facet_parrays() -> Vec<PArray> {
    vec![
        ("Float32", "damage", 1),
        ("Float32", "crack_opening", 1),
        ("Float32", "sigma_N", 1),
        ("Float32", "sigma_M", 1),
        ("Float32", "sigma_L", 1),
        ("Int32", "material", 1),
        ("Int32", "level", 1),
        ("Int64", "facet_id", 1),
    ]
}

/// Write a parallel VTU (`PUnstructuredGrid`) naming `pieces` (file names relative to the
/// `.pvtu`'s folder, in rank order), whose points are Float32 `position` and whose point or
/// cell arrays (`cell`: cell arrays) are `arrays`, as the pieces declare them. Through a
/// temporary file and a rename.
pub fn write_pvtu(
    path: &Path,
    arrays: &[PArray],
    cell: bool,
    pieces: &[String],
) -> Result<(), String> {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\">\n<PUnstructuredGrid GhostLevel=\"0\">\n");
    s.push_str("<PPoints>\n<PDataArray type=\"Float32\" Name=\"position\" NumberOfComponents=\"3\"/>\n</PPoints>\n");
    s.push_str("<PCells>\n<PDataArray type=\"Int64\" Name=\"connectivity\" NumberOfComponents=\"1\"/>\n<PDataArray type=\"Int64\" Name=\"offsets\" NumberOfComponents=\"1\"/>\n<PDataArray type=\"UInt8\" Name=\"types\" NumberOfComponents=\"1\"/>\n</PCells>\n");
    let (tag, main) = if cell {
        ("PCellData", "Scalars=\"damage\"")
    } else {
        ("PPointData", "Vectors=\"displacement\"")
    };
    let _ = writeln!(s, "<{tag} {main}>");
    for (ty, name, comps) in arrays {
        let _ = writeln!(
            s,
            "<PDataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\"/>"
        );
    }
    let _ = writeln!(s, "</{tag}>");
    for p in pieces {
        let _ = writeln!(s, "<Piece Source=\"{p}\"/>");
    }
    s.push_str("</PUnstructuredGrid>\n</VTKFile>\n");
    write_atomic(path, s.as_bytes())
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
        write_atomic(&self.path, s.as_bytes())
    }
}

/// Write `bytes` to `path` through a temporary file in the same folder and a rename, so a
/// reader (or a run killed half-way) sees the old file or the new one, never a torn one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    std::fs::write(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            format!("{}: cannot write: {e}", path.display())
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pvd_series_is_rewritten_whole_through_a_rename() {
        let dir = std::env::temp_dir().join(format!("ldpm-pvd-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("series.pvd");
        let mut p = PvdSeries::new(&path);
        p.add(0.0, "a_0000.vtu").unwrap();
        p.add(1e-6, "a_0001.vtu").unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.matches("<DataSet ").count(), 2, "{text}");
        assert!(text.ends_with("</Collection>\n</VTKFile>\n"));
        // No temporary file is left beside it.
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(left, vec!["series.pvd".to_string()]);
        // A folder that does not exist: the error names the file.
        let bad = dir.join("missing").join("x.pvd");
        let e = write_atomic(&bad, b"x").unwrap_err();
        assert!(
            e.starts_with(&format!("{}: cannot write: ", bad.display())),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Decode one compressed DataArray written by [`binary_array`]: its header and data.
    fn decode(s: &str) -> (Vec<u64>, Vec<u8>) {
        use std::io::Read as _;
        let body = s.lines().nth(1).unwrap();
        let b64 = |t: &str| BASE64.decode(t).unwrap();
        // The first 8 bytes (the block count) take 12 base64 characters.
        let n = u64::from_le_bytes(b64(&body[..12])[..8].try_into().unwrap()) as usize;
        let head_chars = (8 * (3 + n)).div_ceil(3) * 4;
        let header: Vec<u64> = b64(&body[..head_chars])
            .chunks(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let data = b64(&body[head_chars..]);
        let (mut out, mut at) = (Vec::new(), 0);
        for &len in &header[3..] {
            let mut z = flate2::read::ZlibDecoder::new(&data[at..at + len as usize]);
            z.read_to_end(&mut out).unwrap();
            at += len as usize;
        }
        assert_eq!(at, data.len());
        (header, out)
    }

    #[test]
    fn binary_arrays_are_zlib_blocks_behind_a_uint64_header() {
        for len in [
            0,
            1,
            1000,
            VTU_BLOCK_BYTES,
            VTU_BLOCK_BYTES + 1,
            3 * VTU_BLOCK_BYTES + 7,
        ] {
            let raw: Vec<u8> = (0..len).map(|k| (k * 7 % 251) as u8).collect();
            let mut s = String::new();
            binary_array(&mut s, "UInt8", "x", 1, &raw);
            assert!(s.starts_with("<DataArray type=\"UInt8\" Name=\"x\" NumberOfComponents=\"1\" format=\"binary\">\n"), "{s}");
            let (header, back) = decode(&s);
            assert_eq!(header[0] as usize, len.div_ceil(VTU_BLOCK_BYTES), "{len}");
            assert_eq!(header[1] as usize, VTU_BLOCK_BYTES);
            assert_eq!(header[2] as usize, len % VTU_BLOCK_BYTES);
            assert_eq!(back, raw, "{len}");
        }
    }

    #[test]
    fn facet_triangle_vertices_are_shared_when_their_bits_are_equal() {
        let a = DVec3::new(0.0, 0.0, 0.0);
        let b = DVec3::new(1.0, 0.0, 0.0);
        let c = DVec3::new(0.0, 1.0, 0.0);
        // -0.0 and 0.0 are different bits: kept apart (a position is never merged by value).
        let d = DVec3::new(-0.0, 0.0, 0.0);
        let (points, ids) = dedupe([a, b, c, b, c, a, d, b, c].into_iter());
        assert_eq!(points.len(), 4);
        assert_eq!(ids, vec![0, 1, 2, 1, 2, 0, 3, 1, 2]);
        let tris = [[a, b, c], [b, c, a], [d, b, c]];
        let names = ["x".to_string(), "y".to_string()];
        let mesh = FacetMesh::new(&[], &[(0, 1); 3], Some(&tris[..]), &[0, 1, 1], &names);
        assert_eq!((mesh.n_points, mesh.n_cells), (4, 3));
    }

    #[test]
    fn csv_rows_are_the_shortest_round_trip_numbers() {
        let dir = std::env::temp_dir().join(format!("ldpm-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("h.csv");
        let mut w = CsvWriter::create(&path, &["time".into(), "F top".into()]).unwrap();
        w.row(&[0.0, -0.0]).unwrap();
        w.row(&[4e-7, 1.0 / 3.0]).unwrap();
        w.row(&[f64::INFINITY, f64::NAN]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "time,F top\n0e0,-0e0\n4e-7,3.333333333333333e-1\ninf,NaN\n"
        );
        // A row of another length is refused (the history stays rectangular).
        let e = w.row(&[1.0]).unwrap_err();
        assert!(
            e.starts_with(&format!("{}: write failed", path.display())),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
