//! Progress of long jobs: the library reports it through [`Progress`], the CLI draws it.

/// Progress of a long job, reported by the library and drawn by the CLI.
pub trait Progress: Sync {
    /// The number of units of work.
    fn set_total(&self, total: u64);
    /// `n` more units done.
    fn advance(&self, n: u64);
}

/// A progress sink that shows nothing.
pub struct NoProgress;

impl Progress for NoProgress {
    fn set_total(&self, _: u64) {}
    fn advance(&self, _: u64) {}
}
