//! `terrane bench render`: GPU frame costs of the terrain renderer on the flyover path.

use super::{GpuContext, HeadlessRenderer, RenderError, RenderSettings, CLEAR_COLOR};
use crate::bench::{median, Summary};
use crate::camera::Camera;
use crate::terrain::{LodSettings, Terrain};
use serde::Serialize;
use std::time::Instant;

/// The JSON `terrane bench render --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct RenderBenchReport {
    /// The adapter measured ("name (backend, type)").
    pub adapter: String,
    /// How to read the numbers on this adapter.
    pub note: String,
    /// Frames timed.
    pub frames: usize,
    /// Image size.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// LOD selection (and culling), microseconds per frame.
    pub select_us: Summary,
    /// Building and uploading the instances and globals (`TerrainRenderer::prepare`).
    pub prepare_us: Summary,
    /// Encoding the pass and submitting it (CPU side only).
    pub encode_us: Summary,
    /// Selection + prepare + encode: the CPU cost of a frame.
    pub cpu_frame_us: Summary,
    /// GPU time of the terrain pass (terrain, skirts, wireframe) from timestamp
    /// queries; `None` where the adapter has no timestamp support.
    pub gpu_us: Option<Summary>,
    /// GPU time of the sky pass (its own pass before the terrain's); `None` without
    /// timestamps.
    pub gpu_sky_us: Option<Summary>,
    /// CPU time computing light pages per frame, microseconds (part of
    /// `prepare_us`; 0 for a terrain in memory, lit once at setup).
    pub light_us: Summary,
    /// The look measured ("game" or "debug").
    pub look: String,
    /// Lighting every page again for the sun (what a sun move costs), milliseconds
    /// (CPU, all threads).
    pub relight_ms: f64,
    /// Making and uploading the material layers' textures, milliseconds.
    pub materials_ms: f64,
    /// GPU memory of the textures, bytes: height and light pages, materials.
    pub texture_bytes: (u64, u64),
    /// Draw calls per frame (median).
    pub draw_calls_median: f64,
    /// Instances per frame (median).
    pub instances_median: f64,
    /// Triangles per frame (median).
    pub triangles_median: f64,
}

/// Draw one frame per camera offscreen and time each part. GPU times come from
/// timestamp queries around the terrain pass when the adapter supports them.
pub fn run_render_bench(
    terrain: &Terrain,
    cameras: &[Camera],
    lod: &LodSettings,
    settings: &RenderSettings,
    width: u32,
    height: u32,
) -> Result<RenderBenchReport, RenderError> {
    let ctx = GpuContext::headless_with(false, wgpu::Features::TIMESTAMP_QUERY)?;
    let adapter = ctx.adapter_name();
    let software = ctx.adapter.get_info().device_type == wgpu::DeviceType::Cpu;
    let timestamps = ctx
        .device
        .features()
        .contains(wgpu::Features::TIMESTAMP_QUERY);
    let period = ctx.queue.get_timestamp_period() as f64;
    let mut r = HeadlessRenderer::new(ctx, terrain, width, height)?;
    let t_relight = Instant::now();
    r.relight(terrain, &settings.look)?;
    let relight_ms = t_relight.elapsed().as_secs_f64() * 1e3;
    let dev = &r.ctx.device;
    let qs = timestamps.then(|| {
        dev.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("bench render"),
            ty: wgpu::QueryType::Timestamp,
            count: 4,
        })
    });
    let resolve = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("timestamps"),
        size: 32,
        usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let readback = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("timestamps readback"),
        size: 32,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let (mut sel_us, mut prep_us, mut enc_us, mut cpu_us, mut gpu) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut gpu_sky, mut light_us) = (Vec::new(), Vec::new());
    let (mut calls, mut inst, mut tris) = (Vec::new(), Vec::new(), Vec::new());
    let mut sel = None;
    for cam in cameras {
        let t0 = Instant::now();
        let s = match &mut sel {
            Some(s) => {
                terrain
                    .select_into(cam, lod, s)
                    .map_err(|e| RenderError::Setup(e.to_string()))?;
                s
            }
            None => sel.insert(
                terrain
                    .select(cam, lod)
                    .map_err(|e| RenderError::Setup(e.to_string()))?,
            ),
        };
        let t1 = Instant::now();
        let fs = r
            .renderer
            .prepare(&r.ctx.device, &r.ctx.queue, cam, s, settings, &[]);
        let t2 = Instant::now();
        let mut enc = r.ctx.device.create_command_encoder(&Default::default());
        let writes = |i: u32| {
            qs.as_ref().map(|q| wgpu::RenderPassTimestampWrites {
                query_set: q,
                beginning_of_pass_write_index: Some(i),
                end_of_pass_write_index: Some(i + 1),
            })
        };
        // Two passes, so each has its own time: the sky (clearing), then the terrain.
        r.target
            .render_pass_with(&mut enc, Some(CLEAR_COLOR), writes(2), |pass| {
                r.renderer.render_sky(pass)
            });
        r.target
            .render_pass_with(&mut enc, None, writes(0), |pass| {
                r.renderer.render_terrain(pass)
            });
        if let Some(q) = &qs {
            enc.resolve_query_set(q, 0..4, &resolve, 0);
            enc.copy_buffer_to_buffer(&resolve, 0, &readback, 0, 32);
        }
        r.ctx.queue.submit([enc.finish()]);
        let t3 = Instant::now();
        let us = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e6;
        sel_us.push(us(t0, t1));
        prep_us.push(us(t1, t2));
        enc_us.push(us(t2, t3));
        cpu_us.push(us(t0, t3));
        // Wait for the frame (so frames do not pile up) and read the timestamps.
        let (tx, rx) = std::sync::mpsc::channel();
        if qs.is_some() {
            readback.map_async(wgpu::MapMode::Read, .., move |res| {
                let _ = tx.send(res);
            });
        }
        r.ctx
            .device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        if qs.is_some() {
            if let Ok(Ok(())) = rx.recv() {
                let data = readback
                    .slice(..)
                    .get_mapped_range()
                    .map_err(|e| RenderError::Readback(e.to_string()))?;
                let t: [u64; 4] = bytemuck::pod_read_unaligned(&data[..32]);
                drop(data);
                gpu.push(t[1].saturating_sub(t[0]) as f64 * period / 1000.0);
                gpu_sky.push(t[3].saturating_sub(t[2]) as f64 * period / 1000.0);
            }
            readback.unmap();
        }
        calls.push(fs.draw_calls as f64);
        light_us.push(fs.light_us);
        inst.push(fs.instances as f64);
        tris.push(fs.triangles as f64);
    }
    let note = if software {
        "software adapter (e.g. lavapipe): only the CPU-side times and the counts mean much; GPU times measure a CPU rasteriser"
    } else {
        "hardware adapter: GPU times are the terrain pass between timestamps"
    };
    Ok(RenderBenchReport {
        adapter,
        note: note.into(),
        frames: cameras.len(),
        width,
        height,
        select_us: Summary::of(&sel_us),
        prepare_us: Summary::of(&prep_us),
        encode_us: Summary::of(&enc_us),
        cpu_frame_us: Summary::of(&cpu_us),
        gpu_us: (!gpu.is_empty()).then(|| Summary::of(&gpu)),
        gpu_sky_us: (!gpu_sky.is_empty()).then(|| Summary::of(&gpu_sky)),
        light_us: Summary::of(&light_us),
        look: if settings.look.debug { "debug" } else { "game" }.into(),
        relight_ms,
        materials_ms: r.renderer.materials_build_ms(),
        texture_bytes: r.renderer.texture_bytes(),
        draw_calls_median: median(&calls),
        instances_median: median(&inst),
        triangles_median: median(&tris),
    })
}

impl std::fmt::Display for RenderBenchReport {
    /// The report as `terrane bench` prints it without `--json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} frames at {}x{} on {}",
            self.frames, self.width, self.height, self.adapter
        )?;
        writeln!(
            f,
            "{} look; cpu per frame: median {:.0} us (select {:.0}, prepare {:.0} of which light pages {:.0}, encode {:.0}); gpu {}",
            self.look,
            self.cpu_frame_us.median,
            self.select_us.median,
            self.prepare_us.median,
            self.light_us.median,
            self.encode_us.median,
            match (self.gpu_us, self.gpu_sky_us) {
                (Some(g), Some(s)) =>
                    format!("terrain pass median {:.0} us, sky pass {:.0} us", g.median, s.median),
                _ => "no timestamps".into(),
            }
        )?;
        writeln!(
            f,
            "draw calls {:.0}, instances {:.0}, triangles {:.0} (medians); {}",
            self.draw_calls_median, self.instances_median, self.triangles_median, self.note
        )?;
        writeln!(
            f,
            "setup: relighting every page {:.0} ms, material textures {:.0} ms; textures {:.1} MiB pages, {:.1} MiB materials",
            self.relight_ms,
            self.materials_ms,
            self.texture_bytes.0 as f64 / 1048576.0,
            self.texture_bytes.1 as f64 / 1048576.0
        )?;
        Ok(())
    }
}
