//! `DamageLattice::stress_block` (what the force kernel calls: the facets of a block up to
//! their tension boundary, then the boundaries loop by loop) gives every facet the bits of
//! the law without shortcuts, facet by facet: blocks of facets of mixed lengths on random
//! strain walks that load, crack, unload, close and crush them, for the laws of
//! `tests/shortcuts.rs`'s kinds and block sizes below, at and above the kernel's block.

use ldpm_damage_lattice::DamageLattice;
use ldpm_engine::material::{FacetPoint, Material, FACET_BLOCK};
use ldpm_engine::rng::SplitMix64;

fn laws() -> Vec<(&'static str, DamageLattice)> {
    vec![
        ("default", DamageLattice::default()),
        (
            "alpha 1, r_st 1, shear softening",
            DamageLattice {
                alpha: 1.0,
                r_st: 1.0,
                r_s: 0.05,
                ..Default::default()
            },
        ),
        (
            "the VUMAT variants",
            DamageLattice {
                k_t: 0.5,
                densification_ratio: 2.0,
                kappa_c3: 0.1,
                r_s: 0.05,
                beta: 0.3,
                ..Default::default()
            }
            .with_vumat_variants(),
        ),
    ]
}

#[test]
fn a_block_gives_every_facet_the_bits_of_the_full_law() {
    let mut rng = SplitMix64::new(0x5EED_B10C_0000_0016);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (mut updates, mut boundaries) = (0u64, 0u64);
    for (name, m) in laws() {
        let hl = m.history_len();
        let eps_t = m.sigma_t / m.e0;
        let eps_c = m.sigma_c0 / m.e0;
        for &nb in &[1usize, 7, FACET_BLOCK, FACET_BLOCK + 29] {
            // Facet k: its length and the scale of its walk.
            let length: Vec<f64> = (0..nb).map(|k| [0.002, 0.01, 0.119, 0.5][k % 4]).collect();
            let scale: Vec<f64> = (0..nb)
                .map(|k| [0.05 * eps_t, 0.3 * eps_t, eps_t, 0.2 * eps_c][(k / 4) % 4])
                .collect();
            let mut h_block = vec![0.0; nb * hl];
            for k in 0..nb {
                m.init_history(length[k], &mut h_block[k * hl..(k + 1) * hl]);
            }
            let mut h_one = h_block.clone();
            let mut strain = vec![[0.0f64; 3]; nb];
            let mut ev = vec![0.0f64; nb];
            let mut s_block = vec![[0.0f64; 3]; nb];
            let mut s_one = vec![[0.0f64; 3]; nb];
            for step in 0..300 {
                for k in 0..nb {
                    for e in strain[k].iter_mut() {
                        *e += scale[k] * rng.symmetric();
                    }
                    ev[k] = 0.5 * ev[k] + 0.5 * strain[k][0] + 0.1 * scale[k] * rng.symmetric();
                }
                let points = |prev: &[[f64; 3]]| -> Vec<FacetPoint> {
                    (0..nb)
                        .map(|k| FacetPoint {
                            strain: strain[k],
                            volumetric_strain: ev[k],
                            length: length[k],
                            dt: 1e-7,
                            previous_stress: prev[k],
                        })
                        .collect()
                };
                let pb = points(&s_block);
                let po = points(&s_one);
                m.stress_block(&pb, &mut h_block, &mut s_block);
                for k in 0..nb {
                    s_one[k] = m.stress_without_shortcuts(&po[k], &mut h_one[k * hl..(k + 1) * hl]);
                    let past_limit = po[k].strain[0] > 0.0
                        && m.e0 * h_one[k * hl + 3].hypot(m.alpha.sqrt() * h_one[k * hl + 4])
                            > m.sigma_t;
                    boundaries += past_limit as u64;
                }
                for k in 0..nb {
                    assert_eq!(
                        bits(&s_block[k]),
                        bits(&s_one[k]),
                        "{name}, block of {nb}, facet {k}, step {step}: stress"
                    );
                }
                assert_eq!(
                    bits(&h_block),
                    bits(&h_one),
                    "{name}, block of {nb}, step {step}: history"
                );
                updates += nb as u64;
            }
        }
    }
    println!(
        "{updates} updates compared bit for bit, {boundaries} in tension past the elastic limit"
    );
    // The boundary loops were exercised, and not by every update.
    assert!(
        boundaries > updates / 20 && boundaries < updates,
        "{boundaries} of {updates}"
    );
}
