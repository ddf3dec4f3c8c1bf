//! `Team`: a fixed set of items worked on in parallel, once per call, by the calling thread
//! and a few worker threads that spin between calls — the executor for short jobs repeated
//! at a high rate from one foreign thread (a batched environment step called from Python
//! every few hundred microseconds).
//!
//! A thread pool hands each call over to parked workers and parks the caller until they are
//! done: two wake-ups a call, and on these machines a thread that slept 0.2 ms or more runs
//! its next step about twice as slowly. A team instead
//! - counts the caller as one of its `threads` (it works on the items too, so one thread
//!   fewer is woken and none sleeps while the job runs);
//! - lets every thread claim the next unworked item from one atomic counter (the items of a
//!   call are balanced to within one item, whatever each costs);
//! - keeps its workers spinning for [`TeamSettings::spin`] after a call (the time the
//!   caller spends between two calls), then parks them on a condition variable until the
//!   next call wakes them.
//!
//! Protocol of one [`Team::run`] (the caller holds `&mut Team`, so calls never overlap):
//! the caller sets `done = 0`, then `next = 0` (the items' inputs were written before,
//! under each item's mutex); every thread takes `i = next.fetch_add(1)` until `i ≥ n`,
//! works on item `i` under its mutex and adds 1 to `done`; the call returns when
//! `done = n`. Every item is worked on exactly once per call: an item is only claimed
//! through `next`, which only the caller resets, and only after `done = n` (no worker is
//! then working on an item; a worker that still holds an old value of `next` claims from
//! the new call, whose inputs are already written). A panic in the work function is caught,
//! counted as done and reported by `run` as [`TeamError::Panicked`].

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Errors of a [`Team`].
#[derive(Debug, thiserror::Error)]
pub enum TeamError {
    /// `threads` outside 1 to [`MAX_THREADS`].
    #[error("threads {0} (expected 1 to {MAX_THREADS})")]
    Threads(usize),
    /// A spin time over [`MAX_SPIN`].
    #[error("spin {0:?} (expected at most {MAX_SPIN:?})")]
    Spin(Duration),
    /// The operating system refused a worker thread.
    #[error("cannot start worker thread {index}: {source}")]
    Spawn {
        /// Which worker (1-based: the caller is thread 0).
        index: usize,
        /// The system's error.
        source: std::io::Error,
    },
    /// The work function panicked on these items (their state is whatever the panic left).
    #[error("the work panicked on item(s) {0:?}")]
    Panicked(Vec<usize>),
}

/// The most threads a team takes.
pub const MAX_THREADS: usize = 1024;
/// The longest spin a team takes.
pub const MAX_SPIN: Duration = Duration::from_secs(1);

/// How a [`Team`] works.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeamSettings {
    /// Threads working on a call, the caller included (1: the caller alone, no workers).
    /// Default: the machine's cores. Range 1 to [`MAX_THREADS`].
    pub threads: usize,
    /// How long a worker spins after its last item before it parks. Default 2 ms (longer
    /// than the caller's usual time between calls; a parked worker costs a wake-up per
    /// call). At most [`MAX_SPIN`]; zero parks at once.
    pub spin: Duration,
}

impl Default for TeamSettings {
    fn default() -> TeamSettings {
        TeamSettings {
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            spin: Duration::from_millis(2),
        }
    }
}

impl TeamSettings {
    /// Checks the ranges. Errors: [`TeamError::Threads`], [`TeamError::Spin`].
    pub fn validate(&self) -> Result<(), TeamError> {
        if !(1..=MAX_THREADS).contains(&self.threads) {
            return Err(TeamError::Threads(self.threads));
        }
        if self.spin > MAX_SPIN {
            return Err(TeamError::Spin(self.spin));
        }
        Ok(())
    }
}

struct Shared<S> {
    items: Vec<Mutex<S>>,
    work: fn(&mut S),
    /// The next item to claim (≥ n: none left).
    next: AtomicUsize,
    /// Items finished in the current call.
    done: AtomicUsize,
    stop: AtomicBool,
    /// Workers parked (or about to park) on `wake`.
    sleeping: AtomicUsize,
    park: Mutex<()>,
    wake: Condvar,
    /// Items whose work panicked in the current call.
    panicked: Mutex<Vec<usize>>,
    spin: Duration,
}

impl<S> Shared<S> {
    fn lock(&self, i: usize) -> MutexGuard<'_, S> {
        self.items[i].lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Claims and works items until none are left; returns how many it worked.
    fn work_items(&self) -> usize {
        let n = self.items.len();
        let mut worked = 0;
        loop {
            let i = self.next.fetch_add(1, Ordering::AcqRel);
            if i >= n {
                return worked;
            }
            {
                let mut item = self.lock(i);
                let work = self.work;
                if catch_unwind(AssertUnwindSafe(|| work(&mut item))).is_err() {
                    self.panicked
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .push(i);
                }
            }
            worked += 1;
            self.done.fetch_add(1, Ordering::AcqRel);
        }
    }

    fn has_work(&self) -> bool {
        self.next.load(Ordering::Acquire) < self.items.len()
    }

    fn worker(&self) {
        let mut idle_since = Instant::now();
        let mut polls = 0u32;
        loop {
            if self.stop.load(Ordering::Acquire) {
                return;
            }
            if self.has_work() {
                if self.work_items() > 0 {
                    idle_since = Instant::now();
                }
                continue;
            }
            std::hint::spin_loop();
            polls = polls.wrapping_add(1);
            if polls % 64 != 0 || idle_since.elapsed() < self.spin {
                continue;
            }
            let guard = self.park.lock().unwrap_or_else(|p| p.into_inner());
            self.sleeping.fetch_add(1, Ordering::SeqCst);
            let guard = self
                .wake
                .wait_while(guard, |()| {
                    !self.stop.load(Ordering::SeqCst) && !self.has_work()
                })
                .unwrap_or_else(|p| p.into_inner());
            self.sleeping.fetch_sub(1, Ordering::SeqCst);
            drop(guard);
            idle_since = Instant::now();
        }
    }
}

/// Items worked on in parallel by the caller and `threads − 1` spinning workers (see the
/// module doc). Dropping the team stops and joins its workers.
pub struct Team<S: Send + 'static> {
    shared: Arc<Shared<S>>,
    workers: Vec<JoinHandle<()>>,
}

impl<S: Send + 'static> std::fmt::Debug for Team<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Team")
            .field("items", &self.shared.items.len())
            .field("threads", &(self.workers.len() + 1))
            .field("spin", &self.shared.spin)
            .finish()
    }
}

impl<S: Send + 'static> Team<S> {
    /// A team over `items` that applies `work` to each item on every [`Team::run`]. Starts
    /// `min(threads, items) − 1` workers (named `apprentice-team-<k>`). Errors: the
    /// settings' ([`TeamSettings::validate`]), [`TeamError::Spawn`].
    pub fn new(
        items: Vec<S>,
        work: fn(&mut S),
        settings: TeamSettings,
    ) -> Result<Team<S>, TeamError> {
        settings.validate()?;
        let n = items.len();
        let shared = Arc::new(Shared {
            items: items.into_iter().map(Mutex::new).collect(),
            work,
            next: AtomicUsize::new(n),
            done: AtomicUsize::new(n),
            stop: AtomicBool::new(false),
            sleeping: AtomicUsize::new(0),
            park: Mutex::new(()),
            wake: Condvar::new(),
            panicked: Mutex::new(Vec::new()),
            spin: settings.spin,
        });
        let mut team = Team {
            shared,
            workers: Vec::new(),
        };
        for index in 1..settings.threads.min(n.max(1)) {
            let shared = Arc::clone(&team.shared);
            let handle = std::thread::Builder::new()
                .name(format!("apprentice-team-{index}"))
                .spawn(move || shared.worker())
                .map_err(|source| TeamError::Spawn { index, source })?;
            team.workers.push(handle);
        }
        Ok(team)
    }

    /// Number of items.
    pub fn len(&self) -> usize {
        self.shared.items.len()
    }

    /// Whether there are no items.
    pub fn is_empty(&self) -> bool {
        self.shared.items.is_empty()
    }

    /// Threads that work on a call, the caller included.
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Item `index`, locked (between calls nothing else holds it). Panics if `index ≥ len`.
    pub fn item(&mut self, index: usize) -> MutexGuard<'_, S> {
        self.shared.lock(index)
    }

    /// Applies the work function to every item once, in parallel, the caller working too;
    /// returns when all are done. Errors: [`TeamError::Panicked`] naming the items whose
    /// work panicked (the others were worked on normally).
    pub fn run(&mut self) -> Result<(), TeamError> {
        let shared = &*self.shared;
        let n = shared.items.len();
        shared.done.store(0, Ordering::SeqCst);
        shared.next.store(0, Ordering::SeqCst);
        if shared.sleeping.load(Ordering::SeqCst) > 0 {
            let _guard = shared.park.lock().unwrap_or_else(|p| p.into_inner());
            shared.wake.notify_all();
        }
        shared.work_items();
        let mut polls = 0u32;
        while shared.done.load(Ordering::Acquire) < n {
            polls = polls.wrapping_add(1);
            if polls < 4096 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        let mut panicked = shared.panicked.lock().unwrap_or_else(|p| p.into_inner());
        if panicked.is_empty() {
            Ok(())
        } else {
            let mut items = std::mem::take(&mut *panicked);
            items.sort_unstable();
            Err(TeamError::Panicked(items))
        }
    }
}

impl<S: Send + 'static> Drop for Team<S> {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        {
            let _guard = self.shared.park.lock().unwrap_or_else(|p| p.into_inner());
            self.shared.wake.notify_all();
        }
        for handle in self.workers.drain(..) {
            let _ = handle.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default)]
    struct Counter {
        input: u64,
        output: u64,
        calls: u64,
        thread: Option<std::thread::ThreadId>,
    }

    fn square(c: &mut Counter) {
        c.output = c.input * c.input;
        c.calls += 1;
        c.thread = Some(std::thread::current().id());
    }

    fn team(items: usize, threads: usize, spin: Duration) -> Team<Counter> {
        let items = (0..items).map(|_| Counter::default()).collect();
        Team::new(items, square, TeamSettings { threads, spin }).unwrap()
    }

    #[test]
    fn every_item_is_worked_once_per_call_with_its_new_input() {
        for (items, threads, spin) in [
            (8, 2, Duration::from_millis(2)),
            (3, 8, Duration::from_millis(2)),
            (16, 3, Duration::ZERO),
            (1, 1, Duration::ZERO),
        ] {
            let mut t = team(items, threads, spin);
            assert_eq!(t.threads(), threads.min(items));
            for call in 0..300u64 {
                for i in 0..items {
                    t.item(i).input = call * 100 + i as u64;
                }
                t.run().unwrap();
                for i in 0..items {
                    let c = t.item(i);
                    let x = call * 100 + i as u64;
                    assert_eq!(
                        (c.output, c.calls),
                        (x * x, call + 1),
                        "item {i} call {call}"
                    );
                }
            }
        }
    }

    #[test]
    fn parked_workers_wake_for_the_next_call_and_take_part() {
        // A zero spin parks the worker after every call: each call must wake it (no lost
        // wake-up, or the worker never works again and the caller does everything).
        fn slow(c: &mut Counter) {
            // 20 µs an item, 1.3 ms a call: time for a parked worker to wake and take some.
            let start = Instant::now();
            while start.elapsed() < Duration::from_micros(20) {
                std::hint::spin_loop();
            }
            square(c);
        }
        let items = (0..64).map(|_| Counter::default()).collect();
        let settings = TeamSettings {
            threads: 2,
            spin: Duration::ZERO,
        };
        let mut t = Team::new(items, slow, settings).unwrap();
        let caller = std::thread::current().id();
        let mut worker_took_part = 0;
        for _ in 0..50 {
            std::thread::sleep(Duration::from_millis(1));
            t.run().unwrap();
            worker_took_part += usize::from((0..64).any(|i| t.item(i).thread != Some(caller)));
        }
        assert!(
            worker_took_part > 0,
            "the parked worker never woke to work on a call"
        );
    }

    #[test]
    fn a_panic_in_the_work_is_an_error_naming_the_item_and_the_team_goes_on() {
        fn picky(c: &mut Counter) {
            c.calls += 1;
            if c.input == 3 {
                panic!("input 3");
            }
            c.output = c.input;
        }
        let items = (0..6).map(|_| Counter::default()).collect();
        let mut t = Team::new(
            items,
            picky,
            TeamSettings {
                threads: 2,
                spin: Duration::from_millis(1),
            },
        )
        .unwrap();
        for i in 0..6 {
            t.item(i).input = i as u64;
        }
        let err = t.run().unwrap_err();
        assert!(
            matches!(&err, TeamError::Panicked(items) if items == &[3]),
            "{err}"
        );
        t.item(3).input = 30;
        t.run().unwrap();
        assert_eq!(t.item(3).output, 30);
        assert_eq!(t.item(5).calls, 2);
    }

    #[test]
    fn settings_out_of_range_are_refused_by_name() {
        let bad = |threads, spin| TeamSettings { threads, spin }.validate().unwrap_err();
        assert!(matches!(bad(0, Duration::ZERO), TeamError::Threads(0)));
        assert!(
            bad(2000, Duration::ZERO)
                .to_string()
                .contains("threads 2000")
        );
        assert!(
            bad(2, Duration::from_secs(5))
                .to_string()
                .contains("spin 5s")
        );
        assert!(TeamSettings::default().validate().is_ok());
    }
}
