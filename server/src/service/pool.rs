//! The physics pool: the threads where scenes are stepped, observed, encoded and decoded, so
//! that physics never runs on the async reactor's threads. A job keeps running to the end
//! even when the request that started it is cancelled, so an instance is never left half-stepped.
//!
//! Plain threads blocked on one queue, rather than rayon: rayon's idle workers spin (with
//! `sched_yield`) after every job, and on a 2-core machine that spinning took the cores the
//! reactor needed, doubling a unary step's latency. A batch is one job per instance on the same
//! queue, so whichever thread is free takes the next instance.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, mpsc};

use tokio::sync::oneshot;

use super::error::ServiceError;

type Job = Box<dyn FnOnce() + Send>;

/// Threads that async code can await jobs on.
pub struct PhysicsPool {
    queue: mpsc::Sender<Job>,
    threads: usize,
    in_flight: Arc<AtomicUsize>,
}

impl PhysicsPool {
    /// A pool of `threads` threads (0: one per core).
    pub fn new(threads: usize) -> std::io::Result<PhysicsPool> {
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            threads
        };
        let (queue, jobs) = mpsc::channel::<Job>();
        let jobs = Arc::new(Mutex::new(jobs));
        for i in 0..threads {
            let jobs = jobs.clone();
            std::thread::Builder::new()
                .name(format!("tal-physics-{i}"))
                .spawn(move || {
                    loop {
                        // The lock is held only while waiting for the next job, never while running one.
                        let job = match jobs.lock() {
                            Ok(jobs) => jobs.recv(),
                            Err(_) => return,
                        };
                        match job {
                            Ok(job) => job(),
                            Err(_) => return, // the pool was dropped
                        }
                    }
                })?;
        }
        Ok(PhysicsPool {
            queue,
            threads,
            in_flight: Arc::new(AtomicUsize::new(0)),
        })
    }

    /// How many threads it has.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Jobs queued or running now.
    pub fn in_flight(&self) -> usize {
        self.in_flight.load(Ordering::Acquire)
    }

    /// Queues a job. It is counted in `in_flight` from now until it drops its [`Counted`],
    /// which it does before it hands its result over.
    fn enqueue(&self, job: impl FnOnce(Counted) + Send + 'static) {
        self.in_flight.fetch_add(1, Ordering::AcqRel);
        let counted = Counted(self.in_flight.clone());
        // Sending fails only when every worker is gone; the caller's receiver then reports it.
        let _ = self.queue.send(Box::new(move || job(counted)));
    }

    fn submit<R: Send + 'static>(
        &self,
        job: impl FnOnce() -> R + Send + 'static,
    ) -> oneshot::Receiver<std::thread::Result<R>> {
        let (done, result) = oneshot::channel();
        self.enqueue(move |counted| {
            let result = catch_unwind(AssertUnwindSafe(job));
            drop(counted);
            let _ = done.send(result);
        });
        result
    }

    /// Runs `job` on the pool and waits for its result. A panic in the job is an internal
    /// error, not a crash of the server.
    pub async fn run<R: Send + 'static>(
        &self,
        job: impl FnOnce() -> R + Send + 'static,
    ) -> Result<R, ServiceError> {
        collect(self.submit(job).await)
    }

    /// Runs every job on the pool, as many at once as there are threads, and returns their
    /// results in the jobs' order. The caller is woken once, when the last job is done: a wake
    /// per job would take the cores from the very threads doing the jobs.
    pub async fn run_all<R: Send + 'static, F: FnOnce() -> R + Send + 'static>(
        &self,
        jobs: Vec<F>,
    ) -> Result<Vec<R>, ServiceError> {
        struct Batch<R> {
            results: Mutex<Vec<Option<std::thread::Result<R>>>>,
            remaining: AtomicUsize,
            done: Mutex<Option<oneshot::Sender<()>>>,
        }
        let n = jobs.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let (done, finished) = oneshot::channel();
        let batch = Arc::new(Batch {
            results: Mutex::new((0..n).map(|_| None).collect()),
            remaining: AtomicUsize::new(n),
            done: Mutex::new(Some(done)),
        });
        for (i, job) in jobs.into_iter().enumerate() {
            let batch = batch.clone();
            self.enqueue(move |counted| {
                let result = catch_unwind(AssertUnwindSafe(job));
                drop(counted);
                lock(&batch.results)[i] = Some(result);
                if batch.remaining.fetch_sub(1, Ordering::AcqRel) == 1
                    && let Some(done) = lock(&batch.done).take()
                {
                    let _ = done.send(());
                }
            });
        }
        if finished.await.is_err() {
            return Err(ServiceError::Internal(
                "the physics pool is gone".to_string(),
            ));
        }
        let results = std::mem::take(&mut *lock(&batch.results));
        results
            .into_iter()
            .map(|r| collect(r.ok_or(Missing)))
            .collect()
    }
}

/// One job's share of the in-flight count, released on drop (also when the job panics).
struct Counted(Arc<AtomicUsize>);

impl Drop for Counted {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A batch job's result slot was empty (cannot happen once every job has reported).
struct Missing;

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// What a caught panic said (its `&str` or `String` payload), or that it said nothing readable.
pub(super) fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a physics job panicked".to_string())
}

fn collect<R, E>(result: Result<std::thread::Result<R>, E>) -> Result<R, ServiceError> {
    match result {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(panic)) => {
            let message = panic_message(panic.as_ref());
            tracing::error!(%message, "physics job panicked");
            Err(ServiceError::Internal(message))
        }
        Err(_) => Err(ServiceError::Internal(
            "the physics pool is gone".to_string(),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn jobs_run_in_parallel_and_results_keep_their_order() {
        let pool = PhysicsPool::new(2).unwrap();
        let barrier = Arc::new(std::sync::Barrier::new(2));
        // Two jobs that each wait for the other can only finish if they run at the same time.
        let jobs: Vec<_> = (0..2)
            .map(|i| {
                let barrier = barrier.clone();
                move || {
                    barrier.wait();
                    i * 10
                }
            })
            .collect();
        assert_eq!(pool.run_all(jobs).await.unwrap(), vec![0, 10]);
    }

    #[tokio::test]
    async fn a_panicking_job_is_an_internal_error_and_the_pool_lives_on() {
        let pool = PhysicsPool::new(1).unwrap();
        let e = pool.run(|| -> u32 { panic!("boom") }).await.unwrap_err();
        assert!(
            matches!(&e, ServiceError::Internal(m) if m == "boom"),
            "{e}"
        );
        assert_eq!(pool.run(|| 7).await.unwrap(), 7);
    }
}
