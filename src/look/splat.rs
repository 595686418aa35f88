//! User splat maps: RGBA PNGs whose channels are layer weights over the terrain.

use super::{LookError, MAX_IMAGE_TEXELS, MAX_LAYERS};
use std::path::Path;

/// Layer weights painted by the user: file `f`'s channel `c` (R, G, B, A) is the
/// weight of layer `4f + c`. The maps span the whole terrain (texel centres spread
/// from its first to its last sample; row 0 at the smallest Z, like the heights).
/// Where a texel's weights sum to more than zero they replace the rules (blended by
/// that sum up to 1).
#[derive(Clone, Debug, PartialEq)]
pub struct SplatMap {
    /// Texels along X.
    pub width: u32,
    /// Texels along Z.
    pub height: u32,
    /// One RGBA8 image per file, row by row.
    pub images: Vec<Vec<[u8; 4]>>,
}

impl SplatMap {
    /// Load 1 or 2 PNGs of the same size (layers 0–3, then 4–7). Errors name the file:
    /// unreadable, not an image, sizes that differ, larger than 8192² or more files
    /// than layers.
    pub fn load(paths: &[impl AsRef<Path>]) -> Result<Self, LookError> {
        if paths.is_empty() || paths.len() * 4 > MAX_LAYERS {
            return Err(LookError::Invalid(format!(
                "{} splat maps: give 1 or 2 (4 layers each)",
                paths.len()
            )));
        }
        let mut out = SplatMap {
            width: 0,
            height: 0,
            images: Vec::new(),
        };
        for p in paths {
            let p = p.as_ref();
            let err = |message: String| LookError::File {
                path: p.display().to_string(),
                message,
            };
            let reader = image::ImageReader::open(p)
                .map_err(|e| err(e.to_string()))?
                .with_guessed_format()
                .map_err(|e| err(e.to_string()))?;
            let (w, h) = reader.into_dimensions().map_err(|e| err(e.to_string()))?;
            if w as u64 * h as u64 > MAX_IMAGE_TEXELS || w > 8192 || h > 8192 {
                return Err(err(format!("a {w}×{h} splat map: at most 8192×8192")));
            }
            let img = image::ImageReader::open(p)
                .map_err(|e| err(e.to_string()))?
                .with_guessed_format()
                .map_err(|e| err(e.to_string()))?
                .decode()
                .map_err(|e| err(format!("not a readable image: {e}")))?
                .to_rgba8();
            if out.images.is_empty() {
                (out.width, out.height) = img.dimensions();
            } else if img.dimensions() != (out.width, out.height) {
                return Err(err(format!(
                    "{}×{}, the first splat map is {}×{}: all must be the same size",
                    img.width(),
                    img.height(),
                    out.width,
                    out.height
                )));
            }
            out.images.push(img.pixels().map(|p| p.0).collect());
        }
        Ok(out)
    }

    /// Layers the maps cover (4 per file).
    pub fn layers(&self) -> usize {
        self.images.len() * 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splat_maps_load_and_refuse_clearly() {
        let dir = std::env::temp_dir().join(format!("terrane-splat-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = dir.join("a.png");
        let b = dir.join("b.png");
        image::RgbaImage::from_pixel(8, 4, image::Rgba([255, 0, 0, 0]))
            .save(&a)
            .unwrap();
        image::RgbaImage::from_pixel(4, 4, image::Rgba([0, 0, 0, 0]))
            .save(&b)
            .unwrap();
        let s = SplatMap::load(&[&a]).unwrap();
        assert_eq!((s.width, s.height, s.layers()), (8, 4, 4));
        assert_eq!(s.images[0][0], [255, 0, 0, 0]);
        let e = SplatMap::load(&[&a, &b]).unwrap_err().to_string();
        assert!(e.contains("b.png") && e.contains("same size"), "{e}");
        let junk = dir.join("junk.png");
        std::fs::write(&junk, b"not a png").unwrap();
        let e = SplatMap::load(&[&junk]).unwrap_err().to_string();
        assert!(e.contains("junk.png"), "{e}");
        assert!(SplatMap::load(&[&a, &a, &a]).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
