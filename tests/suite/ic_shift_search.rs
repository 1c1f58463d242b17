//! The shift search's first attempt factorises A's values in place (one value buffer where
//! no shift is needed); when it fails, A's values are placed on the pattern again and the
//! search goes on in its attempt buffers. Against the searches that never factorise in place
//! (a hint above zero) and against one factorisation at the shift found.

use crate::common::config2;
use lmc_sph::precond::{IcFill, IcOptions, IcOrdering, IncompleteCholesky};
use lmc_sph::prelude::*;
use lmc_sph::problems::Arrangement;

/// S of the sheared 2D lattice (N = 2500, Gaussian h = spacing) with its diagonal scaled by
/// `f`: below 1 the incomplete factorisations need a shift.
fn weakened(f: f64) -> (sprs::CsMat<f64>, sprs::CsMat<f64>) {
    let c = config2(Arrangement::Perturbed, 2500, KernelKind::Gaussian, 1.0, 1.0);
    let a = lmc_sph::operator::assemble_sparse(&c, Form::Symmetric);
    let mut b = a.clone();
    for (i, mut row) in b.outer_iterator_mut().enumerate() {
        for (j, v) in row.iter_mut() {
            if j == i {
                *v *= f;
            }
        }
    }
    (a, b)
}

/// Orders with a permutation (the re-placement renumbers the columns) and without, both
/// fills, parts or none.
fn orders() -> Vec<IcOptions> {
    let of = |fill, ordering, cluster_coupling| IcOptions {
        fill,
        ordering,
        cluster_coupling,
        ..Default::default()
    };
    let parts = IcOrdering::Partitioned {
        parts: 3,
        threshold: 0.75,
    };
    vec![
        of(IcFill::Zero, IcOrdering::Natural, None),
        of(
            IcFill::Zero,
            IcOrdering::DEFAULT,
            Some(IcOptions::CLUSTER_COUPLING),
        ),
        of(IcFill::Zero, parts, None),
        of(IcFill::Level1, parts, None),
    ]
}

/// Where the first attempt (no shift, in place) fails, the search that follows finds the
/// shift and the factor, bit for bit, of a search that starts from a hint (and so never
/// factorises in place), and of one factorisation at that shift.
#[test]
fn a_failed_in_place_attempt_gives_the_factor_of_a_hinted_search() {
    let (_, b) = weakened(0.9);
    for o in orders() {
        let fresh = IncompleteCholesky::with_options(&b, &o).unwrap();
        let shift = fresh.shift();
        assert!(
            shift > 0.0,
            "{o:?}: the weakened matrix should need a shift"
        );
        assert!(fresh.attempts() > 1, "{o:?}");
        let hinted = IncompleteCholesky::with_options(
            &b,
            &IcOptions {
                shift_hint: Some(shift),
                ..o
            },
        )
        .unwrap();
        assert_eq!(hinted.shift(), shift, "{o:?}");
        assert_eq!(hinted.factor().data(), fresh.factor().data(), "{o:?}");
        let once = IncompleteCholesky::with_shift(&b, &o, shift).unwrap();
        assert_eq!(once.factor().data(), fresh.factor().data(), "{o:?}");
        assert_eq!(once.factor().indices(), fresh.factor().indices(), "{o:?}");
    }
}

/// A refactorisation from a factor that needed no shift factorises the new values in place
/// of the old factor's; when the new matrix needs a shift, it gives the factor of a
/// refactorisation from a shifted factor on the same pattern, which searches from that
/// shift's hint, bit for bit.
#[test]
fn a_refactorisation_that_fails_in_place_gives_the_hinted_one() {
    let (a, b) = weakened(0.9);
    for o in orders() {
        let unshifted = IncompleteCholesky::with_options(&a, &o).unwrap();
        assert_eq!(
            unshifted.shift(),
            0.0,
            "{o:?}: S itself should need no shift"
        );
        assert_eq!(unshifted.attempts(), 1, "{o:?}");
        // The same order and pattern (they depend on the matrix and the options only).
        let shifted = IncompleteCholesky::with_shift(&a, &o, 1e-3).unwrap();
        assert_eq!(shifted.factor().indices(), unshifted.factor().indices());
        let (from_unshifted, fit) = unshifted.refactor(&b).unwrap();
        assert_eq!(fit.dropped, 0);
        let (from_shifted, _) = shifted.refactor(&b).unwrap();
        assert!(from_unshifted.shift() > 0.0, "{o:?}");
        assert_eq!(from_unshifted.shift(), from_shifted.shift(), "{o:?}");
        assert_eq!(
            from_unshifted.factor().data(),
            from_shifted.factor().data(),
            "{o:?}"
        );
    }
}
