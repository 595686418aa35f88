//! In-place tile writes that survive a crash at any moment: a redo journal beside the
//! file (`<file>.terrane-journal`) holds every write (offset and bytes) with a
//! checksum; it is written and synced first, then the writes go to the file, which is
//! synced, then the caller's commit step runs (the quadtree sidecar), then the journal
//! is removed. A journal found when the file is opened ([`recover`], which
//! [`super::TiffSource::open`] calls) is replayed when it is whole (the file then holds
//! the new samples) and discarded when it is not (the file was never touched): the file
//! holds the old terrain or the new one, never a mix. A replay also removes the file's
//! quadtree sidecar, which may describe either, so it is rebuilt.
//!
//! Layout (little-endian): `TRNJRNL1`, the file's length (u64), the number of writes
//! (u64), each write's offset (u64), length (u64) and bytes, then an FNV-1a 64 checksum
//! of everything before it.

use super::tiff_ifd::read_exact_at;
use super::StreamError;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"TRNJRNL1";

/// The suffix of a file's quadtree sidecar (`<file>.terrane-tree`), which a replay
/// removes.
pub const SIDECAR_SUFFIX: &str = ".terrane-tree";

/// The journal of `path`: `<file name>.terrane-journal` beside it.
pub fn journal_path(path: &Path) -> PathBuf {
    with_suffix(path, ".terrane-journal")
}

pub(crate) fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(suffix);
    path.with_file_name(name)
}

/// One write: `bytes` at `offset` of the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TileWrite {
    /// Byte offset in the file.
    pub offset: u64,
    /// What goes there.
    pub bytes: Vec<u8>,
}

/// Where a simulated crash stops [`write_in_place`] (tests): after `0` steps the
/// journal is half written; each later step is one more write (the step it stops in
/// is done halfway, as a torn write).
#[doc(hidden)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CrashAt(pub usize);

/// FNV-1a 64 of `bytes`: the checksum of journals and quadtree sidecars.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> StreamError + '_ {
    move |source| StreamError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn encode(file_len: u64, writes: &[TileWrite]) -> Vec<u8> {
    let total: usize = writes.iter().map(|w| w.bytes.len() + 16).sum();
    let mut b = Vec::with_capacity(32 + total);
    b.extend(MAGIC);
    b.extend(file_len.to_le_bytes());
    b.extend((writes.len() as u64).to_le_bytes());
    for w in writes {
        b.extend(w.offset.to_le_bytes());
        b.extend((w.bytes.len() as u64).to_le_bytes());
        b.extend(&w.bytes);
    }
    let sum = fnv1a(&b);
    b.extend(sum.to_le_bytes());
    b
}

/// The writes of a whole journal for a file of `file_len` bytes; `None` when the
/// journal is torn, damaged or for another file (every count checked against the
/// journal's length before anything is allocated).
fn decode(b: &[u8], file_len: u64) -> Option<Vec<TileWrite>> {
    if b.len() < 32 || &b[..8] != MAGIC {
        return None;
    }
    let (body, sum) = b.split_at(b.len() - 8);
    if fnv1a(body) != u64::from_le_bytes(sum.try_into().ok()?) {
        return None;
    }
    let u64_at = |i: usize| -> Option<u64> {
        Some(u64::from_le_bytes(body.get(i..i + 8)?.try_into().ok()?))
    };
    if u64_at(8)? != file_len {
        return None;
    }
    let n = u64_at(16)?;
    let mut at = 24usize;
    let mut out = Vec::new();
    for _ in 0..n {
        let offset = u64_at(at)?;
        let len = usize::try_from(u64_at(at + 8)?).ok()?;
        let bytes = body
            .get(at + 16..at.checked_add(16)?.checked_add(len)?)?
            .to_vec();
        if offset.checked_add(len as u64)? > file_len {
            return None;
        }
        out.push(TileWrite { offset, bytes });
        at += 16 + len;
    }
    (at == body.len()).then_some(out)
}

fn sync_dir(path: &Path) {
    // Make the journal's creation and removal durable (best effort: not every
    // platform opens directories).
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
}

fn write_at(file: &File, bytes: &[u8], offset: u64) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::write_all_at(file, bytes, offset)
    }
    #[cfg(windows)]
    {
        let mut done = 0;
        while done < bytes.len() {
            done += std::os::windows::fs::FileExt::seek_write(
                file,
                &bytes[done..],
                offset + done as u64,
            )?;
        }
        Ok(())
    }
}

/// Apply `writes` to `path` in place through the journal (see the module docs);
/// `commit` runs after the file is synced and before the journal is removed. Every
/// write must lie inside the file. `crash` stops it early, as a crash would (tests).
pub fn write_in_place(
    path: &Path,
    writes: &[TileWrite],
    commit: impl FnOnce() -> Result<(), StreamError>,
    crash: Option<CrashAt>,
) -> Result<(), StreamError> {
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .map_err(io(path))?;
    let len = file.metadata().map_err(io(path))?.len();
    if let Some(w) = writes.iter().find(|w| {
        w.offset
            .checked_add(w.bytes.len() as u64)
            .is_none_or(|e| e > len)
    }) {
        return Err(StreamError::InvalidParameter(format!(
            "{}: an in-place write of {} bytes at {} past the end ({len} bytes)",
            path.display(),
            w.bytes.len(),
            w.offset
        )));
    }
    let crashed = || StreamError::InvalidRequest("simulated crash".into());
    let stop = |step: usize| crash.is_some_and(|c| c.0 == step);
    let jpath = journal_path(path);
    let journal = encode(len, writes);
    {
        let mut j = File::create(&jpath).map_err(io(&jpath))?;
        if stop(0) {
            j.write_all(&journal[..journal.len() / 2])
                .map_err(io(&jpath))?;
            return Err(crashed());
        }
        j.write_all(&journal).map_err(io(&jpath))?;
        j.sync_all().map_err(io(&jpath))?;
    }
    sync_dir(&jpath);
    for (i, w) in writes.iter().enumerate() {
        if stop(1 + i) {
            write_at(&file, &w.bytes[..w.bytes.len() / 2], w.offset).map_err(io(path))?;
            return Err(crashed());
        }
        write_at(&file, &w.bytes, w.offset).map_err(io(path))?;
    }
    file.sync_all().map_err(io(path))?;
    if stop(1 + writes.len()) {
        return Err(crashed());
    }
    commit()?;
    if stop(2 + writes.len()) {
        return Err(crashed());
    }
    std::fs::remove_file(&jpath).map_err(io(&jpath))?;
    sync_dir(&jpath);
    Ok(())
}

/// Finish or discard an interrupted [`write_in_place`] on `path`: a whole journal is
/// replayed (and the sidecar removed), a torn one deleted. Returns the writes replayed
/// (`None`: no journal, or a torn one).
pub fn recover(path: &Path) -> Result<Option<usize>, StreamError> {
    let jpath = journal_path(path);
    let Ok(bytes) = std::fs::read(&jpath) else {
        return Ok(None);
    };
    let len = std::fs::metadata(path).map_err(io(path))?.len();
    let Some(writes) = decode(&bytes, len) else {
        std::fs::remove_file(&jpath).map_err(io(&jpath))?;
        sync_dir(&jpath);
        return Ok(None);
    };
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .map_err(|source| StreamError::Format {
            path: path.to_path_buf(),
            message: format!(
                "an interrupted save left {} to finish, but the file cannot be written: {source}",
                jpath.display()
            ),
        })?;
    for w in &writes {
        // Skip what already holds the new bytes (most of a replay after a late crash).
        let mut now = vec![0u8; w.bytes.len()];
        if read_exact_at(&file, &mut now, w.offset).is_err() || now != w.bytes {
            write_at(&file, &w.bytes, w.offset).map_err(io(path))?;
        }
    }
    file.sync_all().map_err(io(path))?;
    let sidecar = with_suffix(path, SIDECAR_SUFFIX);
    if sidecar.exists() {
        std::fs::remove_file(&sidecar).map_err(io(&sidecar))?;
    }
    std::fs::remove_file(&jpath).map_err(io(&jpath))?;
    sync_dir(&jpath);
    Ok(Some(writes.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn journals_decode_whole_and_refuse_torn_ones() {
        let w = vec![
            TileWrite {
                offset: 8,
                bytes: vec![1, 2, 3],
            },
            TileWrite {
                offset: 40,
                bytes: vec![9; 17],
            },
        ];
        let j = encode(100, &w);
        assert_eq!(decode(&j, 100), Some(w));
        assert_eq!(decode(&j, 99), None, "another file");
        for cut in 0..j.len() {
            assert_eq!(decode(&j[..cut], 100), None, "torn at {cut}");
        }
        let mut bad = j.clone();
        bad[30] ^= 4;
        assert_eq!(decode(&bad, 100), None);
    }
}
