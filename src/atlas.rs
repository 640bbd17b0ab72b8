//! Tile allocation in the shadow atlas: where each light's two paraboloid maps go.
//!
//! The atlas is one square depth texture of side `size` texels (a power of two). Every shadowed
//! point light gets **two square tiles of the same side**, one for the front hemisphere and one
//! for the back hemisphere (see "Conventions" in `docs/design.md`), allocated and freed
//! together as a [`LightTiles`] pair. Tile sides are powers of two too, so a light's resolution follows its
//! screen coverage in whole tiers (as Godot does: the next power of two of the coverage).
//!
//! # Why a buddy quadtree
//!
//! The allocator is a buddy system on a quadtree: the atlas is the root node, each node splits
//! into four aligned children of half the side, and a tile of side `t` is always a node, so it
//! sits at a position aligned to `t`. Freeing a tile merges it with its three buddies whenever
//! they are all free, all the way up. With power-of-two tiers this is exact:
//!
//! - a freed pair always merges back, so after freeing everything the atlas is one free block
//!   again; there is none of the slow fragmentation of shelf or skyline packers;
//! - a pair of side `t` fits if and only if two aligned `t`-squares are free, and
//!   [`AtlasAllocator::allocate_pair`] then finds them (it takes the smallest free block that
//!   fits, so a big free block is split only when no smaller one will do);
//! - it is deterministic: the free blocks of each tier are kept in Z-order (top-left, top-right,
//!   bottom-left, bottom-right, recursively), the first fitting one is taken, and the state
//!   depends only on the set of live tiles, not on the order things were freed in. The first
//!   pairs fill the atlas from its top-left corner.
//!
//! Everything is bookkeeping on a few sorted sets of free blocks (one set per tier), never per
//! texel, so atlases of side 2¹⁵ and beyond cost next to nothing.
//!
//! # When the atlas is full
//!
//! [`FullAtlasPolicy`] says what to do when no pair of the requested side fits:
//! [`FullAtlasPolicy::Error`] fails with [`AtlasError::Full`];
//! [`FullAtlasPolicy::Downgrade`] tries each smaller tier down to `min_tile` first, so a light
//! gets a coarser shadow instead of none. A failed allocation leaves nothing allocated.
//!
//! This module is CPU-side only: it hands out texel rectangles. The caller checks the atlas side
//! against the device ([`AtlasAllocator::with_limit`]) and renders each hemisphere into its tile.

use std::collections::{BTreeMap, BTreeSet};

/// A square tile inside the atlas, in texels; (x, y) is its top-left texel.
///
/// `x` grows to the right and `y` grows down, as texture coordinates do. The tile covers texels
/// `x..x + size` by `y..y + size`. Tiles from [`AtlasAllocator`] are aligned: `x` and `y` are
/// multiples of `size`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TileRect {
    /// Column of the tile's left-most texels.
    pub x: u32,
    /// Row of the tile's top-most texels.
    pub y: u32,
    /// Side of the tile in texels.
    pub size: u32,
}

impl TileRect {
    /// Whether the two tiles share at least one texel.
    ///
    /// Tiles that only touch along an edge or at a corner do not overlap, and a tile of side 0
    /// overlaps nothing. Exact for any `u32` values (no overflow).
    pub fn overlaps(&self, other: &TileRect) -> bool {
        fn spans_meet(a: u32, a_len: u32, b: u32, b_len: u32) -> bool {
            let (a, a_end) = (u64::from(a), u64::from(a) + u64::from(a_len));
            let (b, b_end) = (u64::from(b), u64::from(b) + u64::from(b_len));
            // Both spans non-empty, and each starts before the other ends.
            a < a_end && b < b_end && a < b_end && b < a_end
        }
        spans_meet(self.x, self.size, other.x, other.size)
            && spans_meet(self.y, self.size, other.y, other.size)
    }

    /// Texels covered by the tile.
    fn area(&self) -> u64 {
        u64::from(self.size) * u64::from(self.size)
    }
}

/// The tiles of one light: two for a point light, one for a spot.
///
/// Both tiles have the same side. `front` holds the front hemisphere (light-space `d.z ≥ 0`;
/// a spot's cone), `back` the back hemisphere, as defined in `docs/design.md` "Conventions";
/// a spot light has no back tile.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LightTiles {
    /// Tile of the front hemisphere's paraboloid map (a spot's one tile).
    pub front: TileRect,
    /// Tile of the back hemisphere's paraboloid map; `None` for a spot.
    pub back: Option<TileRect>,
}

impl LightTiles {
    /// Side of each tile, in texels.
    pub fn size(&self) -> u32 {
        self.front.size
    }

    /// The maps and their tiles, front first: (front, back) for a point light, the front
    /// alone for a spot.
    pub fn maps(&self) -> impl Iterator<Item = (crate::projection::Hemisphere, TileRect)> {
        let back = self.back.map(|b| (crate::projection::Hemisphere::Back, b));
        std::iter::once((crate::projection::Hemisphere::Front, self.front)).chain(back)
    }

    /// The tiles alone, front first.
    pub fn rects(&self) -> impl Iterator<Item = TileRect> {
        self.maps().map(|(_, t)| t)
    }

    /// Texels the tiles cover.
    pub fn texels(&self) -> u64 {
        self.rects().map(|t| t.area()).sum()
    }
}

/// What [`AtlasAllocator::allocate_pair`] does when no pair of the requested size fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FullAtlasPolicy {
    /// Fail with [`AtlasError::Full`].
    #[default]
    Error,
    /// Try each smaller power-of-two tier down to `min_tile` (inclusive) before failing with
    /// [`AtlasError::Full`]. `min_tile` must be a power of two; one larger than the requested
    /// tile means only the requested tile is tried.
    Downgrade {
        /// Smallest tile side, in texels, that the light will accept.
        min_tile: u32,
    },
}

/// Errors from the atlas allocator.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum AtlasError {
    /// An atlas or tile side is not a power of two (or is zero).
    #[error("{what} is {value}, which is not a power of two; pick a power of two such as 256, 512 or 1024")]
    NotPowerOfTwo {
        /// Which argument was wrong: `"atlas size"`, `"tile size"` or `"min_tile"`.
        what: &'static str,
        /// The value given.
        value: u32,
    },
    /// The requested tile is larger than the atlas.
    #[error("tile side {tile} is larger than the atlas side {atlas}; request tiles of at most half the atlas side (each light needs two) or make the atlas larger")]
    TileLargerThanAtlas {
        /// Requested tile side, in texels.
        tile: u32,
        /// Atlas side, in texels.
        atlas: u32,
    },
    /// No room for two tiles of the requested side, nor of any smaller tier the policy allowed.
    #[error("the shadow atlas has no room for two tiles of side {requested} (smallest tile side tried: {smallest_tried}); use a larger atlas, request smaller tiles, or allocate with FullAtlasPolicy::Downgrade (and a lower min_tile)")]
    Full {
        /// Tile side that was asked for, in texels.
        requested: u32,
        /// Smallest tile side that was tried, in texels.
        smallest_tried: u32,
    },
    /// The atlas side is larger than the device's `max_texture_dimension_2d`.
    #[error("atlas side {size} is larger than the device's max_texture_dimension_2d of {max}; pick a power-of-two atlas side of at most {max}")]
    TooLargeForDevice {
        /// Requested atlas side, in texels.
        size: u32,
        /// The device's `max_texture_dimension_2d`.
        max: u32,
    },
    /// The tiles to free are not a live pair of this allocator (a double free, or foreign tiles).
    #[error("{tiles:?} is not a live pair of this atlas (already freed, or not from this allocator); free each pair returned by allocate_pair exactly once")]
    NotAllocated {
        /// The pair that was passed in.
        tiles: LightTiles,
    },
}

/// Power-of-two square tile allocator for a shadow atlas (a buddy quadtree, see the module docs).
///
/// Hands out [`LightTiles`] pairs inside a square of side [`size`](Self::size) texels. Live tiles
/// never overlap, and every tile lies inside the atlas, aligned to its own side.
#[derive(Clone, Debug)]
pub struct AtlasAllocator {
    /// Atlas side in texels, a power of two.
    size: u32,
    /// `free[level]`: free blocks of side `size >> level`, keyed by the Z-order (Morton) code of
    /// their top-left texel. Invariant: no four buddies are all free (they would have merged),
    /// so these sets are the unique maximal aligned decomposition of the free texels.
    free: Vec<BTreeSet<u64>>,
    /// Live pairs, keyed by their front tile's (x, y): live tiles are disjoint, so that is unique.
    live: BTreeMap<(u32, u32), LightTiles>,
    /// Texels covered by live tiles.
    live_texels: u64,
}

impl AtlasAllocator {
    /// Makes an empty allocator for a square atlas of side `size` texels.
    ///
    /// # Errors
    ///
    /// [`AtlasError::NotPowerOfTwo`] if `size` is zero or not a power of two.
    pub fn new(size: u32) -> Result<Self, AtlasError> {
        if !size.is_power_of_two() {
            return Err(AtlasError::NotPowerOfTwo {
                what: "atlas size",
                value: size,
            });
        }
        let levels = size.trailing_zeros() as usize + 1;
        let mut atlas = Self {
            size,
            free: vec![BTreeSet::new(); levels],
            live: BTreeMap::new(),
            live_texels: 0,
        };
        atlas.clear();
        Ok(atlas)
    }

    /// Like [`new`](Self::new), and checks that `size` fits the device's texture limit too.
    ///
    /// `max_texture_dimension_2d` is the device's limit of that name (`wgpu::Limits`), in texels.
    ///
    /// # Errors
    ///
    /// [`AtlasError::NotPowerOfTwo`] if `size` is zero or not a power of two;
    /// [`AtlasError::TooLargeForDevice`] if `size > max_texture_dimension_2d`.
    pub fn with_limit(size: u32, max_texture_dimension_2d: u32) -> Result<Self, AtlasError> {
        let atlas = Self::new(size)?;
        if size > max_texture_dimension_2d {
            return Err(AtlasError::TooLargeForDevice {
                size,
                max: max_texture_dimension_2d,
            });
        }
        Ok(atlas)
    }

    /// Side of the atlas in texels.
    pub fn size(&self) -> u32 {
        self.size
    }

    /// Allocates two tiles of side `tile` texels for one light (or smaller ones, per `policy`).
    ///
    /// Returns the pair; both tiles have the same side, lie inside the atlas, are aligned to
    /// their side and overlap no live tile. The pair fits whenever two aligned free squares of
    /// that side exist. Among free blocks the smallest that fits is used, the first in Z-order
    /// (from the top-left) among those, so placement is deterministic. Never panics.
    ///
    /// # Errors
    ///
    /// - [`AtlasError::NotPowerOfTwo`] if `tile`, or the policy's `min_tile`, is zero or not a
    ///   power of two;
    /// - [`AtlasError::TileLargerThanAtlas`] if `tile > self.size()`;
    /// - [`AtlasError::Full`] if no tier the policy allows has room for two tiles. Nothing is
    ///   left allocated then (no half pair).
    pub fn allocate_pair(&mut self, tile: u32, policy: FullAtlasPolicy) -> Result<LightTiles, AtlasError> {
        self.allocate(tile, 2, policy)
    }

    /// Allocates one tile of side `tile` texels for a spot light (or a smaller one, per
    /// `policy`): [`allocate_pair`](Self::allocate_pair) with no back tile (`back` is `None`),
    /// under the same rules and errors. Free it with [`free_pair`](Self::free_pair).
    ///
    /// # Errors
    /// As [`allocate_pair`](Self::allocate_pair).
    pub fn allocate_single(&mut self, tile: u32, policy: FullAtlasPolicy) -> Result<LightTiles, AtlasError> {
        self.allocate(tile, 1, policy)
    }

    /// Allocates `maps` (1 or 2) tiles of side `tile`: the tiles of a light of that many maps.
    pub(crate) fn allocate(
        &mut self,
        tile: u32,
        maps: u32,
        policy: FullAtlasPolicy,
    ) -> Result<LightTiles, AtlasError> {
        if !tile.is_power_of_two() {
            return Err(AtlasError::NotPowerOfTwo {
                what: "tile size",
                value: tile,
            });
        }
        if tile > self.size {
            return Err(AtlasError::TileLargerThanAtlas {
                tile,
                atlas: self.size,
            });
        }
        let smallest = match policy {
            FullAtlasPolicy::Error => tile,
            FullAtlasPolicy::Downgrade { min_tile } => {
                if !min_tile.is_power_of_two() {
                    return Err(AtlasError::NotPowerOfTwo {
                        what: "min_tile",
                        value: min_tile,
                    });
                }
                min_tile.min(tile)
            }
        };

        let mut side = tile;
        loop {
            if let Some(front) = self.take_block(side) {
                let back = if maps >= 2 { self.take_block(side) } else { None };
                if maps < 2 || back.is_some() {
                    let tiles = LightTiles { front, back };
                    self.live.insert((front.x, front.y), tiles);
                    self.live_texels += tiles.texels();
                    return Ok(tiles);
                }
                // Only one tile of this side fits: give it back. Merging undoes the split
                // exactly, so the free sets are as before.
                self.return_block(front);
            }
            if side == smallest {
                return Err(AtlasError::Full {
                    requested: tile,
                    smallest_tried: smallest,
                });
            }
            side /= 2;
        }
    }

    /// Frees the tiles returned by [`allocate_pair`](Self::allocate_pair) or
    /// [`allocate_single`](Self::allocate_single), merging free buddies back into larger
    /// blocks.
    ///
    /// # Errors
    ///
    /// [`AtlasError::NotAllocated`] if `tiles` is not a live pair of this allocator (freed
    /// already, never allocated here, or front and back mixed up); nothing changes then.
    pub fn free_pair(&mut self, tiles: LightTiles) -> Result<(), AtlasError> {
        let key = (tiles.front.x, tiles.front.y);
        if self.live.get(&key) != Some(&tiles) {
            return Err(AtlasError::NotAllocated { tiles });
        }
        self.live.remove(&key);
        self.live_texels -= tiles.texels();
        for t in tiles.rects() {
            self.return_block(t);
        }
        Ok(())
    }

    /// Live tiles, each live light contributing its front and (for a pair) back tile; in no
    /// promised order.
    pub fn live_tiles(&self) -> Vec<TileRect> {
        self.live.values().flat_map(|pair| pair.rects()).collect()
    }

    /// Number of atlas texels not covered by a live tile.
    pub fn free_texels(&self) -> u64 {
        u64::from(self.size) * u64::from(self.size) - self.live_texels
    }

    /// Frees every pair: the whole atlas becomes one free block again.
    pub fn clear(&mut self) {
        for level in &mut self.free {
            level.clear();
        }
        self.free[0].insert(0);
        self.live.clear();
        self.live_texels = 0;
    }

    /// Tree level of blocks of side `side` (a power of two ≤ `self.size`); the root is level 0.
    fn level_of(&self, side: u32) -> usize {
        (self.size.trailing_zeros() - side.trailing_zeros()) as usize
    }

    /// Takes the first free aligned square of side `side` (a power of two ≤ `self.size`) out of
    /// the smallest free block that holds one, splitting that block as needed; `None` if none.
    fn take_block(&mut self, side: u32) -> Option<TileRect> {
        let target = self.level_of(side);
        // Smallest free block that fits: the deepest non-empty level at or above the target.
        let mut level = (0..=target).rev().find(|&l| !self.free[l].is_empty())?;
        // The level is non-empty (just checked), so pop_first yields a block.
        let code = self.free[level].pop_first()?;
        let (x, y) = morton_decode(code);
        // Split down to the target, keeping the top-left child and freeing its three buddies.
        while level < target {
            level += 1;
            let half = self.size >> level;
            let buddies = &mut self.free[level];
            buddies.insert(morton_encode(x + half, y));
            buddies.insert(morton_encode(x, y + half));
            buddies.insert(morton_encode(x + half, y + half));
        }
        Some(TileRect { x, y, size: side })
    }

    /// Puts a block taken by [`take_block`](Self::take_block) back, merging it with its buddies
    /// as long as all four of a parent's children are free.
    fn return_block(&mut self, block: TileRect) {
        let (mut x, mut y, mut side) = (block.x, block.y, block.size);
        let mut level = self.level_of(side);
        while level > 0 {
            // level > 0 means side < self.size ≤ 2^31, so 2 * side does not overflow.
            let parent = 2 * side;
            let (px, py) = (x - x % parent, y - y % parent);
            let buddies = [(px, py), (px + side, py), (px, py + side), (px + side, py + side)]
                .map(|(bx, by)| morton_encode(bx, by));
            let own = morton_encode(x, y);
            let free = &mut self.free[level];
            if !buddies.iter().all(|code| *code == own || free.contains(code)) {
                break;
            }
            for code in buddies {
                free.remove(&code);
            }
            (x, y, side) = (px, py, parent);
            level -= 1;
        }
        self.free[level].insert(morton_encode(x, y));
    }
}

/// Spreads the bits of `v` to the even bit positions of a `u64`.
fn spread_bits(v: u32) -> u64 {
    let mut v = u64::from(v);
    v = (v | (v << 16)) & 0x0000_ffff_0000_ffff;
    v = (v | (v << 8)) & 0x00ff_00ff_00ff_00ff;
    v = (v | (v << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
    v = (v | (v << 2)) & 0x3333_3333_3333_3333;
    v = (v | (v << 1)) & 0x5555_5555_5555_5555;
    v
}

/// Inverse of [`spread_bits`]: gathers the even bits of `v`.
fn gather_bits(v: u64) -> u32 {
    let mut v = v & 0x5555_5555_5555_5555;
    v = (v | (v >> 1)) & 0x3333_3333_3333_3333;
    v = (v | (v >> 2)) & 0x0f0f_0f0f_0f0f_0f0f;
    v = (v | (v >> 4)) & 0x00ff_00ff_00ff_00ff;
    v = (v | (v >> 8)) & 0x0000_ffff_0000_ffff;
    v = (v | (v >> 16)) & 0x0000_0000_ffff_ffff;
    // Only the low 32 bits can be set after the last step.
    v as u32
}

/// Z-order code of a texel: y bits above x bits, so siblings sort top-left, top-right,
/// bottom-left, bottom-right, and aligned blocks of one side sort in quadtree order.
fn morton_encode(x: u32, y: u32) -> u64 {
    spread_bits(x) | (spread_bits(y) << 1)
}

/// Inverse of [`morton_encode`].
fn morton_decode(code: u64) -> (u32, u32) {
    (gather_bits(code), gather_bits(code >> 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Small deterministic PRNG (xorshift64*), so failures reproduce.
    struct XorShift(u64);

    impl XorShift {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }

        /// Uniform-ish integer in `0..n` (n > 0).
        fn below(&mut self, n: u64) -> u64 {
            (self.next() >> 11) % n
        }
    }

    fn tile(x: u32, y: u32, size: u32) -> TileRect {
        TileRect { x, y, size }
    }

    fn pair(front: TileRect, back: TileRect) -> LightTiles {
        LightTiles {
            front,
            back: Some(back),
        }
    }

    const ERROR: FullAtlasPolicy = FullAtlasPolicy::Error;

    fn downgrade(min_tile: u32) -> FullAtlasPolicy {
        FullAtlasPolicy::Downgrade { min_tile }
    }

    /// Independent occupancy model, built from `live_tiles()` alone: a grid of `cell`-sized cells
    /// (`cell` ≤ every tile side used) and, per tier, which aligned squares are entirely free.
    struct Occupancy {
        size: u32,
        cell: u32,
        /// `free[k]`: row-major flags for aligned squares of side `cell << k`.
        free: Vec<Vec<bool>>,
    }

    impl Occupancy {
        /// Checks the allocator's invariants and returns the model.
        ///
        /// Asserts: every live tile is inside the atlas and aligned to its side, no two live
        /// tiles overlap, and `free_texels` equals size² minus the live area.
        fn check(atlas: &AtlasAllocator, cell: u32) -> Self {
            let size = atlas.size();
            let n = (size / cell) as usize;
            let mut covered = vec![false; n * n];
            let mut live_area = 0u64;
            for t in atlas.live_tiles() {
                assert!(t.size >= cell && t.size.is_power_of_two(), "bad side: {t:?}");
                assert!(
                    u64::from(t.x) + u64::from(t.size) <= u64::from(size)
                        && u64::from(t.y) + u64::from(t.size) <= u64::from(size),
                    "tile outside the {size} atlas: {t:?}"
                );
                assert!(t.x % t.size == 0 && t.y % t.size == 0, "unaligned tile: {t:?}");
                live_area += t.area();
                let (cx, cy, k) = (
                    (t.x / cell) as usize,
                    (t.y / cell) as usize,
                    (t.size / cell) as usize,
                );
                for row in cy..cy + k {
                    for col in cx..cx + k {
                        assert!(!covered[row * n + col], "live tiles overlap at {t:?}");
                        covered[row * n + col] = true;
                    }
                }
            }
            assert_eq!(
                atlas.free_texels(),
                u64::from(size) * u64::from(size) - live_area,
                "free_texels disagrees with the live tiles"
            );

            let mut free = vec![covered.iter().map(|c| !c).collect::<Vec<_>>()];
            let mut side = n;
            while side > 1 {
                let prev = free.last().expect("starts non-empty");
                let half = side / 2;
                let mut next = vec![false; half * half];
                for row in 0..half {
                    for col in 0..half {
                        let at = |r: usize, c: usize| prev[r * side + c];
                        next[row * half + col] = at(2 * row, 2 * col)
                            && at(2 * row, 2 * col + 1)
                            && at(2 * row + 1, 2 * col)
                            && at(2 * row + 1, 2 * col + 1);
                    }
                }
                free.push(next);
                side = half;
            }
            Self { size, cell, free }
        }

        /// How many aligned squares of side `t` are entirely free.
        fn free_squares(&self, t: u32) -> usize {
            let k = (t / self.cell).trailing_zeros() as usize;
            self.free[k].iter().filter(|f| **f).count()
        }

        /// The tier a correct allocator must return for `tile` under `policy`, or `None` if a
        /// correct allocator must report Full.
        fn expected_tier(&self, tile: u32, policy: FullAtlasPolicy) -> Option<u32> {
            assert!(tile <= self.size);
            let smallest = match policy {
                FullAtlasPolicy::Error => tile,
                FullAtlasPolicy::Downgrade { min_tile } => min_tile.min(tile),
            };
            let mut t = tile;
            loop {
                if self.free_squares(t) >= 2 {
                    return Some(t);
                }
                if t == smallest {
                    return None;
                }
                t /= 2;
            }
        }
    }

    /// Runs `steps` random allocate/free/clear operations, checking everything after each.
    fn random_sequence(seed: u64, size: u32, min_tile: u32, max_tile: u32, steps: usize) {
        let mut rng = XorShift(seed);
        let mut atlas = AtlasAllocator::new(size).unwrap();
        let mut pairs: Vec<LightTiles> = Vec::new();
        let tiers = (max_tile / min_tile).trailing_zeros() as u64 + 1;
        let (mut allocated, mut full, mut downgraded) = (0, 0, 0);

        for step in 0..steps {
            let model = Occupancy::check(&atlas, min_tile);
            let op = rng.below(1000);
            if op < 600 || pairs.is_empty() {
                let tile = min_tile << rng.below(tiers);
                let policy = if rng.below(2) == 0 {
                    ERROR
                } else {
                    // Sometimes above `tile`, which must mean "only `tile`".
                    downgrade(min_tile << rng.below(tiers))
                };
                let before_free = atlas.free_texels();
                let before_live = atlas.live_tiles();
                match (
                    atlas.allocate_pair(tile, policy),
                    model.expected_tier(tile, policy),
                ) {
                    (Ok(got), Some(tier)) => {
                        assert_eq!(got.size(), tier, "step {step}: wrong tier for {tile} {policy:?}");
                        assert_eq!(got.front.size, got.back.unwrap().size);
                        assert_ne!(got.front, got.back.unwrap());
                        if tier < tile {
                            downgraded += 1;
                        }
                        allocated += 1;
                        pairs.push(got);
                    }
                    (
                        Err(AtlasError::Full {
                            requested,
                            smallest_tried,
                        }),
                        None,
                    ) => {
                        assert_eq!(requested, tile);
                        let smallest = match policy {
                            FullAtlasPolicy::Error => tile,
                            FullAtlasPolicy::Downgrade { min_tile } => min_tile.min(tile),
                        };
                        assert_eq!(smallest_tried, smallest);
                        assert_eq!(atlas.free_texels(), before_free, "step {step}: Full leaked");
                        assert_eq!(atlas.live_tiles(), before_live, "step {step}: Full changed state");
                        full += 1;
                    }
                    (got, want) => {
                        panic!("step {step}: allocate_pair({tile}, {policy:?}) = {got:?}, a pair of {want:?} fits")
                    }
                }
            } else if op < 998 {
                let index = rng.below(pairs.len() as u64) as usize;
                let gone = pairs.swap_remove(index);
                atlas.free_pair(gone).unwrap();
                if rng.below(8) == 0 {
                    let before = atlas.live_tiles();
                    assert_eq!(
                        atlas.free_pair(gone),
                        Err(AtlasError::NotAllocated { tiles: gone })
                    );
                    assert_eq!(atlas.live_tiles(), before);
                }
            } else {
                atlas.clear();
                pairs.clear();
                assert_eq!(atlas.free_texels(), u64::from(size) * u64::from(size));
                // An empty atlas must take the largest pair the test uses.
                pairs.push(atlas.allocate_pair(max_tile, ERROR).unwrap());
            }

            if step % 64 == 0 {
                // Cross-check with TileRect::overlaps, pairwise.
                let live = atlas.live_tiles();
                for (i, a) in live.iter().enumerate() {
                    for b in &live[i + 1..] {
                        assert!(!a.overlaps(b), "step {step}: {a:?} overlaps {b:?}");
                    }
                }
            }
        }
        Occupancy::check(&atlas, min_tile);
        // The sequence must have exercised every path, or it tests little.
        assert!(allocated > steps / 4, "only {allocated} allocations");
        assert!(full > steps / 50, "only {full} Full results");
        assert!(downgraded > steps / 100, "only {downgraded} downgrades");

        // Freeing everything, in a random order, merges back to one block.
        while !pairs.is_empty() {
            let index = rng.below(pairs.len() as u64) as usize;
            atlas.free_pair(pairs.swap_remove(index)).unwrap();
        }
        assert_eq!(atlas.free_texels(), u64::from(size) * u64::from(size));
        assert_eq!(
            atlas.allocate_pair(size / 2, ERROR).unwrap(),
            pair(tile(0, 0, size / 2), tile(size / 2, 0, size / 2))
        );
    }

    #[test]
    fn random_sequences_keep_tiles_disjoint_aligned_and_exact() {
        random_sequence(0x9e37_79b9_7f4a_7c15, 1024, 16, 256, 4000);
        random_sequence(0xdead_beef_cafe_f00d, 4096, 64, 1024, 4000);
        // Tiles down to one texel, and tiles of half the atlas.
        random_sequence(0x0123_4567_89ab_cdef, 64, 1, 32, 3000);
    }

    #[test]
    fn tile_rect_overlaps_is_half_open() {
        let a = tile(0, 0, 4);
        assert!(a.overlaps(&a));
        assert!(a.overlaps(&tile(3, 3, 4)));
        assert!(a.overlaps(&tile(1, 1, 1)), "containment overlaps");
        assert!(tile(1, 1, 1).overlaps(&a));
        assert!(!a.overlaps(&tile(4, 0, 4)), "edge contact is not overlap");
        assert!(!a.overlaps(&tile(0, 4, 4)));
        assert!(!a.overlaps(&tile(4, 4, 4)), "corner contact is not overlap");
        assert!(!a.overlaps(&tile(2, 2, 0)), "an empty tile overlaps nothing");
        let far = tile(u32::MAX - 1, u32::MAX - 1, 1 << 31);
        assert!(
            far.overlaps(&tile(u32::MAX, u32::MAX, 1)),
            "no overflow near u32::MAX"
        );
        assert!(!far.overlaps(&a));
    }

    #[test]
    fn first_pairs_fill_from_the_top_left() {
        let mut atlas = AtlasAllocator::new(1024).unwrap();
        let first = atlas.allocate_pair(256, ERROR).unwrap();
        assert_eq!(first, pair(tile(0, 0, 256), tile(256, 0, 256)));
        assert_eq!(first.size(), 256);
        let second = atlas.allocate_pair(256, ERROR).unwrap();
        assert_eq!(second, pair(tile(0, 256, 256), tile(256, 256, 256)));
        // Same operations, same result.
        let mut again = AtlasAllocator::new(1024).unwrap();
        assert_eq!(again.allocate_pair(256, ERROR).unwrap(), first);
        assert_eq!(again.allocate_pair(256, ERROR).unwrap(), second);
    }

    #[test]
    fn exact_fill_then_full_then_reuse_same_place() {
        let mut atlas = AtlasAllocator::new(1024).unwrap();
        let top = atlas.allocate_pair(512, ERROR).unwrap();
        let bottom = atlas.allocate_pair(512, ERROR).unwrap();
        assert_eq!(top, pair(tile(0, 0, 512), tile(512, 0, 512)));
        assert_eq!(bottom, pair(tile(0, 512, 512), tile(512, 512, 512)));
        assert_eq!(atlas.free_texels(), 0);

        assert_eq!(
            atlas.allocate_pair(512, ERROR),
            Err(AtlasError::Full {
                requested: 512,
                smallest_tried: 512
            })
        );
        assert_eq!(
            atlas.allocate_pair(512, downgrade(1)),
            Err(AtlasError::Full {
                requested: 512,
                smallest_tried: 1
            })
        );
        assert_eq!(
            atlas.allocate_pair(1, ERROR),
            Err(AtlasError::Full {
                requested: 1,
                smallest_tried: 1
            })
        );
        assert_eq!(atlas.free_texels(), 0);

        atlas.free_pair(top).unwrap();
        assert_eq!(atlas.free_texels(), 2 * 512 * 512);
        assert_eq!(atlas.allocate_pair(512, ERROR).unwrap(), top);
        assert_eq!(atlas.free_texels(), 0);
    }

    #[test]
    fn downgrade_returns_smaller_tier_when_only_small_room_remains() {
        let mut atlas = AtlasAllocator::new(1024).unwrap();
        // Top half: one 512 pair. Bottom-left 512 square: two 256 pairs (the second goes into
        // the 256 squares the first one's split left free, not into the bottom-right 512).
        atlas.allocate_pair(512, ERROR).unwrap();
        let left = atlas.allocate_pair(256, ERROR).unwrap();
        assert_eq!(left, pair(tile(0, 512, 256), tile(256, 512, 256)));
        let below = atlas.allocate_pair(256, ERROR).unwrap();
        assert_eq!(below, pair(tile(0, 768, 256), tile(256, 768, 256)));

        assert_eq!(
            atlas.allocate_pair(512, ERROR),
            Err(AtlasError::Full {
                requested: 512,
                smallest_tried: 512
            })
        );
        let small = atlas.allocate_pair(512, downgrade(64)).unwrap();
        assert_eq!(small, pair(tile(512, 512, 256), tile(768, 512, 256)));
        assert_eq!(small.size(), 256);
        assert_eq!(small.front.size, small.back.unwrap().size);

        // Split one of the two remaining 256 squares with a 128 pair: one 256 and two 128 free.
        let quarter = atlas.allocate_pair(128, ERROR).unwrap();
        assert_eq!(quarter, pair(tile(512, 768, 128), tile(640, 768, 128)));
        // No 256 pair fits; the 128 pair goes into the 128 squares, keeping the 256 whole.
        let eighth = atlas.allocate_pair(256, downgrade(128)).unwrap();
        assert_eq!(eighth, pair(tile(512, 896, 128), tile(640, 896, 128)));
        assert_eq!(eighth.front.size, eighth.back.unwrap().size);
        // One 256 square left (768, 768): a 256 pair never fits, min_tile stops at 256.
        assert_eq!(
            atlas.allocate_pair(512, downgrade(256)),
            Err(AtlasError::Full {
                requested: 512,
                smallest_tried: 256
            })
        );
        let last = atlas.allocate_pair(512, downgrade(8)).unwrap();
        assert_eq!(last, pair(tile(768, 768, 128), tile(896, 768, 128)));

        // Freeing a 256 pair makes room for a 256 pair in exactly that place again.
        atlas.free_pair(left).unwrap();
        assert_eq!(atlas.allocate_pair(512, downgrade(16)).unwrap(), left);
    }

    #[test]
    fn downgrade_with_min_tile_above_tile_tries_only_tile() {
        let mut atlas = AtlasAllocator::new(256).unwrap();
        // Top half: a 128 pair. Bottom-left 128 square: a 64 pair. Free: the bottom-right 128
        // square and two 64 squares, so no 128 pair fits but 64 pairs do.
        atlas.allocate_pair(128, ERROR).unwrap();
        atlas.allocate_pair(64, ERROR).unwrap();
        assert_eq!(
            atlas.allocate_pair(128, downgrade(1024)),
            Err(AtlasError::Full {
                requested: 128,
                smallest_tried: 128
            })
        );
        assert_eq!(atlas.allocate_pair(64, downgrade(1024)).unwrap().size(), 64);
    }

    #[test]
    fn full_leaks_nothing() {
        let mut atlas = AtlasAllocator::new(1024).unwrap();
        atlas.allocate_pair(512, ERROR).unwrap();
        atlas.allocate_pair(256, ERROR).unwrap();
        atlas.allocate_pair(256, ERROR).unwrap();
        // Both 256 pairs went to the bottom-left 512 square; the bottom-right one is free, so the
        // first 512 tile of a pair fits and the second does not.
        let live = atlas.live_tiles();
        assert_eq!(atlas.free_texels(), 512 * 512);
        for policy in [ERROR, downgrade(512), downgrade(4096)] {
            assert!(matches!(
                atlas.allocate_pair(512, policy),
                Err(AtlasError::Full { .. })
            ));
            assert_eq!(atlas.free_texels(), 512 * 512, "{policy:?} leaked a half pair");
            assert_eq!(atlas.live_tiles(), live);
        }
        // The 512 square is still whole: a 256 pair lands at its top-left.
        assert_eq!(
            atlas.allocate_pair(256, ERROR).unwrap(),
            pair(tile(512, 512, 256), tile(768, 512, 256))
        );
    }

    #[test]
    fn double_free_is_rejected_and_changes_nothing() {
        let mut atlas = AtlasAllocator::new(512).unwrap();
        let a = atlas.allocate_pair(128, ERROR).unwrap();
        let b = atlas.allocate_pair(64, ERROR).unwrap();
        atlas.free_pair(a).unwrap();
        let (live, free) = (atlas.live_tiles(), atlas.free_texels());
        assert_eq!(atlas.free_pair(a), Err(AtlasError::NotAllocated { tiles: a }));
        assert_eq!((atlas.live_tiles(), atlas.free_texels()), (live.clone(), free));

        // Foreign pairs: front and back swapped, a made-up tile, a pair mixing two lights.
        let swapped = pair(b.back.unwrap(), b.front);
        let made_up = pair(tile(256, 256, 64), tile(320, 256, 64));
        let mixed = pair(b.front, tile(0, 0, 64));
        for foreign in [swapped, made_up, mixed] {
            assert_eq!(
                atlas.free_pair(foreign),
                Err(AtlasError::NotAllocated { tiles: foreign })
            );
            assert_eq!((atlas.live_tiles(), atlas.free_texels()), (live.clone(), free));
        }
        // The real pair still frees.
        atlas.free_pair(b).unwrap();
        assert_eq!(atlas.free_texels(), 512 * 512);
        assert!(atlas.live_tiles().is_empty());
    }

    #[test]
    fn bad_sizes_are_rejected() {
        for size in [0, 3, 1000, u32::MAX] {
            assert_eq!(
                AtlasAllocator::new(size).unwrap_err(),
                AtlasError::NotPowerOfTwo {
                    what: "atlas size",
                    value: size
                }
            );
        }
        let mut atlas = AtlasAllocator::new(1024).unwrap();
        for t in [0, 3, 384] {
            assert_eq!(
                atlas.allocate_pair(t, ERROR),
                Err(AtlasError::NotPowerOfTwo {
                    what: "tile size",
                    value: t
                })
            );
        }
        for min_tile in [0, 48] {
            assert_eq!(
                atlas.allocate_pair(256, downgrade(min_tile)),
                Err(AtlasError::NotPowerOfTwo {
                    what: "min_tile",
                    value: min_tile
                })
            );
        }
        assert_eq!(
            atlas.allocate_pair(2048, ERROR),
            Err(AtlasError::TileLargerThanAtlas {
                tile: 2048,
                atlas: 1024
            })
        );
        assert_eq!(
            atlas.allocate_pair(2048, downgrade(16)),
            Err(AtlasError::TileLargerThanAtlas {
                tile: 2048,
                atlas: 1024
            })
        );
        // None of that allocated anything.
        assert_eq!(atlas.free_texels(), 1024 * 1024);
        let message = AtlasError::NotPowerOfTwo {
            what: "tile size",
            value: 3,
        }
        .to_string();
        assert!(
            message.contains("tile size is 3") && message.contains("power of two"),
            "{message}"
        );
    }

    #[test]
    fn device_limit_is_checked() {
        let err = AtlasAllocator::with_limit(8192, 4096).unwrap_err();
        assert_eq!(
            err,
            AtlasError::TooLargeForDevice {
                size: 8192,
                max: 4096
            }
        );
        let message = err.to_string();
        assert!(message.contains("8192") && message.contains("4096"), "{message}");
        assert_eq!(AtlasAllocator::with_limit(4096, 4096).unwrap().size(), 4096);
        assert_eq!(AtlasAllocator::with_limit(2048, 8192).unwrap().size(), 2048);
        assert_eq!(
            AtlasAllocator::with_limit(3000, 8192).unwrap_err(),
            AtlasError::NotPowerOfTwo {
                what: "atlas size",
                value: 3000
            }
        );
    }

    #[test]
    fn full_message_says_what_to_do() {
        let message = AtlasError::Full {
            requested: 512,
            smallest_tried: 64,
        }
        .to_string();
        for needle in ["512", "64", "larger atlas", "smaller tiles", "Downgrade"] {
            assert!(message.contains(needle), "{needle:?} missing from {message:?}");
        }
    }

    #[test]
    fn freeing_everything_merges_back() {
        let mut atlas = AtlasAllocator::new(256).unwrap();
        let mut rng = XorShift(42);
        let mut pairs = Vec::new();
        // Fill with mixed small tiles until even a 1-texel pair does not fit.
        loop {
            let t = 1 << rng.below(5);
            match atlas.allocate_pair(t, downgrade(1)) {
                Ok(p) => pairs.push(p),
                Err(AtlasError::Full { .. }) => break,
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!(atlas.free_texels(), 0);
        assert!(pairs.len() > 100);
        while !pairs.is_empty() {
            let index = rng.below(pairs.len() as u64) as usize;
            atlas.free_pair(pairs.swap_remove(index)).unwrap();
        }
        assert_eq!(atlas.free_texels(), 256 * 256);
        assert_eq!(
            atlas.allocate_pair(128, ERROR).unwrap(),
            pair(tile(0, 0, 128), tile(128, 0, 128))
        );
    }

    #[test]
    fn tiny_and_huge_atlases() {
        // A one-texel atlas exists but can never hold a pair.
        let mut one = AtlasAllocator::new(1).unwrap();
        assert_eq!(
            one.allocate_pair(1, downgrade(1)),
            Err(AtlasError::Full {
                requested: 1,
                smallest_tried: 1
            })
        );
        assert_eq!(one.free_texels(), 1);
        assert_eq!(
            one.allocate_pair(2, ERROR),
            Err(AtlasError::TileLargerThanAtlas { tile: 2, atlas: 1 })
        );
        let mut two = AtlasAllocator::new(2).unwrap();
        assert_eq!(
            two.allocate_pair(1, ERROR).unwrap(),
            pair(tile(0, 0, 1), tile(1, 0, 1))
        );

        // Large atlases are bookkeeping only: one-texel tiles in a 2^15 and a 2^31 atlas.
        for size in [1 << 15, 1 << 31] {
            let mut atlas = AtlasAllocator::new(size).unwrap();
            let full = u64::from(size) * u64::from(size);
            let a = atlas.allocate_pair(1, ERROR).unwrap();
            assert_eq!(a, pair(tile(0, 0, 1), tile(1, 0, 1)));
            // The split for `a` left quarter-side buddies free beside (0, 0); b takes the first two.
            let q = size / 4;
            let b = atlas.allocate_pair(q, ERROR).unwrap();
            assert_eq!(b, pair(tile(q, 0, q), tile(0, q, q)));
            assert_eq!(atlas.free_texels(), full - 2 - 2 * u64::from(size / 4).pow(2));
            atlas.free_pair(a).unwrap();
            atlas.free_pair(b).unwrap();
            assert_eq!(atlas.free_texels(), full);
            assert_eq!(atlas.allocate_pair(size / 2, ERROR).unwrap().size(), size / 2);
        }
    }

    #[test]
    fn morton_code_round_trips_and_orders_quadrants() {
        for (x, y) in [
            (0, 0),
            (1, 0),
            (0, 1),
            (12345, 678),
            (u32::MAX, 0),
            (0, u32::MAX),
            (u32::MAX, u32::MAX),
        ] {
            assert_eq!(morton_decode(morton_encode(x, y)), (x, y));
        }
        let order = [(0, 0), (1, 0), (0, 1), (1, 1), (2, 0)].map(|(x, y)| morton_encode(x, y));
        assert!(order.windows(2).all(|w| w[0] < w[1]), "{order:?}");
    }
}
