//! Filling missing samples (GeoTIFF NoData, grid cells outside a point cloud's hull)
//! from the nearest valid sample, by an exact Euclidean distance transform with
//! nearest-site tracking (Felzenszwalb & Huttenlocher, "Distance Transforms of Sampled
//! Functions", 2012): one pass down every column, then a lower envelope of parabolas
//! along every row. O(width × depth), no search radius.

use super::HeightfieldError;

/// How missing samples are filled.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Fill {
    /// The value of the nearest valid sample (Euclidean distance in samples; ties are
    /// broken deterministically). The default.
    #[default]
    Nearest,
    /// A constant height (stored units for GeoTIFF, metres for points).
    Value(f32),
}

/// Replace every `values[i]` with `valid[i] == false` as `fill` says; returns how many
/// were filled. `values` and `valid` are row-major `width × depth`.
///
/// Errors: `Fill::Nearest` with no valid sample at all, a non-finite `Fill::Value`.
pub(crate) fn fill_missing(
    values: &mut [f32],
    valid: &[bool],
    width: usize,
    depth: usize,
    fill: Fill,
) -> Result<u64, HeightfieldError> {
    assert_eq!(values.len(), width * depth);
    assert_eq!(valid.len(), width * depth);
    let missing = valid.iter().filter(|v| !**v).count() as u64;
    if missing == 0 {
        return Ok(0);
    }
    match fill {
        Fill::Value(v) => {
            if !v.is_finite() {
                return Err(HeightfieldError::InvalidParameter(format!(
                    "fill value {v} is not finite"
                )));
            }
            for (h, &ok) in values.iter_mut().zip(valid) {
                if !ok {
                    *h = v;
                }
            }
        }
        Fill::Nearest => {
            if missing as usize == values.len() {
                return Err(HeightfieldError::NoValidData(
                    "every sample is missing (NoData); nothing to fill from".into(),
                ));
            }
            let src = nearest_valid(valid, width, depth);
            let old = values.to_vec();
            for (i, h) in values.iter_mut().enumerate() {
                if !valid[i] {
                    *h = old[src[i] as usize];
                }
            }
        }
    }
    Ok(missing)
}

/// For every sample, the row-major index of its nearest valid sample (exact squared
/// Euclidean distance). At least one sample must be valid.
pub(crate) fn nearest_valid(valid: &[bool], width: usize, depth: usize) -> Vec<u64> {
    const NONE: u32 = u32::MAX;
    // Pass 1, per column: nearest valid row above or below (`NONE` for an empty column).
    let mut near_z = vec![NONE; width * depth];
    for x in 0..width {
        let mut last = NONE;
        for z in 0..depth {
            if valid[z * width + x] {
                last = z as u32;
            }
            near_z[z * width + x] = last;
        }
        let mut next = NONE;
        for z in (0..depth).rev() {
            if valid[z * width + x] {
                next = z as u32;
            }
            let cur = near_z[z * width + x];
            let d = |s: u32| (s as i64 - z as i64).abs();
            if next != NONE && (cur == NONE || d(next) < d(cur)) {
                near_z[z * width + x] = next;
            }
        }
    }
    // Pass 2, per row: lower envelope of the parabolas (q − x')² + g(x')², g the column
    // distance from pass 1; columns without a valid sample take no part.
    let mut out = vec![0u64; width * depth];
    let mut sites: Vec<usize> = Vec::with_capacity(width);
    let mut starts: Vec<f64> = Vec::with_capacity(width);
    for z in 0..depth {
        let row = &near_z[z * width..(z + 1) * width];
        let g2 = |x: usize| {
            let d = row[x] as i64 - z as i64;
            (d * d) as f64
        };
        // Where the parabolas of sites p < q cross.
        let cross = |p: usize, q: usize| -> f64 {
            ((g2(q) + (q * q) as f64) - (g2(p) + (p * p) as f64)) / (2.0 * (q as f64 - p as f64))
        };
        sites.clear();
        starts.clear();
        for (x, &nz) in row.iter().enumerate() {
            if nz == NONE {
                continue;
            }
            loop {
                match sites.last() {
                    Some(&p) => {
                        let s = cross(p, x);
                        if s <= *starts.last().expect("one start per site") {
                            sites.pop();
                            starts.pop();
                            continue;
                        }
                        sites.push(x);
                        starts.push(s);
                    }
                    None => {
                        sites.push(x);
                        starts.push(f64::NEG_INFINITY);
                    }
                }
                break;
            }
        }
        debug_assert!(!sites.is_empty(), "some sample is valid");
        let mut k = 0;
        for q in 0..width {
            while k + 1 < sites.len() && starts[k + 1] < q as f64 {
                k += 1;
            }
            let x = sites[k];
            out[z * width + q] = row[x] as u64 * width as u64 + x as u64;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn brute_d2(valid: &[bool], width: usize, i: usize) -> i64 {
        let (x, z) = ((i % width) as i64, (i / width) as i64);
        valid
            .iter()
            .enumerate()
            .filter(|(_, v)| **v)
            .map(|(j, _)| {
                let (a, b) = ((j % width) as i64, (j / width) as i64);
                (a - x).pow(2) + (b - z).pow(2)
            })
            .min()
            .unwrap()
    }

    #[test]
    fn nearest_matches_brute_force() {
        let mut rng = SplitMix64::new(3);
        for case in 0..60 {
            let width = rng.range_u32(1, 24) as usize;
            let depth = rng.range_u32(1, 20) as usize;
            let p = [0.02, 0.1, 0.5, 0.9][case % 4];
            let mut valid: Vec<bool> = (0..width * depth).map(|_| rng.next_f64() < p).collect();
            if !valid.iter().any(|v| *v) {
                valid[rng.range_u32(0, (width * depth) as u32 - 1) as usize] = true;
            }
            let src = nearest_valid(&valid, width, depth);
            for i in 0..width * depth {
                let s = src[i] as usize;
                assert!(valid[s], "case {case}: source {s} of {i} is not valid");
                let (x, z) = ((i % width) as i64, (i / width) as i64);
                let (a, b) = ((s % width) as i64, (s / width) as i64);
                let d2 = (a - x).pow(2) + (b - z).pow(2);
                assert_eq!(d2, brute_d2(&valid, width, i), "case {case} sample {i}");
                if valid[i] {
                    assert_eq!(s, i);
                }
            }
        }
    }

    #[test]
    fn fills_and_counts() {
        let valid = [true, false, false, false, false, true];
        let mut v = [1.0, 0.0, 0.0, 0.0, 0.0, 6.0];
        assert_eq!(
            fill_missing(&mut v, &valid, 3, 2, Fill::Nearest).unwrap(),
            4
        );
        assert_eq!(v, [1.0, 1.0, 6.0, 1.0, 6.0, 6.0]);
        let mut v = [1.0, 0.0, 0.0, 0.0, 0.0, 6.0];
        assert_eq!(
            fill_missing(&mut v, &valid, 3, 2, Fill::Value(-5.0)).unwrap(),
            4
        );
        assert_eq!(v, [1.0, -5.0, -5.0, -5.0, -5.0, 6.0]);
        let mut v = [0.0; 4];
        assert!(matches!(
            fill_missing(&mut v, &[false; 4], 2, 2, Fill::Nearest),
            Err(HeightfieldError::NoValidData(_))
        ));
        assert!(fill_missing(&mut [0.0; 2], &[true, false], 2, 1, Fill::Value(f32::NAN)).is_err());
    }
}
