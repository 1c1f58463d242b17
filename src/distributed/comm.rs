//! What the distributed code asks of a message-passing layer, as a trait: the MPI
//! communicator (`MpiComm`, feature `mpi`) and a one-process stand-in
//! ([`SelfComm`]) that needs no MPI.
//!
//! Every collective here gathers each process's part and combines the parts in rank order on
//! every process, so the result does not depend on which message arrived first: a run with
//! the same number of processes gives the same bits every time, and every process takes the
//! same branch.

use std::sync::Arc;

use crate::error::{Error, Result};
use crate::solver::Reduction;

/// The operations the distributed code needs, all collective (every process calls them in
/// the same order) except none: there is no one-sided call.
pub trait Comm: Send + Sync + std::fmt::Debug {
    /// This process's rank, 0..size.
    fn rank(&self) -> usize;
    /// The number of processes.
    fn size(&self) -> usize;
    /// Every process's `send` (the same length on all), concatenated in rank order into
    /// `recv` (size × that length).
    fn all_gather(&self, send: &[f64], recv: &mut [f64]);
    /// Every process's `send` (lengths may differ) concatenated in rank order; returns
    /// each process's length.
    fn all_gather_varcount(&self, send: &[f64], recv: &mut Vec<f64>) -> Vec<usize>;
    /// Personalised exchange: `sends[q]` goes to process q; returns what each process sent
    /// here, indexed by its rank (`sends` has `size` entries; empty ones are not sent).
    fn all_to_all_varcount(&self, sends: &[Vec<f64>]) -> Vec<Vec<f64>>;
    /// Point-to-point exchange of known sizes with a few peers, non-blocking (the halo
    /// values of every operator application): `sends[k].1` to rank `sends[k].0`, and
    /// `recvs[k].1` filled from rank `recvs[k].0`. Collective over the peers named.
    fn exchange(&self, sends: &[(usize, &[f64])], recvs: &mut [(usize, &mut [f64])]);
}

/// One process, no MPI: every collective returns this process's part.
#[derive(Clone, Copy, Debug, Default)]
pub struct SelfComm;

impl Comm for SelfComm {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_gather(&self, send: &[f64], recv: &mut [f64]) {
        recv.copy_from_slice(send);
    }
    fn all_gather_varcount(&self, send: &[f64], recv: &mut Vec<f64>) -> Vec<usize> {
        recv.clear();
        recv.extend_from_slice(send);
        vec![send.len()]
    }
    fn all_to_all_varcount(&self, sends: &[Vec<f64>]) -> Vec<Vec<f64>> {
        vec![sends[0].clone()]
    }
    fn exchange(&self, sends: &[(usize, &[f64])], recvs: &mut [(usize, &mut [f64])]) {
        // Only messages to oneself can exist here.
        for ((_, s), (_, r)) in sends.iter().zip(recvs.iter_mut()) {
            r.copy_from_slice(s);
        }
    }
}

/// `values` summed over the processes, in rank order (the same bits on every process).
pub fn sum_in_rank_order(comm: &dyn Comm, values: &mut [f64]) {
    if comm.size() == 1 {
        return;
    }
    let k = values.len();
    let mut all = vec![0.0; k * comm.size()];
    comm.all_gather(values, &mut all);
    values.fill(0.0);
    for part in all.chunks_exact(k) {
        for (v, p) in values.iter_mut().zip(part) {
            *v += p;
        }
    }
}

/// The largest of `values` over the processes, entry by entry (a NaN anywhere wins).
pub fn max_over_ranks(comm: &dyn Comm, values: &mut [f64]) {
    if comm.size() == 1 {
        return;
    }
    let k = values.len();
    let mut all = vec![0.0; k * comm.size()];
    comm.all_gather(values, &mut all);
    for (c, v) in values.iter_mut().enumerate() {
        *v = all
            .iter()
            .skip(c)
            .step_by(k)
            .fold(f64::NEG_INFINITY, |a, &b| {
                if b.is_nan() || a.is_nan() {
                    f64::NAN
                } else {
                    a.max(b)
                }
            });
    }
}

/// Each process's count, gathered in rank order.
pub fn gather_counts(comm: &dyn Comm, count: usize) -> Vec<usize> {
    let mut all = vec![0.0; comm.size()];
    comm.all_gather(&[count as f64], &mut all);
    all.into_iter().map(|c| c as usize).collect()
}

/// Makes a per-process outcome collective: `Ok` on every process when every process had
/// `Ok`; otherwise an error on every process (its own where it failed, and
/// [`Error::Distributed`] naming the lowest failing rank and its message elsewhere), so that
/// no process goes on to a collective the others will not enter.
pub fn agree<T>(comm: &dyn Comm, local: Result<T>) -> Result<T> {
    if comm.size() == 1 {
        return local;
    }
    let message: Vec<f64> = match &local {
        Ok(_) => Vec::new(),
        Err(e) => e.to_string().bytes().map(f64::from).collect(),
    };
    let flag = [if local.is_ok() { 0.0 } else { 1.0 }];
    let mut flags = vec![0.0; comm.size()];
    comm.all_gather(&flag, &mut flags);
    let Some(first) = flags.iter().position(|&f| f != 0.0) else {
        return local;
    };
    let mut all = Vec::new();
    let counts = comm.all_gather_varcount(&message, &mut all);
    let Ok(_) = local else {
        return local;
    };
    let start: usize = counts[..first].iter().sum();
    let bytes: Vec<u8> = all[start..start + counts[first]]
        .iter()
        .map(|&b| b as u8)
        .collect();
    let text = String::from_utf8_lossy(&bytes).into_owned();
    Err(Error::Distributed {
        rank: first,
        message: text,
    })
}

/// The solvers' [`Reduction`] over a communicator: partial sums added in rank order.
#[derive(Clone, Debug)]
pub struct CommReduction(pub Arc<dyn Comm>);

impl Reduction for CommReduction {
    fn sum(&self, partials: &mut [f64]) {
        sum_in_rank_order(&*self.0, partials);
    }
}
