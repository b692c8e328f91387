//! With m = 1 the Gravouil–Combescure scheme is monolithic central difference written on two
//! subdomains: the interface multipliers make both copies of an interface particle move as
//! the original particle, whatever the split. With no S facet (splitter Single) it is central
//! difference with the coarse step, bit for bit.

mod common;
use common::*;
use ldpm_central_difference::CentralDifference;
use ldpm_engine::integrator::Stepper;
use ldpm_gravouil_combescure::GravouilCombescure;

const BAR: &str = r#"(
    mesh: Chain(n: 101, length: 1.0, area: 1e-4),
    materials: [
        (law: Elastic(e0: 200e9, density: 7800)),
        (law: Elastic(e0: 5e9, density: 19500), region: Box(min: (0.5, -1, -1), max: (2, 1, 1))),
    ],
    sets: { "left": Ids([0]), "right": Ids([100]) },
    boundary: [Velocity(set: "left", dof: X, value: -1.0, ramp: 2e-5), Fixed(set: "left", dofs: [Y, Z])],
    integrator: CentralDifference(dt: 1e-6),
    SPLITTER
    duration: 1e-3,
)"#;

fn bar(splitter: &str) -> ldpm_engine::scenario::Scene {
    scene(&BAR.replace("SPLITTER", splitter))
}

/// GC with m = 1 against CD after `steps` steps: (relative displacement difference, |interface
/// energy| / W_ext, difference of the energy balances / W_ext).
fn compare(sc: &ldpm_engine::scenario::Scene, dt: f64, steps: u64) -> (f64, f64, f64) {
    let model = &sc.model;
    let part = partition(sc, dt);
    let cd = CentralDifference::new(dt, 0.0);
    let mut u_cd = Vec::new();
    let mut e_cd = 0.0;
    drive(&cd, model, &part, steps, |i, k, _| {
        if k == steps {
            u_cd = global_u(&i.parts(), model);
            e_cd = balance(&i.parts()).0;
        }
    });
    let gc_spec = GravouilCombescure::new(dt, Some(1));
    let mut out = (0.0, 0.0, 0.0);
    drive(&gc_spec, model, &part, steps, |i, k, _| {
        if k == steps {
            let parts = i.parts();
            let u = global_u(&parts, model);
            let (e, w_ext, _) = balance(&parts);
            let ie = i.interface().map_or(0.0, |r| r.interface_energy);
            let w_if: Vec<f64> = parts
                .iter()
                .map(|p| p.state.ledger.interface_work)
                .collect();
            println!("  interface work per part {w_if:?} J, W_ext {w_ext:.4e} J");
            out = (
                rel_diff(&u, &u_cd),
                ie.abs() / w_ext.abs(),
                (e - e_cd).abs() / w_ext.abs(),
            );
        }
    });
    out
}

#[test]
fn ratio_one_reproduces_central_difference_on_a_bimaterial_chain() {
    for (name, sp) in [
        ("Single", "splitter: Single(),"),
        (
            "Region (material interface)",
            "splitter: Region(shape: Box(min: (-1, -1, -1), max: (0.5, 1, 1))),",
        ),
        (
            "Region (inside the stiff half)",
            "splitter: Region(shape: Box(min: (0.2, -1, -1), max: (0.3, 1, 1))),",
        ),
        ("ByMaterial", "splitter: ByMaterial(indices: [1]),"),
    ] {
        let sc = bar(sp);
        let (du, ie, eb) = compare(&sc, 4e-7, 1000);
        println!("m = 1, {name}: displacement difference {du:.3e} (relative), |interface energy| / W_ext {ie:.3e}, energy balance minus CD's {eb:.3e}");
        assert!(du < 1e-12, "{name}: {du}");
        assert!(ie < 1e-12, "{name}: {ie}");
        assert!(eb < 1e-10, "{name}: {eb}");
    }
}

#[test]
fn ratio_one_reproduces_central_difference_on_a_cubic_lattice_with_prescribed_interface_dofs() {
    // Rotational DOFs; the bottom face (fixed) and the top face (pulled) cross the
    // interface plane x = 1.5 h, so interface particles carry prescribed DOFs.
    let sc = scene(
        r#"(
        mesh: CubicLattice(n: (4, 4, 6), spacing: 0.01),
        materials: [(law: Elastic(e0: 30e9, alpha: 0.3, density: 2400))],
        sets: {
            "bottom": Box(min: (-1, -1, -1), max: (1, 1, 0.001)),
            "top": Box(min: (-1, -1, 0.049), max: (1, 1, 1)),
        },
        boundary: [
            Fixed(set: "bottom", dofs: [X, Y, Z, RX, RY, RZ]),
            Velocity(set: "top", dof: Z, value: 0.5, ramp: 1e-5),
            Velocity(set: "top", dof: X, value: 0.2),
        ],
        integrator: CentralDifference(dt: 1e-7),
        splitter: Region(shape: Box(min: (-1, -1, -1), max: (0.015, 1, 1))),
        duration: 1e-4,
    )"#,
    );
    let dt = 5e-7;
    let (du, ie, eb) = compare(&sc, dt, 1000);
    println!("m = 1, cubic lattice with rotations: displacement difference {du:.3e}, |interface energy| / W_ext {ie:.3e}, energy balance minus CD's {eb:.3e}");
    assert!(du < 1e-12, "{du}");
    assert!(ie < 1e-12, "{ie}");
    assert!(eb < 1e-10, "{eb}");
    // The interface carries prescribed DOFs that are kept out of the multiplier system.
    let gc = GravouilCombescure::new(dt, Some(1))
        .stepper(&sc.model, &partition(&sc, dt))
        .unwrap();
    let (free, prescribed) = gc.multiplier_count();
    println!("multipliers {free}, interface DOFs prescribed on both copies {prescribed}");
    assert!(prescribed > 0 && free > 0);
}

#[test]
fn single_splitter_is_central_difference_with_the_coarse_step_bit_for_bit() {
    let sc = bar("splitter: Single(),");
    let model = &sc.model;
    let part = partition(&sc, 1e-7);
    let (m, dt) = (3, 1e-7);
    let cd = CentralDifference::new(m as f64 * dt, 0.0);
    let mut u_cd = Vec::new();
    drive(&cd, model, &part, 500, |i, k, _| {
        if k == 500 {
            u_cd = global_u(&i.parts(), model);
        }
    });
    let gc_spec = GravouilCombescure::new(dt, Some(m));
    let mut u_gc = Vec::new();
    drive(&gc_spec, model, &part, 500, |i, k, _| {
        if k == 500 {
            assert_eq!(i.parts().len(), 1);
            assert!(i.interface().is_none());
            u_gc = global_u(&i.parts(), model);
        }
    });
    assert_eq!(u_gc, u_cd);
}
