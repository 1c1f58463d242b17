use std::sync::Arc;

use super::{check_shapes, Form, LinearOperator};
use crate::configuration::Configuration;
use crate::kernel::{dispatch, Shape, Visit};
use crate::par::{for_each_row, Par, ROW_CHUNK};

/// The operator's coefficients stored once per configuration in CSR form with u32 column
/// indices: `a_ij = m_j W_ij / rho_i` (average) or `s_ij = m_i m_j W_ij` (symmetric).
/// An application is one sparse product; it outlives the configuration. The offsets and
/// column indices are the configuration's neighbour lists, shared rather than copied.
#[derive(Clone, Debug)]
pub struct CachedWeights {
    offsets: Arc<Vec<usize>>,
    indices: Arc<Vec<u32>>,
    values: Vec<f64>,
    form: Form,
    par: Par,
}

impl CachedWeights {
    /// Evaluates and stores the coefficients of `config`'s operator in `form`.
    pub fn new<const D: usize>(config: &Configuration<D>, form: Form) -> Self {
        Self::new_on(config, form, crate::simd::wide(), Vec::new())
    }

    /// [`Self::new`] into `values`' memory (its contents are overwritten; the same bits as
    /// [`Self::new`]): a time loop hands back the previous step's [`Self::into_values`] and
    /// asks the allocator for nothing new while the lists do not grow.
    pub fn new_reusing<const D: usize>(
        config: &Configuration<D>,
        form: Form,
        values: Vec<f64>,
    ) -> Self {
        Self::new_on(config, form, crate::simd::wide(), values)
    }

    /// The coefficients' buffer, for [`Self::new_reusing`].
    pub fn into_values(self) -> Vec<f64> {
        self.values
    }

    /// [`Self::new`], with the AVX2 build allowed or not, into `values`' memory.
    pub(crate) fn new_on<const D: usize>(
        config: &Configuration<D>,
        form: Form,
        wide: bool,
        mut values: Vec<f64>,
    ) -> Self {
        let list = config.neighbours();
        // Every entry is written by the fill. No buffer: zeroed memory from the allocator
        // (its pages are zeroed when first touched); a buffer too small: one with 1/16 to
        // spare, since the pair count drifts by a fraction of that per time step.
        let nnz = list.nnz();
        if values.capacity() == 0 {
            values = vec![0.0; nnz];
        } else {
            if values.capacity() < nnz {
                values = Vec::with_capacity(nnz + nnz / 16);
            }
            values.resize(nnz, 0.0);
        }
        dispatch(
            config.kernel(),
            Fill {
                config,
                form,
                values: &mut values,
                wide,
            },
        );
        let (offsets, indices) = list.shared();
        CachedWeights {
            offsets,
            indices,
            values,
            form,
            par: config.par(),
        }
    }

    /// The same coefficients as a sprs CSR matrix (usize indices).
    pub fn to_csr(&self) -> sprs::CsMat<f64> {
        let n = self.offsets.len() - 1;
        sprs::CsMat::new(
            (n, n),
            self.offsets.to_vec(),
            self.indices.iter().map(|&j| j as usize).collect(),
            self.values.clone(),
        )
    }

    /// Which form the stored coefficients are of.
    pub fn form(&self) -> Form {
        self.form
    }

    /// Row offsets.
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }

    /// Column indices.
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// Stored coefficients.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Bytes of the matrix: what one application streams besides the vectors (the offsets
    /// and indices among them, although they are the neighbour lists' own).
    pub fn memory_bytes(&self) -> usize {
        self.offsets.len() * std::mem::size_of::<usize>()
            + self.indices.len() * std::mem::size_of::<u32>()
            + self.values.len() * std::mem::size_of::<f64>()
    }
}

impl LinearOperator for CachedWeights {
    fn nrows(&self) -> usize {
        self.offsets.len() - 1
    }

    fn apply(&self, x: &[f64], y: &mut [f64], ncols: usize) {
        check_shapes(self.nrows(), x, y, ncols);
        match ncols {
            1 => self.rows::<1>(x, y),
            2 => self.rows::<2>(x, y),
            3 => self.rows::<3>(x, y),
            k => for_each_row(self.par, y, k, |i, yi| {
                yi.fill(0.0);
                let (lo, hi) = (self.offsets[i], self.offsets[i + 1]);
                self.prefetch_row(lo, hi);
                for (&j, &w) in self.indices[lo..hi].iter().zip(&self.values[lo..hi]) {
                    let j = j as usize;
                    super::axpy_row(yi, w, &x[j * k..(j + 1) * k]);
                }
            }),
        }
    }
}

impl CachedWeights {
    /// The product with `K` columns fixed at compile time: a register accumulator per row and
    /// one contiguous load of x_j per entry, so that the D velocity columns cost about one
    /// column's memory traffic. Each column is summed in entry order, as with one column.
    fn rows<const K: usize>(&self, x: &[f64], y: &mut [f64]) {
        let prefetch = crate::simd::prefetch_pays(false);
        for_each_row(self.par, y, K, |i, yi| {
            let (lo, hi) = (self.offsets[i], self.offsets[i + 1]);
            if prefetch {
                self.prefetch_row(lo, hi);
            }
            let mut acc = [0.0; K];
            for (&j, &w) in self.indices[lo..hi].iter().zip(&self.values[lo..hi]) {
                let xj: &[f64; K] = x[j as usize * K..][..K].try_into().expect("K entries");
                for c in 0..K {
                    acc[c] += w * xj[c];
                }
            }
            yi.copy_from_slice(&acc);
        });
    }

    /// Asks for the index and value lines a row [`PREFETCH_AHEAD`](crate::simd::PREFETCH_AHEAD)
    /// entries further on will read: on most CPUs measured the hardware prefetcher alone does
    /// not keep the product near the memory bandwidth ([`crate::simd::prefetch_pays`]).
    #[inline(always)]
    fn prefetch_row(&self, lo: usize, hi: usize) {
        crate::simd::prefetch_ahead(&self.indices, lo, hi);
        crate::simd::prefetch_ahead(&self.values, lo, hi);
    }
}

/// Evaluates every stored coefficient, rows in parallel (each row owns its slice).
struct Fill<'a, const D: usize> {
    config: &'a Configuration<D>,
    form: Form,
    values: &'a mut [f64],
    /// Whether the AVX2 build may run (see [`crate::simd`]).
    wide: bool,
}

impl<const D: usize> Visit for Fill<'_, D> {
    type Out = ();
    fn visit<S: Shape>(self, s: S) {
        let (c, form, wide) = (self.config, self.form, self.wide);
        let offsets = c.neighbours().offsets();
        // Blocks of ROW_CHUNK rows, each owning its slice of the values.
        let mut blocks: Vec<(usize, &mut [f64])> = Vec::with_capacity(c.len() / ROW_CHUNK + 1);
        let mut rest = self.values;
        for first in (0..c.len()).step_by(ROW_CHUNK) {
            let last = (first + ROW_CHUNK).min(c.len());
            let (head, tail) = rest.split_at_mut(offsets[last] - offsets[first]);
            blocks.push((first, head));
            rest = tail;
        }
        let fill = |(first, out): &mut (usize, &mut [f64])| {
            fill_rows::<S, D>(wide, s, c, form, *first, out)
        };
        match c.par() {
            Par::Seq => blocks.iter_mut().for_each(fill),
            Par::Rayon => {
                use rayon::prelude::*;
                blocks.par_iter_mut().for_each(fill)
            }
        }
    }
}

crate::simd::multiversion! {
    /// The coefficients of one block of rows, on the widest instruction set the CPU has.
    ///
    /// Coefficients of the rows from `first` on, into `values` (their entries, in order):
    /// `(sc_i m_j) (sigma/h^d w)`, with one h through the batched row kernels.
    fn fill_rows / fill_rows_wide = fill_body<S: Shape; const D: usize>(
        s: S,
        c: &Configuration<D>,
        form: Form,
        first: usize,
        values: &mut [f64],
    ) {
        let list = c.neighbours();
        let pos = c.particles().positions();
        let m = c.particles().masses();
        let f = c.pair_factors();
        let domain = c.domain();
        let rho = c.density();
        let reach = c.reach();
        let mut rest = values;
        for i in first..(first + ROW_CHUNK).min(c.len()) {
            let row = list.row(i);
            let (out, tail) = std::mem::take(&mut rest).split_at_mut(row.len());
            rest = tail;
            let sc = form.row_scale(m[i], rho[i]);
            match f.uniform {
                Some((norm, ih2)) => {
                    crate::kernel::row_shape::<WIDE, S, D>(
                        s, domain, &pos[i], pos, row, ih2, out, reach,
                    );
                    for (o, &j) in out.iter_mut().zip(row) {
                        *o = sc * m[j as usize] * (norm * *o);
                    }
                }
                None => {
                    for (o, &j) in out.iter_mut().zip(row) {
                        let j = j as usize;
                        *o = sc * m[j] * f.weight(s, i, j, domain.distance_sq(&pos[i], &pos[j]));
                    }
                }
            }
        }
    }
}
