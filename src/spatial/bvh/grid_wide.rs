//! The 4-wide traversal form of a height-grid BLAS, one 64-byte cache line per node.
//!
//! Every node of a [`GridBlas`](super::GridBlas) covers a rectangle of cells, so a
//! child's box is its cell rectangle (four bytes) plus its height range (two f32): a
//! wide node holds four of them in 64 bytes, half the generic
//! [`WideNode`](super::wide::WideNode). The slab test runs in cell units (the ray is
//! scaled once per chunk), so the rectangle bytes convert straight into box bounds,
//! widened by a bound on the rounding. Built by regrouping the generic collapse of the
//! binary tree; heights are copied from the binary nodes on every refit.

use super::node::BvhNode;
use super::wide::{validate_collapse, Lanes, Wide, WideRay, EMPTY_SLOT, INNER_SLOT, LEAF_SLOT};
use glam::Vec4;

/// A cell rectangle `[x0, x1] × [z0, z1]`, last cells inclusive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct CellRect {
    pub(crate) x0: u32,
    pub(crate) z0: u32,
    pub(crate) x1: u32,
    pub(crate) z1: u32,
}

impl CellRect {
    /// The rectangle in one `u32`: `x0 | z0 << 8 | x1 << 16 | z1 << 24` (cells < 256).
    #[inline(always)]
    pub(crate) fn pack(self) -> u32 {
        self.x0 | self.z0 << 8 | self.x1 << 16 | self.z1 << 24
    }
    #[inline(always)]
    pub(crate) fn unpack(v: u32) -> Self {
        Self {
            x0: v & 0xFF,
            z0: (v >> 8) & 0xFF,
            x1: (v >> 16) & 0xFF,
            z1: v >> 24,
        }
    }
    fn union(self, o: Self) -> Self {
        Self {
            x0: self.x0.min(o.x0),
            z0: self.z0.min(o.z0),
            x1: self.x1.max(o.x1),
            z1: self.z1.max(o.z1),
        }
    }
}

/// Four child boxes: height ranges in metres and cell rectangles (bytes), 64 bytes.
///
/// | bytes | field |
/// |---|---|
/// | 0..16 | `ylo`: lowest height per slot (+∞ in an empty slot) |
/// | 16..32 | `yhi`: highest height per slot (−∞ in an empty slot) |
/// | 32..48 | `rect`: first cell column per slot (4 bytes), last column, first row, last row |
/// | 48..56 | `child`: wide node index of an inner slot |
/// | 56..60 | `kind`: empty, inner or leaf |
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GridNode {
    ylo: Vec4,
    yhi: Vec4,
    rect: [u8; 16],
    child: [u16; 4],
    kind: [u8; 4],
    _pad: [u8; 4],
}

impl GridNode {
    fn rect(&self, k: usize) -> CellRect {
        CellRect {
            x0: self.rect[k] as u32,
            x1: self.rect[4 + k] as u32,
            z0: self.rect[8 + k] as u32,
            z1: self.rect[12 + k] as u32,
        }
    }

    /// The rectangle bytes as four lanes each: first column, last column, first row,
    /// last row.
    #[inline(always)]
    fn rect_lanes(&self) -> [Vec4; 4] {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline; the unaligned load reads exactly
        // the 16 bytes of `rect`.
        unsafe {
            use std::arch::x86_64::*;
            let b = _mm_loadu_si128(self.rect.as_ptr() as *const __m128i);
            let z = _mm_setzero_si128();
            let (lo, hi) = (_mm_unpacklo_epi8(b, z), _mm_unpackhi_epi8(b, z));
            [
                _mm_cvtepi32_ps(_mm_unpacklo_epi16(lo, z)).into(),
                _mm_cvtepi32_ps(_mm_unpackhi_epi16(lo, z)).into(),
                _mm_cvtepi32_ps(_mm_unpacklo_epi16(hi, z)).into(),
                _mm_cvtepi32_ps(_mm_unpackhi_epi16(hi, z)).into(),
            ]
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let l = |o: usize| {
                let r = &self.rect[o..o + 4];
                Vec4::new(r[0] as f32, r[1] as f32, r[2] as f32, r[3] as f32)
            };
            [l(0), l(4), l(8), l(12)]
        }
    }
}

/// The wide form: nodes and, per node and slot, the binary node each slot copies.
#[derive(Clone, Debug, Default)]
pub(crate) struct GridWide {
    nodes: Vec<GridNode>,
    src: Vec<[u32; 4]>,
}

impl GridWide {
    /// Regroup `bin` (whose node `i` covers `rects[i]`) as the generic collapse does.
    /// `None` when a rectangle reaches cell 256 or there are more than 65 535 nodes.
    pub(crate) fn from_binary(bin: &[BvhNode], rects: &[CellRect]) -> Option<Self> {
        let wide = Wide::from_binary(bin);
        let (wnodes, wsrc) = wide.parts();
        if wnodes.len() > u16::MAX as usize || rects.iter().any(|r| r.x1 > 255 || r.z1 > 255) {
            return None;
        }
        let mut g = GridWide {
            nodes: Vec::with_capacity(wnodes.len()),
            src: wsrc.to_vec(),
        };
        for (wn, src) in wnodes.iter().zip(wsrc) {
            let mut n = GridNode {
                ylo: Vec4::INFINITY,
                yhi: Vec4::NEG_INFINITY,
                rect: [0; 16],
                child: [0; 4],
                kind: [EMPTY_SLOT as u8; 4],
                _pad: [0; 4],
            };
            for k in 0..4 {
                let (kind, child) = wn.child(k);
                if kind == EMPTY_SLOT {
                    continue;
                }
                let r = rects[src[k] as usize];
                n.kind[k] = kind as u8;
                n.child[k] = if kind == INNER_SLOT { child as u16 } else { 0 };
                for (lane, v) in [r.x0, r.x1, r.z0, r.z1].into_iter().enumerate() {
                    n.rect[4 * lane + k] = v as u8;
                }
            }
            g.nodes.push(n);
        }
        g.refit(bin);
        Some(g)
    }

    /// The rectangle of every binary node (leaves from `leaf_rect(first, count)`).
    pub(crate) fn binary_rects(
        bin: &[BvhNode],
        leaf_rect: impl Fn(usize, usize) -> CellRect,
    ) -> Vec<CellRect> {
        let mut r = vec![
            CellRect {
                x0: 0,
                z0: 0,
                x1: 0,
                z1: 0
            };
            bin.len()
        ];
        for i in (0..bin.len()).rev() {
            r[i] = if bin[i].is_leaf() {
                let (first, count) = bin[i].leaf_range();
                leaf_rect(first, count)
            } else {
                r[i + 1].union(r[bin[i + 1].skip as usize])
            };
        }
        r
    }

    /// Copy every slot's height range again from its binary node.
    pub(crate) fn refit(&mut self, bin: &[BvhNode]) {
        for (node, src) in self.nodes.iter_mut().zip(&self.src) {
            for (k, &s) in src.iter().enumerate() {
                if node.kind[k] as u32 != EMPTY_SLOT {
                    node.ylo[k] = bin[s as usize].min[1];
                    node.yhi[k] = bin[s as usize].max[1];
                }
            }
        }
    }

    /// Bytes of the nodes and their source table.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<GridNode>() + self.src.len() * 16
    }

    /// The nodes, for [`walk_lanes`](super::wide::walk_lanes).
    pub(crate) fn nodes(&self) -> &[GridNode] {
        &self.nodes
    }

    /// Check the regrouping (see [`validate_collapse`]) and that every slot's height
    /// range and rectangle (vertex columns `xs`, rows `zs`) equal its binary node's box.
    pub(crate) fn validate(&self, bin: &[BvhNode], xs: &[f32], zs: &[f32]) -> Result<(), String> {
        if self.src.len() != self.nodes.len() {
            return Err("source table size differs".into());
        }
        validate_collapse(
            bin,
            self.nodes.len(),
            |i| {
                let n = &self.nodes[i];
                (
                    n.kind.map(|k| k as u32),
                    n.child.map(|c| c as u32),
                    self.src[i],
                )
            },
            |i, k, b| {
                let n = &self.nodes[i];
                let r = n.rect(k);
                let (Some(&xa), Some(&xb), Some(&za), Some(&zb)) = (
                    xs.get(r.x0 as usize),
                    xs.get(r.x1 as usize + 1),
                    zs.get(r.z0 as usize),
                    zs.get(r.z1 as usize + 1),
                ) else {
                    return Err(format!(
                        "grid node {i} slot {k}: rectangle outside the grid"
                    ));
                };
                if n.ylo[k] != b.min[1]
                    || n.yhi[k] != b.max[1]
                    || [xa, za, xb, zb] != [b.min[0], b.min[2], b.max[0], b.max[2]]
                {
                    return Err(format!(
                        "grid node {i} slot {k}: box differs from its binary node"
                    ));
                }
                Ok(())
            },
        )
    }
}

/// Direction-only constants of the grid node test (cell units across x and z, metres
/// in y), shared by every grid of one spacing a ray visits.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CellDir {
    inv: [f32; 3],
    zero: [bool; 3],
}

impl CellDir {
    /// For direction `dir` (metres) and `inv_step` cells per metre across x and z.
    pub(crate) fn new(dir: glam::Vec3, inv_step: [f32; 2]) -> Self {
        let d = [dir.x * inv_step[0], dir.y, dir.z * inv_step[1]];
        Self {
            inv: d.map(|v| if v == 0.0 { 0.0 } else { 1.0 / v }),
            zero: d.map(|v| v == 0.0),
        }
    }
}

/// Per-grid constants of the grid node test, splatted across lanes.
pub(crate) struct CellRay {
    /// The ray in cell units across x and z.
    ray: WideRay,
    /// Cells by which rectangles are widened (rounding of the scaled ray and grid).
    eps: Vec4,
}

impl CellRay {
    /// `org`: the ray origin in the grid's frame (metres, first vertex at x = z = 0);
    /// `dir` from the same `inv_step` (cells per metre); `slack`: metres of rounding to
    /// allow for.
    #[inline(always)]
    pub(crate) fn new(org: glam::Vec3, dir: &CellDir, inv_step: [f32; 2], slack: f32) -> Self {
        let o = glam::Vec3::new(org.x * inv_step[0], org.y, org.z * inv_step[1]);
        Self {
            ray: WideRay::from_parts(o, dir.inv.into(), dir.zero),
            eps: Vec4::splat(slack * inv_step[0].max(inv_step[1]) + 2e-3),
        }
    }
}

impl Lanes for GridNode {
    type Ray = CellRay;

    #[inline(always)]
    fn enter(&self, ray: &CellRay, t_min: f32, t_max: f32) -> (u32, [f32; 4]) {
        let one = Vec4::ONE + ray.eps;
        let [x0, x1, z0, z1] = self.rect_lanes();
        let lo = [x0 - ray.eps, self.ylo, z0 - ray.eps];
        let hi = [x1 + one, self.yhi, z1 + one];
        let (mask, near) = ray.ray.slabs(&lo, &hi, t_min, t_max);
        // Empty slots have ylo = +∞ > yhi = −∞.
        let mask = mask & self.ylo.cmple(self.yhi);
        (mask.bitmask(), near.to_array())
    }

    #[inline(always)]
    fn child(&self, k: usize) -> (u32, u32) {
        let kind = self.kind[k] as u32;
        if kind == LEAF_SLOT {
            (kind, self.rect(k).pack())
        } else {
            (kind, self.child[k] as u32)
        }
    }
}
