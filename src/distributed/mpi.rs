//! [`Comm`] over MPI (the `mpi` crate, rsmpi): the world communicator of `mpirun -n P`, or a
//! one-process world when the program is started without it (MPI's singleton start).

use mpi::collective::CommunicatorCollectives;
use mpi::datatype::{Partition, PartitionMut};
use mpi::environment::Universe;
use mpi::point_to_point::{Destination, Source};
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::Threading;

use super::comm::Comm;
use crate::error::{Error, Result};

/// The MPI world. Holds MPI for the life of the program: dropping it finalises MPI, which
/// cannot be started again in the same process.
pub struct MpiComm {
    world: SimpleCommunicator,
    /// Kept for its drop (MPI_Finalize).
    _universe: Universe,
}

impl std::fmt::Debug for MpiComm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "MpiComm(rank {} of {})", self.rank(), self.size())
    }
}

// SAFETY: MPI is initialised with MPI_THREAD_MULTIPLE (`MpiComm::init` refuses less), under
// which any thread may call MPI. The distributed code calls it from the thread that runs a
// solve or a step, never from rayon's row loops.
unsafe impl Send for MpiComm {}
unsafe impl Sync for MpiComm {}

impl MpiComm {
    /// Starts MPI with full thread support. Errors: MPI already started in this process, or
    /// a library that does not grant MPI_THREAD_MULTIPLE.
    pub fn init() -> Result<Self> {
        let (universe, threading) = mpi::initialize_with_threading(Threading::Multiple)
            .ok_or_else(|| Error::invalid("MPI", "already initialised in this process"))?;
        if threading != Threading::Multiple {
            return Err(Error::invalid(
                "MPI",
                format!("the library grants {threading:?}, the distributed code needs Multiple"),
            ));
        }
        Ok(MpiComm {
            world: universe.world(),
            _universe: universe,
        })
    }

    /// The MPI library's version string.
    pub fn library_version() -> String {
        mpi::environment::library_version()
            .unwrap_or_default()
            .trim_end_matches('\0')
            .to_string()
    }
}

fn counts_displs(counts: &[usize]) -> (Vec<i32>, Vec<i32>) {
    let c: Vec<i32> = counts.iter().map(|&c| c as i32).collect();
    let mut d = Vec::with_capacity(c.len());
    let mut at = 0i32;
    for &n in &c {
        d.push(at);
        at += n;
    }
    (c, d)
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    fn all_gather(&self, send: &[f64], recv: &mut [f64]) {
        self.world.all_gather_into(send, recv);
    }

    fn all_gather_varcount(&self, send: &[f64], recv: &mut Vec<f64>) -> Vec<usize> {
        let mut counts = vec![0.0; self.size()];
        self.world
            .all_gather_into(&[send.len() as f64], &mut counts[..]);
        let counts: Vec<usize> = counts.into_iter().map(|c| c as usize).collect();
        let (c, d) = counts_displs(&counts);
        recv.clear();
        recv.resize(counts.iter().sum(), 0.0);
        let mut part = PartitionMut::new(&mut recv[..], &c[..], &d[..]);
        self.world.all_gather_varcount_into(send, &mut part);
        counts
    }

    fn all_to_all_varcount(&self, sends: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let p = self.size();
        assert_eq!(sends.len(), p, "one send buffer per process");
        let out_counts: Vec<i32> = sends.iter().map(|s| s.len() as i32).collect();
        let mut in_counts = vec![0i32; p];
        self.world
            .all_to_all_into(&out_counts[..], &mut in_counts[..]);
        let flat: Vec<f64> = sends.concat();
        let (oc, od) = counts_displs(&sends.iter().map(Vec::len).collect::<Vec<_>>());
        let in_usize: Vec<usize> = in_counts.iter().map(|&c| c as usize).collect();
        let (ic, id) = counts_displs(&in_usize);
        let mut recv = vec![0.0; in_usize.iter().sum()];
        {
            let send_part = Partition::new(&flat[..], &oc[..], &od[..]);
            let mut recv_part = PartitionMut::new(&mut recv[..], &ic[..], &id[..]);
            self.world
                .all_to_all_varcount_into(&send_part, &mut recv_part);
        }
        let mut out = Vec::with_capacity(p);
        let mut at = 0;
        for &n in &in_usize {
            out.push(recv[at..at + n].to_vec());
            at += n;
        }
        out
    }

    fn exchange(&self, sends: &[(usize, &[f64])], recvs: &mut [(usize, &mut [f64])]) {
        const TAG: i32 = 7;
        mpi::request::scope(|scope| {
            let mut pending = Vec::with_capacity(sends.len() + recvs.len());
            for (rank, buf) in recvs.iter_mut() {
                let process = self.world.process_at_rank(*rank as i32);
                pending.push(process.immediate_receive_into_with_tag(scope, &mut buf[..], TAG));
            }
            let mut sent = Vec::with_capacity(sends.len());
            for &(rank, buf) in sends {
                let process = self.world.process_at_rank(rank as i32);
                sent.push(process.immediate_send_with_tag(scope, buf, TAG));
            }
            for r in pending {
                r.wait();
            }
            for r in sent {
                r.wait();
            }
        });
    }
}
