//! The README's "Write your own plugin" steps and this crate cannot drift apart:
//!
//! - every code block of the README marked `<!-- readme-file: examples/plugin-example/PATH -->`
//!   is that file of this crate, byte for byte (its `Cargo.toml` with `../ldpm` for `../..`), and
//!   the blocks cover every file of the crate but its tests. After changing the crate,
//!   `LDPM_BLESS=1 cargo test -p ldpm-plugin-example --test readme` rewrites the README's blocks
//!   from the files (review the diff);
//! - `cargo test -p ldpm-plugin-example --test readme -- --ignored` follows the steps: it writes
//!   the blocks to a new crate beside a link named `ldpm` to this workspace and runs the
//!   README's `cargo run --release -- run scene.ron` there (offline, a full release build of
//!   ldpm in its own target folder under the temporary folder: several minutes the first time).

use std::path::{Path, PathBuf};
use std::process::Command;

const MARK: &str = "<!-- readme-file: ";
const PREFIX: &str = "examples/plugin-example/";
/// The command of the README's last step.
const RUN: &str = "cargo run --release -- run scene.ron";

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A marked code block of the README: the file it shows and its text.
struct Block {
    path: String,
    /// Byte range of the block's text in the README.
    range: std::ops::Range<usize>,
}

fn blocks(readme: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(k) = readme[at..].find(MARK) {
        let start = at + k + MARK.len();
        let end = start
            + readme[start..]
                .find(" -->")
                .expect("marker ends with ' -->'");
        let path = readme[start..end].to_string();
        let fence = end
            + readme[end..]
                .find("\n```")
                .expect("a code block after the marker")
            + 1;
        let text = fence + readme[fence..].find('\n').unwrap() + 1;
        let close = text
            + readme[text..]
                .find("\n```\n")
                .map_or_else(|| panic!("{path}: unclosed block"), |c| c + 1);
        out.push(Block {
            path,
            range: text..close,
        });
        at = close;
    }
    out
}

/// The README's text for the crate's file `path` (its Cargo.toml points at a checkout beside it).
fn readme_form(path: &str, file: &str) -> String {
    if path.ends_with("Cargo.toml") {
        file.replace("\"../..", "\"../ldpm")
    } else {
        file.to_string()
    }
}

fn files_of_the_crate() -> Vec<String> {
    fn walk(dir: &Path, rel: &str, out: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            let rel = format!("{rel}{name}");
            if e.file_type().unwrap().is_dir() {
                if name != "tests" && name != "target" && name != "out" {
                    walk(&e.path(), &format!("{rel}/"), out);
                }
            } else {
                out.push(rel);
            }
        }
    }
    let mut v = Vec::new();
    walk(Path::new(env!("CARGO_MANIFEST_DIR")), PREFIX, &mut v);
    v.sort();
    v
}

#[test]
fn the_readme_shows_every_file_of_the_example_crate() {
    let readme_path = workspace().join("README.md");
    let readme = std::fs::read_to_string(&readme_path).unwrap();
    let blocks = blocks(&readme);
    let mut shown: Vec<String> = blocks.iter().map(|b| b.path.clone()).collect();
    shown.sort();
    assert_eq!(
        shown,
        [
            "examples/plugin-example/Cargo.toml",
            "examples/plugin-example/scene.ron",
            "examples/plugin-example/src/lib.rs",
            "examples/plugin-example/src/main.rs",
        ]
    );
    assert_eq!(
        shown,
        files_of_the_crate(),
        "every file of the crate is shown"
    );
    assert!(
        readme.contains(&format!("`{RUN}`")),
        "the README's run step"
    );

    let bless = std::env::var_os("LDPM_BLESS").is_some();
    let mut blessed = readme.clone();
    let mut differ = Vec::new();
    // From the last block back, so the earlier ranges stay valid while blessing.
    for b in blocks.iter().rev() {
        let file = std::fs::read_to_string(workspace().join(&b.path)).unwrap();
        let want = readme_form(&b.path, &file);
        if readme[b.range.clone()] != want {
            differ.push(b.path.clone());
            blessed.replace_range(b.range.clone(), &want);
        }
    }
    if bless && !differ.is_empty() {
        std::fs::write(&readme_path, &blessed).unwrap();
        return;
    }
    assert!(
        differ.is_empty(),
        "README blocks differ from the files {differ:?}; \
         LDPM_BLESS=1 cargo test -p ldpm-plugin-example --test readme rewrites them"
    );
}

#[test]
#[ignore = "a full offline release build of ldpm in a new crate: several minutes"]
#[cfg(unix)]
fn the_readme_steps_give_a_program_that_runs_the_scene() {
    let readme = std::fs::read_to_string(workspace().join("README.md")).unwrap();
    // Step 1: a new crate beside the ldpm checkout (here a link to this workspace), outside
    // the workspace's folder (cargo would take it for a member).
    let root = std::env::temp_dir().join("ldpm-readme-plugin");
    let krate = root.join("ldpm-plugin-example");
    let _ = std::fs::remove_dir_all(&krate);
    std::fs::create_dir_all(krate.join("src")).unwrap();
    let link = root.join("ldpm");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(workspace().canonicalize().unwrap(), &link).unwrap();
    // Steps 2 to 5: the README's files, as written there.
    for b in blocks(&readme) {
        let rel = b.path.strip_prefix(PREFIX).unwrap();
        std::fs::write(krate.join(rel), &readme[b.range.clone()]).unwrap();
    }
    // The workspace's lock file pins the same versions, all in the local cache (offline).
    std::fs::copy(workspace().join("Cargo.lock"), krate.join("Cargo.lock")).unwrap();
    // Step 6: the README's command (offline: the registry is not needed).
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut args: Vec<&str> = RUN.split(' ').skip(1).collect();
    args.insert(1, "--offline");
    let out = Command::new(&cargo)
        .args(&args)
        .current_dir(&krate)
        .env("CARGO_TARGET_DIR", root.join("target"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.starts_with("status: Completed — "), "{stdout}");
    assert!(stdout.contains("  F_tension: peak "), "{stdout}");
    assert!(stdout.contains("  F_compression: peak "), "{stdout}");
    assert!(krate.join("out/scene/history.csv").exists(), "{stdout}");
}
