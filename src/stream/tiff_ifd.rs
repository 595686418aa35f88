//! Minimal TIFF / BigTIFF structure: the header, the chain of IFDs and their entries,
//! read with positioned reads (no shared cursor, so tiles can be read from several
//! threads at once), and the entry encoding the writer uses.
//!
//! Every count and offset read from the file is checked against the file's length
//! before anything is allocated for it.

use super::StreamError;
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

/// Read exactly `buf.len()` bytes at `offset` without moving a shared cursor.
pub(crate) fn read_exact_at(file: &File, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
    }
    #[cfg(windows)]
    {
        let mut done = 0;
        while done < buf.len() {
            let n = std::os::windows::fs::FileExt::seek_read(
                file,
                &mut buf[done..],
                offset + done as u64,
            )?;
            if n == 0 {
                return Err(std::io::ErrorKind::UnexpectedEof.into());
            }
            done += n;
        }
        Ok(())
    }
}

/// TIFF field types by code: bytes per value.
pub(crate) fn type_size(typ: u16) -> Option<u64> {
    Some(match typ {
        1 | 2 | 6 | 7 => 1,
        3 | 8 => 2,
        4 | 9 | 11 | 13 => 4,
        5 | 10 | 12 | 16..=18 => 8,
        _ => return None,
    })
}

/// One IFD entry as stored: its type, count and the raw inline value / offset field.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Entry {
    typ: u16,
    count: u64,
    /// The value field's bytes (4 used in classic TIFF, 8 in BigTIFF).
    field: [u8; 8],
}

/// Where a TIFF's bytes are: a file read with positioned reads, or bytes in memory.
pub(crate) enum Backing {
    File(File),
    Bytes(std::sync::Arc<[u8]>),
}

/// An open TIFF: the file, its byte order and flavour, and its IFDs in chain order.
pub(crate) struct TiffFile {
    pub file: Backing,
    pub path: PathBuf,
    pub len: u64,
    pub little: bool,
    pub big: bool,
    pub ifds: Vec<BTreeMap<u16, Entry>>,
}

/// Most IFDs followed in one file (GDAL writes one per overview and mask).
const MAX_IFDS: usize = 256;
/// Most entries in one IFD (real files have 10–30).
const MAX_ENTRIES: u64 = 4096;

impl TiffFile {
    fn fmt(&self, m: impl Into<String>) -> StreamError {
        StreamError::Format {
            path: self.path.clone(),
            message: m.into(),
        }
    }

    fn u16(&self, b: &[u8]) -> u16 {
        let a = [b[0], b[1]];
        if self.little {
            u16::from_le_bytes(a)
        } else {
            u16::from_be_bytes(a)
        }
    }

    fn u32(&self, b: &[u8]) -> u32 {
        let a = [b[0], b[1], b[2], b[3]];
        if self.little {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        }
    }

    fn u64(&self, b: &[u8]) -> u64 {
        let a: [u8; 8] = b[..8].try_into().unwrap();
        if self.little {
            u64::from_le_bytes(a)
        } else {
            u64::from_be_bytes(a)
        }
    }

    /// Read `n` bytes at `off`, checked against the file's length first.
    pub fn bytes_at(&self, off: u64, n: u64) -> Result<Vec<u8>, StreamError> {
        if off.checked_add(n).is_none_or(|e| e > self.len) {
            return Err(self.fmt(format!(
                "{n} bytes at offset {off} run past the end of the file ({} bytes): truncated or corrupt",
                self.len
            )));
        }
        match &self.file {
            Backing::File(f) => {
                let mut buf = vec![0u8; n as usize];
                read_exact_at(f, &mut buf, off).map_err(|source| StreamError::Io {
                    path: self.path.clone(),
                    source,
                })?;
                Ok(buf)
            }
            Backing::Bytes(b) => Ok(b[off as usize..(off + n) as usize].to_vec()),
        }
    }

    /// Open `path` and read its header and IFD chain.
    pub fn open(path: &Path) -> Result<Self, StreamError> {
        let io = |source| StreamError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        Self::parse(Backing::File(file), len, path)
    }

    /// Read the header and IFD chain of a TIFF held in memory; `name` names it in
    /// errors.
    pub fn from_bytes(bytes: &[u8], name: &Path) -> Result<Self, StreamError> {
        let len = bytes.len() as u64;
        Self::parse(Backing::Bytes(bytes.into()), len, name)
    }

    fn parse(file: Backing, len: u64, path: &Path) -> Result<Self, StreamError> {
        let mut t = TiffFile {
            file,
            path: path.to_path_buf(),
            len,
            little: true,
            big: false,
            ifds: Vec::new(),
        };
        if len < 8 {
            return Err(t.fmt(format!("{len} bytes: too short for a TIFF header")));
        }
        let head = t.bytes_at(0, 8)?;
        t.little = match &head[..2] {
            b"II" => true,
            b"MM" => false,
            _ => return Err(t.fmt("not a TIFF file (no II/MM byte-order mark)")),
        };
        let first = match t.u16(&head[2..4]) {
            42 => t.u32(&head[4..8]) as u64,
            43 => {
                t.big = true;
                let h = t.bytes_at(0, 16)?;
                if t.u16(&h[4..6]) != 8 {
                    return Err(t.fmt("BigTIFF with an offset size other than 8"));
                }
                t.u64(&h[8..16])
            }
            v => return Err(t.fmt(format!("TIFF version {v} (expected 42 or 43)"))),
        };
        let mut next = first;
        let mut seen = std::collections::BTreeSet::new();
        while next != 0 {
            if !seen.insert(next) {
                return Err(t.fmt(format!("the IFD chain loops back to offset {next}")));
            }
            if t.ifds.len() == MAX_IFDS {
                return Err(t.fmt(format!("more than {MAX_IFDS} IFDs")));
            }
            let (ifd, after) = t.read_ifd(next)?;
            t.ifds.push(ifd);
            next = after;
        }
        if t.ifds.is_empty() {
            return Err(t.fmt("no image (the first IFD offset is 0)"));
        }
        Ok(t)
    }

    fn read_ifd(&self, off: u64) -> Result<(BTreeMap<u16, Entry>, u64), StreamError> {
        let (count_len, entry_len, next_len) = if self.big { (8, 20, 8) } else { (2, 12, 4) };
        let c = self.bytes_at(off, count_len)?;
        let n = if self.big {
            self.u64(&c)
        } else {
            self.u16(&c) as u64
        };
        if n > MAX_ENTRIES {
            return Err(self.fmt(format!("an IFD at {off} with {n} entries (corrupt)")));
        }
        let body = self.bytes_at(off + count_len, n * entry_len + next_len)?;
        let mut out = BTreeMap::new();
        for e in body[..(n * entry_len) as usize].chunks_exact(entry_len as usize) {
            let tag = self.u16(&e[0..2]);
            let typ = self.u16(&e[2..4]);
            let (count, field) = if self.big {
                (self.u64(&e[4..12]), e[12..20].try_into().unwrap())
            } else {
                let mut f = [0u8; 8];
                f[..4].copy_from_slice(&e[8..12]);
                (self.u32(&e[4..8]) as u64, f)
            };
            out.insert(tag, Entry { typ, count, field });
        }
        let nb = &body[(n * entry_len) as usize..];
        let next = if self.big {
            self.u64(nb)
        } else {
            self.u32(nb) as u64
        };
        Ok((out, next))
    }

    /// The raw bytes of an entry's values (inline or at its offset).
    fn values(&self, e: &Entry, tag: u16) -> Result<Vec<u8>, StreamError> {
        let size = type_size(e.typ)
            .ok_or_else(|| self.fmt(format!("tag {tag} has an unknown type {}", e.typ)))?;
        let total = e
            .count
            .checked_mul(size)
            .filter(|&t| t <= self.len)
            .ok_or_else(|| {
                self.fmt(format!(
                    "tag {tag} claims {} values, more than the file holds",
                    e.count
                ))
            })?;
        let inline = if self.big { 8 } else { 4 };
        if total <= inline {
            Ok(e.field[..total as usize].to_vec())
        } else {
            let off = if self.big {
                self.u64(&e.field)
            } else {
                self.u32(&e.field) as u64
            };
            self.bytes_at(off, total)
        }
    }

    /// An integer tag's values (BYTE, SHORT, LONG, LONG8 and their signed kinds).
    pub fn ints(&self, ifd: usize, tag: u16) -> Result<Option<Vec<u64>>, StreamError> {
        let Some(e) = self.ifds[ifd].get(&tag) else {
            return Ok(None);
        };
        let raw = self.values(e, tag)?;
        let v = match e.typ {
            1 | 6 | 7 => raw.iter().map(|&b| b as u64).collect(),
            3 | 8 => raw.chunks_exact(2).map(|b| self.u16(b) as u64).collect(),
            4 | 9 | 13 => raw.chunks_exact(4).map(|b| self.u32(b) as u64).collect(),
            16..=18 => raw.chunks_exact(8).map(|b| self.u64(b)).collect(),
            t => return Err(self.fmt(format!("tag {tag}: type {t} where integers belong"))),
        };
        Ok(Some(v))
    }

    /// The first value of an integer tag.
    pub fn int(&self, ifd: usize, tag: u16) -> Result<Option<u64>, StreamError> {
        Ok(self.ints(ifd, tag)?.and_then(|v| v.first().copied()))
    }

    /// A DOUBLE (or FLOAT) tag's values.
    pub fn doubles(&self, ifd: usize, tag: u16) -> Result<Option<Vec<f64>>, StreamError> {
        let Some(e) = self.ifds[ifd].get(&tag) else {
            return Ok(None);
        };
        let raw = self.values(e, tag)?;
        let v = match e.typ {
            12 => raw
                .chunks_exact(8)
                .map(|b| f64::from_bits(self.u64(b)))
                .collect(),
            11 => raw
                .chunks_exact(4)
                .map(|b| f32::from_bits(self.u32(b)) as f64)
                .collect(),
            t => return Err(self.fmt(format!("tag {tag}: type {t} where doubles belong"))),
        };
        Ok(Some(v))
    }

    /// An ASCII tag, without its trailing NULs.
    pub fn ascii(&self, ifd: usize, tag: u16) -> Result<Option<String>, StreamError> {
        let Some(e) = self.ifds[ifd].get(&tag) else {
            return Ok(None);
        };
        let raw = self.values(e, tag)?;
        Ok(Some(
            String::from_utf8_lossy(&raw)
                .trim_end_matches('\0')
                .to_string(),
        ))
    }

    /// Whether IFD `ifd` has `tag`.
    pub fn has(&self, ifd: usize, tag: u16) -> bool {
        self.ifds[ifd].contains_key(&tag)
    }
}

/// A value for [`IfdWriter`]: what the writer stores.
#[derive(Clone, Debug)]
pub(crate) enum Value {
    Short(Vec<u16>),
    Long(Vec<u32>),
    Long8(Vec<u64>),
    Double(Vec<f64>),
    /// ASCII text, stored with its terminating NUL.
    Ascii(String),
}

impl Value {
    fn typ(&self) -> u16 {
        match self {
            Value::Short(_) => 3,
            Value::Long(_) => 4,
            Value::Long8(_) => 16,
            Value::Double(_) => 12,
            Value::Ascii(_) => 2,
        }
    }

    fn count(&self) -> u64 {
        match self {
            Value::Short(v) => v.len() as u64,
            Value::Long(v) => v.len() as u64,
            Value::Long8(v) => v.len() as u64,
            Value::Double(v) => v.len() as u64,
            Value::Ascii(t) => t.len() as u64 + 1,
        }
    }

    fn bytes(&self) -> Vec<u8> {
        match self {
            Value::Short(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Value::Long(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Value::Long8(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Value::Double(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Value::Ascii(t) => t.bytes().chain([0]).collect(),
        }
    }
}

/// Encode one little-endian IFD placed at `at`, with its out-of-line values right after
/// its entry table, and `next` as the following IFD's offset. Entries are sorted by tag.
pub(crate) fn encode_ifd(entries: &[(u16, Value)], at: u64, next: u64, big: bool) -> Vec<u8> {
    let mut entries = entries.to_vec();
    entries.sort_by_key(|e| e.0);
    let (count_len, entry_len, next_len, inline) = if big { (8, 20, 8, 8) } else { (2, 12, 4, 4) };
    let table = count_len + entries.len() as u64 * entry_len + next_len;
    let mut out = Vec::new();
    let mut extra = Vec::new();
    if big {
        out.extend((entries.len() as u64).to_le_bytes());
    } else {
        out.extend((entries.len() as u16).to_le_bytes());
    }
    for (tag, v) in &entries {
        out.extend(tag.to_le_bytes());
        out.extend(v.typ().to_le_bytes());
        if big {
            out.extend(v.count().to_le_bytes());
        } else {
            out.extend((v.count() as u32).to_le_bytes());
        }
        let mut b = v.bytes();
        if b.len() as u64 <= inline {
            b.resize(inline as usize, 0);
            out.extend(b);
        } else {
            let off = at + table + extra.len() as u64;
            if big {
                out.extend(off.to_le_bytes());
            } else {
                out.extend((off as u32).to_le_bytes());
            }
            extra.extend(b);
            // Keep every value word-aligned (TIFF 6.0) and 8-byte aligned for BigTIFF.
            while extra.len() % 8 != 0 {
                extra.push(0);
            }
        }
    }
    if big {
        out.extend(next.to_le_bytes());
    } else {
        out.extend((next as u32).to_le_bytes());
    }
    out.extend(extra);
    out
}
