//! A spatial order of the particles: neighbours near in memory.
//!
//! Every operator application and every neighbour-list row gathers the data of a particle's
//! neighbours; when the particles are stored in an arbitrary order (read from a file, or
//! mixed by the flow over many steps) those gathers miss the caches. Renumbering the particles
//! along a Morton (Z-order) curve keeps most neighbours within a few cache lines of each other.
//! A Hilbert curve does as well and has no jumps: consecutive places are always neighbouring
//! cells, which incomplete Cholesky prefers (on the sheared 2D lattices of docs/solvers.md §5,
//! CG + ic0 in blocks takes 14-19 iterations in Hilbert order against 29-40 in Morton order).
//! Apply either with [`Particles::permuted`](crate::particles::Particles::permuted).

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
    let bits = 63 / D.max(1) as u32;
    sorted_by_key(positions, |q| interleave(q, bits))
}

/// The order of `positions` along a Hilbert curve over their bounding box, in the convention
/// of [`morton_order`] (`order[k]` is the particle that goes to place `k`).
///
/// The same quantisation as [`morton_order`] (63 / D bits an axis over the bounding box;
/// ties keep their index order); the key is Skilling's Hilbert index (J. Skilling,
/// "Programming the Hilbert curve", AIP Conf. Proc. 707, 2004), so on a 2^k lattice
/// consecutive places are lattice neighbours. An error for a non-finite coordinate.
///
/// ```
/// use lmc_sph::neighbours::hilbert_order;
/// // The four corners of a square: the curve visits (0,0), (0,1), (1,1), (1,0).
/// let pts = [[1.0, 1.0], [0.0, 1.0], [1.0, 0.0], [0.0, 0.0]];
/// assert_eq!(hilbert_order(&pts).unwrap(), vec![3, 1, 0, 2]);
/// ```
pub fn hilbert_order<const D: usize>(positions: &[[f64; D]]) -> Result<Vec<usize>> {
    let bits = 63 / D.max(1) as u32;
    sorted_by_key(positions, |q| hilbert_index(q, bits))
}

/// The Hilbert index of each position quantised over the fixed box `[0, lengths)` (63 / D
/// bits an axis; a coordinate outside is clamped to the box's edge cells): unlike
/// [`hilbert_order`], whose quantisation follows the bounding box of the points given, keys
/// of different point sets (the particles of different processes, or of different times)
/// compare on one curve, so contiguous key ranges cut the box into compact pieces (the
/// domain decomposition of `crate::distributed`). An error for a non-finite coordinate.
///
/// ```
/// use lmc_sph::neighbours::hilbert_keys;
/// // The curve over the unit square visits the quadrant at the origin first.
/// let k = hilbert_keys(&[[0.1, 0.1], [0.9, 0.1]], &[1.0, 1.0]).unwrap();
/// assert!(k[0] < k[1]);
/// ```
pub fn hilbert_keys<const D: usize>(
    positions: &[[f64; D]],
    lengths: &[f64; D],
) -> Result<Vec<u64>> {
    if D == 0 || D > 3 {
        return Err(Error::invalid("dimension", format!("{D} (1, 2 or 3)")));
    }
    let bits = 63 / D as u32;
    let top = ((1u64 << bits) - 1) as f64;
    let scale: [f64; D] = std::array::from_fn(|k| (top + 1.0) / lengths[k]);
    positions
        .iter()
        .enumerate()
        .map(|(index, p)| {
            if let Some(k) = (0..D).find(|&k| !p[k].is_finite()) {
                return Err(Error::NonFinite {
                    what: "position",
                    index,
                    value: p[k],
                });
            }
            let q: [u64; D] = std::array::from_fn(|k| (p[k] * scale[k]).clamp(0.0, top) as u64);
            Ok(hilbert_index(&q, bits))
        })
        .collect()
}

/// The particles sorted by `key` of their coordinates quantised to 63 / D bits over the
/// bounding box (ties in index order).
fn sorted_by_key<const D: usize>(
    positions: &[[f64; D]],
    key: impl Fn(&[u64; D]) -> u64,
) -> Result<Vec<usize>> {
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
            (key(&q), i)
        })
        .collect();
    keyed.sort_unstable();
    Ok(keyed.into_iter().map(|(_, i)| i).collect())
}

/// Skilling's Hilbert index of the cell `q` (`bits` bits an axis): his AxestoTranspose, then
/// the transposed bits read from the top level down, axis 0 first within a level.
fn hilbert_index<const D: usize>(q: &[u64; D], bits: u32) -> u64 {
    if D == 1 {
        return q[0]; // the curve of a line is the line (the transform below is for D >= 2)
    }
    let mut x = *q;
    let top = 1u64 << (bits - 1);
    // Inverse undo: at each level, invert or exchange the lower bits.
    let mut bit = top;
    while bit > 1 {
        let low = bit - 1;
        for i in 0..D {
            if x[i] & bit != 0 {
                x[0] ^= low;
            } else {
                let t = (x[0] ^ x[i]) & low;
                x[0] ^= t;
                x[i] ^= t;
            }
        }
        bit >>= 1;
    }
    // Gray encode.
    for i in 1..D {
        x[i] ^= x[i - 1];
    }
    let mut t = 0;
    let mut bit = top;
    while bit > 1 {
        if x[D - 1] & bit != 0 {
            t ^= bit - 1;
        }
        bit >>= 1;
    }
    for c in x.iter_mut() {
        *c ^= t;
    }
    let mut key = 0u64;
    for b in (0..bits).rev() {
        for c in &x {
            key = (key << 1) | ((c >> b) & 1);
        }
    }
    key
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

    /// On a 2^k lattice (2D and 3D) consecutive places of the Hilbert order are lattice
    /// neighbours (distance exactly 1), the first place is the origin, and every point is
    /// visited once.
    #[test]
    fn hilbert_order_is_continuous_on_a_lattice() {
        fn check<const D: usize>(side: usize) {
            let n = side.pow(D as u32);
            let pts: Vec<[f64; D]> = (0..n)
                .map(|i| std::array::from_fn(|k| ((i / side.pow(k as u32)) % side) as f64))
                .collect();
            let order = hilbert_order(&pts).unwrap();
            assert_eq!(pts[order[0]], [0.0; D]);
            for w in order.windows(2) {
                let d: f64 = (0..D).map(|k| (pts[w[0]][k] - pts[w[1]][k]).abs()).sum();
                assert_eq!(d, 1.0, "{D}D: {:?} -> {:?}", pts[w[0]], pts[w[1]]);
            }
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert!(sorted.iter().enumerate().all(|(k, &i)| k == i));
        }
        check::<2>(16);
        check::<3>(8);
        check::<1>(16);
    }

    #[test]
    fn is_a_permutation_and_rejects_nan() {
        let pts: Vec<[f64; 3]> = (0..1000)
            .map(|i| {
                let f = i as f64;
                [(f * 0.37).fract(), (f * 0.61).fract(), 0.5]
            })
            .collect();
        for f in [morton_order::<3>, hilbert_order::<3>] {
            let mut order = f(&pts).unwrap();
            order.sort_unstable();
            assert!(order.iter().enumerate().all(|(k, &i)| k == i));
            assert!(f(&[]).unwrap().is_empty());
            assert!(matches!(
                f(&[[0.0, f64::NAN, 0.0]]),
                Err(Error::NonFinite { index: 0, .. })
            ));
        }
        assert!(hilbert_order::<2>(&[]).unwrap().is_empty());
    }
}
