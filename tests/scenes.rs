//! Every scene shipped in `scenarios/` passes `ldpm check` (loads, builds, and its steps are
//! within their stable steps).

fn scenes(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            scenes(&p, out);
        } else if p.extension().is_some_and(|e| e == "ron") {
            out.push(p);
        }
    }
}

#[test]
fn every_shipped_scene_passes_check() {
    let mut all = Vec::new();
    scenes(std::path::Path::new("scenarios"), &mut all);
    all.sort();
    assert!(!all.is_empty());
    let reg = ldpm::registry().unwrap();
    for p in all {
        // Scenes under scenarios/extreme/ may be meant to be refused; they carry their own tests.
        if p.components().any(|c| c.as_os_str() == "extreme") {
            continue;
        }
        let prep = ldpm::prepare(&p, &reg, &ldpm_engine::exec::Exec::Current)
            .unwrap_or_else(|e| panic!("{}: {}", p.display(), e.1));
        assert!(
            prep.refusal().is_none(),
            "{}: {:?}",
            p.display(),
            prep.refusal()
        );
        let text = ldpm::check_text(&prep);
        assert!(text.contains("stable step: Gershgorin bound"), "{text}");
    }
}
