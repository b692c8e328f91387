//! ByStableStep's automatic levels: every particle within `safety` of its local stable step on
//! its levels, ratio-r ladders, the optimising ladder against an exhaustive search and the
//! other modes, and the parameter checks.

use ldpm_engine::model::Model;
use ldpm_engine::plan::{speedup_ideal, SplitContext, SplitPlan, SubdomainSplitter};
use ldpm_engine::registry::Plugin;
use ldpm_engine::stability;
use ldpm_splitters::{validate, AutoLevels, ByStableStep, LevelCount};
use ldpm_test_support::RegistryBuilder;

fn model(text: &str) -> Model {
    let r = RegistryBuilder::new()
        .material::<ldpm_elastic::Elastic>("Elastic")
        .material::<ldpm_polymer::Polymer>("Polymer")
        .mesh_source::<ldpm_mesh_basic::Chain>("Chain")
        .mesh_source::<ldpm_mesh_gen::LdpmMesh>("Ldpm")
        .integrator::<ldpm_central_difference::CentralDifference>("CentralDifference")
        .build();
    ldpm_test_support::scene::model(&r, text)
}

/// Local stable step of a chain region relative to the first (stiffest) one: six regions of
/// ten particles (h = 0.1 m), E_k = E_0 / t_k² so that h/c grows by t_k.
const GRADES: [f64; 6] = [1.0, 1.4, 3.05, 3.3, 6.2, 9.5];

/// A chain of 60 particles in six materials of the same density, ever softer along x.
fn graded_chain() -> Model {
    let e0 = 200e9;
    let mats: Vec<String> = GRADES
        .iter()
        .enumerate()
        .map(|(k, t)| {
            format!(
                "(law: Elastic(e0: {:e}, density: 7800), region: Box(min: ({}, -1, -1), max: ({}, 1, 1)))",
                e0 / (t * t),
                k as f64 - 0.001,
                k as f64 + 0.999
            )
        })
        .collect();
    model(&format!(
        r#"(
        mesh: Chain(n: 61, length: 6.0),
        materials: [{}],
        integrator: CentralDifference(dt: 1e-6),
        duration: 1e-3,
    )"#,
        mats.join(", ")
    ))
}

/// A polymer prism (it reads the tet volumetric strain, so plans are closed over tets) with
/// particles of 1.5-3 mm in a slab at mid-height, 3-6 mm elsewhere, graded over 4 mm.
fn graded_prism() -> Model {
    model(
        r#"(
        mesh: Ldpm(
            shape: Box(size: (0.02, 0.02, 0.05)), d_min: 0.003, d_max: 0.006,
            zones: [(region: Slab(axis: Z, min: 0.022, max: 0.028), d_min: 0.0015, d_max: 0.003, transition: 0.004)],
            seed: 3,
        ),
        materials: [(law: Polymer())],
        integrator: CentralDifference(dt: 1e-7),
        duration: 1e-6,
    )"#,
    )
}

fn auto(levels: Option<LevelCount>, ratio: Option<usize>, safety: f64) -> ByStableStep {
    let s = ByStableStep {
        threshold: None,
        safety,
        levels,
        ratio,
    };
    s.validate().unwrap();
    s
}

/// The plan's step multiples M_k = Π_{j<k} m_j, from its suggested ratios.
fn multiples(plan: &SplitPlan) -> Vec<u64> {
    let mut m = vec![1u64];
    for r in &plan.ratios {
        let r = r.expect("every ratio suggested") as u64;
        m.push(m[m.len() - 1] * r);
    }
    m
}

/// Every particle of every level's facets (before and after the tet closure) has its local
/// stable step ≥ the level's step / safety; the plan's stable steps are the smallest local
/// steps off each level's interface; returns the levels' facet counts after the closure.
fn assert_within_safety(m: &Model, a: &AutoLevels, dt: f64, safety: f64) -> Vec<usize> {
    let local = stability::particle_steps(m);
    assert_eq!(a.local_steps, local);
    let mult = multiples(&a.plan);
    assert_eq!(a.multiples, mult);
    assert_eq!(a.plan.n_levels, mult.len());
    for (k, &mk) in mult.iter().enumerate() {
        assert_eq!(a.steps[k], dt * mk as f64);
    }
    let levels = validate(m, &a.plan).unwrap();
    for (k, l) in levels.iter().enumerate() {
        assert!(!l.facets.is_empty(), "level {k} has no facets");
        let bulk = l
            .particles
            .iter()
            .filter(|p| l.interface.binary_search(p).is_err())
            .map(|&p| local[p as usize])
            .fold(f64::INFINITY, f64::min);
        assert_eq!(a.plan.stable_steps[k], bulk, "level {k}");
    }
    let mut closed = a.plan.clone();
    closed.close_over_tets(m);
    for plan in [&a.plan, &closed] {
        for (k, l) in plan.levels(m).unwrap().iter().enumerate() {
            let step = dt * mult[k] as f64;
            for &p in &l.particles {
                assert!(
                    step <= safety * local[p as usize],
                    "particle {p} on level {k}: step {step:e} s > {safety} x its local stable step {:e} s",
                    local[p as usize]
                );
            }
        }
    }
    let counts = closed.facet_counts();
    assert!(counts.iter().all(|&c| c > 0), "{counts:?}");
    let ideal = speedup_ideal(
        &counts
            .iter()
            .zip(&mult)
            .map(|(&n, &mk)| (n, mk as f64))
            .collect::<Vec<_>>(),
    );
    assert!((a.speedup_ideal - ideal).abs() <= 1e-14 * ideal);
    counts
}

/// The smallest local step of a particle with facets [s].
fn smallest_step(m: &Model) -> f64 {
    let local = stability::particle_steps(m);
    (0..m.facets.len())
        .map(|k| local[m.facets.i[k] as usize].min(local[m.facets.j[k] as usize]))
        .fold(f64::INFINITY, f64::min)
}

/// The best ideal speedup over every ladder 1 < M_1 < … < M_{K−1} ≤ `max_m` with integer
/// ratios (K ≤ `max_levels`), each facet on the coarsest level with Δt·M_k ≤ safety·b_f
/// and (as the splitter does) levels without facets removed, the finest then at Δt.
fn exhaustive_best(bounds: &[f64], dt: f64, safety: f64, max_levels: usize, max_m: u64) -> f64 {
    fn rec(
        ladder: &mut Vec<u64>,
        max_levels: usize,
        max_m: u64,
        eval: &dyn Fn(&[u64]) -> f64,
        best: &mut f64,
    ) {
        *best = best.max(eval(ladder));
        if ladder.len() == max_levels {
            return;
        }
        let last = ladder[ladder.len() - 1];
        let mut next = 2 * last;
        while next <= max_m {
            ladder.push(next);
            rec(ladder, max_levels, max_m, eval, best);
            ladder.pop();
            next += last;
        }
    }
    let eval = |ladder: &[u64]| {
        let mut counts = vec![0usize; ladder.len()];
        for &b in bounds {
            let k = ladder
                .iter()
                .rposition(|&mk| dt * mk as f64 <= safety * b)
                .unwrap_or(0);
            counts[k] += 1;
        }
        let first = counts.iter().position(|&c| c > 0).unwrap();
        let per: Vec<(usize, f64)> = counts
            .iter()
            .zip(ladder)
            .skip(first)
            .map(|(&n, &mk)| (n, mk as f64 / ladder[first] as f64))
            .collect();
        speedup_ideal(&per)
    };
    let mut best = 1.0;
    rec(&mut vec![1], max_levels, max_m, &eval, &mut best);
    best
}

fn two_level_speedup(m: &Model, threshold: f64, safety: f64, dt: f64) -> f64 {
    let s = ByStableStep {
        threshold: Some(threshold),
        safety,
        ..ByStableStep::default()
    };
    let mut plan = s.split(m, &SplitContext { dt }).unwrap();
    let ratio = plan.ratios[0].unwrap() as f64;
    plan.close_over_tets(m);
    let c = plan.facet_counts();
    speedup_ideal(&[(c[0], 1.0), (c[1], ratio)])
}

#[test]
fn graded_chain_ratio_two_optimised_and_two_levels() {
    let m = graded_chain();
    let safety = 0.9;
    let b_min = smallest_step(&m);
    // Particle 1, next to the half-mass end particle, has the Gershgorin row (3 + √2) k/M:
    // its step is 2/√(3 + √2) · h/c.
    let c0 = (200e9f64 / 7800.0).sqrt();
    let expect = 2.0 / (3.0 + 2f64.sqrt()).sqrt() * 0.1 / c0;
    assert!((b_min - expect).abs() < 1e-9 * b_min, "{b_min} vs {expect}");
    let dt = 0.99 * safety * b_min;
    // Ratio 2: bounds 1, 1.4, 3.05, 3.3, 6.2, 9.5 (in b_min) on levels [1, 2), [2, 4),
    // [4, 8), [8, 16) of Δt/safety.
    let two = auto(None, Some(2), safety).split_auto(&m, dt).unwrap();
    let counts = assert_within_safety(&m, &two, dt, safety);
    assert_eq!(two.plan.ratios, vec![Some(2); 3], "{counts:?}");
    assert_eq!(two.multiples, vec![1, 2, 4, 8]);
    // Each facet is on the coarsest level it may be on (no tet closure on a chain).
    let local = &two.local_steps;
    let f = &m.facets;
    for (k, &l) in two.plan.facet_level.iter().enumerate() {
        let b = local[f.i[k] as usize].min(local[f.j[k] as usize]);
        if (l as usize) + 1 < two.steps.len() {
            assert!(two.steps[l as usize + 1] > safety * b, "facet {k}");
        }
    }
    // The same plan through the plugin interface.
    let via_split = auto(None, Some(2), safety)
        .split(&m, &SplitContext { dt })
        .unwrap();
    assert_eq!(via_split, two.plan);
    // Ratio 3: 1, 3, 9.
    let three = auto(None, Some(3), safety).split_auto(&m, dt).unwrap();
    assert_within_safety(&m, &three, dt, safety);
    assert_eq!(three.plan.ratios, vec![Some(3), Some(3)]);
    // The optimised ladder is the best of an exhaustive search over ladders up to 64 Δt.
    let opt = auto(Some(LevelCount::Auto), None, safety)
        .split_auto(&m, dt)
        .unwrap();
    assert_within_safety(&m, &opt, dt, safety);
    let bounds: Vec<f64> = (0..f.len())
        .map(|k| local[f.i[k] as usize].min(local[f.j[k] as usize]))
        .collect();
    let best = exhaustive_best(&bounds, dt, safety, 5, 64);
    println!(
        "graded chain: ratio 2 {:?} -> {:.4}, ratio 3 {:?} -> {:.4}, optimised {:?} -> {:.4} (exhaustive {best:.4})",
        two.multiples,
        two.speedup_ideal,
        three.multiples,
        three.speedup_ideal,
        opt.multiples,
        opt.speedup_ideal
    );
    assert!(
        (opt.speedup_ideal - best).abs() <= 1e-12 * best,
        "{} vs {best}",
        opt.speedup_ideal
    );
    assert!(opt.speedup_ideal > two.speedup_ideal * 1.05);
    assert!(opt.speedup_ideal >= three.speedup_ideal);
    // Every two-level split by a threshold does worse.
    for t in [1.2, 2.0, 3.2, 5.0, 8.0] {
        let s2 = two_level_speedup(&m, t * b_min, safety, dt);
        assert!(opt.speedup_ideal > s2, "threshold {t}: {s2}");
    }
    // At most two levels: the best single threshold (exhaustive over two-level ladders).
    let opt2 = auto(Some(LevelCount::Count(2)), None, safety)
        .split_auto(&m, dt)
        .unwrap();
    assert_within_safety(&m, &opt2, dt, safety);
    assert_eq!(opt2.plan.n_levels, 2);
    let best2 = exhaustive_best(&bounds, dt, safety, 2, 64);
    assert!((opt2.speedup_ideal - best2).abs() <= 1e-12 * best2);
    // One level.
    let one = auto(Some(LevelCount::Count(1)), None, safety)
        .split_auto(&m, dt)
        .unwrap();
    assert_eq!(one.plan.n_levels, 1);
    assert_eq!(one.speedup_ideal, 1.0);
}

#[test]
fn without_a_step_the_finest_level_runs_at_safety_times_the_smallest_local_step() {
    let m = graded_chain();
    let a = auto(None, Some(2), 0.8).split_auto(&m, f64::NAN).unwrap();
    let dt = 0.8 * smallest_step(&m);
    assert_eq!(a.steps[0], dt);
    assert_within_safety(&m, &a, dt, 0.8);
    // A step far below the limit leaves the ladder's first levels empty: they are dropped and
    // the finest kept level runs at Δt (the integrator's step).
    let dt = 0.1 * smallest_step(&m);
    let a = auto(None, Some(2), 0.9).split_auto(&m, dt).unwrap();
    assert_within_safety(&m, &a, dt, 0.9);
    assert_eq!(a.plan.ratios, vec![Some(2); 3]);
    let opt = auto(None, None, 0.9).split_auto(&m, dt).unwrap();
    assert_within_safety(&m, &opt, dt, 0.9);
    assert!(opt.speedup_ideal >= a.speedup_ideal);
}

#[test]
fn graded_prism_levels_are_closed_over_tets_within_safety() {
    let m = graded_prism();
    assert!(m.needs_volumetric_strain());
    let safety = 0.9;
    let b_min = smallest_step(&m);
    let dt = safety * b_min;
    let two = auto(None, Some(2), safety).split_auto(&m, dt).unwrap();
    let c2 = assert_within_safety(&m, &two, dt, safety);
    let opt = auto(None, None, safety).split_auto(&m, dt).unwrap();
    let co = assert_within_safety(&m, &opt, dt, safety);
    let opt3 = auto(Some(LevelCount::Count(3)), None, safety)
        .split_auto(&m, dt)
        .unwrap();
    let c3 = assert_within_safety(&m, &opt3, dt, safety);
    let b_max = opt.local_steps.iter().copied().fold(0.0, f64::max);
    println!(
        "graded prism: {} facets, local steps {b_min:.4e} .. {b_max:.4e} s; ratio 2 {:?} {c2:?} -> {:.4}; optimised {:?} {co:?} -> {:.4}; at most 3 {:?} {c3:?} -> {:.4}",
        m.facets.len(),
        two.multiples,
        two.speedup_ideal,
        opt.multiples,
        opt.speedup_ideal,
        opt3.multiples,
        opt3.speedup_ideal
    );
    assert!(two.plan.n_levels >= 3, "{:?}", two.plan.ratios);
    assert!(
        two.plan.ratios.iter().all(|&r| r == Some(2)),
        "{:?}",
        two.plan.ratios
    );
    assert!(opt.speedup_ideal >= two.speedup_ideal);
    assert!(opt.speedup_ideal >= opt3.speedup_ideal && opt3.plan.n_levels <= 3);
    // Better than two-level splits by a threshold.
    for t in [1.5, 2.0, 2.5, 3.0] {
        let s2 = two_level_speedup(&m, t * b_min, safety, dt);
        assert!(opt.speedup_ideal >= s2, "threshold {t} b_min: {s2}");
        assert!(opt3.speedup_ideal >= s2, "threshold {t} b_min: {s2}");
    }
}

#[test]
fn the_two_level_mode_is_unchanged_by_the_new_parameters() {
    let m = graded_chain();
    let b_min = smallest_step(&m);
    let s: ByStableStep = ron::from_str(&format!("(threshold: {:e})", 3.2 * b_min)).unwrap();
    assert_eq!((s.levels, s.ratio, s.safety), (None, None, 0.9));
    let plan = s.split(&m, &SplitContext { dt: 0.5 * b_min }).unwrap();
    let (p, dt_s, dt_l) = s.split_with_steps(&m).unwrap();
    assert_eq!(plan.n_levels, 2);
    assert_eq!(plan.facet_level, p.facet_level);
    assert_eq!(plan.stable_steps, vec![dt_s, dt_l]);
    assert_eq!(plan.ratios, vec![s.ratio_for(0.5 * b_min, dt_l)]);
    assert_eq!(
        auto(None, None, 0.9).split_with_steps(&m).unwrap_err(),
        "the two-level mode of ByStableStep needs a threshold"
    );
}

#[test]
fn parameters_are_parsed_and_checked_with_exact_messages() {
    let parse = |t: &str| ron::from_str::<ByStableStep>(t);
    let check = |t: &str| parse(t).unwrap().validate();
    assert_eq!(
        parse("(levels: Auto)").unwrap().levels,
        Some(LevelCount::Auto)
    );
    assert_eq!(
        parse("(levels: 3)").unwrap().levels,
        Some(LevelCount::Count(3))
    );
    let s = parse("()").unwrap();
    assert_eq!(
        (s.threshold, s.levels, s.ratio, s.safety),
        (None, None, None, 0.9)
    );
    assert_eq!(s.validate(), Ok(()));
    assert_eq!(check("(ratio: 2, levels: 16, safety: 1.0)"), Ok(()));
    let err = parse("(levels: Many)").unwrap_err().to_string();
    assert!(
        err.ends_with("levels: expected Auto or a number of levels from 1 to 16"),
        "{err}"
    );
    let err = parse("(levels: -2)").unwrap_err().to_string();
    assert!(
        err.ends_with("levels: expected Auto or a number of levels from 1 to 16"),
        "{err}"
    );
    assert_eq!(
        check("(levels: 0)").unwrap_err(),
        "levels must be Auto or 1 to 16, got 0"
    );
    assert_eq!(
        check("(levels: 17)").unwrap_err(),
        "levels must be Auto or 1 to 16, got 17"
    );
    assert_eq!(
        check("(ratio: 1)").unwrap_err(),
        "ratio must be an integer >= 2, got 1"
    );
    assert_eq!(
        check("(ratio: 0)").unwrap_err(),
        "ratio must be an integer >= 2, got 0"
    );
    assert_eq!(
        check("(safety: 0)").unwrap_err(),
        "safety must be in (0, 1], got 0"
    );
    assert_eq!(
        check("(levels: Auto, safety: 1.01)").unwrap_err(),
        "safety must be in (0, 1], got 1.01"
    );
    assert_eq!(
        check("(safety: NaN)").unwrap_err(),
        "safety must be in (0, 1], got NaN"
    );
    // Issue 13: a factor of 1e-320 passed and left GC a plan without levels or ratios.
    assert_eq!(
        check("(safety: 1e-320)").unwrap_err(),
        "safety must be at least 1e-3: a smaller factor asks for steps more than a thousand times below the stable step (a typo?), got 1e-320"
    );
    assert_eq!(check("(safety: 1e-3)"), Ok(()));
    for both in [
        "(threshold: 1e-7, levels: 3)",
        "(threshold: 1e-7, ratio: 2)",
    ] {
        assert_eq!(
            check(both).unwrap_err(),
            "give either threshold (two levels) or levels/ratio (automatic levels), not both"
        );
    }
    assert_eq!(
        check("(threshold: 0)").unwrap_err(),
        "threshold must be > 0 s, got 0"
    );
    // The documented defaults.
    let docs: Vec<(&str, &str, &str)> = ByStableStep::PARAMS
        .iter()
        .map(|p| (p.name, p.unit, p.default))
        .collect();
    assert_eq!(
        docs,
        vec![
            ("threshold", "s", "none (automatic levels)"),
            ("safety", "-", "0.9"),
            ("levels", "-", "Auto"),
            ("ratio", "-", "chosen to maximise the ideal speedup"),
        ]
    );
}
