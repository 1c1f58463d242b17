//! `lmc-sph bench`: the performance report of issue 5 (triad, stages of a step, applications
//! per strategy, threads, memory), printed and written as markdown.

use std::path::PathBuf;

use clap::Args;
use lmc_sph::error::{Error, Result};

use crate::report::{self, BenchOptions};
use crate::Failure;

/// Flags of `lmc-sph bench`.
#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Fewer sizes (no 3D N = 1e6) and repetitions: finishes within about two minutes.
    #[arg(long)]
    pub quick: bool,
    /// Only this dimension (2 or 3) [default: both].
    #[arg(long, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: Option<u8>,
    /// Particle counts, comma-separated (1e4,1e5,...) [default: 1e4,1e5,1e6 in 2D; 1e5 and,
    /// unless --quick, 1e6 in 3D].
    #[arg(long, value_name = "LIST", value_parser = parse_counts)]
    pub n: Option<Counts>,
    /// Rayon thread counts, comma-separated.
    #[arg(long, value_name = "LIST", default_value = "1,2", value_parser = parse_threads)]
    pub threads: Threads,
    /// Where the markdown report is written (the maintainers' runs give docs/benchmarks.md).
    #[arg(long, value_name = "FILE", default_value = "out/benchmarks.md")]
    pub out: PathBuf,
    /// Markdown files appended verbatim at the end (repeatable): the peer comparison written
    /// by benches/peer/scipy_cg.py, notes [default: benches/peer/results.md when it exists].
    #[arg(long, value_name = "FILE")]
    pub append: Vec<PathBuf>,
    /// Write each 2D Gaussian case's system (S.mtx, particles.csv with rho, v and the warm start,
    /// ours.json) into DIR/<d>d-n<N>/ for benches/peer/scipy_cg.py.
    #[arg(long, value_name = "DIR")]
    pub export_peer: Option<PathBuf>,
    /// Measure nothing: re-render the report from the JSON of an earlier run (written by
    /// --json), with the current peer file, into --out.
    #[arg(long, value_name = "FILE.json")]
    pub render: Option<PathBuf>,
    /// Also write the measurements as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// The distributed mass-conserving evaluation per process (2D, the first of --n, 1e6 by
    /// default): halo, exchange, all-reduce and solve, as a markdown table into --out. Run
    /// alone for P = 1 or under `mpirun -n P` (built with the `mpi` feature).
    #[arg(long)]
    pub mpi: bool,
    /// Only the hydrodynamic step of both schemes (2D; --n, default 1e5,1e6; at the most
    /// threads of --threads), as a markdown table into --out.
    #[arg(long)]
    pub hydro: bool,
}

/// A parsed --n list (a newtype so clap keeps it as one value).
#[derive(Debug, Clone)]
pub struct Counts(pub Vec<usize>);

/// A parsed --threads list.
#[derive(Debug, Clone)]
pub struct Threads(pub Vec<usize>);

fn parse_counts(s: &str) -> Result<Counts> {
    report::parse_counts(s).map(Counts)
}

fn parse_threads(s: &str) -> Result<Threads> {
    report::parse_threads(s).map(Threads)
}

/// Runs the hydrodynamic step table.
fn run_hydro(args: &BenchArgs) -> std::result::Result<(), Failure> {
    let counts = args
        .n
        .as_ref()
        .map_or_else(|| vec![100_000, 1_000_000], |c| c.0.clone());
    let threads = args.threads.0.iter().copied().max().unwrap_or(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::invalid("threads", e.to_string()))?;
    let reps = if args.quick { 1 } else { 3 };
    let rows = pool.install(|| {
        report::hydro::measure_hydro(&counts, reps, &mut |l| eprintln!("bench: {l}"))
    })?;
    let md = format!(
        "{}
{}",
        report::hydro::hydro_markdown(&rows, threads),
        {
            let m = report::machine::Machine::detect();
            format!(
                "Machine: {}, {} logical CPUs, {:.1} GiB, load {} at the start, {}.\n",
                m.cpu,
                m.cores,
                m.memory_bytes as f64 / (1u64 << 30) as f64,
                m.load_at_start,
                report::machine::utc_now()
            )
        }
    );
    print!("{md}");
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::write(&args.out, &md).map_err(|e| Error::io(&args.out, e))?;
    eprintln!("bench: wrote {}", args.out.display());
    Ok(())
}

/// Runs the report.
pub fn run(args: &BenchArgs) -> std::result::Result<(), Failure> {
    if args.hydro {
        return run_hydro(args);
    }
    let mut options = BenchOptions::new(
        args.quick,
        args.dim.map(usize::from),
        args.n.as_ref().map(|c| c.0.clone()),
        args.threads.0.clone(),
    )?;
    options.export_peer = args.export_peer.clone();
    let mut paths = args.append.clone();
    if paths.is_empty() {
        let p = PathBuf::from("benches/peer/results.md");
        if p.exists() {
            paths.push(p);
        }
    }
    let mut appended = Vec::new();
    for p in &paths {
        appended.push(std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?);
    }
    let peer = (!appended.is_empty()).then(|| appended.join("\n"));
    let mut report = match &args.render {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
            serde_json::from_str::<report::Report>(&text).map_err(|e| Error::Parse {
                path: path.clone(),
                reason: e.to_string(),
            })?
        }
        None => {
            let mut r = report::run(&options, &mut |line| eprintln!("bench: {line}"))?;
            r.command = std::env::args().collect::<Vec<_>>().join(" ");
            r
        }
    };
    report.peer = peer;
    let md = report.to_markdown();
    print!("{md}");
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::write(&args.out, &md).map_err(|e| Error::io(&args.out, e))?;
    if let Some(path) = &args.json {
        lmc_sph::io::write_json(path, &report)?;
    }
    eprintln!("bench: wrote {}", args.out.display());
    Ok(())
}
