//! Filling missing samples (GeoTIFF NoData, grid cells outside a point cloud's hull):
//! from the nearest valid samples by the push–pull fill of [`super::push_pull`], which
//! a streamed file computes tile by tile with the same result, or with a constant.

use super::HeightfieldError;

/// How missing samples are filled.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Fill {
    /// From the nearest valid samples: the push–pull fill (means of the valid samples
    /// over a pyramid of 2×2 blocks, blended back down bilinearly), so a hole fills
    /// smoothly from its borders with heights within theirs. The same heights whether a
    /// file is loaded whole or streamed tile by tile. The default.
    #[default]
    Nearest,
    /// A constant height, metres (relative to the origin's height for a GeoTIFF).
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
            for (h, &ok) in values.iter_mut().zip(valid) {
                if !ok {
                    *h = f32::NAN;
                }
            }
            let filled = super::push_pull::fill_whole(values, width as u32, depth as u32);
            debug_assert!(filled, "a valid sample was counted");
        }
    }
    Ok(missing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_and_counts() {
        let valid = [true, false, false, false, false, true];
        let mut v = [1.0, 0.0, 0.0, 0.0, 0.0, 6.0];
        assert_eq!(
            fill_missing(&mut v, &valid, 3, 2, Fill::Nearest).unwrap(),
            4
        );
        // Each hole blends the two valid corners: within 1..6, nearer the nearer one.
        assert!(v.iter().all(|h| (1.0..=6.0).contains(h)), "{v:?}");
        assert!(v[1] < v[2] && v[3] < v[4], "{v:?}");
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
