use kiddo::{Chebyshev, ImmutableKdTree, SquaredEuclidean};

use super::NeighbourSearch;
use crate::error::{Error, Result};
use crate::geometry::Domain;

/// Candidate search through a kiddo `ImmutableKdTree`.
///
/// kiddo 6's periodic radius queries only return allocated vectors, so periodic images are
/// handled here: a query point within the radius of a periodic face is queried again shifted
/// by the box length (at most 2^D queries). Because the radius is below L/2, a particle is
/// near at most one image of the query point, so no candidate is reported twice.
#[derive(Debug)]
pub struct KdTreeSearch<const D: usize> {
    tree: ImmutableKdTree<f64, D>,
    domain: Domain<D>,
}

/// Relative slack on the query radius, so that kiddo's own rounding never drops a pair that
/// the exact predicate keeps ([`Domain::check_support`] leaves room for it).
const RADIUS_SLACK: f64 = 1e-9;

impl<const D: usize> KdTreeSearch<D> {
    /// Builds the tree over `positions`, which must lie in `[0, L)` on periodic axes.
    pub fn new(positions: &[[f64; D]], domain: &Domain<D>) -> Result<Self> {
        for (i, p) in positions.iter().enumerate() {
            for k in 0..D {
                let ok = p[k].is_finite()
                    && (!domain.periodic()[k] || (0.0..domain.lengths()[k]).contains(&p[k]));
                if !ok {
                    return Err(Error::NeighbourSearch(format!(
                        "particle {i} lies outside the box on axis {k} ({})",
                        p[k]
                    )));
                }
            }
        }
        let tree = ImmutableKdTree::new_from_slice(positions)
            .map_err(|e| Error::NeighbourSearch(format!("{e:?}")))?;
        Ok(KdTreeSearch {
            tree,
            domain: *domain,
        })
    }

    /// Calls `f(j, x_j)` once for every particle j whose minimum-image displacement from
    /// `centre` is at most `half_side` on every axis (possibly for a few more: the caller
    /// filters), with its position as the tree stores it (the same bits as the input, read
    /// from the tree's leaves rather than the particle arrays): one kd-tree query per
    /// periodic image of the cube, as in [`NeighbourSearch::for_each_candidate`]. `centre`
    /// must lie in the box on periodic axes. A cube as wide as a periodic axis would meet
    /// itself, so then every particle is reported (still once each).
    pub fn for_each_candidate_in_cube(
        &self,
        centre: &[f64; D],
        half_side: f64,
        mut f: impl FnMut(u32, &[f64; D]),
    ) {
        let r = half_side * (1.0 + RADIUS_SLACK);
        let too_wide =
            (0..D).any(|k| self.domain.periodic()[k] && 2.0 * r >= self.domain.lengths()[k]);
        if too_wide || !r.is_finite() {
            // The whole tree, once.
            self.cube(centre, f64::MAX, &mut f);
            return;
        }
        for_each_image(&self.domain, centre, r, |q| self.cube(q, r, &mut f));
    }

    /// One cube query (Chebyshev radius `r`) around `q`, points included.
    #[inline]
    fn cube(&self, q: &[f64; D], r: f64, f: &mut impl FnMut(u32, &[f64; D])) {
        self.tree
            .query(q)
            .within::<Chebyshev<f64>>(r)
            .unsorted()
            .with_points()
            .visit(|nb| f(nb.item, &nb.point));
    }
}

/// Calls `f` with `point` and each of its periodic images within `r` of a periodic face (at
/// most 2^D points; with r < L / 2 a face on each side cannot both be near).
fn for_each_image<const D: usize>(
    domain: &Domain<D>,
    point: &[f64; D],
    r: f64,
    mut f: impl FnMut(&[f64; D]),
) {
    // Per axis: the shifts of the query point that can reach particles through a face.
    let mut shifts = [[0.0f64; 2]; D];
    let mut counts = [1usize; D];
    for k in 0..D {
        if domain.periodic()[k] {
            let l = domain.lengths()[k];
            if point[k] < r {
                shifts[k][1] = l;
                counts[k] = 2;
            } else if point[k] > l - r {
                shifts[k][1] = -l;
                counts[k] = 2;
            }
        }
    }
    let total: usize = counts.iter().product();
    for combo in 0..total {
        let mut c = combo;
        let q: [f64; D] = std::array::from_fn(|k| {
            let s = shifts[k][c % counts[k]];
            c /= counts[k];
            point[k] + s
        });
        f(&q);
    }
}

impl<const D: usize> NeighbourSearch<D> for KdTreeSearch<D> {
    fn for_each_candidate(&self, point: &[f64; D], radius: f64, f: &mut dyn FnMut(u32)) {
        let r = radius * (1.0 + RADIUS_SLACK);
        for_each_image(&self.domain, point, r, |q| {
            self.tree
                .query(q)
                .within::<SquaredEuclidean<f64>>(r * r)
                .unsorted()
                .visit(|nb| f(nb.item));
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problems::{arrange, Arrangement};

    /// Every particle within the cube (minimum image) is reported exactly once, with its
    /// position, on periodic, open and mixed boxes, cubes near faces and corners included,
    /// and every particle once when the cube is as wide as the box.
    #[test]
    fn cube_query_reports_each_particle_in_the_cube_once() {
        let pos = arrange::<2>(Arrangement::Random, 2000, 4).unwrap();
        for periodic in [[true, true], [false, false], [true, false]] {
            let domain = Domain::new([1.0, 1.0], periodic).unwrap();
            let tree = KdTreeSearch::new(&pos, &domain).unwrap();
            for (centre, half) in [
                ([0.5, 0.5], 0.1),
                ([0.01, 0.99], 0.07),
                ([0.97, 0.02], 0.2),
                ([0.3, 0.6], 0.6),
            ] {
                let mut count = vec![0u32; pos.len()];
                tree.for_each_candidate_in_cube(&centre, half, |j, p| {
                    assert_eq!(*p, pos[j as usize]);
                    count[j as usize] += 1;
                });
                for (j, p) in pos.iter().enumerate() {
                    let d = domain.min_image(p, &centre);
                    let inside = d.iter().all(|v| v.abs() <= half);
                    assert!(count[j] <= 1, "{j} reported {} times", count[j]);
                    assert!(!inside || count[j] == 1, "{j} missed ({periodic:?})");
                }
                if half >= 0.5 && periodic[0] {
                    assert!(count.iter().all(|&c| c == 1));
                }
            }
        }
    }
}
