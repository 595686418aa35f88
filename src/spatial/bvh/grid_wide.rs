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
use super::traverse::FAR_SCALE;
use super::wide::{validate_collapse, Lanes, Wide, EMPTY_SLOT, INNER_SLOT, LEAF_SLOT};
use glam::{BVec4A, Vec4};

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
/// | 32..48 | `x0`, `x1`, `z0`, `z1`: first and last cell column and row per slot |
/// | 48..56 | `child`: wide node index of an inner slot |
/// | 56..60 | `kind`: empty, inner or leaf |
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GridNode {
    ylo: Vec4,
    yhi: Vec4,
    x0: [u8; 4],
    x1: [u8; 4],
    z0: [u8; 4],
    z1: [u8; 4],
    child: [u16; 4],
    kind: [u8; 4],
    _pad: [u8; 4],
}

impl GridNode {
    fn rect(&self, k: usize) -> CellRect {
        CellRect {
            x0: self.x0[k] as u32,
            z0: self.z0[k] as u32,
            x1: self.x1[k] as u32,
            z1: self.z1[k] as u32,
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
                x0: [0; 4],
                x1: [0; 4],
                z0: [0; 4],
                z1: [0; 4],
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
                (n.x0[k], n.x1[k], n.z0[k], n.z1[k]) =
                    (r.x0 as u8, r.x1 as u8, r.z0 as u8, r.z1 as u8);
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

/// Per-ray constants of the grid node test: the ray in cell units across x and z
/// (metres in y), splatted across lanes.
pub(crate) struct CellRay {
    org: [Vec4; 3],
    inv: [Vec4; 3],
    zero: [bool; 3],
    /// Cells by which rectangles are widened (rounding of the scaled ray and grid).
    eps: Vec4,
}

impl CellRay {
    /// `org`, `dir`: the ray in the grid's frame (metres); `inv_step`: cells per metre
    /// across x and z, with the grid's first vertex at x = z = 0; `slack`: metres of
    /// rounding to allow for.
    pub(crate) fn new(org: glam::Vec3, dir: glam::Vec3, inv_step: [f32; 2], slack: f32) -> Self {
        let o = [org.x * inv_step[0], org.y, org.z * inv_step[1]];
        let d = [dir.x * inv_step[0], dir.y, dir.z * inv_step[1]];
        let inv = |v: f32| if v == 0.0 { 0.0 } else { 1.0 / v };
        Self {
            org: o.map(Vec4::splat),
            inv: d.map(|v| Vec4::splat(inv(v))),
            zero: d.map(|v| v == 0.0),
            eps: Vec4::splat(slack * inv_step[0].max(inv_step[1]) + 2e-3),
        }
    }
}

#[inline(always)]
fn lanes(b: [u8; 4]) -> Vec4 {
    Vec4::new(b[0] as f32, b[1] as f32, b[2] as f32, b[3] as f32)
}

impl Lanes for GridNode {
    type Ray = CellRay;

    #[inline(always)]
    fn enter(&self, ray: &CellRay, t_min: f32, t_max: f32) -> (u32, [f32; 4]) {
        let one = Vec4::ONE + ray.eps;
        let lo = [lanes(self.x0) - ray.eps, self.ylo, lanes(self.z0) - ray.eps];
        let hi = [lanes(self.x1) + one, self.yhi, lanes(self.z1) + one];
        let mut near = Vec4::splat(t_min);
        let mut far = Vec4::splat(t_max);
        let mut inside = BVec4A::splat(true);
        for a in 0..3 {
            if ray.zero[a] {
                inside &= ray.org[a].cmpge(lo[a]) & ray.org[a].cmple(hi[a]);
            } else {
                let t1 = (lo[a] - ray.org[a]) * ray.inv[a];
                let t2 = (hi[a] - ray.org[a]) * ray.inv[a];
                near = near.max(t1.min(t2));
                far = far.min(t1.max(t2));
            }
        }
        // Empty slots have ylo = +∞ > yhi = −∞.
        let valid = self.ylo.cmple(self.yhi);
        let mask = near.cmple(far * FAR_SCALE) & inside & valid;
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
