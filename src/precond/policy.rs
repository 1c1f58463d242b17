/// When a kept preconditioner is rebuilt (it stays a valid, if aging, preconditioner as the
/// particles move, because it only approximates the operator).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RebuildPolicy {
    /// Before every solve.
    Always,
    /// Every `k` solves.
    Every(usize),
    /// When a solve needed more than `factor` times the iterations of the first solve after
    /// the last rebuild.
    IterationGrowth(f64),
}

impl Default for RebuildPolicy {
    fn default() -> Self {
        RebuildPolicy::IterationGrowth(1.5)
    }
}

impl RebuildPolicy {
    /// Whether to rebuild, given the solves since the last rebuild, the iterations of the
    /// first solve after it and of the latest solve.
    pub fn should_rebuild(
        self,
        solves_since: usize,
        first_iters: usize,
        last_iters: usize,
    ) -> bool {
        match self {
            RebuildPolicy::Always => true,
            RebuildPolicy::Every(k) => solves_since >= k.max(1),
            RebuildPolicy::IterationGrowth(f) => {
                solves_since > 0 && last_iters as f64 > f * (first_iters.max(1) as f64)
            }
        }
    }
}
