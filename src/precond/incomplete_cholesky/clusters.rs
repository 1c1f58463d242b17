//! The strong couplings a_ij >= t sqrt(a_ii a_jj): which rows have one (the strong-first
//! orders eliminate them first), and the clusters they join
//! ([`IcOptions::cluster_coupling`](super::IcOptions::cluster_coupling)).

use super::rows::{map_rows, pattern_block, Ix};
use crate::par::Par;

/// The diagonal of the rows (0 where a row has none).
pub(super) fn diagonal_of<I: Ix>(
    par: Par,
    n: usize,
    ip: &[usize],
    ind: &[I],
    val: &[f64],
) -> Vec<f64> {
    let o = ip[0];
    map_rows(par, n, |i| {
        (ip[i] - o..ip[i + 1] - o)
            .rev()
            .find(|&q| ind[q].ix() == i)
            .map_or(0.0, |q| val[q])
    })
}

/// Whether entry `q` (row i, column j != i) couples at >= the threshold whose square is
/// `t2`: a_ij >= t sqrt(a_ii a_jj)  <=>  a_ij^2 >= t^2 a_ii a_jj (a_ij > 0), no square roots.
#[inline]
fn strong_entry(val: f64, t2: f64, dii: f64, djj: f64) -> bool {
    val > 0.0 && val * val >= t2 * dii * djj
}

/// Whether each row's strongest normalised coupling reaches `threshold` (`diag`: the
/// rows' [`diagonal_of`]).
pub(super) fn strong_rows<I: Ix>(
    par: Par,
    n: usize,
    ip: &[usize],
    ind: &[I],
    val: &[f64],
    diag: &[f64],
    threshold: f64,
) -> Vec<bool> {
    let o = ip[0];
    let t2 = threshold * threshold;
    map_rows(par, n, |i| {
        (ip[i] - o..ip[i + 1] - o).any(|q| {
            let j = ind[q].ix();
            j != i && strong_entry(val[q], t2, diag[i], diag[j])
        })
    })
}

/// The clusters of [`IcOptions::cluster_coupling`](super::IcOptions::cluster_coupling), in
/// A's numbering: the connected components of the couplings >= the threshold, those of two
/// rows or more.
pub(super) struct Clusters {
    /// Row -> its cluster (u32::MAX: a row alone).
    id: Vec<u32>,
    /// Cluster k's rows, increasing: `members[start[k]..start[k + 1]]`; the clusters in the
    /// order of their first rows (so they depend on the matrix alone).
    start: Vec<usize>,
    members: Vec<u32>,
}

impl Clusters {
    /// `diag`: the rows' [`diagonal_of`].
    pub(super) fn new<I: Ix>(
        par: Par,
        n: usize,
        ip: &[usize],
        ind: &[I],
        val: &[f64],
        diag: &[f64],
        threshold: f64,
    ) -> Self {
        let o = ip[0];
        let t2 = threshold * threshold;
        // The strong entries (i, j != i), found in parallel blocks and joined in order. Both
        // triangles are read, so that a pair is strong when either of its entries is,
        // whatever the numbering (a_ij and a_ji may differ in the last bit).
        let size = pattern_block(n);
        let blocks = map_rows(par, n.div_ceil(size), |b| {
            let mut pairs = Vec::new();
            for i in b * size..n.min((b + 1) * size) {
                for q in ip[i] - o..ip[i + 1] - o {
                    let j = ind[q].ix();
                    if j != i && strong_entry(val[q], t2, diag[i], diag[j]) {
                        pairs.push((i as u32, j as u32));
                    }
                }
            }
            pairs
        });
        // Union-find, sequential over the strong pairs (a few per cent of the rows): each
        // root is its component's smallest row, whatever the order of the unions.
        let mut parent: Vec<u32> = (0..n as u32).collect();
        let find = |parent: &mut [u32], mut x: u32| {
            while parent[x as usize] != x {
                let up = parent[parent[x as usize] as usize];
                parent[x as usize] = up;
                x = up;
            }
            x
        };
        for &(i, j) in blocks.iter().flatten() {
            let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
            parent[ri.max(rj) as usize] = ri.min(rj);
        }
        let mut size = vec![0u32; n];
        let roots: Vec<u32> = (0..n as u32).map(|i| find(&mut parent, i)).collect();
        for &r in &roots {
            size[r as usize] += 1;
        }
        // Number the clusters of two or more by their roots, then place their rows.
        let mut id = vec![u32::MAX; n];
        let mut start = vec![0];
        for r in 0..n {
            if size[r] > 1 {
                id[r] = (start.len() - 1) as u32;
                start.push(start[start.len() - 1] + size[r] as usize);
            }
        }
        let mut next = start.clone();
        let mut members = vec![0u32; start[start.len() - 1]];
        for (i, &r) in roots.iter().enumerate() {
            let k = id[r as usize];
            if k != u32::MAX {
                id[i] = k;
                members[next[k as usize]] = i as u32;
                next[k as usize] += 1;
            }
        }
        Clusters { id, start, members }
    }

    /// The rows of `row`'s cluster (itself included); empty for a row alone.
    pub(super) fn of(&self, row: usize) -> &[u32] {
        match self.id[row] {
            u32::MAX => &[],
            k => &self.members[self.start[k as usize]..self.start[k as usize + 1]],
        }
    }

    /// Whether no row has a cluster.
    pub(super) fn is_empty(&self) -> bool {
        self.members.is_empty()
    }
}
