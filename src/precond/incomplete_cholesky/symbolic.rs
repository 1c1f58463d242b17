//! The symbolic part of a factorisation: the elimination order, the clusters, the factor's
//! pattern (A's permuted lower triangle, the clusters' unions, the level-1 fill) with A's
//! values placed on it ([`place`]), and where the parts' own columns start. Built once; the
//! shift search's attempts and a refactorisation reuse it.

use rayon::prelude::*;

use super::clusters::{diagonal_of, strong_rows, Clusters};
use super::options::{check_threshold, IcFill, IcOptions, IcOrdering};
use super::ordering::{inverse, partitioned, rcm, strong_first};
use super::place::{place, Layout, Rows};
use super::rows::{join_blocks, map_rows, pattern_block, Ix};
use crate::error::{Error, Result};
use crate::par::Par;

/// A pattern task's scratch: the stamps, the row's columns.
type Scratch = (Vec<u32>, Vec<u32>);

/// The permuted lower-triangle pattern of the factor, A's values on it, the order and its
/// parts.
pub(super) struct Symbolic {
    /// The rows of the pattern, the diagonal last in each row.
    pub(super) offsets: Vec<usize>,
    pub(super) cols: Vec<u32>,
    /// A's values in the pattern (zero at the fill).
    pub(super) base: Vec<f64>,
    /// New index -> old index; `None` for the natural order.
    pub(super) perm: Option<Vec<usize>>,
    /// Old index -> new index (empty for the natural order).
    pub(super) inv: Vec<usize>,
    /// The parts' boundaries (see [`IncompleteCholesky::parts`](super::IncompleteCholesky::parts)).
    pub(super) split: Vec<usize>,
    /// See [`Pattern::mid`](super::numeric::Pattern::mid).
    pub(super) mid: Vec<usize>,
}

impl Symbolic {
    /// From the rows `a` of a symmetric matrix.
    pub(super) fn new<I: Ix>(a: Rows<I>, options: &IcOptions) -> Result<Self> {
        let Rows { ip, ind, val } = a;
        let n = a.n();
        let IcOptions {
            ordering,
            fill,
            cluster_coupling,
            par,
            ..
        } = *options;
        if u32::try_from(n).is_err() {
            return Err(Error::invalid("matrix", "IC(0) takes fewer than 2^32 rows"));
        }
        let cluster_coupling = cluster_coupling.filter(|_| fill == IcFill::Zero);
        // The diagonal, read once for the clusters and the strong-first orders.
        let diag = match (cluster_coupling, ordering) {
            (None, IcOrdering::Natural | IcOrdering::ReverseCuthillMcKee) => Vec::new(),
            _ => diagonal_of(par, n, ip, ind, val),
        };
        let clusters = match cluster_coupling {
            Some(t) => {
                check_threshold(t)?;
                Some(Clusters::new(par, n, ip, ind, val, &diag, t)).filter(|c| !c.is_empty())
            }
            None => None,
        };
        let mut split = vec![0];
        let perm = match ordering {
            IcOrdering::Natural => None,
            IcOrdering::ReverseCuthillMcKee => Some(rcm(n, ip, ind)),
            IcOrdering::StrongFirst { threshold } => {
                check_threshold(threshold)?;
                Some(strong_first(par, n, ip, ind, val, &diag, threshold))
            }
            IcOrdering::Partitioned { parts, threshold } => {
                check_threshold(threshold)?;
                let parts = if parts == 0 {
                    IcOrdering::auto_parts(n)
                } else {
                    parts
                };
                let strong = strong_rows(par, n, ip, ind, val, &diag, threshold);
                let (order, bounds) =
                    partitioned(par, n, ip, ind, &strong, parts, clusters.as_ref());
                split = bounds;
                Some(order)
            }
        };
        // Row i of the factor is row perm[i] of A, its columns renumbered by the inverse.
        let inv = perm.as_ref().map(|p| inverse(p));
        let adj = (fill == IcFill::Level1)
            .then(|| Adjacency::new(par, n, ip, ind, perm.as_deref(), inv.as_deref()));
        let renumber = |j: usize| inv.as_ref().map_or(j, |v| v[j]);
        let (first, last) = (split[0], split[split.len() - 1]);
        // Level-1 fill (i, j) may not join the interiors of two parts: a row of part p takes
        // fill only in the columns before the parts or from split[p] on (once per row).
        let own_start = |i: usize| {
            if i < first || i >= last {
                0
            } else {
                split[split.partition_point(|&e| e <= i) - 1]
            }
        };
        // Per task: `stamp[j] == i` marks column j as taken by row i.
        let size = pattern_block(n);
        let pattern = |(stamp, row): &mut Scratch, b: usize| {
            let rows = b * size..n.min((b + 1) * size);
            let mut ends = Vec::with_capacity(rows.len());
            // Room for A's lower triangle and as much fill again (no regrowth at ic1).
            let room = rows.len() * (ip[n] - ip[0]).div_ceil(n.max(1));
            let mut cols = Vec::with_capacity(room);
            for i in rows {
                let old = perm.as_ref().map_or(i, |p| p[i]);
                let (lo, hi) = (ip[old] - ip[0], ip[old + 1] - ip[0]);
                row.clear();
                for q in lo..hi {
                    let j = renumber(ind[q].ix());
                    if j < i {
                        row.push(j as u32);
                    }
                }
                if adj.is_some() || clusters.is_some() {
                    // Mark A's entries (the fill below is added once each).
                    stamp[i] = i as u32;
                    for &j in row.iter() {
                        stamp[j as usize] = i as u32;
                    }
                }
                let own = own_start(i);
                // (The parts' separator counts the clusters' couplings: none of this fill
                // joins two parts' interiors.)
                let mut take = |j: usize| {
                    if j < i && stamp[j] != i as u32 {
                        debug_assert!(j < first || j >= own, "cluster fill across parts");
                        stamp[j] = i as u32;
                        row.push(j as u32);
                    }
                };
                if let Some(cl) = &clusters {
                    // Row i takes the union of its cluster's rows, and the members of the
                    // clusters of its neighbours (the same pairs seen from the other side).
                    for &c in cl.of(old) {
                        for q in ip[c as usize] - ip[0]..ip[c as usize + 1] - ip[0] {
                            take(renumber(ind[q].ix()));
                        }
                    }
                    for q in lo..hi {
                        for &c in cl.of(ind[q].ix()) {
                            take(renumber(c as usize));
                        }
                    }
                }
                if let Some(adj) = &adj {
                    // Add j < i coupled to some k < j of row i.
                    let a_lower = row.len();
                    for t in 0..a_lower {
                        let k = row[t];
                        for &j in adj
                            .upper(k as usize)
                            .iter()
                            .take_while(|&&j| (j as usize) < i)
                        {
                            let ju = j as usize;
                            if stamp[ju] != i as u32 && (ju < first || ju >= own) {
                                stamp[ju] = i as u32;
                                row.push(j);
                            }
                        }
                    }
                }
                row.sort_unstable();
                cols.extend_from_slice(row);
                cols.push(i as u32);
                ends.push(cols.len());
            }
            (ends, cols)
        };
        let init = || -> Scratch {
            let stamp = if adj.is_some() || clusters.is_some() {
                vec![u32::MAX; n]
            } else {
                Vec::new()
            };
            (stamp, Vec::new())
        };
        // Blocks of rows, in parallel, then joined in order (a block's rows do not depend on
        // the scratch it was built with).
        let nblocks = n.div_ceil(size);
        let blocks: Vec<_> = match par {
            Par::Seq => {
                let mut scratch = init();
                (0..nblocks).map(|b| pattern(&mut scratch, b)).collect()
            }
            Par::Rayon => (0..nblocks)
                .into_par_iter()
                .map_init(init, pattern)
                .collect(),
        };
        let (offsets, cols) = join_blocks(par, &blocks);
        drop(blocks);
        // A's values written once, into the one buffer the factorisation then works in.
        let inv = inv.unwrap_or_default();
        let mut base = vec![0.0; cols.len()];
        let layout = Layout::new(&offsets, &cols, perm.as_deref(), &inv, par);
        place(&layout, a, Some(&mut base));
        let (a, b) = (split[0], split[split.len() - 1]);
        let mid = (a..b)
            .map(|i| {
                let (lo, hi) = (offsets[i], offsets[i + 1] - 1);
                lo + cols[lo..hi].partition_point(|&c| (c as usize) < a)
            })
            .collect();
        Ok(Symbolic {
            offsets,
            cols,
            base,
            perm,
            inv,
            split,
            mid,
        })
    }
}

/// A's strictly upper pattern in the elimination order: row i holds the new indices above i
/// of the columns of row perm[i], sorted (what the level-1 fill of a later row scans, with
/// no search for where the row passes i).
struct Adjacency {
    offsets: Vec<usize>,
    cols: Vec<u32>,
}

impl Adjacency {
    fn new<I: Ix>(
        par: Par,
        n: usize,
        ip: &[usize],
        ind: &[I],
        perm: Option<&[usize]>,
        inv: Option<&[usize]>,
    ) -> Self {
        let o = ip[0];
        let size = pattern_block(n);
        let blocks = map_rows(par, n.div_ceil(size), |b| {
            let rows = b * size..n.min((b + 1) * size);
            let mut cols = Vec::with_capacity(rows.len() * (ip[n] - o).div_ceil(2 * n.max(1)));
            let mut ends = Vec::with_capacity(rows.len());
            for i in rows {
                let old = perm.map_or(i, |p| p[i]);
                let start = cols.len();
                cols.extend(
                    ind[ip[old] - o..ip[old + 1] - o]
                        .iter()
                        .map(|&j| inv.map_or(j.ix(), |v| v[j.ix()]) as u32)
                        .filter(|&j| j as usize > i),
                );
                cols[start..].sort_unstable();
                ends.push(cols.len());
            }
            (ends, cols)
        });
        let (offsets, cols) = join_blocks(par, &blocks);
        Adjacency { offsets, cols }
    }

    fn upper(&self, i: usize) -> &[u32] {
        &self.cols[self.offsets[i]..self.offsets[i + 1]]
    }
}
