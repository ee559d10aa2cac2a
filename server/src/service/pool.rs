//! The physics pool: the threads where scenes are stepped, observed, encoded and decoded, so
//! that physics never runs on the async reactor's threads. A job keeps running to the end
//! even when the request that started it is cancelled, so an instance is never left half-stepped.

use std::panic::{AssertUnwindSafe, catch_unwind};

use tokio::sync::oneshot;

use super::error::ServiceError;

/// A rayon pool that async code can await jobs on.
pub struct PhysicsPool {
    pool: rayon::ThreadPool,
}

impl PhysicsPool {
    /// A pool of `threads` threads (0: one per core).
    pub fn new(threads: usize) -> std::io::Result<PhysicsPool> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("tal-physics-{i}"))
            .build()
            .map_err(std::io::Error::other)?;
        Ok(PhysicsPool { pool })
    }

    /// How many threads it has.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Runs `job` on the pool and waits for its result. Inside, rayon's parallel iterators use
    /// this pool. A panic in the job is an internal error, not a crash of the server.
    pub async fn run<R: Send + 'static>(&self, job: impl FnOnce() -> R + Send + 'static) -> Result<R, ServiceError> {
        let (done, result) = oneshot::channel();
        self.pool.spawn(move || {
            let _ = done.send(catch_unwind(AssertUnwindSafe(job)));
        });
        match result.await {
            Ok(Ok(value)) => Ok(value),
            Ok(Err(panic)) => {
                let message = panic.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| panic.downcast_ref::<String>().cloned());
                let message = message.unwrap_or_else(|| "a physics job panicked".to_string());
                tracing::error!(%message, "physics job panicked");
                Err(ServiceError::Internal(message))
            }
            Err(_) => Err(ServiceError::Internal("the physics pool dropped a job".to_string())),
        }
    }
}
