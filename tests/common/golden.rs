//! The one golden-image helper: every image test compares through it.
//!
//! * `tests/golden/{name}.png` is the expected image. A missing golden **fails** (and
//!   writes `{name}-actual.png` to check in), unless `UPDATE_SNAPSHOTS=1`, which
//!   (re)writes every golden a run compares against.
//! * On a mismatch it writes `{name}-actual.png` and, when the sizes agree,
//!   `{name}-diff.png` (differing pixels bright) next to the golden, then fails with
//!   the measured difference. A passing comparison removes stale `-actual`/`-diff`
//!   files.

use std::path::PathBuf;

/// How close an image must be to its reference. Differences are per pixel: the
/// largest absolute difference over the R, G and B channels (0–255).
#[derive(Clone, Copy, Debug)]
pub enum Tolerance {
    /// Every byte equal (CPU rasterisers: tiny-skia and the tile renderer).
    Exact,
    /// Mean difference at most `mean` and 99th percentile (nearest rank) at most `p99`
    /// (GPU images: rasterisers differ in the last bit of coverage and rounding).
    MeanP99 {
        /// Largest mean difference.
        mean: f64,
        /// Largest 99th-percentile difference.
        p99: u8,
    },
    /// No pixel differs by more than `max`, and at most `fraction` of the pixels differ
    /// at all (a GPU pass against the CPU renderer of the same draw list).
    Worst {
        /// Largest difference of any pixel.
        max: u8,
        /// Largest fraction of differing pixels.
        fraction: f64,
    },
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn update() -> bool {
    std::env::var("UPDATE_SNAPSHOTS").as_deref() == Ok("1")
}

/// Straight (not premultiplied) RGBA8 of a tiny-skia pixmap, as its PNG stores it.
pub fn pixmap_rgba(pm: &tiny_skia::Pixmap) -> Vec<u8> {
    pm.pixels()
        .iter()
        .flat_map(|p| {
            let c = p.demultiply();
            [c.red(), c.green(), c.blue(), c.alpha()]
        })
        .collect()
}

fn save(path: &PathBuf, w: u32, h: u32, rgba: &[u8]) {
    image::RgbaImage::from_raw(w, h, rgba.to_vec())
        .expect("rgba length is w·h·4")
        .save(path)
        .unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

/// Compare `actual` (`w × h` RGBA8) with `expected` (same layout) under `tol`; on a
/// mismatch write `{name}-actual.png`, `{name}-diff.png` (and `{name}-expected.png`
/// when `write_expected`, for references that are not files) and fail.
pub fn compare_images(
    name: &str,
    w: u32,
    h: u32,
    actual: &[u8],
    expected: (u32, u32, &[u8]),
    tol: Tolerance,
    write_expected: bool,
) {
    let dir = golden_dir();
    let actual_path = dir.join(format!("{name}-actual.png"));
    let diff_path = dir.join(format!("{name}-diff.png"));
    assert_eq!(
        actual.len(),
        (w * h * 4) as usize,
        "{name}: actual is not {w}x{h} RGBA8"
    );
    let (ew, eh, exp) = expected;
    if (ew, eh) != (w, h) {
        save(&actual_path, w, h, actual);
        panic!(
            "{name}: image is {w}x{h}, the reference {ew}x{eh}; wrote {}",
            actual_path.display()
        );
    }
    let diffs: Vec<u8> = actual
        .chunks_exact(4)
        .zip(exp.chunks_exact(4))
        .map(|(a, e)| (0..3).map(|c| a[c].abs_diff(e[c])).max().unwrap())
        .collect();
    let bytes_equal = actual == exp;
    let differing = diffs.iter().filter(|&&d| d > 0).count();
    let worst = diffs.iter().copied().max().unwrap_or(0);
    let mean = diffs.iter().map(|&d| d as f64).sum::<f64>() / diffs.len().max(1) as f64;
    let as_f64: Vec<f64> = diffs.iter().map(|&d| d as f64).collect();
    let p99 = terrane::bench::percentile(&as_f64, 99.0) as u8;
    let (ok, what) = match tol {
        Tolerance::Exact => (
            bytes_equal,
            format!("{differing} pixels differ (worst by {worst}); exact match required"),
        ),
        Tolerance::MeanP99 { mean: m, p99: p } => (
            mean <= m && p99 <= p,
            format!("mean difference {mean:.3}, p99 {p99} (limits {m}, {p})"),
        ),
        Tolerance::Worst { max, fraction } => (
            worst <= max && differing as f64 <= fraction * diffs.len() as f64,
            format!(
                "{differing} pixels differ, worst by {worst} (limits {max}, {:.0} pixels)",
                fraction * diffs.len() as f64
            ),
        ),
    };
    if ok {
        let _ = std::fs::remove_file(&actual_path);
        let _ = std::fs::remove_file(&diff_path);
        return;
    }
    save(&actual_path, w, h, actual);
    let diff: Vec<u8> = diffs
        .iter()
        .flat_map(|&d| {
            if d == 0 {
                [0, 0, 0, 255]
            } else {
                [255, d.saturating_mul(4).max(64), 255, 255]
            }
        })
        .collect();
    save(&diff_path, w, h, &diff);
    if write_expected {
        save(&dir.join(format!("{name}-expected.png")), w, h, exp);
    }
    panic!(
        "{name}: {what}; wrote {} and {}",
        actual_path.display(),
        diff_path.display()
    );
}

/// Compare `rgba` (`w × h` straight RGBA8) with `tests/golden/{name}.png` under `tol`
/// (see the module docs for missing goldens and `UPDATE_SNAPSHOTS=1`).
pub fn check_golden(name: &str, w: u32, h: u32, rgba: &[u8], tol: Tolerance) {
    let path = golden_dir().join(format!("{name}.png"));
    if update() {
        save(&path, w, h, rgba);
        eprintln!("UPDATE_SNAPSHOTS=1: wrote {}", path.display());
        return;
    }
    if !path.exists() {
        let actual = golden_dir().join(format!("{name}-actual.png"));
        save(&actual, w, h, rgba);
        panic!(
            "{name}: golden {} is missing; wrote {} (check it, then rerun with \
             UPDATE_SNAPSHOTS=1 to accept it)",
            path.display(),
            actual.display()
        );
    }
    let golden = image::open(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        .to_rgba8();
    let (gw, gh) = golden.dimensions();
    compare_images(name, w, h, rgba, (gw, gh, golden.as_raw()), tol, false);
}
