//! The scene-file harness: every `tests/scenarios/good/*.ron` loads and prepares; every
//! `tests/scenarios/bad/*.ron` is rejected before any work with exactly the message written on
//! its first line as `// error: <message>`. `LDPM_BLESS=1 cargo test --test scenario_files`
//! rewrites those lines from the current messages (review the diff before committing).

use ldpm_engine::exec::Exec;
use ldpm_plugin_example as _;
use std::path::{Path, PathBuf};

fn files(dir: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    v.sort();
    v
}

fn message(path: &Path) -> Result<(), String> {
    let reg = ldpm::registry().unwrap();
    ldpm::prepare(path, &reg, &Exec::Current)
        .map(|_| ())
        .map_err(|e| e.1)
}

#[test]
fn good_scenes_load() {
    let good = files("tests/scenarios/good");
    assert!(good.len() >= 4);
    for p in good {
        if let Err(e) = message(&p) {
            panic!("{} should load but: {e}", p.display());
        }
    }
}

#[test]
fn bad_scenes_fail_with_their_exact_message() {
    let bad = files("tests/scenarios/bad");
    assert!(bad.len() >= 15);
    let mut failures = Vec::new();
    for p in bad {
        let text = std::fs::read_to_string(&p).unwrap();
        let first = text.lines().next().unwrap_or("");
        let expected = first
            .strip_prefix("// error: ")
            .unwrap_or_else(|| panic!("{}: first line must be '// error: <message>'", p.display()));
        let got = message(&p);
        if std::env::var_os("LDPM_BLESS").is_some() {
            if let Err(m) = &got {
                let rest = text.split_once('\n').map_or("", |r| r.1);
                std::fs::write(&p, format!("// error: {m}\n{rest}")).unwrap();
            }
        }
        match got {
            Ok(()) => failures.push(format!("{}: loaded, expected: {expected}", p.display())),
            Err(got) if got != expected => failures.push(format!(
                "{}:\n  expected: {expected}\n  got:      {got}",
                p.display()
            )),
            Err(_) => {}
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
