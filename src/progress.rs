//! Progress of long work (writing a GeoTIFF, converting one, building a quadtree from a
//! file, loading a large one), reported the way the `log` crate reports messages: the
//! library calls [`Task`], the application decides whether and how to show it by
//! installing a sink ([`set_sink`]; the `terrane` CLI draws progress bars on a
//! terminal). With no sink installed a report costs an atomic add and a load.
//!
//! Reports are throttled: a sink hears a task when it starts, at most once per
//! percent of its total, and when it ends (`done == total`). Tasks on several threads
//! may report at once; each report names its task.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, RwLock};

/// One report: `done` of `total` units (tiles, rows, chunks) of the task `task`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Report<'a> {
    /// What is being done, e.g. `"writing big.tif"`.
    pub task: &'a str,
    /// Units done so far.
    pub done: u64,
    /// Units in all (at least 1).
    pub total: u64,
}

/// What receives the reports.
pub type Sink = Arc<dyn Fn(&Report) + Send + Sync>;

static SINK: RwLock<Option<Sink>> = RwLock::new(None);

/// Install (or, with `None`, remove) the process's progress sink.
pub fn set_sink(sink: Option<Sink>) {
    *SINK.write().unwrap_or_else(|e| e.into_inner()) = sink;
}

/// The installed sink, if any (to chain a new one in front of it).
pub fn current_sink() -> Option<Sink> {
    sink()
}

fn sink() -> Option<Sink> {
    SINK.read().unwrap_or_else(|e| e.into_inner()).clone()
}

/// A long piece of work being reported. Dropping it reports the end if it did not
/// reach its total (an error ended it early: the sink closes its bar).
pub struct Task {
    name: String,
    total: u64,
    done: AtomicU64,
    sink: Option<Sink>,
}

impl Task {
    /// Start `name` with `total` units (reported as started when a sink is installed).
    pub fn new(name: impl Into<String>, total: u64) -> Self {
        let t = Self {
            name: name.into(),
            total: total.max(1),
            done: AtomicU64::new(0),
            sink: sink(),
        };
        t.report(0);
        t
    }

    fn report(&self, done: u64) {
        if let Some(s) = &self.sink {
            s(&Report {
                task: &self.name,
                done: done.min(self.total),
                total: self.total,
            });
        }
    }

    /// `n` more units done (any thread).
    pub fn add(&self, n: u64) {
        if self.sink.is_none() || n == 0 {
            return;
        }
        let before = self.done.fetch_add(n, Ordering::Relaxed);
        let after = before + n;
        let pct = |v: u64| v.min(self.total) * 100 / self.total;
        if pct(after) != pct(before) || (after >= self.total && before < self.total) {
            self.report(after);
        }
    }
}

impl Drop for Task {
    fn drop(&mut self) {
        if self.done.load(Ordering::Relaxed) < self.total {
            self.report(self.total);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn reports_are_throttled_and_end_at_the_total() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s = seen.clone();
        set_sink(Some(Arc::new(move |r: &Report| {
            if r.task == "unit-test" {
                s.lock().unwrap().push((r.done, r.total));
            }
        })));
        {
            let t = Task::new("unit-test", 1000);
            for _ in 0..1000 {
                t.add(1);
            }
        }
        {
            // Ended early (an error): the end is still reported.
            let t = Task::new("unit-test", 10);
            t.add(3);
        }
        set_sink(None);
        let v = seen.lock().unwrap().clone();
        // Start, 100 percent steps (the last one the total), then the early task.
        assert_eq!(v.len(), 1 + 100 + 3, "{v:?}");
        assert_eq!(v[0], (0, 1000));
        assert_eq!(v[100], (1000, 1000));
        assert_eq!(&v[101..], &[(0, 10), (3, 10), (10, 10)]);
    }
}
