//! Residency of a [`HeightSource`]'s tiles ("pages") under a byte budget: loads on
//! background threads, least-recently-used eviction that never drops a page used in the
//! current frame, the coarsest levels pinned, and a per-frame limit on how many loaded
//! pages are taken in (the GPU upload budget).
//!
//! Per frame: [`PageCache::begin_frame`] (drops requests no loader has started, so the
//! new frame's wants come first), [`PageCache::poll`] (take in finished loads),
//! [`PageCache::touch`] / [`PageCache::get`] for the pages the frame uses, then
//! [`PageCache::request`] for the missing ones in priority order. Nothing here blocks
//! on I/O except [`PageCache::new`] (the pinned levels) and [`PageCache::wait_idle`].
//!
//! Over a resident source ([`HeightSource::is_resident`]: the terrain's own heights in
//! memory) the cache holds nothing and starts no loader: every page is resident, and
//! [`PageCache::get`] reads the source's tile when asked (a renderer's upload).

use super::{HeightSource, StreamError, TileKey};
use crate::fast_hash::{FastMap, FastSet};
use std::collections::{BTreeSet, VecDeque};
use std::panic::AssertUnwindSafe;
use std::sync::{mpsc, Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

/// Options of a [`PageCache`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PageCacheOptions {
    /// Most bytes of resident pages (default 512 MiB). The pinned levels count too.
    pub budget_bytes: u64,
    /// Levels with at most this many tiles are loaded when the cache opens and never
    /// evicted (default 64: for a 32769² source in 256² tiles, levels 5 to 8, 85 tiles,
    /// 21 MiB).
    pub pinned_tiles_per_level: u32,
    /// Background loader threads (default 2).
    pub loader_threads: usize,
    /// Most requests queued or being read at once (default 64); later wants wait for the
    /// next frame, when they may no longer be wanted.
    pub max_in_flight: usize,
}

impl Default for PageCacheOptions {
    fn default() -> Self {
        Self {
            budget_bytes: 512 << 20,
            pinned_tiles_per_level: 64,
            loader_threads: 2,
            max_in_flight: 64,
        }
    }
}

/// Counters of a [`PageCache`]. `Copy`, for per-frame histories.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PageStats {
    /// Pages resident now (over a resident source: every page).
    pub resident: u64,
    /// Bytes of resident pages held by the cache (over a resident source 0: the
    /// source holds the samples).
    pub resident_bytes: u64,
    /// Pinned pages (part of `resident`).
    pub pinned: u64,
    /// Requests queued or being read now.
    pub in_flight: u64,
    /// Pages loaded since the cache opened (pinned ones included).
    pub loaded: u64,
    /// Bytes read into pages since the cache opened (decoded samples).
    pub loaded_bytes: u64,
    /// Pages evicted since the cache opened.
    pub evicted: u64,
    /// Loaded pages dropped because every resident page was in use this frame or
    /// pinned (the budget is smaller than one frame's working set).
    pub rejected: u64,
    /// Tiles that failed to load (each logged once; never retried).
    pub failed: u64,
}

struct Page {
    data: Arc<[f32]>,
    last_used: u64,
    pinned: bool,
}

/// Work shared with the loader threads.
struct Queue {
    keys: VecDeque<TileKey>,
    shutdown: bool,
}

type Loaded = (TileKey, Result<Vec<f32>, StreamError>);

/// Resident tiles of a source. See the module docs.
pub struct PageCache {
    src: Arc<dyn HeightSource>,
    opts: PageCacheOptions,
    page_bytes: u64,
    pages: FastMap<TileKey, Page>,
    in_flight: FastSet<TileKey>,
    /// In-flight loads that may hold samples from before an edit: dropped on arrival.
    stale: FastSet<TileKey>,
    failed: FastMap<TileKey, String>,
    frame: u64,
    queue: Arc<(Mutex<Queue>, Condvar)>,
    done: mpsc::Receiver<Loaded>,
    /// The unpinned resident pages by (last used frame, key): the eviction order, kept
    /// in step with `pages`, so an eviction is O(log n) rather than a scan.
    lru: BTreeSet<(u64, TileKey)>,
    threads: Vec<JoinHandle<()>>,
    stats: PageStats,
    errors: Vec<String>,
    /// The source is resident: nothing held, every page resident.
    through: bool,
}

impl PageCache {
    /// Open a cache over `src`: start the loaders and load the pinned levels (the only
    /// blocking reads). A pinned tile that fails to load is an error: there would be
    /// nothing to fall back to.
    pub fn new(src: Arc<dyn HeightSource>, opts: PageCacheOptions) -> Result<Self, StreamError> {
        if opts.loader_threads == 0 || opts.max_in_flight == 0 {
            return Err(StreamError::InvalidParameter(
                "a page cache needs at least one loader thread and one request in flight".into(),
            ));
        }
        let info = src.info().clone();
        let page_bytes = info.tile_samples() as u64 * 4;
        let queue = Arc::new((
            Mutex::new(Queue {
                keys: VecDeque::new(),
                shutdown: false,
            }),
            Condvar::new(),
        ));
        let (tx, done) = mpsc::channel::<Loaded>();
        let mut threads = Vec::new();
        let through = src.is_resident();
        for i in 0..if through { 0 } else { opts.loader_threads } {
            let (q, s, tx) = (queue.clone(), src.clone(), tx.clone());
            let n = info.tile_samples();
            let h = std::thread::Builder::new()
                .name(format!("terrane-pages-{i}"))
                .spawn(move || loop {
                    let key = {
                        let (m, cv) = &*q;
                        let mut g = lock(m);
                        loop {
                            if g.shutdown {
                                return;
                            }
                            if let Some(k) = g.keys.pop_front() {
                                break k;
                            }
                            g = cv.wait(g).unwrap_or_else(PoisonError::into_inner);
                        }
                    };
                    // A source that panics on one tile fails that tile, not the loader
                    // (nor the cache): it is logged and drawn from its ancestor.
                    let r = read_caught(&*s, key, n);
                    if tx.send((key, r)).is_err() {
                        return;
                    }
                })
                .map_err(|e| StreamError::InvalidParameter(format!("loader thread: {e}")))?;
            threads.push(h);
        }
        let mut c = Self {
            src,
            opts,
            page_bytes,
            pages: FastMap::default(),
            in_flight: FastSet::default(),
            stale: FastSet::default(),
            failed: FastMap::default(),
            frame: 0,
            queue,
            done,
            lru: BTreeSet::new(),
            threads,
            stats: PageStats::default(),
            errors: Vec::new(),
            through,
        };
        for (k, l) in info.levels.iter().enumerate() {
            if through {
                break;
            }
            if l.tiles_x as u64 * l.tiles_z as u64 > opts.pinned_tiles_per_level as u64 {
                continue;
            }
            for key in info.level_keys(k as u32) {
                let buf = read_caught(&*c.src, key, info.tile_samples())?;
                c.pages.insert(
                    key,
                    Page {
                        data: buf.into(),
                        last_used: 0,
                        pinned: true,
                    },
                );
                c.stats.loaded += 1;
                c.stats.loaded_bytes += page_bytes;
                c.stats.pinned += 1;
            }
        }
        Ok(c)
    }

    /// The source.
    pub fn source(&self) -> &Arc<dyn HeightSource> {
        &self.src
    }

    /// The options.
    pub fn options(&self) -> &PageCacheOptions {
        &self.opts
    }

    /// Bytes of one page.
    pub fn page_bytes(&self) -> u64 {
        self.page_bytes
    }

    /// The current frame number (starts at 0, +1 per [`PageCache::begin_frame`]).
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// Start a frame: requests that no loader has started are withdrawn (the frame
    /// re-requests what it still wants, in its own order).
    pub fn begin_frame(&mut self) {
        self.frame += 1;
        let (m, _) = &*self.queue;
        let mut g = lock(m);
        for k in g.keys.drain(..) {
            // Never read: neither in flight nor stale any more.
            self.in_flight.remove(&k);
            self.stale.remove(&k);
        }
    }

    /// Take in at most `max` finished loads; returns how many became resident.
    pub fn poll(&mut self, max: usize) -> usize {
        let mut n = 0;
        while n < max {
            let Ok((key, r)) = self.done.try_recv() else {
                break;
            };
            n += self.take_in(key, r) as usize;
        }
        n
    }

    /// A finished load: resident (true) or dropped, or a failure logged once.
    fn take_in(&mut self, key: TileKey, r: Result<Vec<f32>, StreamError>) -> bool {
        self.in_flight.remove(&key);
        if self.stale.remove(&key) {
            return false;
        }
        match r {
            Ok(data) => self.insert(key, data),
            Err(e) => {
                self.stats.failed += 1;
                self.errors.push(e.to_string());
                self.failed.insert(key, e.to_string());
                false
            }
        }
    }

    /// Insert a loaded page, evicting least-recently-used pages not used this frame.
    fn insert(&mut self, key: TileKey, data: Vec<f32>) -> bool {
        if self.pages.contains_key(&key) {
            return false;
        }
        while self.resident_bytes() + self.page_bytes > self.opts.budget_bytes {
            // The least recently used unpinned page, if it was not used this frame.
            let victim = self
                .lru
                .first()
                .filter(|(used, _)| *used < self.frame)
                .map(|&(_, k)| k);
            match victim {
                Some(v) => {
                    self.remove_page(v);
                    self.stats.evicted += 1;
                }
                None => {
                    self.stats.rejected += 1;
                    return false;
                }
            }
        }
        self.stats.loaded += 1;
        self.stats.loaded_bytes += self.page_bytes;
        self.pages.insert(
            key,
            Page {
                data: data.into(),
                last_used: self.frame,
                pinned: false,
            },
        );
        self.lru.insert((self.frame, key));
        true
    }

    /// Drop a resident page (and its place in the eviction order).
    fn remove_page(&mut self, key: TileKey) {
        if let Some(p) = self.pages.remove(&key) {
            if !p.pinned {
                self.lru.remove(&(p.last_used, key));
            }
        }
    }

    /// Whether the source is resident (nothing held; every page resident).
    pub fn passes_through(&self) -> bool {
        self.through
    }

    /// Mark a resident page used this frame; false when it is not resident.
    fn mark_used(&mut self, key: TileKey) -> bool {
        if self.through {
            return self.src.info().check(key).is_ok();
        }
        let f = self.frame;
        match self.pages.get_mut(&key) {
            Some(p) => {
                if !p.pinned && p.last_used != f {
                    self.lru.remove(&(p.last_used, key));
                    self.lru.insert((f, key));
                }
                p.last_used = f;
                true
            }
            None => false,
        }
    }

    fn resident_bytes(&self) -> u64 {
        self.pages.len() as u64 * self.page_bytes
    }

    /// Whether `key` is resident; marks it used this frame (so it is not evicted).
    pub fn touch(&mut self, key: TileKey) -> bool {
        self.mark_used(key)
    }

    /// The source's samples of `key` changed (an edit): a resident page is read again
    /// from the source now (an edit layer in memory: no disk), a load in flight is
    /// dropped when it arrives (it may have read the old samples; the next frame asks
    /// again).
    pub fn refresh(&mut self, key: TileKey) {
        if self.through {
            return;
        }
        if self.in_flight.contains(&key) {
            self.stale.insert(key);
        }
        if self.pages.contains_key(&key) {
            // The source's shared samples when it has them (an edit layer's tile: no
            // copy), else a read.
            let fresh = match self.src.shared_tile(key) {
                Some(t) => Ok(t),
                None => {
                    let mut buf = vec![0f32; self.src.info().tile_samples()];
                    self.src.read_tile(key, &mut buf).map(|_| buf.into())
                }
            };
            match fresh {
                Ok(data) => {
                    if let Some(p) = self.pages.get_mut(&key) {
                        p.data = data;
                    }
                }
                Err(e) => {
                    if !self.pages.get(&key).is_some_and(|p| p.pinned) {
                        self.remove_page(key);
                    }
                    self.errors.push(e.to_string());
                }
            }
        }
    }

    /// Whether `key` is resident, without marking it used.
    pub fn is_resident(&self, key: TileKey) -> bool {
        if self.through {
            return self.src.info().check(key).is_ok();
        }
        self.pages.contains_key(&key)
    }

    /// The samples of a resident page (marks it used this frame).
    pub fn get(&mut self, key: TileKey) -> Option<Arc<[f32]>> {
        if self.through {
            return match read_caught(&*self.src, key, self.src.info().tile_samples()) {
                Ok(v) => Some(v.into()),
                Err(e) => {
                    self.errors.push(e.to_string());
                    None
                }
            };
        }
        if !self.mark_used(key) {
            return None;
        }
        self.pages.get(&key).map(|p| p.data.clone())
    }

    /// Whether `key` failed to load (it is never retried; draw it from a coarser level).
    pub fn has_failed(&self, key: TileKey) -> bool {
        self.failed.contains_key(&key)
    }

    /// Ask for `key` to be loaded (nothing if resident, in flight, failed, or the
    /// in-flight limit is reached). Returns whether a request was queued.
    pub fn request(&mut self, key: TileKey) -> bool {
        if self.through
            || self.pages.contains_key(&key)
            || self.in_flight.contains(&key)
            || self.failed.contains_key(&key)
            || self.in_flight.len() >= self.opts.max_in_flight
            || self.src.info().check(key).is_err()
        {
            return false;
        }
        self.in_flight.insert(key);
        let (m, cv) = &*self.queue;
        lock(m).keys.push_back(key);
        cv.notify_one();
        true
    }

    /// Block until every queued request has been read and taken in (tests, benchmarks'
    /// warm-up). Not for a frame loop.
    pub fn wait_idle(&mut self) {
        while !self.in_flight.is_empty() {
            match self.done.recv() {
                Ok((key, r)) => {
                    self.take_in(key, r);
                }
                Err(_) => break,
            }
        }
    }

    /// Counters now.
    pub fn stats(&self) -> PageStats {
        if self.through {
            return PageStats {
                resident: self.src.info().all_keys().count() as u64,
                ..self.stats
            };
        }
        PageStats {
            resident: self.pages.len() as u64,
            resident_bytes: self.resident_bytes(),
            in_flight: self.in_flight.len() as u64,
            ..self.stats
        }
    }

    /// Load errors not yet taken (each tile's error once), oldest first.
    pub fn take_errors(&mut self) -> Vec<String> {
        std::mem::take(&mut self.errors)
    }
}

/// Read one tile into a new buffer of `n` samples; a panic in the source becomes an
/// error for that tile.
fn read_caught(src: &dyn HeightSource, key: TileKey, n: usize) -> Result<Vec<f32>, StreamError> {
    let read = std::panic::catch_unwind(AssertUnwindSafe(|| {
        let mut buf = vec![0f32; n];
        src.read_tile(key, &mut buf).map(|_| buf)
    }));
    read.unwrap_or_else(|p| {
        let what = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        Err(StreamError::Tile {
            path: "<source>".into(),
            level: key.level,
            tx: key.tx,
            tz: key.tz,
            message: format!("the source panicked reading it: {what}"),
        })
    })
}

/// The loaders' queue, even after a thread panicked holding it (the queue is a list
/// of keys and a flag: never left half-changed).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Drop for PageCache {
    fn drop(&mut self) {
        {
            let (m, cv) = &*self.queue;
            let mut g = lock(m);
            g.shutdown = true;
            g.keys.clear();
            cv.notify_all();
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
