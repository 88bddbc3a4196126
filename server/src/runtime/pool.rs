//! Where the solver's data-parallel loops run.
//!
//! A rayon loop started from a thread outside a pool is injected into the
//! global pool and its caller sleeps on a latch until a worker has run it:
//! two thread hand-offs per loop. A DFSPH step is some 35 such loops, each
//! only tens of µs of work at haptic sizes, so the hand-offs were most of
//! the step (measured with `simulate haptic_default --end 2` when it was 2,016
//! particles, 2 threads: 3.10 s of wall time from a plain thread, 1.70 s
//! with the thread as a worker). [`on_worker_pool`] makes the calling
//! thread itself worker 0 of a pool, so a loop runs on it at once and the
//! other workers steal halves of it.

/// Runs `f` on the calling thread as worker 0 of a new rayon pool of
/// rayon's default size (`RAYON_NUM_THREADS`, else one per CPU), so that
/// every rayon loop inside `f` starts without a thread hand-off. Call it
/// once per long-lived thread (the process's main thread, the daemon's
/// solver thread): rayon keeps such a thread's registration for the life
/// of the process. If the pool cannot be built (the thread already belongs
/// to one), `f` runs as it is.
pub fn on_worker_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    match rayon::ThreadPoolBuilder::new()
        .use_current_thread()
        .thread_name(|i| format!("sphaptic-rayon-{i}"))
        .build()
    {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}
