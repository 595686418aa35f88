//! The quadtree of a streamed terrain cached beside its source file: a small binary
//! file (`<source>.terrane-tree`) with a version, the source's identity (size,
//! modification time, raster size) and the tree's arrays, checked by a checksum.
//! Opening a terrain loads it when it matches and rebuilds it (one streaming pass, see
//! [`QuadTree::build_from_source`]) when it is missing, stale or damaged.
//!
//! Layout (little-endian): `TRNQTREE`, version (u32), the [`SidecarKey`] fields, leaf
//! size (u32), spacing (f32 bits), then the per-level extents, `[min, max]` per node,
//! error per node of levels ≥ 1, the error cell (u16) of each, and an FNV-1a 64 checksum
//! of everything before it.

use super::quadtree::QuadTree;
use super::quadtree_source::{SourceBuildOptions, SourceBuildStats, SourceTreeError};
use crate::heightfield::write_atomic;
use crate::stream::{fnv1a, with_suffix, HeightSource, StreamError, SIDECAR_SUFFIX};
use std::path::{Path, PathBuf};
use std::time::UNIX_EPOCH;

const MAGIC: &[u8; 8] = b"TRNQTREE";
/// Bumped whenever the layout or the tree's definition changes.
const VERSION: u32 = 1;

/// What a sidecar was built from; a sidecar whose key differs is stale.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SidecarKey {
    /// Source file size, bytes.
    pub file_bytes: u64,
    /// Source modification time, nanoseconds since the Unix epoch (0 if unknown).
    pub mtime_ns: u64,
    /// Full-resolution samples along X.
    pub width: u32,
    /// Full-resolution samples along Z.
    pub depth: u32,
}

impl SidecarKey {
    /// The key of `path` holding a `width × depth` raster.
    pub fn of_file(path: &Path, width: u32, depth: u32) -> Result<Self, StreamError> {
        let meta = std::fs::metadata(path).map_err(|source| StreamError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mtime_ns = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_nanos() as u64);
        Ok(Self {
            file_bytes: meta.len(),
            mtime_ns,
            width,
            depth,
        })
    }
}

/// The sidecar path of a source file: `<file name>.terrane-tree` beside it.
pub fn sidecar_path(source: &Path) -> PathBuf {
    with_suffix(source, SIDECAR_SUFFIX)
}

impl QuadTree {
    /// The tree as sidecar bytes for a source with `key`.
    pub fn to_sidecar(&self, key: &SidecarKey) -> Vec<u8> {
        let mut b = Vec::with_capacity(64 + self.memory_bytes() + self.levels() as usize * 4);
        b.extend(MAGIC);
        b.extend(VERSION.to_le_bytes());
        b.extend(key.file_bytes.to_le_bytes());
        b.extend(key.mtime_ns.to_le_bytes());
        b.extend(key.width.to_le_bytes());
        b.extend(key.depth.to_le_bytes());
        b.extend(self.leaf_size().to_le_bytes());
        b.extend(self.spacing().to_bits().to_le_bytes());
        for e in &self.level_max_extent {
            b.extend(e.to_bits().to_le_bytes());
        }
        for [lo, hi] in &self.minmax {
            b.extend(lo.to_bits().to_le_bytes());
            b.extend(hi.to_bits().to_le_bytes());
        }
        for e in &self.error {
            b.extend(e.to_bits().to_le_bytes());
        }
        for c in &self.error_cell {
            b.extend(c.to_le_bytes());
        }
        let sum = fnv1a(&b);
        b.extend(sum.to_le_bytes());
        b
    }

    /// Read a sidecar written for `key` with leaves of `leaf_size` cells. Any mismatch
    /// (another source, version, leaf size, spacing, length or checksum) is an error
    /// saying which; nothing is allocated from the file's own counts.
    pub fn from_sidecar(
        bytes: &[u8],
        key: &SidecarKey,
        leaf_size: u32,
        spacing: f32,
    ) -> Result<Self, String> {
        let head = 8 + 4 + 8 + 8 + 4 + 4 + 4 + 4;
        if bytes.len() < head + 8 || &bytes[..8] != MAGIC {
            return Err("not a Terrane quadtree sidecar".into());
        }
        let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap());
        let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap());
        let version = u32_at(8);
        if version != VERSION {
            return Err(format!("sidecar version {version}, expected {VERSION}"));
        }
        let got = SidecarKey {
            file_bytes: u64_at(12),
            mtime_ns: u64_at(20),
            width: u32_at(28),
            depth: u32_at(32),
        };
        if got != *key {
            return Err(format!(
                "built for another source ({} bytes, mtime {} ns, {}×{}; the source now is {} bytes, mtime {} ns, {}×{})",
                got.file_bytes, got.mtime_ns, got.width, got.depth,
                key.file_bytes, key.mtime_ns, key.width, key.depth
            ));
        }
        if u32_at(36) != leaf_size || u32_at(40) != spacing.to_bits() {
            return Err(format!(
                "built with leaf size {} and spacing {} m, not {leaf_size} and {spacing} m",
                u32_at(36),
                f32::from_bits(u32_at(40))
            ));
        }
        let body = &bytes[..bytes.len() - 8];
        if fnv1a(body) != u64_at(bytes.len() - 8) {
            return Err("checksum mismatch (damaged file)".into());
        }
        let mut t = QuadTree::layout((key.width - 1, key.depth - 1), spacing, leaf_size)
            .map_err(|e| e.to_string())?;
        let need = head
            + t.level_max_extent.len() * 4
            + t.minmax.len() * 8
            + t.error.len() * 4
            + t.error_cell.len() * 2
            + 8;
        if bytes.len() != need {
            return Err(format!(
                "{} bytes, the tree needs {need} (damaged file)",
                bytes.len()
            ));
        }
        let f = |i: usize| f32::from_bits(u32_at(i));
        let mut at = head;
        for e in t.level_max_extent.iter_mut() {
            *e = f(at);
            at += 4;
        }
        for m in t.minmax.iter_mut() {
            *m = [f(at), f(at + 4)];
            at += 8;
        }
        for e in t.error.iter_mut() {
            *e = f(at);
            at += 4;
        }
        for c in t.error_cell.iter_mut() {
            *c = u16::from_le_bytes([bytes[at], bytes[at + 1]]);
            at += 2;
        }
        Ok(t)
    }
}

/// How [`open_tree`] got its tree.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct TreeOpenReport {
    /// The sidecar path.
    pub sidecar: PathBuf,
    /// The tree came from the sidecar (no pass over the raster).
    pub from_sidecar: bool,
    /// The build's statistics when it was (re)built.
    pub build: Option<SourceBuildStats>,
    /// Why an existing sidecar was not used, or why a new one could not be written.
    pub warnings: Vec<String>,
    /// Time to load or build, milliseconds.
    pub ms: f64,
}

/// The quadtree of `src` (read from the file `source_path`): from its sidecar when that
/// matches the file, else built in one streaming pass and saved as the sidecar
/// (atomically; a sidecar that cannot be written, e.g. in a read-only folder, is a
/// warning, not an error).
pub fn open_tree(
    source_path: &Path,
    src: &dyn HeightSource,
    leaf_size: u32,
    opts: &SourceBuildOptions,
) -> Result<(QuadTree, TreeOpenReport), SourceTreeError> {
    let start = std::time::Instant::now();
    let info = src.info();
    let key = SidecarKey::of_file(source_path, info.width, info.depth)?;
    let path = sidecar_path(source_path);
    let mut rep = TreeOpenReport {
        sidecar: path.clone(),
        ..Default::default()
    };
    match std::fs::read(&path) {
        Ok(bytes) => match QuadTree::from_sidecar(&bytes, &key, leaf_size, info.spacing) {
            Ok(t) => {
                rep.from_sidecar = true;
                rep.ms = start.elapsed().as_secs_f64() * 1e3;
                return Ok((t, rep));
            }
            Err(why) => rep
                .warnings
                .push(format!("{}: {why}; rebuilt", path.display())),
        },
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => rep
            .warnings
            .push(format!("{}: {e}; rebuilt", path.display())),
    }
    let (t, stats) = QuadTree::build_from_source(src, leaf_size, opts)?;
    rep.build = Some(stats);
    if let Err(e) = write_atomic(&path, &t.to_sidecar(&key)) {
        rep.warnings
            .push(format!("the sidecar could not be saved: {e}"));
    }
    rep.ms = start.elapsed().as_secs_f64() * 1e3;
    Ok((t, rep))
}
