use super::NeighbourSearch;
use crate::geometry::Domain;

/// The O(N^2) reference search: every particle is tested against every other by minimum image.
#[derive(Clone, Debug)]
pub struct BruteForce<const D: usize> {
    positions: Vec<[f64; D]>,
    domain: Domain<D>,
}

impl<const D: usize> BruteForce<D> {
    /// A reference search over `positions` (inside the box on periodic axes).
    pub fn new(positions: &[[f64; D]], domain: &Domain<D>) -> Self {
        BruteForce {
            positions: positions.to_vec(),
            domain: *domain,
        }
    }
}

impl<const D: usize> NeighbourSearch<D> for BruteForce<D> {
    fn for_each_candidate(&self, point: &[f64; D], radius: f64, f: &mut dyn FnMut(u32)) {
        let r2 = radius * radius;
        for (j, p) in self.positions.iter().enumerate() {
            if self.domain.distance_sq(point, p) <= r2 {
                f(j as u32);
            }
        }
    }
}
