use super::pair::{dispatch, Shape, Visit};
use super::{check_shapes, Form, LinearOperator};
use crate::configuration::Configuration;
use crate::par::for_each_row;

/// Matrix-free with the neighbour lists kept: the kernel is re-evaluated in every application,
/// so memory is one u32 per pair and nothing depends on stored weights.
#[derive(Debug)]
pub struct CachedNeighbours<'a, const D: usize> {
    config: &'a Configuration<D>,
    form: Form,
}

impl<'a, const D: usize> CachedNeighbours<'a, D> {
    /// The operator of `config` in `form`.
    pub fn new(config: &'a Configuration<D>, form: Form) -> Self {
        CachedNeighbours { config, form }
    }
}

/// One application, generic over the kernel shape and the column count (`K` = 0: any).
struct Apply<'a, 'c, const D: usize> {
    op: &'a CachedNeighbours<'c, D>,
    x: &'a [f64],
    y: &'a mut [f64],
    ncols: usize,
}

impl<const D: usize> Visit for Apply<'_, '_, D> {
    type Out = ();
    fn visit<S: Shape>(self, s: S) {
        match self.ncols {
            1 => rows::<S, D, 1>(s, self.op, self.x, self.y, 1),
            2 => rows::<S, D, 2>(s, self.op, self.x, self.y, 2),
            3 => rows::<S, D, 3>(s, self.op, self.x, self.y, 3),
            k => rows::<S, D, 0>(s, self.op, self.x, self.y, k),
        }
    }
}

/// Rows up to this long are evaluated in three passes over a stack buffer (squared
/// distances; kernel, vectorised; sum); longer rows pair by pair.
const BATCH: usize = 256;
/// The smaller buffer (2D rows have about 30 entries).
const SMALL: usize = 64;

/// One row in three passes over a buffer of `B` entries: squared distances over h^2, the
/// kernel (vectorised), then the weighted sum of the `K` columns.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn batched<S: Shape, const D: usize, const K: usize, const B: usize>(
    s: S,
    row: &[u32],
    xi: &[f64; D],
    pos: &[[f64; D]],
    m: &[f64],
    x: &[f64],
    domain: &crate::geometry::Domain<D>,
    ih2: f64,
) -> [f64; K] {
    let mut buf = [0.0f64; B];
    let buf = &mut buf[..row.len()];
    for (b, &j) in buf.iter_mut().zip(row) {
        *b = domain.distance_sq(xi, &pos[j as usize]) * ih2;
    }
    s.w_batch(buf);
    let mut acc = [0.0; K];
    for (&w, &j) in buf.iter().zip(row) {
        let j = j as usize;
        let w = m[j] * w;
        for (a, &b) in acc.iter_mut().zip(&x[j * K..j * K + K]) {
            *a += w * b;
        }
    }
    acc
}

/// The row loop; `K` > 0 fixes the column count at compile time (a register accumulator).
fn rows<S: Shape, const D: usize, const K: usize>(
    s: S,
    op: &CachedNeighbours<'_, D>,
    x: &[f64],
    y: &mut [f64],
    k: usize,
) {
    let c = op.config;
    let pos = c.particles().positions();
    let m = c.particles().masses();
    let f = c.pair_factors();
    let domain = c.domain();
    let rho = c.density();
    let list = c.neighbours();
    let form = op.form;
    for_each_row(c.par(), y, k, |i, yi| {
        let xi = pos[i];
        let row = list.row(i);
        let sc = form.row_scale(m[i], rho[i]);
        match (f.uniform, K > 0 && row.len() <= BATCH) {
            (Some((norm, ih2)), true) => {
                // Two buffer sizes, so a short 2D row does not zero a 3D-sized buffer.
                let acc = if row.len() <= SMALL {
                    batched::<S, D, K, SMALL>(s, row, &xi, pos, m, x, domain, ih2)
                } else {
                    batched::<S, D, K, BATCH>(s, row, &xi, pos, m, x, domain, ih2)
                };
                for (o, a) in yi.iter_mut().zip(acc) {
                    *o = sc * norm * a;
                }
            }
            _ => {
                yi.fill(0.0);
                for &j in row {
                    let j = j as usize;
                    let w = m[j] * f.weight(s, i, j, domain.distance_sq(&xi, &pos[j]));
                    super::axpy_row(yi, w, &x[j * k..(j + 1) * k]);
                }
                yi.iter_mut().for_each(|v| *v *= sc);
            }
        }
    });
}

impl<const D: usize> LinearOperator for CachedNeighbours<'_, D> {
    fn nrows(&self) -> usize {
        self.config.len()
    }

    fn apply(&self, x: &[f64], y: &mut [f64], ncols: usize) {
        check_shapes(self.config.len(), x, y, ncols);
        dispatch(
            self.config.kernel(),
            Apply {
                op: self,
                x,
                y,
                ncols,
            },
        );
    }
}
