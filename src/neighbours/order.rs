//! A spatial order of the particles: neighbours near in memory.
//!
//! Every operator application and every neighbour-list row gathers the data of a particle's
//! neighbours; when the particles are stored in an arbitrary order (read from a file, or
//! mixed by the flow over many steps) those gathers miss the caches. Renumbering the particles
//! along a Morton (Z-order) curve keeps most neighbours within a few cache lines of each other.
//! Apply it with [`Particles::permuted`](crate::particles::Particles::permuted).

use crate::error::{Error, Result};

/// The order of `positions` along a Morton curve over their bounding box: `order[k]` is the
/// particle that goes to place `k` (the convention of
/// [`Particles::permuted`](crate::particles::Particles::permuted)).
///
/// Each coordinate is quantised to 63 / D bits over the bounding box and the bits are
/// interleaved (axis 0 lowest); ties (particles in one quantisation cell) keep their index
/// order, so the result is deterministic. An error for a non-finite coordinate.
///
/// ```
/// use lmc_sph::neighbours::morton_order;
/// // The four corners of a square: Z order visits (0,0), (1,0), (0,1), (1,1).
/// let pts = [[1.0, 1.0], [0.0, 1.0], [1.0, 0.0], [0.0, 0.0]];
/// assert_eq!(morton_order(&pts).unwrap(), vec![3, 2, 1, 0]);
/// ```
pub fn morton_order<const D: usize>(positions: &[[f64; D]]) -> Result<Vec<usize>> {
    if D == 0 || D > 3 {
        return Err(Error::invalid("dimension", format!("{D} (1, 2 or 3)")));
    }
    let mut lo = [f64::INFINITY; D];
    let mut hi = [f64::NEG_INFINITY; D];
    for (index, p) in positions.iter().enumerate() {
        for k in 0..D {
            if !p[k].is_finite() {
                return Err(Error::NonFinite {
                    what: "position",
                    index,
                    value: p[k],
                });
            }
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let bits = 63 / D as u32;
    let top = ((1u64 << bits) - 1) as f64;
    // Cells per unit length on each axis (a flat axis maps to cell 0).
    let scale: [f64; D] = std::array::from_fn(|k| {
        let extent = hi[k] - lo[k];
        if extent > 0.0 {
            top / extent
        } else {
            0.0
        }
    });
    let mut keyed: Vec<(u64, usize)> = positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let q: [u64; D] =
                std::array::from_fn(|k| (((p[k] - lo[k]) * scale[k]).clamp(0.0, top)) as u64);
            (interleave(&q, bits), i)
        })
        .collect();
    keyed.sort_unstable();
    Ok(keyed.into_iter().map(|(_, i)| i).collect())
}

/// Bit b of coordinate k goes to bit b D + k of the key.
fn interleave<const D: usize>(q: &[u64; D], bits: u32) -> u64 {
    let mut key = 0u64;
    for b in 0..bits {
        for (k, &c) in q.iter().enumerate() {
            key |= ((c >> b) & 1) << (b as usize * D + k);
        }
    }
    key
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a 2^k x 2^k lattice the order is the Z curve: place t holds the point whose
    /// coordinates are the even and odd bits of t.
    #[test]
    fn lattice_order_is_the_z_curve() {
        let side = 16usize;
        let pts: Vec<[f64; 2]> = (0..side * side)
            .map(|i| [(i % side) as f64, (i / side) as f64])
            .collect();
        let order = morton_order(&pts).unwrap();
        for (t, &i) in order.iter().enumerate() {
            let (mut x, mut y) = (0, 0);
            for b in 0..4 {
                x |= ((t >> (2 * b)) & 1) << b;
                y |= ((t >> (2 * b + 1)) & 1) << b;
            }
            assert_eq!(i, y * side + x, "place {t}");
        }
    }

    #[test]
    fn is_a_permutation_and_rejects_nan() {
        let pts: Vec<[f64; 3]> = (0..1000)
            .map(|i| {
                let f = i as f64;
                [(f * 0.37).fract(), (f * 0.61).fract(), 0.5]
            })
            .collect();
        let mut order = morton_order(&pts).unwrap();
        order.sort_unstable();
        assert!(order.iter().enumerate().all(|(k, &i)| k == i));
        assert!(morton_order::<2>(&[]).unwrap().is_empty());
        assert!(matches!(
            morton_order(&[[0.0, f64::NAN]]),
            Err(Error::NonFinite { index: 0, .. })
        ));
    }
}
