//! What the phases share: the column index type of an input matrix, and the loops over
//! blocks of rows and over the parts of a partitioned order, which run in parallel and give
//! the same result whatever the threads.

use std::ops::Range;

use rayon::prelude::*;

use crate::par::{concat, Par};

/// A column index of an input matrix: sprs's `usize` or the cached weights' `u32`.
pub(super) trait Ix: Copy + Send + Sync {
    /// The index as a `usize`.
    fn ix(self) -> usize;
}

impl Ix for usize {
    #[inline(always)]
    fn ix(self) -> usize {
        self
    }
}

impl Ix for u32 {
    #[inline(always)]
    fn ix(self) -> usize {
        self as usize
    }
}

/// Rows of one parallel task (building the pattern, the adjacency or the clusters' strong
/// pairs, placing new values on a kept pattern) for n rows: 4096, or an eighth of the rows
/// (at least 256) where that leaves too few tasks for the threads. A function of n alone,
/// and nothing built depends on it but the tasks.
pub(super) fn pattern_block(n: usize) -> usize {
    n.div_ceil(8).clamp(256, 4096)
}

/// `(0..n).map(f)`, on rayon for [`Par::Rayon`] (in order either way).
pub(super) fn map_rows<T: Send>(
    par: Par,
    n: usize,
    f: impl Fn(usize) -> T + Sync + Send,
) -> Vec<T> {
    match par {
        Par::Seq => (0..n).map(f).collect(),
        Par::Rayon => (0..n).into_par_iter().map(f).collect(),
    }
}

/// The rows built in blocks, joined in order: the offsets (from 0), and each array of the
/// blocks concatenated. The copies run in parallel for [`Par::Rayon`], each block to its own
/// place (so the result does not depend on the threads): on fresh memory their page faults
/// cost more than the copying, and the threads share them.
pub(super) fn join_blocks<T: Copy + Default + Send + Sync>(
    par: Par,
    blocks: &[(Vec<usize>, Vec<T>)],
) -> (Vec<usize>, Vec<T>) {
    let total = blocks.iter().map(|b| b.1.len()).sum();
    let mut offsets = Vec::with_capacity(blocks.iter().map(|b| b.0.len()).sum::<usize>() + 1);
    offsets.push(0);
    let mut at = 0;
    for (ends, c) in blocks {
        offsets.extend(ends.iter().map(|e| at + e));
        at += c.len();
    }
    (offsets, concat(par, blocks.iter().map(|b| &b.1[..]), total))
}

/// Runs `f(p, a_p, b_p)` for the parts p in `parts`: `a_p = a[at_a(p)..at_a(p + 1)]` with
/// `a` starting at `at_a(parts.start)`, and the same for `b`. With [`Par::Rayon`], halves of
/// the range in `rayon::join` (no allocation); each part's work is the same whatever the
/// threads. The error of the first failing part, in part order.
#[allow(clippy::type_complexity)]
pub(super) fn for_each_part<A: Send, B: Send, E: Send>(
    par: Par,
    parts: Range<usize>,
    a: &mut [A],
    at_a: &(dyn Fn(usize) -> usize + Sync),
    b: &mut [B],
    at_b: &(dyn Fn(usize) -> usize + Sync),
    f: &(dyn Fn(usize, &mut [A], &mut [B]) -> std::result::Result<(), E> + Sync),
) -> std::result::Result<(), E> {
    match parts.len() {
        0 => Ok(()),
        1 => f(parts.start, a, b),
        len => {
            let mid = parts.start + len / 2;
            let (a0, a1) = a.split_at_mut(at_a(mid) - at_a(parts.start));
            let (b0, b1) = b.split_at_mut(at_b(mid) - at_b(parts.start));
            let mut left = move || for_each_part(par, parts.start..mid, a0, at_a, b0, at_b, f);
            let mut right = move || for_each_part(par, mid..parts.end, a1, at_a, b1, at_b, f);
            let (r0, r1) = match par {
                Par::Seq => (left(), right()),
                Par::Rayon => rayon::join(left, right),
            };
            r0.and(r1)
        }
    }
}
