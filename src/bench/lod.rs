use super::camera_path::flyover_path;
use super::stats::{median, Summary};
use crate::math::Frustum;
use crate::terrain::{
    brute_force_leaf_lod, brute_force_leaf_sse, LodMode, LodRanges, LodSelection, LodSettings,
    Terrain,
};
use crate::Camera;
use glam::UVec2;
use serde::Serialize;
use std::time::Instant;

/// What `terrane bench lod` runs.
#[derive(Clone, Debug)]
pub struct LodBenchConfig {
    /// Selection settings (mode, error, budget, ranges).
    pub settings: LodSettings,
    /// Number of camera frames on the flyover path.
    pub frames: usize,
    /// Viewport in pixels.
    pub viewport: UVec2,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    /// Far plane, metres.
    pub far: f32,
    /// Seed of the camera path.
    pub seed: u64,
    /// Also compare SSE against ranges at the same max pixel error, per frame.
    pub compare: bool,
    /// Describes where the heightfield came from (`"procedural seed=1"`, a path).
    pub source: String,
    /// Seconds spent loading or generating the heightfield (reported, not measured here).
    pub load_s: f64,
    /// Seconds spent building the quadtree (reported, not measured here).
    pub build_s: f64,
}

/// Heightfield facts in the report.
#[derive(Clone, Debug, Serialize)]
pub struct HeightfieldInfo {
    /// Samples along X.
    pub width: u32,
    /// Samples along Z.
    pub depth: u32,
    /// Where it came from.
    pub source: String,
    /// Seconds to load or generate it.
    pub load_s: f64,
    /// Seconds to build the quadtree over it.
    pub quadtree_build_s: f64,
}

/// Median node counts per frame.
#[derive(Clone, Debug, Serialize)]
pub struct NodeCounts {
    /// Nodes visited.
    pub visited_median: f64,
    /// Nodes selected.
    pub selected_median: f64,
    /// Nodes culled.
    pub culled_median: f64,
}

/// Median of a single value.
#[derive(Clone, Debug, Serialize)]
pub struct Median {
    /// Median over frames.
    pub median: f64,
}

/// SSE vs ranges at the same max pixel error (per frame: ranges first, then SSE with an
/// unlimited budget and the error the ranges selection reached).
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    /// Frames where ranges selected something with a finite, non-zero max error.
    pub frames_compared: usize,
    /// Median of `sse_triangles / ranges_triangles`.
    pub triangle_ratio_median: f64,
    /// Median triangles of the ranges selection.
    pub ranges_triangles_median: f64,
    /// Median triangles of the SSE selection.
    pub sse_triangles_median: f64,
    /// Median max pixel error reached by ranges (the SSE target).
    pub pixel_error_median: f64,
}

/// The JSON `terrane bench lod --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct LodBenchReport {
    /// Heightfield size and source.
    pub heightfield: HeightfieldInfo,
    /// `"ranges"` or `"sse"`.
    pub mode: String,
    /// Frames run.
    pub frames: usize,
    /// Viewport `[width, height]`.
    pub viewport: [u32; 2],
    /// Wall time of one selection per frame, microseconds.
    pub select_us: Summary,
    /// Wall time of the brute-force baseline of the same mode per frame, microseconds:
    /// every leaf tested alone against the frustum and given its level by distance
    /// ([`brute_force_leaf_lod`], ranges) or by the projected error of the nodes over it
    /// ([`brute_force_leaf_sse`], SSE).
    pub brute_us: Median,
    /// `brute_us.median / select_us.median`.
    pub speedup_vs_brute: f64,
    /// Node counts.
    pub nodes: NodeCounts,
    /// Median triangles drawn.
    pub triangles_median: f64,
    /// Median over frames of the largest projected error of a selected node, pixels
    /// (`null` when infinite: a camera inside a node with non-zero error).
    pub max_pixel_error: f64,
    /// Largest projected error over all frames, pixels.
    pub max_pixel_error_worst: f64,
    /// Node budget (SSE) or `null` (ranges).
    pub budget: Option<u32>,
    /// Frames where the budget stopped refinement.
    pub budget_hit_frames: usize,
    /// Frames flagged "view distance too small" (ranges).
    pub view_distance_too_small_frames: usize,
    /// Bytes of the quadtree's node arrays.
    pub quadtree_bytes: usize,
    /// Quadtree levels and leaf size.
    pub quadtree_levels: u32,
    /// Cells per leaf side.
    pub leaf_size: u32,
    /// Median leaves the brute force found visible.
    pub brute_visible_leaves_median: f64,
    /// SSE vs ranges triangle comparison (with `--compare`).
    pub sse_vs_ranges: Option<Comparison>,
}

/// Run the LOD benchmark on `terrain` along the flyover path.
pub fn run_lod_bench(
    terrain: &Terrain,
    cfg: &LodBenchConfig,
) -> Result<LodBenchReport, crate::terrain::LodError> {
    let hf = terrain.heightfield().ok_or_else(|| {
        crate::terrain::LodError::Setting(
            "the LOD benchmark compares against the heights: give it a resident terrain".into(),
        )
    })?;
    let hf = &*hf;
    let tree = terrain.tree();
    let cams: Vec<Camera> =
        flyover_path(hf, cfg.frames, cfg.viewport, cfg.fov_y, cfg.far, cfg.seed);
    let mut sel = LodSelection::default();
    // Warm-up: one pass over a few frames so caches and allocations settle.
    for c in cams.iter().take(8) {
        terrain.select_into(c, &cfg.settings, &mut sel)?;
    }
    let (mut t_sel, mut t_brute) = (Vec::new(), Vec::new());
    let (mut visited, mut selected, mut culled, mut tris, mut err) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut budget_hit, mut too_small) = (0, 0);
    let mut brute_out = Vec::new();
    let mut brute_vis = Vec::new();
    for c in &cams {
        let t0 = Instant::now();
        terrain.select_into(c, &cfg.settings, &mut sel)?;
        t_sel.push(t0.elapsed().as_secs_f64() * 1e6);
        let s = sel.stats;
        visited.push(s.visited as f64);
        selected.push(s.selected as f64);
        culled.push(s.culled as f64);
        tris.push(s.triangles as f64);
        err.push(s.max_pixel_error as f64);
        budget_hit += s.budget_hit as usize;
        too_small += s.view_distance_too_small as usize;

        // Brute force of the same mode: every leaf on its own, same frustum and ranges
        // (ranges) or the same pixel-error bound (SSE).
        let t0 = Instant::now();
        let frustum = Frustum::from_view_projection(c.view_projection(hf.origin()));
        let vis = match cfg.settings.mode {
            LodMode::Ranges => {
                let view = cfg.settings.view_distance.unwrap_or(c.far);
                let ranges = LodRanges::new(
                    tree.levels(),
                    view,
                    cfg.settings.lod_ratio,
                    cfg.settings.morph_fraction,
                );
                brute_force_leaf_lod(
                    tree,
                    &frustum,
                    c.local_position(hf.origin()),
                    &ranges,
                    &mut brute_out,
                )
            }
            LodMode::ScreenSpaceError => brute_force_leaf_sse(
                tree,
                &frustum,
                c.local_position(hf.origin()),
                c.pixel_scale(),
                cfg.settings.max_pixel_error,
                &mut brute_out,
            ),
        };
        t_brute.push(t0.elapsed().as_secs_f64() * 1e6);
        brute_vis.push(vis as f64);
    }
    let sse_vs_ranges = cfg
        .compare
        .then(|| compare(terrain, &cams, &cfg.settings))
        .transpose()?;
    let select_us = Summary::of(&t_sel);
    let brute_med = median(&t_brute);
    Ok(LodBenchReport {
        heightfield: HeightfieldInfo {
            width: hf.width(),
            depth: hf.depth(),
            source: cfg.source.clone(),
            load_s: cfg.load_s,
            quadtree_build_s: cfg.build_s,
        },
        mode: cfg.settings.mode.name().into(),
        frames: cams.len(),
        viewport: [cfg.viewport.x, cfg.viewport.y],
        select_us,
        brute_us: Median { median: brute_med },
        speedup_vs_brute: if select_us.median > 0.0 {
            brute_med / select_us.median
        } else {
            0.0
        },
        nodes: NodeCounts {
            visited_median: median(&visited),
            selected_median: median(&selected),
            culled_median: median(&culled),
        },
        triangles_median: median(&tris),
        max_pixel_error: median(&err),
        max_pixel_error_worst: err.iter().cloned().fold(0.0, f64::max),
        budget: (cfg.settings.mode == LodMode::ScreenSpaceError)
            .then_some(cfg.settings.node_budget),
        budget_hit_frames: budget_hit,
        view_distance_too_small_frames: too_small,
        quadtree_bytes: tree.memory_bytes(),
        quadtree_levels: tree.levels(),
        leaf_size: tree.leaf_size(),
        brute_visible_leaves_median: median(&brute_vis),
        sse_vs_ranges,
    })
}

fn compare(
    terrain: &Terrain,
    cams: &[Camera],
    base: &LodSettings,
) -> Result<Comparison, crate::terrain::LodError> {
    let ranges = LodSettings {
        mode: LodMode::Ranges,
        ..*base
    };
    let mut sel = LodSelection::default();
    let (mut ratio, mut rt, mut st, mut pe) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for c in cams {
        terrain.select_into(c, &ranges, &mut sel)?;
        let e = sel.stats.max_pixel_error;
        let r_tris = sel.stats.triangles;
        if !(e.is_finite() && e > 0.0) || r_tris == 0 {
            continue;
        }
        let sse = LodSettings::sse(e, u32::MAX);
        terrain.select_into(c, &sse, &mut sel)?;
        ratio.push(sel.stats.triangles as f64 / r_tris as f64);
        rt.push(r_tris as f64);
        st.push(sel.stats.triangles as f64);
        pe.push(e as f64);
    }
    Ok(Comparison {
        frames_compared: ratio.len(),
        triangle_ratio_median: median(&ratio),
        ranges_triangles_median: median(&rt),
        sse_triangles_median: median(&st),
        pixel_error_median: median(&pe),
    })
}

impl std::fmt::Display for LodBenchReport {
    /// The report as `terrane bench` prints it without `--json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "heightfield {}x{} ({}), load/generate {:.2} s, quadtree build {:.2} s, {} levels, {:.2} MiB",
            self.heightfield.width,
            self.heightfield.depth,
            self.heightfield.source,
            self.heightfield.load_s,
            self.heightfield.quadtree_build_s,
            self.quadtree_levels,
            self.quadtree_bytes as f64 / (1 << 20) as f64
        )?;
        writeln!(
            f,
            "mode {}, {} frames at {}x{}: select median {:.1} us (p99 {:.1}, max {:.1}); brute force {:.1} us; speedup {:.1}x",
            self.mode, self.frames, self.viewport[0], self.viewport[1], self.select_us.median, self.select_us.p99,
            self.select_us.max, self.brute_us.median, self.speedup_vs_brute
        )?;
        writeln!(
            f,
            "nodes visited {} selected {} culled {} (medians); triangles {}; max pixel error median {:.2} px; budget hit {} frames; view distance too small {} frames",
            self.nodes.visited_median, self.nodes.selected_median, self.nodes.culled_median, self.triangles_median,
            self.max_pixel_error, self.budget_hit_frames, self.view_distance_too_small_frames
        )?;
        if let Some(c) = &self.sse_vs_ranges {
            writeln!(
            f,
            "sse/ranges triangles at the same max pixel error: median ratio {:.3} over {} frames ({} vs {} triangles, {:.2} px)",
                c.triangle_ratio_median, c.frames_compared, c.sse_triangles_median, c.ranges_triangles_median,
                c.pixel_error_median
            )?;
        }
        Ok(())
    }
}
