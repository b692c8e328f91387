//! `ldpm-bench`, the benchmark harness moved out of the product binary: its counting allocator
//! counts, and the binary takes `ldpm bench`'s arguments and measures a small mesh.

use std::process::Command;

// This test binary installs the allocator the way `ldpm-bench`'s main.rs does.
#[global_allocator]
static ALLOC: ldpm_bench::CountingAlloc = ldpm_bench::CountingAlloc;

#[test]
fn the_counting_allocator_counts_allocations_and_reallocations() {
    let a0 = ldpm_bench::allocations();
    let mut v: Vec<u64> = Vec::with_capacity(4);
    v.extend([1, 2, 3, 4]);
    let a1 = ldpm_bench::allocations();
    v.reserve_exact(1000); // a reallocation
    let a2 = ldpm_bench::allocations();
    // Other test threads may allocate meanwhile: at least ours are counted.
    assert!(a1 > a0, "{a0} {a1}");
    assert!(a2 > a1, "{a1} {a2}");
    assert_eq!(v.iter().sum::<u64>(), 10);
}

fn bench() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ldpm-bench"));
    // The default dog-bone scenes are read relative to the workspace root.
    c.current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    c
}

#[test]
fn the_bench_binary_measures_the_kernels_of_a_small_mesh() {
    let json = std::env::temp_dir().join("ldpm-bench-small.json");
    let _ = std::fs::remove_file(&json);
    let out = bench()
        .args([
            "--no-gc",
            "--mesh",
            "CubicLattice(n: (8, 8, 8), spacing: 0.01)",
            "--material",
            "Elastic(e0: 60e9, alpha: 0.25, density: 2400)",
            "--material",
            "DamageLattice()",
            "--evals",
            "2",
            "--repeat",
            "1",
            "--threads",
            "1,2",
            "--json",
        ])
        .arg(&json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout
            .contains("force kernels on CubicLattice(n: (8, 8, 8), spacing: 0.01): 512 particles"),
        "{stdout}"
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = j["kernels"].as_array().unwrap();
    assert_eq!(rows.len(), 4, "{j}");
    for (r, (material, threads)) in rows.iter().zip([
        ("Elastic(e0: 60e9, alpha: 0.25, density: 2400)", 1),
        ("Elastic(e0: 60e9, alpha: 0.25, density: 2400)", 2),
        ("DamageLattice()", 1),
        ("DamageLattice()", 2),
    ]) {
        assert_eq!(r["material"], material);
        assert_eq!(r["threads"], threads);
        // 8³ particles on a cubic lattice: 3 · 7 · 8² facets.
        assert_eq!(r["facets"], 1344);
        assert_eq!(r["allocations_in_loop"], 0, "{r}");
        assert_eq!(r["bit_identical"], true, "{r}");
        assert!(r["facet_updates_per_s"].as_f64().unwrap() > 0.0, "{r}");
    }
    assert!(j["gc"].as_array().unwrap().is_empty());
}

#[test]
fn the_bench_binary_refuses_a_zero_thread_count() {
    let out = bench().args(["--threads", "0"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "error: --threads: give thread counts >= 1, e.g. 1,2\n"
    );
}
