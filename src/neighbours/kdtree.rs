use kiddo::{ImmutableKdTree, SquaredEuclidean};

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
}

impl<const D: usize> NeighbourSearch<D> for KdTreeSearch<D> {
    fn for_each_candidate(&self, point: &[f64; D], radius: f64, f: &mut dyn FnMut(u32)) {
        let r = radius * (1.0 + RADIUS_SLACK);
        // Per axis: the shifts of the query point that can reach particles through a face.
        let mut shifts = [[0.0f64; 2]; D];
        let mut counts = [1usize; D];
        for k in 0..D {
            if self.domain.periodic()[k] {
                let l = self.domain.lengths()[k];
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
            self.tree
                .query(&q)
                .within::<SquaredEuclidean<f64>>(r * r)
                .unsorted()
                .visit(|nb| f(nb.item));
        }
    }
}
