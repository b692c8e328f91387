//! `ldpm compare`: run one scene with several integrators and score each by its error
//! against a reference and by its run time.
//!
//! The reference of a monitored quantity is the scene's analytic solution where it declares
//! one (`compare.analytic`), else a reference run: the one the user names (`--reference` or
//! `compare.reference`), else the finest CentralDifference among the runs — which is then not
//! scored against itself. Scored quantities: every monitor, and the kinetic energy and the
//! external work. Error measures over time: relative L2, ‖x − x_ref‖₂/‖x_ref‖₂, and relative
//! max, max|x − x_ref|/max|x_ref|; and the final displacement-field error
//! ‖u − u_ref‖/‖u_ref‖ over all particles. A run's `error_l2` and `error_max` are the largest
//! over its quantities. A quantity whose reference stays below 1e-12 (SI units: 1 pm, 1 pN,
//! 1 pJ) is not scored: a relative error of round-off is meaningless.

use ldpm_engine::exec::Exec;
use ldpm_engine::integrator::IntegratorSpec;
use ldpm_engine::registry::Registry;
use ldpm_engine::run::{self, History, RunOptions, Status, Summary};
use ldpm_engine::scenario::{parse_spec, Analytic, Scene};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Arguments of `ldpm compare`.
#[derive(clap::Args, Debug, Default)]
pub struct CompareArgs {
    /// Scene file (.ron).
    pub scene: PathBuf,
    /// An integrator spec to run, e.g. 'CentralDifference(dt: 1e-7)' (repeatable).
    #[arg(long = "integrator")]
    pub integrators: Vec<String>,
    /// A spec with one list of values, expanded into one run per value, e.g.
    /// 'GravouilCombescure(dt: 1e-7, ratio: [1, 2, 5, 10, 20])' (repeatable).
    #[arg(long = "sweep")]
    pub sweeps: Vec<String>,
    /// The reference run's integrator (default: the finest CentralDifference among the runs).
    #[arg(long)]
    pub reference: Option<String>,
    /// Output folder for compare.csv and compare.svg.
    #[arg(long, default_value = ".")]
    pub out: PathBuf,
    /// Write the runs as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Error of one quantity.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct QuantityError {
    /// Relative L2 error over time.
    pub l2: f64,
    /// Relative max error over time.
    pub max: f64,
}

/// One run of the comparison.
#[derive(Clone, Debug, Serialize)]
pub struct CompareRow {
    /// The integrator spec as given.
    pub integrator: String,
    /// How the run ended.
    pub status: Status,
    /// The run's message.
    pub message: String,
    /// Wall-clock time of the time loop [s].
    pub wall_s: f64,
    /// CPU time of the time loop [s].
    pub cpu_s: f64,
    /// Macro steps.
    pub steps: u64,
    /// Largest relative L2 error over the scored quantities (NaN when not scored).
    pub error_l2: f64,
    /// Largest relative max error over the scored quantities.
    pub error_max: f64,
    /// Final displacement-field error (NaN without a reference run).
    pub field_error: f64,
    /// Errors per scored quantity.
    pub errors: BTreeMap<String, QuantityError>,
    /// This run is the reference (not scored).
    pub reference: bool,
    /// On the Pareto front of error against wall time.
    pub pareto: bool,
    /// Interface energy [J] (GC).
    pub interface_energy: f64,
}

/// Expand a spec with one `[a, b, c]` list into one spec per value; a spec without a list is
/// returned as it is. Lists nest left to right (several lists give their product).
pub fn expand_sweep(spec: &str) -> Result<Vec<String>, String> {
    let Some(open) = spec.find('[') else {
        return Ok(vec![spec.to_string()]);
    };
    let close = spec[open..]
        .find(']')
        .map(|c| open + c)
        .ok_or_else(|| format!("sweep '{spec}': '[' without a matching ']'"))?;
    let values: Vec<&str> = spec[open + 1..close]
        .split(',')
        .map(str::trim)
        .filter(|v| !v.is_empty())
        .collect();
    if values.is_empty() {
        return Err(format!("sweep '{spec}': empty list"));
    }
    let mut out = Vec::new();
    for v in values {
        let one = format!("{}{}{}", &spec[..open], v, &spec[close + 1..]);
        out.extend(expand_sweep(&one)?);
    }
    Ok(out)
}

fn interp(times: &[f64], values: &[f64], t: f64) -> f64 {
    if times.is_empty() {
        return f64::NAN;
    }
    if t <= times[0] {
        return values[0];
    }
    let k = times.partition_point(|&x| x < t);
    if k >= times.len() {
        return values[values.len() - 1];
    }
    let (t0, t1) = (times[k - 1], times[k]);
    let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
    values[k - 1] + s * (values[k] - values[k - 1])
}

fn series(h: &History, col: &str) -> Option<(Vec<f64>, Vec<f64>)> {
    let c = h.column(col)?;
    let t = h.column("time")?;
    Some((
        h.rows.iter().map(|r| r[t]).collect(),
        h.rows.iter().map(|r| r[c]).collect(),
    ))
}

/// Below this magnitude (SI units) a reference quantity is not scored.
const NEGLIGIBLE: f64 = 1e-12;

/// Relative errors of `run` against `reference`, sampled at the reference times up to the
/// shorter of the two runs; None when the reference is negligible.
fn errors_against(
    ref_t: &[f64],
    ref_v: &[f64],
    run_t: &[f64],
    run_v: &[f64],
) -> Option<QuantityError> {
    let t_end = run_t
        .last()
        .copied()
        .unwrap_or(0.0)
        .min(ref_t.last().copied().unwrap_or(0.0));
    let (mut num, mut den, mut emax, mut rmax) = (0.0, 0.0, 0.0f64, 0.0f64);
    for (&t, &r) in ref_t.iter().zip(ref_v) {
        if t > t_end * (1.0 + 1e-12) {
            break;
        }
        let x = interp(run_t, run_v, t);
        num += (x - r) * (x - r);
        den += r * r;
        emax = emax.max((x - r).abs());
        rmax = rmax.max(r.abs());
    }
    if rmax <= NEGLIGIBLE {
        return None;
    }
    Some(QuantityError {
        l2: (num / den).sqrt(),
        max: emax / rmax,
    })
}

/// Build a stepper of `spec` on the compiled scene (shared by every run) and run it.
fn run_one(scene: &Arc<Scene>, reg: &Registry, spec: &str, exec: &Exec) -> Result<Summary, String> {
    let integrator = parse_spec::<dyn IntegratorSpec>(reg, spec)
        .map_err(|e| format!("integrator '{spec}': {e}"))?;
    let opts = RunOptions {
        no_files: true,
        keep_history: true,
        ..Default::default()
    };
    let file = scene.path.display().to_string();
    Ok(
        match run::prepare_with(scene, &integrator.name, &*integrator.value, exec) {
            Ok(p) => run::run(p, &opts, exec),
            Err(e) => Summary::failed(&file, e.status(), e.to_string()),
        },
    )
}

/// Run the comparison: returns one row per run, prints nothing.
pub fn compare(args: &CompareArgs, reg: &Registry, exec: &Exec) -> Result<Vec<CompareRow>, String> {
    let path = &args.scene;
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{file}: cannot read scene file: {e}"))?;
    let parsed = Scene::parse(&text, &file, reg).map_err(|e| e.to_string())?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let block = parsed.compare.clone();
    let (mut specs, sweeps) = if args.integrators.is_empty() && args.sweeps.is_empty() {
        (block.integrators.clone(), block.sweeps.clone())
    } else {
        (args.integrators.clone(), args.sweeps.clone())
    };
    for s in &sweeps {
        specs.extend(expand_sweep(s)?);
    }
    if specs.is_empty() {
        return Err(
            "no runs: give --integrator or --sweep, or a compare block in the scene".into(),
        );
    }
    for s in &specs {
        parse_spec::<dyn IntegratorSpec>(reg, s).map_err(|e| format!("integrator '{s}': {e}"))?;
    }
    let monitors: Vec<String> = parsed
        .monitors
        .iter()
        .map(|m| m.parts().0.to_string())
        .collect();
    let analytic: BTreeMap<String, Analytic> = block.analytic.clone();
    let mut quantities: Vec<String> = monitors.clone();
    quantities.extend(["kinetic".to_string(), "external_work".to_string()]);
    // The reference run.
    let user_ref = args.reference.clone().or(block.reference.clone());
    let needs_run = quantities.iter().any(|q| !analytic.contains_key(q));
    let mut ref_index = None;
    let mut extra_ref = None;
    if needs_run {
        match &user_ref {
            Some(r) => {
                if let Some(k) = specs.iter().position(|s| s == r) {
                    ref_index = Some(k);
                } else {
                    extra_ref = Some(r.clone());
                }
            }
            None => {
                let mut best: Option<(usize, f64)> = None;
                for (k, s) in specs.iter().enumerate() {
                    let p = parse_spec::<dyn IntegratorSpec>(reg, s).map_err(|e| e.to_string())?;
                    if p.name == "CentralDifference" {
                        let dt = p.value.fine_step();
                        if best.is_none_or(|b| dt < b.1) {
                            best = Some((k, dt));
                        }
                    }
                }
                ref_index = Some(
                    best.ok_or(
                        "no reference: add a CentralDifference run, or name one with --reference",
                    )?
                    .0,
                );
            }
        }
    }
    // One model for every run: each integrator builds its own stepper on it.
    let scene =
        Arc::new(Scene::compile(parsed, &text, &file, path, &dir).map_err(|e| e.to_string())?);
    let mut summaries = Vec::new();
    for s in &specs {
        eprintln!("compare: running {s}");
        summaries.push(run_one(&scene, reg, s, exec)?);
    }
    let reference = match (&extra_ref, ref_index) {
        (Some(r), _) => {
            eprintln!("compare: running the reference {r}");
            Some(run_one(&scene, reg, r, exec)?)
        }
        (None, Some(k)) => Some(summaries[k].clone()),
        _ => None,
    };
    if let Some(r) = &reference {
        if r.status != Status::Completed {
            return Err(format!("the reference run did not complete: {}", r.message));
        }
    }
    let mut rows = Vec::new();
    for (k, (spec, s)) in specs.iter().zip(&summaries).enumerate() {
        let is_ref = ref_index == Some(k);
        let mut errors = BTreeMap::new();
        let (mut l2, mut mx, mut field) = (f64::NAN, f64::NAN, f64::NAN);
        if !is_ref && s.status == Status::Completed {
            let h = s.history.as_ref().expect("history kept");
            l2 = 0.0;
            mx = 0.0;
            for q in &quantities {
                let Some((rt, rv)) = series(h, q) else {
                    continue;
                };
                let e = if let Some(a) = analytic.get(q) {
                    let av: Vec<f64> = rt.iter().map(|&t| a.at(t)).collect();
                    errors_against(&rt, &av, &rt, &rv)
                } else if let Some((ft, fv)) = reference
                    .as_ref()
                    .and_then(|r| series(r.history.as_ref()?, q))
                {
                    errors_against(&ft, &fv, &rt, &rv)
                } else {
                    continue;
                };
                let Some(e) = e else { continue };
                l2 = f64::max(l2, e.l2);
                mx = f64::max(mx, e.max);
                errors.insert(q.clone(), e);
            }
            if let Some(r) = &reference {
                let (a, b) = (&s.final_displacement, &r.final_displacement);
                if a.len() == b.len() && !a.is_empty() {
                    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
                    let den: f64 = b.iter().map(|y| y * y).sum();
                    field = if den > 0.0 {
                        (num / den).sqrt()
                    } else {
                        num.sqrt()
                    };
                }
            }
        }
        rows.push(CompareRow {
            integrator: spec.clone(),
            status: s.status,
            message: s.message.clone(),
            wall_s: s.wall_s,
            cpu_s: s.cpu_s,
            steps: s.steps,
            error_l2: l2,
            error_max: mx,
            field_error: field,
            errors,
            reference: is_ref,
            pareto: false,
            interface_energy: s.diagnostic("interface_energy"),
        });
    }
    // Pareto front of (wall time, L2 error) among scored runs.
    let scored: Vec<usize> = (0..rows.len())
        .filter(|&k| rows[k].error_l2.is_finite())
        .collect();
    for &a in &scored {
        let dominated = scored.iter().any(|&b| {
            b != a
                && rows[b].wall_s <= rows[a].wall_s
                && rows[b].error_l2 <= rows[a].error_l2
                && (rows[b].wall_s < rows[a].wall_s || rows[b].error_l2 < rows[a].error_l2)
        });
        rows[a].pareto = !dominated;
    }
    Ok(rows)
}

/// The Markdown table printed on stdout.
pub fn markdown(rows: &[CompareRow]) -> String {
    let mut s = String::from(
        "| integrator | status | steps | wall_s | cpu_s | error_l2 | error_max | field_error | pareto |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let f = |x: f64| {
            if x.is_finite() {
                format!("{x:.3e}")
            } else {
                "—".into()
            }
        };
        let _ = writeln!(
            s,
            "| {}{} | {:?} | {} | {:.3} | {:.3} | {} | {} | {} | {} |",
            r.integrator,
            if r.reference { " (reference)" } else { "" },
            r.status,
            r.steps,
            r.wall_s,
            r.cpu_s,
            f(r.error_l2),
            f(r.error_max),
            f(r.field_error),
            if r.pareto { "yes" } else { "" }
        );
    }
    s
}

/// The CSV file: one row per run, with the error of each quantity (written with the `csv`
/// crate: fields with commas or quotes are quoted).
pub fn csv(rows: &[CompareRow]) -> String {
    let mut qs: Vec<String> = rows.iter().flat_map(|r| r.errors.keys().cloned()).collect();
    qs.sort();
    qs.dedup();
    let mut w = ldpm_engine::output::csv_writer(Vec::new());
    let mut header: Vec<String> = [
        "integrator",
        "status",
        "reference",
        "pareto",
        "steps",
        "wall_s",
        "cpu_s",
        "error_l2",
        "error_max",
        "field_error",
        "interface_energy",
    ]
    .map(String::from)
    .to_vec();
    for q in &qs {
        header.push(format!("{q}_l2"));
        header.push(format!("{q}_max"));
    }
    let _ = w.write_record(&header);
    for r in rows {
        let mut rec = vec![
            r.integrator.clone(),
            format!("{:?}", r.status),
            r.reference.to_string(),
            r.pareto.to_string(),
            r.steps.to_string(),
        ];
        for v in [
            r.wall_s,
            r.cpu_s,
            r.error_l2,
            r.error_max,
            r.field_error,
            r.interface_energy,
        ] {
            rec.push(format!("{v:e}"));
        }
        for q in &qs {
            match r.errors.get(q) {
                Some(e) => {
                    rec.push(format!("{:e}", e.l2));
                    rec.push(format!("{:e}", e.max));
                }
                None => rec.extend([String::new(), String::new()]),
            }
        }
        let _ = w.write_record(&rec);
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// An SVG plot of L2 error against wall time, log–log, one marker per scored run, the Pareto
/// front joined by a line and its markers filled.
pub fn svg(rows: &[CompareRow]) -> String {
    let pts: Vec<&CompareRow> = rows
        .iter()
        .filter(|r| r.error_l2.is_finite() && r.error_l2 > 0.0 && r.wall_s > 0.0)
        .collect();
    let (w, h) = (720.0, 480.0);
    let (ml, mr, mt, mb) = (80.0, 30.0, 30.0, 60.0);
    let lx: Vec<f64> = pts.iter().map(|r| r.wall_s.log10()).collect();
    let ly: Vec<f64> = pts.iter().map(|r| r.error_l2.log10()).collect();
    let span = |v: &[f64]| -> (f64, f64) {
        if v.is_empty() {
            return (0.0, 1.0);
        }
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min).floor();
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max).ceil();
        if hi > lo {
            (lo, hi)
        } else {
            (lo, lo + 1.0)
        }
    };
    let (x0, x1) = span(&lx);
    let (y0, y1) = span(&ly);
    let px = |x: f64| ml + (x - x0) / (x1 - x0) * (w - ml - mr);
    let py = |y: f64| h - mb - (y - y0) / (y1 - y0) * (h - mt - mb);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n"
    );
    let _ = writeln!(
        s,
        "<rect x=\"{ml}\" y=\"{mt}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>",
        w - ml - mr,
        h - mt - mb
    );
    for d in (x0 as i32)..=(x1 as i32) {
        let x = px(d as f64);
        let _ = writeln!(s, "<line x1=\"{x}\" y1=\"{}\" x2=\"{x}\" y2=\"{}\" stroke=\"#ccc\"/><text x=\"{x}\" y=\"{}\" text-anchor=\"middle\">1e{d}</text>", mt, h - mb, h - mb + 18.0);
    }
    for d in (y0 as i32)..=(y1 as i32) {
        let y = py(d as f64);
        let _ = writeln!(s, "<line x1=\"{ml}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"#ccc\"/><text x=\"{}\" y=\"{}\" text-anchor=\"end\">1e{d}</text>", w - mr, ml - 6.0, y + 4.0);
    }
    let _ = writeln!(s, "<text class=\"xlabel\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">run time (wall) [s]</text>", (ml + w - mr) / 2.0, h - 15.0);
    let _ = writeln!(s, "<text class=\"ylabel\" x=\"20\" y=\"{}\" text-anchor=\"middle\" transform=\"rotate(-90 20 {})\">relative L2 error [-]</text>", (mt + h - mb) / 2.0, (mt + h - mb) / 2.0);
    let mut front: Vec<(f64, f64)> = pts
        .iter()
        .zip(lx.iter().zip(&ly))
        .filter(|(r, _)| r.pareto)
        .map(|(_, (x, y))| (px(*x), py(*y)))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    if front.len() > 1 {
        let p: Vec<String> = front
            .iter()
            .map(|(x, y)| format!("{x:.2},{y:.2}"))
            .collect();
        let _ = writeln!(s, "<polyline class=\"pareto\" points=\"{}\" fill=\"none\" stroke=\"#c00\" stroke-dasharray=\"4 3\"/>", p.join(" "));
    }
    for (r, (x, y)) in pts.iter().zip(lx.iter().zip(&ly)) {
        let (cx, cy) = (px(*x), py(*y));
        let _ = writeln!(
            s,
            "<circle class=\"run\" cx=\"{cx:.2}\" cy=\"{cy:.2}\" r=\"5\" fill=\"{}\" stroke=\"#c00\"><title>{}</title></circle><text x=\"{:.2}\" y=\"{:.2}\" font-size=\"10\">{}</text>",
            if r.pareto { "#c00" } else { "white" },
            escape(&r.integrator),
            cx + 7.0,
            cy - 7.0,
            escape(&r.integrator)
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"18\" text-anchor=\"end\" font-size=\"11\">filled: Pareto front</text>",
        w - mr
    );
    s.push_str("</svg>\n");
    s
}

/// `ldpm compare`: run, write compare.csv, compare.svg (and JSON), print the table.
pub fn command(args: &CompareArgs, reg: &Registry, exec: &Exec) -> Result<String, String> {
    let rows = compare(args, reg, exec)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let c = args.out.join("compare.csv");
    std::fs::write(&c, csv(&rows)).map_err(|e| format!("{}: {e}", c.display()))?;
    let g = args.out.join("compare.svg");
    std::fs::write(&g, svg(&rows)).map_err(|e| format!("{}: {e}", g.display()))?;
    let mut files = vec![c.display().to_string(), g.display().to_string()];
    if let Some(j) = &args.json {
        let text = serde_json::to_string_pretty(&rows).map_err(|e| e.to_string())?;
        std::fs::write(j, text).map_err(|e| format!("{}: {e}", j.display()))?;
        files.push(j.display().to_string());
    }
    Ok(format!(
        "{}\nfiles: {}\n",
        markdown(&rows),
        files.join(", ")
    ))
}
