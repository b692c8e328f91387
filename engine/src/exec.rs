//! The thread pool a run uses, passed as a handle.
//!
//! Force assembly is parallel (rayon) and gives the same bits for any number of threads. The
//! step loop itself runs on a thread of the pool ([`Exec::install`]): parallel work started
//! from a pool thread queues its jobs on that thread's own deque, so a step allocates nothing.

use std::sync::Arc;

/// Most worker threads [`Exec::with_threads`] accepts.
pub const MAX_THREADS: usize = 1024;

/// Why a pool cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    /// Zero threads or more than [`MAX_THREADS`].
    #[error("--threads must be between 1 and {MAX_THREADS}, got {0}")]
    Threads(usize),
    /// The operating system refused the threads.
    #[error("cannot start {threads} worker threads: {source}")]
    Pool {
        /// Threads asked for.
        threads: usize,
        /// Rayon's error.
        source: rayon::ThreadPoolBuildError,
    },
}

/// Where the parallel work of a run goes.
#[derive(Clone, Debug, Default)]
pub enum Exec {
    /// The pool the caller is in (the global pool when called from outside any pool).
    #[default]
    Current,
    /// A pool of its own.
    Pool(Arc<rayon::ThreadPool>),
}

impl Exec {
    /// A pool of `threads` worker threads.
    pub fn with_threads(threads: usize) -> Result<Exec, ExecError> {
        if threads == 0 || threads > MAX_THREADS {
            return Err(ExecError::Threads(threads));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map(|p| Exec::Pool(Arc::new(p)))
            .map_err(|source| ExecError::Pool { threads, source })
    }

    /// Number of worker threads.
    pub fn threads(&self) -> usize {
        match self {
            Exec::Current => rayon::current_num_threads(),
            Exec::Pool(p) => p.current_num_threads(),
        }
    }

    /// Run `f` on a worker thread of the pool and return its result.
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match self {
            Exec::Pool(p) => p.install(f),
            Exec::Current => {
                if rayon::current_thread_index().is_some() {
                    f()
                } else {
                    // `scope` runs its body on a worker thread of the global pool.
                    rayon::scope(|_| f())
                }
            }
        }
    }
}
