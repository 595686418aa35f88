//! One map cell and where it is: [`Tile`] (a global id and flips, as Tiled stores
//! it), [`TilePos`] and [`ChunkPos`].

/// Opaque white: the tint that changes nothing.
pub const NO_TINT: [u8; 4] = [255; 4];

/// A tile position, in tiles: x right, **y down** (screen convention), tile (0, 0) at
/// the map's top-left. Any i32 works (maps grow in every direction).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TilePos {
    /// Column.
    pub x: i32,
    /// Row (down).
    pub y: i32,
}

/// A chunk position, in chunks (`TilePos / chunk_size`, rounded down).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ChunkPos {
    /// Chunk column.
    pub x: i32,
    /// Chunk row (down).
    pub y: i32,
}

/// One tile: a global tile id (0 = empty, as in Tiled) and flip flags.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Tile {
    /// Global tile id: tileset `first_gid + local id`; 0 is no tile.
    pub gid: u32,
    /// Mirrored left–right.
    pub flip_h: bool,
    /// Mirrored top–bottom.
    pub flip_v: bool,
    /// Mirrored along the top-left–bottom-right diagonal (with the other two: rotations).
    pub flip_d: bool,
}

impl Tile {
    /// A tile of `gid` without flips.
    pub fn new(gid: u32) -> Self {
        Self {
            gid,
            ..Self::default()
        }
    }

    /// Whether this is no tile.
    pub fn is_empty(&self) -> bool {
        self.gid == 0
    }
}
