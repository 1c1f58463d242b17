//! A [`Report`] as markdown: the header, then one function per numbered section.

use std::fmt::Write as _;

use super::cases::{COURANT, DT_MAX, KEPT_MAX_ITER};
use super::results::{ms, Report};
use super::solve::RTOL;
use super::timing::MAX_REPS;

impl Report {
    /// The report as markdown: header, one table per measurement, the targets.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        self.header(&mut s);
        self.bandwidth_section(&mut s);
        self.step_section(&mut s);
        self.kept_table(&mut s);
        self.refactored_table(&mut s);
        self.application_section(&mut s);
        self.thread_section(&mut s);
        self.memory_section(&mut s);
        self.target_section(&mut s);
        s
    }

    /// The title, the machine, the run and the problem.
    fn header(&self, s: &mut String) {
        let m = &self.machine;
        let _ = writeln!(s, "# lmc-sph benchmarks\n");
        let _ = writeln!(
            s,
            "Written by `lmc-sph bench`; every number below was measured in one process, in \
             one run.\n"
        );
        let _ = writeln!(
            s,
            "- **Machine:** {} — {} logical CPUs, {:.1} GiB memory",
            m.cpu,
            m.cores,
            m.memory_bytes as f64 / (1u64 << 30) as f64
        );
        let _ = writeln!(
            s,
            "- **Load average** (1, 5, 15 min): {} at the start, {} at the end (the machine is \
             shared: a load above the thread count means the timings are pessimistic){}",
            m.load_at_start,
            m.load_at_end,
            m.steal_percent.map_or(String::new(), |p| format!(
                "; CPU time stolen by the hypervisor during the run: {p:.1} % (others' work \
                 on the host: above a few percent the timings are pessimistic and noisy)"
            ))
        );
        let _ = writeln!(s, "- **Date:** {}", self.date);
        let _ = writeln!(s, "- **Command:** `{}`", self.command);
        let _ = writeln!(
            s,
            "- **Build:** {}; threads {:?}; wall time of the run {:.0} s{}",
            if cfg!(debug_assertions) {
                "debug (timings meaningless)"
            } else {
                "release"
            },
            self.threads,
            self.wall_seconds,
            self.peak_rss_bytes.map_or(String::new(), |b| format!(
                "; peak resident set {:.2} GiB",
                b as f64 / (1u64 << 30) as f64
            ))
        );
        let _ = writeln!(
            s,
            "- **Problem:** perturbed lattice (seed 1) in the periodic unit box, sheared to T = 1 \
             by the exact map, equal masses, renumbered along a Morton curve \
             (`neighbours::morton_order`: neighbours near in memory; in 3D since 2026-12-24); \
             v = (0, sin 2πx); a previous step \
             solved from xdot = v with CG (+ ic1 in 2D, ic0 in 3D), the particles moved with that \
             xdot by one time step dt = C h_min / max |xdot| (C = {COURANT}, the paper's dt = \
             0.01 at N = 4000; at most {DT_MAX}), and the step measured there, CG warm-started from the previous xdot to \
             ||v − A xdot||₂/||v||₂ ≤ {RTOL:e} per column (both columns at once)."
        );
        for note in &self.skipped {
            let _ = writeln!(s, "- **Skipped:** {note}");
        }
    }

    /// §1: the triad at every thread count.
    fn bandwidth_section(&self, s: &mut String) {
        let _ = writeln!(s, "\n## 1. Memory bandwidth: triad a = b + s c\n");
        let _ = writeln!(s, "| threads | arrays | best of | best ms | GB/s |");
        let _ = writeln!(s, "|---:|---|---:|---:|---:|");
        for t in &self.triad {
            let _ = writeln!(
                s,
                "| {} | 3 × {} MiB | {} | {} | {:.2} |",
                t.threads,
                (t.len * 8) >> 20,
                t.reps,
                ms(t.best_seconds),
                t.gbytes_per_second
            );
        }
        let _ = writeln!(
            s,
            "\nBytes counted: 24 per entry (read b, c; write a), STREAM's convention."
        );
    }

    /// §2: one step, stage by stage, per case, thread count and preconditioner.
    fn step_section(&self, s: &mut String) {
        let _ = writeln!(s, "\n## 2. One step, stage by stage (milliseconds)\n");
        // A report without a repetition budget (JSON of an older run) timed the MC step once.
        let repeats = if self.rep_budget > 0.0 {
            format!(
                "Every stage and both whole steps are the fastest of at least 3 runs \
                 (N ≤ 2e4), 2 (N ≤ 2e5, and 2D N ≤ 1e6) or 1 (larger N, and with `--quick` \
                 above 2e4), then \
                 of as many more as fit in {} s (at most {MAX_REPS}; `best_within`); \
                 `weights`, `pc setup` and `solve` are those of the fastest MC step, and the \
                 standard step is run exactly as many times as the MC step. ",
                self.rep_budget,
            )
        } else {
            "Stages: best of a few runs; MC step: one run. ".to_string()
        };
        let _ = writeln!(
            s,
            "{repeats}`tree`, `lists`, `density`: the configuration's stages timed on their own \
             (`lists` = cell grid + rows, as the configuration builds them; the kd-tree \
             serves on-the-fly queries only, and a configuration builds it on first use, so \
             the steps below do not include it); `std step`: \
             the configuration (lists + density) as a \
             whole, built as every configuration of a step below is, into the previous one's \
             memory as in a time loop (`Configuration::new_reusing`); \
             `weights`: S stored as CSR (in the MC step, into the previous run's buffer: \
             `CachedWeights::new_reusing`, as `VelocitySolver` does in a time loop); `pc setup`: factorisation from the weights \
             in place (the shift search from the previous step's shift of the same kind, as in \
             a time loop; ic1, and in 3D ic0, in two parallel slabs of the Morton order, `IC1_ORDERING`, `IC0_ORDERING_3D`); `solve`: \
             warm-started CG (right-hand side and the check of `res` included); `MC step`: the \
             whole mass-conserving step timed as one sequence (configuration, weights, \
             preconditioner, solve); `cold`: iterations of the previous step's solve from \
             xdot = v; `res`: ||v − A xdot||₂/||v||₂ by a fresh application of A \
             (`velocity::true_residual`: the kernel evaluated anew over the neighbour lists, \
             not the stored weights). `pc`: ic0 \
             (incomplete Cholesky, zero fill, in blocks of \
             close particles: `IcOptions::cluster_coupling`), ic1 (level-1 fill; 2D \
             only), block-jacobi \
             (overlapping, for comparison; small N only).\n",
        );
        let _ = writeln!(
            s,
            "| case | thr | pc | nnz/N | tree | lists | density | std step | weights | pc setup \
             | solve | iters (cold) | apps | res | MC step | MC/std | µs/particle |"
        );
        let _ = writeln!(
            s,
            "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        for r in &self.steps {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.1} | {} | {} | {} | {} | {} | {} | {} | {} ({}) | {} | {:.1e} \
                 | {} | {:.2} | {:.2} |",
                r.case.label(),
                r.threads,
                r.precond,
                r.nnz as f64 / r.case.n as f64,
                ms(r.tree_seconds),
                ms(r.lists_seconds),
                ms(r.density_seconds),
                ms(r.standard_step_seconds),
                ms(r.weights_seconds),
                ms(r.precond_seconds),
                ms(r.solve_seconds),
                r.iterations,
                r.cold_iterations,
                r.applications,
                r.true_residual,
                ms(r.mc_step_seconds),
                r.overhead(),
                r.seconds_per_particle() * 1e6
            );
        }
    }

    /// §2, continued: the steps that kept the previous step's preconditioner, if any.
    fn kept_table(&self, s: &mut String) {
        let kept: Vec<_> = self
            .steps
            .iter()
            .filter_map(|r| r.kept.map(|k| (r, k)))
            .collect();
        if kept.is_empty() {
            return;
        }
        let _ = writeln!(
            s,
            "\nThe same step keeping the previous step's preconditioner (factorised at the \
             positions one time step earlier; the particles keep their indices), as a time \
             loop with a `RebuildPolicy` runs the steps between two rebuilds: \
             configuration, weights and the warm-started solve, timed as one sequence. \
             `dt`: the time step between the two positions; `fresh`: the iterations with a \
             new factorisation (the table above); `> k`: stopped at the cap of {KEPT_MAX_ITER} \
             iterations, far from the tolerance it would reach in a few with a new factor.\n",
        );
        let _ = writeln!(
            s,
            "| case | thr | pc | dt | iters kept (fresh) | solve | res | MC step, pc kept | \
             ÷ std step |"
        );
        let _ = writeln!(s, "|---|---:|---|---:|---:|---:|---:|---:|---:|");
        for (r, k) in kept {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.2e} | {}{} ({}) | {} | {:.1e} | {}{} | {:.2}{} |",
                r.case.label(),
                r.threads,
                r.precond,
                r.dt,
                k.bound(),
                k.iterations,
                r.iterations,
                ms(k.solve_seconds),
                k.true_residual,
                k.bound(),
                ms(k.step_seconds),
                k.step_seconds / r.standard_step_seconds,
                if k.converged { "" } else { " (lower bound)" }
            );
        }
    }

    /// §2, continued: the steps that kept only the previous step's pattern, if any.
    fn refactored_table(&self, s: &mut String) {
        let refactored: Vec<_> = self
            .steps
            .iter()
            .filter_map(|r| r.refactored.map(|k| (r, k)))
            .collect();
        if refactored.is_empty() {
            return;
        }
        let _ = writeln!(
            s,
            "\nThe same step keeping only the previous step's *pattern* (the symbolic part of \
             its incomplete Cholesky: elimination order, pattern, level-1 fill) and \
             factorising the new weights on it (`IncompleteCholesky::refactor_from_weights_reusing`, its two \
             value buffers kept from run to run as a time loop keeps them; what a time \
             loop can do while the neighbour graph barely changes): configuration, weights, \
             numeric factorisation and the warm-started solve, timed as one sequence, as \
             many times as the fresh step. `dropped`: the share of the new weights' lower \
             entries that fall outside the kept pattern (left out of the factorisation; the \
             solve applies the exact S); `fresh`: the figures of the table above.\n"
        );
        let _ = writeln!(
            s,
            "| case | thr | pc | dropped | pc setup (fresh) | iters (fresh) | solve | res | \
             MC step, pattern kept | ÷ std step |"
        );
        let _ = writeln!(s, "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|");
        for (r, k) in refactored {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.1e} | {} ({}) | {} ({}) | {} | {:.1e} | {} | {:.2} |",
                r.case.label(),
                r.threads,
                r.precond,
                k.dropped_fraction,
                ms(k.precond_seconds),
                ms(r.precond_seconds),
                k.iterations,
                r.iterations,
                ms(k.solve_seconds),
                k.true_residual,
                ms(k.step_seconds),
                k.step_seconds / r.standard_step_seconds,
            );
        }
    }

    /// §3: one operator application per strategy, against the triad.
    fn application_section(&self, s: &mut String) {
        let _ = writeln!(s, "\n## 3. One operator application per strategy\n");
        let _ = writeln!(
            s,
            "Time of the fastest application (`best of`: how many were timed: at least the \
             plan's minimum, then more until {budget} s were spent, at most {MAX_REPS} (\
             `best_within`; `–` in reports from before it was recorded); \
             `Mpairs/s` = nnz / time; `GB/s` = bytes moved / \
             time under the byte model (cached weights: 12 B per nnz (f64 value + u32 index) + \
             8 B per row offset + x and y, 8 B per entry each; sprs: 16 B per nnz (usize \
             indices); cached neighbours: 4 B per nnz + offsets + positions, mass, h, density + \
             x, y; on the fly: the tree's points and items + particle data + its groups \
             (member, position, row scale) + its m x buffer written and read + x, y — each \
             array read once; the on-the-fly operator is built once, not \
             timed: it groups the particles for one kd-tree query per group); `triad`: the GB/s \
             of a triad run on the same pool just before the memory-bound applications of the \
             row's group (between cached neighbours and cached weights; before each reordered \
             configuration's), the denominator of `% triad` (the machine's bandwidth is shared \
             and drifts within a run: §1 is its start; reports from before this column \
             compare with §1); `× cw`: time over \
             cached weights with the same columns and threads. The three strategies apply S to \
             the D velocity columns at once (what the solver does); cached weights and sprs are \
             also shown on one column (`mul_acc_mat_vec_csr` is sequential). Rows `…, shuffled`: \
             the same particles in a seeded random order (as a file, or many steps of mixing, \
             would leave them), the configuration rebuilt; `…, shuffled + Morton`: those \
             renumbered along a Morton curve (`neighbours::morton_order`); their `× cw` is \
             against cached weights in the bench's own order (Morton in 2D, so `shuffled + \
             Morton` is nearly that order again).\n",
            budget = self.rep_budget,
        );
        let _ = writeln!(
            s,
            "| case | thr | strategy | cols | best of | ms | Mpairs/s | GB/s | triad | % triad | × cw |"
        );
        let _ = writeln!(s, "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|");
        for a in &self.apps {
            let triad = self.app_triad_gbps(a);
            let cw = self
                .app(&a.case, a.threads, "cached-weights", a.ncols)
                .map_or(f64::NAN, |c| a.seconds / c.seconds);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {:.0} | {:.2} | {:.2} | {:.0} | {:.2} |",
                a.case.label(),
                a.threads,
                a.strategy,
                a.ncols,
                if a.reps == 0 {
                    "–".to_string()
                } else {
                    a.reps.to_string()
                },
                ms(a.seconds),
                a.interactions_per_second() / 1e6,
                a.gbytes_per_second(),
                triad,
                100.0 * a.gbytes_per_second() / triad,
                cw
            );
        }
    }

    /// §4: the speedups from the fewest to the most threads.
    fn thread_section(&self, s: &mut String) {
        let speedups = self.speedups();
        let _ = writeln!(
            s,
            "\n## 4. Threads: speedup from {} to {} thread(s)\n",
            self.min_threads(),
            self.max_threads()
        );
        if speedups.is_empty() {
            let _ = writeln!(s, "Only one thread count was measured.");
            return;
        }
        let _ = writeln!(s, "| case | what | ms (fewest) | ms (most) | speedup |");
        let _ = writeln!(s, "|---|---|---:|---:|---:|");
        for (case, what, a, b, sp) in &speedups {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.2} |",
                case.label(),
                what,
                ms(*a),
                ms(*b),
                sp
            );
        }
    }

    /// §5: the memory each strategy and the whole step hold.
    fn memory_section(&self, s: &mut String) {
        let _ = writeln!(s, "\n## 5. Memory per particle\n");
        let _ = writeln!(
            s,
            "Counted from the lengths of the arrays each strategy holds (bytes / N; allocator \
             overhead and the kd-tree's inner nodes not counted): particles = positions + mass \
             + h + density; on the fly = particles + kd-tree (points + u32 items) + its \
             groups and m x buffer; cached \
             neighbours = particles + lists (u32 per pair, offsets); cached weights = its CSR \
             alone (all an application reads); sprs = CSR with usize indices; whole step = \
             everything alive at once while the step's preconditioner is built (configuration \
             without the kd-tree, weights, \
             the factor (12 B an entry when the shift search's first attempt, in place of A's \
             values, is the factor; 28 when a shift is searched) with its order and scratch, \
             CG workspace as the solve left it (the columns with \
             b ≠ 0 only), vectors; the factor reads the weights in place, no sprs copy). \
             `examples/step_memory.rs` measures the same step's live heap and peak resident \
             set.\n"
        );
        let _ = writeln!(s, "| case | what | bytes/particle | total MiB |");
        let _ = writeln!(s, "|---|---|---:|---:|");
        for r in &self.memory {
            let _ = writeln!(
                s,
                "| {} | {} | {:.0} | {:.1} |",
                r.case.label(),
                r.what,
                r.per_particle(),
                r.bytes as f64 / (1u64 << 20) as f64
            );
        }
    }

    /// §6: the targets, then the appended peer comparison and notes.
    fn target_section(&self, s: &mut String) {
        let _ = writeln!(s, "\n## 6. Issue 5 targets, as measured in this run\n");
        for line in self.targets() {
            let _ = writeln!(s, "- {line}");
        }
        if let Some(peer) = &self.peer {
            let _ = writeln!(s, "\n{}", peer.trim_end());
        }
    }
}
