//! Copying an RGBA8/BGRA8 texture out to CPU memory: the copy pads rows to wgpu's
//! 256-byte alignment; reading removes the padding (and swizzles BGRA).

use super::RenderError;

/// A pending copy of a `width × height` 4-byte-per-pixel texture.
pub struct Readback {
    buffer: wgpu::Buffer,
    padded: u32,
    width: u32,
    height: u32,
}

impl Readback {
    /// Encode a copy of mip 0 of `texture` (which needs `COPY_SRC`) into a new buffer.
    pub fn encode(
        device: &wgpu::Device,
        encoder: &mut wgpu::CommandEncoder,
        texture: &wgpu::Texture,
        width: u32,
        height: u32,
    ) -> Self {
        let padded = (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane readback"),
            size: padded as u64 * height as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded),
                    rows_per_image: Some(height),
                },
            },
            wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
        );
        Self {
            buffer,
            padded,
            width,
            height,
        }
    }

    /// After the copy was submitted: wait for it and return RGBA8 rows, top to bottom
    /// (`bgra`: the texture is BGRA, swizzled here; alpha kept as drawn: the sky's is
    /// 0, see [`crate::render::HeadlessRenderer::last_coverage`]).
    pub fn read(self, device: &wgpu::Device, bgra: bool) -> Result<Vec<u8>, RenderError> {
        let err = |e: &dyn std::fmt::Display| RenderError::Readback(e.to_string());
        let (tx, rx) = std::sync::mpsc::channel();
        self.buffer.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| err(&e))?;
        rx.recv().map_err(|e| err(&e))?.map_err(|e| err(&e))?;
        let data = self
            .buffer
            .slice(..)
            .get_mapped_range()
            .map_err(|e| err(&e))?;
        let row = (self.width * 4) as usize;
        let mut out = Vec::with_capacity(row * self.height as usize);
        for y in 0..self.height as usize {
            let r = &data[y * self.padded as usize..][..row];
            if bgra {
                for p in r.chunks_exact(4) {
                    out.extend_from_slice(&[p[2], p[1], p[0], p[3]]);
                }
            } else {
                out.extend_from_slice(r);
            }
        }
        drop(data);
        self.buffer.unmap();
        Ok(out)
    }
}
