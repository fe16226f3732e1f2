//! Dedicated worker threads with a bounded queue: generation never runs on async runtime
//! threads, and a full queue is refused at once instead of making callers wait without bound.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// A unit of work; it receives its worker's private state (e.g. its own model sessions).
pub type Job<S> = Box<dyn FnOnce(&mut S) + Send>;

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PoolError {
    #[error("the queue is full")]
    Full,
    #[error("the worker pool has shut down")]
    ShutDown,
}

/// Counters shared with the workers.
#[derive(Debug, Default)]
struct Counters {
    /// Jobs accepted so far; a job's ticket is the value before it was accepted.
    submitted: AtomicU64,
    /// Jobs a worker has taken so far (FIFO, so tickets below this have started).
    started: AtomicU64,
    /// Jobs running now.
    running: AtomicUsize,
}

/// Where a submitted job stands.
#[derive(Debug, Clone)]
pub struct Ticket {
    number: u64,
    counters: Arc<Counters>,
}

impl Ticket {
    /// Jobs ahead of this one that have not started; 0 = running or next.
    pub fn queue_position(&self) -> usize {
        self.number.saturating_sub(self.counters.started.load(Ordering::SeqCst)) as usize
    }
}

pub struct WorkerPool<S> {
    sender: Option<SyncSender<(u64, Job<S>)>>,
    counters: Arc<Counters>,
    /// Serialises ticket numbering with the queue order.
    submit_lock: Mutex<()>,
    threads: Vec<JoinHandle<()>>,
}

impl<S: Send + 'static> WorkerPool<S> {
    /// One OS thread per state in `states`; at most `queue_capacity` jobs wait beyond those
    /// running (0 = a job is accepted only when a worker is idle *and already waiting* for work,
    /// which right after start it may not be yet: use ≥ 1 unless refusing is the point).
    pub fn start(states: Vec<S>, queue_capacity: usize, name: &str) -> std::io::Result<Self> {
        let (sender, receiver) = sync_channel::<(u64, Job<S>)>(queue_capacity);
        let receiver = Arc::new(Mutex::new(receiver));
        let counters = Arc::new(Counters::default());
        let mut threads = Vec::with_capacity(states.len());
        for (index, state) in states.into_iter().enumerate() {
            let (receiver, counters) = (receiver.clone(), counters.clone());
            let thread = std::thread::Builder::new()
                .name(format!("{name}-{index}"))
                .spawn(move || worker_loop(state, &receiver, &counters))?;
            threads.push(thread);
        }
        Ok(Self { sender: Some(sender), counters, submit_lock: Mutex::new(()), threads })
    }

    /// Queues `job`, or refuses at once with [`PoolError::Full`].
    pub fn try_submit(&self, job: Job<S>) -> Result<Ticket, PoolError> {
        let sender = self.sender.as_ref().ok_or(PoolError::ShutDown)?;
        let _order = self.submit_lock.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let number = self.counters.submitted.load(Ordering::SeqCst);
        match sender.try_send((number, job)) {
            Ok(()) => {
                self.counters.submitted.fetch_add(1, Ordering::SeqCst);
                Ok(Ticket { number, counters: self.counters.clone() })
            }
            Err(TrySendError::Full(_)) => Err(PoolError::Full),
            Err(TrySendError::Disconnected(_)) => Err(PoolError::ShutDown),
        }
    }

    /// Jobs accepted but not yet started.
    pub fn queue_depth(&self) -> usize {
        let c = &self.counters;
        c.submitted.load(Ordering::SeqCst).saturating_sub(c.started.load(Ordering::SeqCst)) as usize
    }

    /// Jobs running now.
    pub fn in_flight(&self) -> usize {
        self.counters.running.load(Ordering::SeqCst)
    }
}

fn worker_loop<S>(mut state: S, receiver: &Mutex<Receiver<(u64, Job<S>)>>, counters: &Counters) {
    loop {
        let next = receiver.lock().unwrap_or_else(|poisoned| poisoned.into_inner()).recv();
        let Ok((_number, job)) = next else { return };
        counters.running.fetch_add(1, Ordering::SeqCst);
        counters.started.fetch_add(1, Ordering::SeqCst);
        // A panicking job must not take the worker down with it; its result channel is dropped,
        // which the waiting caller sees as an internal error.
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(&mut state)));
        if outcome.is_err() {
            tracing::error!("a generation job panicked; the worker continues");
        }
        counters.running.fetch_sub(1, Ordering::SeqCst);
    }
}

impl<S> Drop for WorkerPool<S> {
    /// Closes the queue and waits for the workers to finish the jobs already accepted.
    fn drop(&mut self) {
        self.sender.take();
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc::channel;
    use std::time::Duration;

    #[test]
    fn jobs_run_on_worker_threads_with_their_state() {
        let pool = WorkerPool::start(vec![10u32, 20], 4, "test").unwrap();
        let (tx, rx) = channel();
        for _ in 0..4 {
            let tx = tx.clone();
            pool.try_submit(Box::new(move |state: &mut u32| {
                *state += 1;
                tx.send((*state, std::thread::current().name().unwrap().to_string())).unwrap();
            }))
            .unwrap();
        }
        let results: Vec<(u32, String)> = (0..4).map(|_| rx.recv_timeout(Duration::from_secs(10)).unwrap()).collect();
        assert!(results.iter().all(|(_, name)| name.starts_with("test-")));
        assert!(results.iter().all(|(value, _)| (11..=14).contains(value) || (21..=24).contains(value)));
    }

    #[test]
    fn a_full_queue_is_refused_at_once_and_positions_count_down() {
        let pool = WorkerPool::start(vec![()], 2, "busy").unwrap();
        let (release_tx, release_rx) = channel::<()>();
        let (started_tx, started_rx) = channel::<()>();
        let blocker = move |_: &mut ()| {
            started_tx.send(()).unwrap();
            let _ = release_rx.recv();
        };
        let first = pool.try_submit(Box::new(blocker)).unwrap();
        started_rx.recv_timeout(Duration::from_secs(10)).unwrap();
        assert_eq!((pool.in_flight(), first.queue_position()), (1, 0));
        let second = pool.try_submit(Box::new(|_: &mut ()| {})).unwrap();
        let third = pool.try_submit(Box::new(|_: &mut ()| {})).unwrap();
        assert_eq!((pool.queue_depth(), second.queue_position(), third.queue_position()), (2, 0, 1));
        assert_eq!(pool.try_submit(Box::new(|_: &mut ()| {})).unwrap_err(), PoolError::Full);
        release_tx.send(()).unwrap();
        drop(pool); // joins: every accepted job finishes
        assert_eq!(third.queue_position(), 0);
    }

    #[test]
    fn a_panicking_job_does_not_kill_its_worker() {
        let pool = WorkerPool::start(vec![()], 2, "panics").unwrap();
        pool.try_submit(Box::new(|_: &mut ()| panic!("boom"))).unwrap();
        let (tx, rx) = channel();
        pool.try_submit(Box::new(move |_: &mut ()| tx.send(7).unwrap())).unwrap();
        assert_eq!(rx.recv_timeout(Duration::from_secs(10)).unwrap(), 7);
    }
}
