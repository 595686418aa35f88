//! The builder's knobs and errors, shared by every BVH built here.

/// Builder knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildParams {
    /// SAH bins per axis (2..=64, default 16).
    pub bins: u32,
    /// Largest number of triangles in a leaf (1..=255, default 4).
    pub max_leaf: u32,
    /// Cost of visiting an inner node relative to one triangle test (default 1).
    pub traversal_cost: f32,
    /// Cost of one triangle test (default 1).
    pub intersect_cost: f32,
    /// Which builder makes the tree (default [`Builder::BinnedSah`]). The terrain
    /// picker's height-grid chunks always use binned SAH (their leaves must be
    /// rectangles of cells).
    pub builder: Builder,
}

/// How a BVH's hierarchy is chosen. Both emit the same depth-first node array, so every
/// traversal, refit and check is shared.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Builder {
    /// Binned surface-area heuristic (Wald 2007; `bins` per axis): the better tree.
    #[default]
    BinnedSah,
    /// Linear BVH (Karras 2012): Morton-code order, splits at the highest differing
    /// bit. Several times faster to build, lower quality (`bins` and the costs unused);
    /// for sets rebuilt every frame.
    Lbvh,
}

impl Default for BuildParams {
    fn default() -> Self {
        Self {
            bins: 16,
            max_leaf: 4,
            traversal_cost: 1.0,
            intersect_cost: 1.0,
            builder: Builder::BinnedSah,
        }
    }
}

impl BuildParams {
    /// Check every knob's range.
    pub(crate) fn check(&self) -> Result<(), BvhError> {
        if !(2..=64).contains(&self.bins) {
            return Err(BvhError::Params("bins must be in 2..=64"));
        }
        if !(1..=255).contains(&self.max_leaf) {
            return Err(BvhError::Params("max_leaf must be in 1..=255"));
        }
        if !(self.traversal_cost.is_finite()
            && self.intersect_cost.is_finite()
            && self.traversal_cost >= 0.0
            && self.intersect_cost > 0.0)
        {
            return Err(BvhError::Params("costs must be finite, intersect_cost > 0"));
        }
        Ok(())
    }
}

/// Why a BVH could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BvhError {
    /// More triangles than the node encoding holds (2²⁴).
    #[error("{0} triangles is more than the 16 777 215 a BVH holds")]
    TooManyTriangles(usize),
    /// More primitives than the node encoding holds (2²⁴).
    #[error("{0} primitives is more than the 16 777 215 a BVH holds")]
    TooMany(usize),
    /// A vertex is NaN or infinite.
    #[error("triangle {0} has a non-finite vertex")]
    NonFinite(usize),
    /// A box has a NaN or infinite corner, or `min > max`.
    #[error("box {0} is not finite or has min > max")]
    BadBox(usize),
    /// A parameter is out of range.
    #[error("invalid BVH parameter: {0}")]
    Params(&'static str),
}
