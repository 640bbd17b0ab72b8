// dpsm exact coverage, setup, in two stages (src/exact/setup.rs has the reasons).
//
// `main`: one dispatch per batch and geometry binding (the casters on the same buffers), one
// compute thread per (triangle, hemisphere); each finds its run (one caster's consecutive maps)
// in the run table, pulls the triangle from its caster's buffers, moves it into the hemisphere's frame and takes the quick bound of its image in the
// tile (dpsm_exact_quick_bound in shaders/exact_coverage.wgsl). Then:
// - no texel centre in it: nothing;
// - at most job.direct_texels centres: the thread tests each centre's ray itself and keeps the
//   nearest hit with an atomic max of its inverted bits in the update's texel buffer, which
//   the resolve pass (shaders/pass/exact_resolve.wgsl) writes into the atlas;
// - otherwise (more centres, or a triangle too large for the quick bound): it appends the
//   triangle to the batch's list, in the records' own slots, for `refine`.
// Most triangles of a dense mesh end here, so this stage is kept small.
//
// `refine`: one thread per listed triangle (an indirect dispatch that `main` sizes) takes the
// full bound and, by the centres it holds, tests them directly, cuts the triangle into pieces
// in its own plane (more than job.split_texels: into about that many centres' worth of pieces
// each, at most DPSM_SPLIT_MAX² of them, each bounded on its own and tested
// directly or recorded with the whole triangle as its test, so the boxes follow the
// triangle's curved image), or turns its slot into a record: the covering quad in atlas clip
// space and what the texel test needs, which the depth pass draws as one instance
// (shaders/pass/shadow_exact.wgsl). A slot whose triangle needs no record of its own is left
// as an empty quad.
#import dpsm::exact_coverage
#import dpsm::vertex_pull
#import dpsm::hemisphere_params

// One record, read back as six Float32x4 instance attributes; ExactPass in src/exact/setup.rs.
// c.w = 1 marks a covering strip instead of a box (dpsm_exact_strip): its corners are
// p01.xy, p01.zw, (a.w, b.w) and (p2.y, tile.w), the last repeating the third for a triangle.
// A listed triangle waiting for `refine` holds a, b, c and, in a.w, its map's index (bits).
struct DpsmExactRecord {
    // The covering quad's lower and upper corners (atlas clip space, w = 1).
    p01: vec4<f32>,
    // x: the quad's depth, a lower bound of the triangle's (dpsm_exact_depth_floor); y: a
    // strip's fourth corner's x; zw: the tile's side in texels and its scale s.
    p2: vec4<f32>,
    // The tile's top-left texel; the light's range (metres); a strip's fourth corner's y.
    tile: vec4<f32>,
    // The triangle relative to the light, in the hemisphere's frame (metres).
    a: vec4<f32>,
    b: vec4<f32>,
    c: vec4<f32>,
}

// One dispatch of `main`: the `runs` runs from `first_run` in the run table, `threads` threads
// in all; `refine` reads the batch's fields from its first dispatch's.
struct DpsmSetupJob {
    first_run: u32,
    batch: u32,
    runs: u32,
    threads: u32,
    atlas_size: f32,
    // Where the pieces' records start in `records`, and how many fit there.
    piece_first: u32,
    piece_capacity: u32,
    // The thresholds of the direct test and of the split, in texel centres (ExactOptions).
    direct_texels: u32,
    split_texels: u32,
    // Non-zero: count the work into the counters at the front of `args` (WORK_* below).
    count_work: u32,
    // The batch's record slots: a pair that finds them full is tested directly instead.
    slot_capacity: u32,
    // The first map of the dispatch's window in `map_window` (its runs' maps lie within
    // DPSM_MAP_WINDOW of it).
    window_first: u32,
    // Non-zero for the GPU-driven update: each run holds every map of its window, and a pair
    // whose caster's bounding sphere cannot reach the map is skipped here (dpsm_map_reaches)
    // instead of by the CPU.
    cull_on_gpu: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// `args`, in words: the work counters first (texel counts 64-bit, low then high), then per
// batch BATCH_WORDS words from WORK_WORDS + BATCH_WORDS * batch: the draw-indirect arguments of
// the whole triangles' slots (one per listed triangle, so they always fit), those of the
// pieces (which a thread reserves all or none) and the `refine` dispatch's workgroup counts.
const WORK_PAIRS: u32 = 0u;
const WORK_BOUND_TEXELS: u32 = 1u;
const WORK_DIRECT_TEXELS: u32 = 3u;
const WORK_DIRECT_HITS: u32 = 5u;
const WORK_RECORDS: u32 = 7u;
const WORK_LISTED: u32 = 8u;
const WORK_OVERFLOWED: u32 = 9u;
const WORK_WORDS: u32 = 16u;
const BATCH_WORDS: u32 = 12u;
// Within a batch's words: the instance counts of its two draws, and the dispatch's x.
const SLOT_INSTANCES: u32 = 1u;
const PIECE_INSTANCES: u32 = 5u;
const REFINE_GROUPS: u32 = 8u;

// A map's texel buffer entries start at its hemisphere record's texel_base (DPSM_NO_TEXELS: the
// map has none, so every triangle is recorded).
const DPSM_NO_TEXELS: u32 = 0xffffffffu;
// Pieces per side of a cut triangle, at most (so at most 64 pieces).
const DPSM_SPLIT_MAX: u32 = 8u;
// Threads per workgroup of both stages.
const GROUP: u32 = 64u;
// Maps in `map_window` (MAP_WINDOW in src/exact/setup.rs): 64 KiB.
const DPSM_MAP_WINDOW: u32 = 1024u;

@group(0) @binding(0) var<storage, read> maps: array<DpsmHemisphereParams>;
@group(0) @binding(1) var<storage, read_write> records: array<DpsmExactRecord>;
@group(0) @binding(2) var<storage, read_write> args: array<atomic<u32>>;
// Per texel of the update's maps, map by map in rows: 0, or the inverted bits of the nearest
// depth a direct test found (non-negative floats order as their bits, so the atomic max of the
// inverted bits keeps the nearest, and a cleared buffer means no hit).
@group(0) @binding(3) var<storage, read_write> texels: array<atomic<u32>>;
// The same maps, DPSM_MAP_WINDOW of them from job.window_first, as a uniform window (a dynamic
// offset per dispatch) that `main` reads its pairs' maps through. A CPU rasterizer gathers a
// uniform buffer's words for all lanes at once and loads a storage buffer's lane by lane; on
// a GPU a run's lanes read one map, which a uniform buffer serves as well.
@group(0) @binding(4) var<uniform> map_window: array<DpsmHemisphereParams, DPSM_MAP_WINDOW>;
@group(3) @binding(0) var<uniform> job: DpsmSetupJob;
// A masked caster's alpha mask (an opaque caster binds a 1 x 1 texture here, never read).
@group(2) @binding(3) var dpsm_mask: texture_2d<f32>;
@group(2) @binding(4) var dpsm_mask_sampler: sampler;

// A triangle's mask: its corners' UVs and the cutoff; `on` is 0 for an opaque caster.
struct DpsmTriangleMask {
    ua: vec2<f32>,
    ub: vec2<f32>,
    uc: vec2<f32>,
    cutoff: f32,
    on: u32,
}

// No mask (refine's triangles are never masked: setup_pair tests a masked pair itself).
fn no_mask() -> DpsmTriangleMask {
    return DpsmTriangleMask(vec2<f32>(0.0), vec2<f32>(0.0), vec2<f32>(0.0), 0.0, 0u);
}

// Whether the mask keeps the hit of the centre ray of the texel at `pixel` of `tile` on the
// triangle (a, b, c): the UV interpolated with the hit's weights, read at the level of the
// texel's footprint (dpsm_mask_lod), against the cutoff.
fn mask_keeps(pixel: vec2<f32>, tile: vec4<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, mask: DpsmTriangleMask) -> bool {
    let d = dpsm_texel_ray(pixel, tile);
    let w = dpsm_ray_weights(d, a, b, c);
    let uv = mask.ua * w.x + mask.ub * w.y + mask.uc * w.z;
    let size = vec2<f32>(textureDimensions(dpsm_mask, 0));
    let t = dpsm_ray_triangle(d, a, b, c);
    let lod = dpsm_mask_lod(dpsm_texel_solid_angle(pixel, tile), t, d, a, b, c, mask.ua, mask.ub, mask.uc, size);
    return textureSampleLevel(dpsm_mask, dpsm_mask_sampler, uv, lod).a >= mask.cutoff;
}

// One run: `count` consecutive maps from `first` in `maps` against caster `caster`'s
// `triangles` triangles, `lanes` threads per triangle (looping over the maps) from thread
// `start` of its dispatch. `lanes` is 1 but for a masked caster of big triangles, whose
// threads share each masked pair's texel centres (mask_lanes in src/exact/setup.rs).
struct DpsmRun {
    caster: u32,
    first: u32,
    count: u32,
    triangles: u32,
    start: u32,
    lanes: u32,
    _pad1: u32,
    _pad2: u32,
}

// Every caster of the update (dpsm::vertex_pull's functions take one as a value), and the runs;
// `main` only.
@group(1) @binding(0) var<storage, read> casters: array<DpsmPullParams>;
@group(1) @binding(1) var<storage, read> run_table: array<DpsmRun>;

// The first word of this batch's arguments.
fn batch_words() -> u32 {
    return WORK_WORDS + BATCH_WORDS * job.batch;
}

// Adds v to the 32-bit counter at word e.
fn tally(e: u32, v: u32) {
    atomicAdd(&args[e], v);
}

// Adds v to the 64-bit counter at words e (low) and e + 1 (high).
fn tally64(e: u32, v: u32) {
    let old = atomicAdd(&args[e], v);
    if old + v < old {
        atomicAdd(&args[e + 1u], 1u);
    }
}

// The texel centres that the range r (dpsm_exact_texel_range, not empty) holds.
fn range_texels(r: vec4<f32>) -> f32 {
    return (r.z - r.x + 1.0) * (r.w - r.y + 1.0);
}

// Whether the setup tests the range r of map m itself.
fn is_direct(m: DpsmHemisphereParams, r: vec4<f32>) -> bool {
    return m.texel_base != DPSM_NO_TEXELS && range_texels(r) <= f32(job.direct_texels);
}

// Tests the texel centre (x, y) of map m against the triangle (a, b, c) and keeps its hit in
// the texel buffer where `mask` keeps it; 1 for a kept hit, else 0.
fn test_texel(m: DpsmHemisphereParams, x: f32, y: f32, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, mask: DpsmTriangleMask) -> u32 {
    let tile = vec4<f32>(m.tile_origin, m.tile_size, m.guard_scale);
    let side = u32(m.tile_size);
    // Texel y counts up along q.y; the atlas's rows run down.
    let row = side - 1u - u32(y);
    let pixel = m.tile_origin + vec2<f32>(x + 0.5, f32(row) + 0.5);
    let depth = dpsm_texel_depth(pixel, tile, a, b, c, m.range);
    // A hit at depth 1 is no nearer than the cleared texel, as the depth test says.
    if depth >= 0.0 && depth < 1.0 && (mask.on == 0u || mask_keeps(pixel, tile, a, b, c, mask)) {
        atomicMax(&texels[m.texel_base + row * side + u32(x)], ~bitcast<u32>(depth));
        return 1u;
    }
    return 0u;
}

// Tests every texel centre of range r in map m against the triangle (a, b, c) and keeps each
// hit that `mask` keeps in the texel buffer.
fn direct(m: DpsmHemisphereParams, r: vec4<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, mask: DpsmTriangleMask) {
    var hits = 0u;
    for (var y = r.y; y <= r.w; y += 1.0) {
        for (var x = r.x; x <= r.z; x += 1.0) {
            hits += test_texel(m, x, y, a, b, c, mask);
        }
    }
    if job.count_work != 0u {
        tally64(WORK_BOUND_TEXELS, u32(range_texels(r)));
        tally64(WORK_DIRECT_TEXELS, u32(range_texels(r)));
        tally64(WORK_DIRECT_HITS, hits);
    }
}

// The share of thread `sub` of `lanes` of direct's test (a masked pair's): every lanes-th
// centre of range r from the sub-th, in row order, through the same test_texel, so the atlas
// is the one a single thread's loop writes. Thread 0 counts the range.
fn direct_share(m: DpsmHemisphereParams, r: vec4<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, mask: DpsmTriangleMask, sub: u32, lanes: u32) {
    let width = u32(r.z - r.x) + 1u;
    let total = width * (u32(r.w - r.y) + 1u);
    var hits = 0u;
    for (var k = sub; k < total; k += lanes) {
        hits += test_texel(m, r.x + f32(k % width), r.y + f32(k / width), a, b, c, mask);
    }
    if job.count_work != 0u {
        if sub == 0u {
            tally64(WORK_BOUND_TEXELS, total);
            tally64(WORK_DIRECT_TEXELS, total);
        }
        tally64(WORK_DIRECT_HITS, hits);
    }
}

// Writes the record of box `bx` (q units, not empty) for the triangle (a, b, c) at `index`.
fn write_record(index: u32, m: DpsmHemisphereParams, bx: vec4<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) {
    let s = m.guard_scale;
    let lo = dpsm_exact_atlas_clip(bx.xy, m.tile_origin, m.tile_size, s, job.atlas_size);
    let hi = dpsm_exact_atlas_clip(bx.zw, m.tile_origin, m.tile_size, s, job.atlas_size);
    records[index] = DpsmExactRecord(
        vec4<f32>(lo, hi),
        vec4<f32>(dpsm_exact_depth_floor(a, b, c, m.range), 0.0, m.tile_size, s),
        vec4<f32>(m.tile_origin, m.range, 0.0),
        vec4<f32>(a, 0.0),
        vec4<f32>(b, 0.0),
        vec4<f32>(c, 0.0),
    );
}

// The record of range r (q box dpsm_exact_range_box) at `index`, counted.
fn record_range(index: u32, m: DpsmHemisphereParams, r: vec4<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) {
    write_record(index, m, dpsm_exact_range_box(r, m.guard_scale, m.tile_size), a, b, c);
    count_record(r);
}

// Counts a record of range r.
fn count_record(r: vec4<f32>) {
    if job.count_work != 0u {
        tally64(WORK_BOUND_TEXELS, u32(range_texels(r)));
        tally(WORK_RECORDS, 1u);
    }
}

// Writes the smallest covering strip of the triangle (a, b, c) (dpsm_exact_strip: its covering
// triangle or its band) as the record at `index` where one is smaller than the box `bx`; false
// (nothing written) where the box is the smallest. `small`: the triangle is small enough for
// the quick bound.
fn write_cover(index: u32, m: DpsmHemisphereParams, bx: vec4<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, small: bool) -> bool {
    return write_piece_cover(index, m, bx, array<vec3<f32>, 3>(a, b, c), a, b, c, small);
}

// As write_cover, for the piece `piece` of the triangle (a, b, c) (its records test the whole
// triangle): the strip covers the piece, whose box is `bx`.
fn write_piece_cover(index: u32, m: DpsmHemisphereParams, bx: vec4<f32>, piece: array<vec3<f32>, 3>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, small: bool) -> bool {
    let s = m.guard_scale;
    let strip = dpsm_exact_strip(piece[0], piece[1], piece[2], s, m.tile_size, bx, small);
    if strip.kind == DPSM_STRIP_BOX {
        return false;
    }
    let w0 = dpsm_exact_atlas_clip(strip.p0, m.tile_origin, m.tile_size, s, job.atlas_size);
    let w1 = dpsm_exact_atlas_clip(strip.p1, m.tile_origin, m.tile_size, s, job.atlas_size);
    let w2 = dpsm_exact_atlas_clip(strip.p2, m.tile_origin, m.tile_size, s, job.atlas_size);
    let w3 = dpsm_exact_atlas_clip(strip.p3, m.tile_origin, m.tile_size, s, job.atlas_size);
    records[index] = DpsmExactRecord(
        vec4<f32>(w0, w1),
        vec4<f32>(dpsm_exact_depth_floor(a, b, c, m.range), w3.x, m.tile_size, s),
        vec4<f32>(m.tile_origin, m.range, w3.y),
        vec4<f32>(a, w2.x),
        vec4<f32>(b, w2.y),
        vec4<f32>(c, 1.0),
    );
    return true;
}

// The point (i, j) of the n × n grid over the triangle (a, b, c): a + (b − a) i / n + (c − a) j / n.
fn grid_point(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, i: u32, j: u32, n: u32) -> vec3<f32> {
    let u = f32(i) / f32(n);
    let v = f32(j) / f32(n);
    return a * (1.0 - u - v) + b * u + c * v;
}

// Piece p (0 .. n²) of the n × n cut of the triangle (a, b, c): row i holds 2 (n − i) − 1
// pieces, upright ones at even positions and inverted ones between.
fn piece(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, p: u32, n: u32) -> array<vec3<f32>, 3> {
    var i = 0u;
    var k = p;
    while k >= 2u * (n - i) - 1u {
        k -= 2u * (n - i) - 1u;
        i += 1u;
    }
    let j = k / 2u;
    let upright = (k & 1u) == 0u;
    let v0 = select(grid_point(a, b, c, i + 1u, j, n), grid_point(a, b, c, i, j, n), upright);
    let v1 = select(grid_point(a, b, c, i + 1u, j + 1u, n), grid_point(a, b, c, i + 1u, j, n), upright);
    let v2 = grid_point(a, b, c, i, j + 1u, n);
    return array<vec3<f32>, 3>(v0, v1, v2);
}

// The texel range of a piece (see `piece`) in map m.
fn piece_range(m: DpsmHemisphereParams, v: array<vec3<f32>, 3>) -> vec4<f32> {
    return dpsm_exact_texel_range(v[0], v[1], v[2], m.guard_scale, m.tile_size, m.range);
}

// Reserves `count` piece records, all or none: the first one's index, or DPSM_NO_TEXELS.
fn reserve_pieces(count: u32) -> u32 {
    let word = batch_words() + PIECE_INSTANCES;
    var seen = atomicLoad(&args[word]);
    loop {
        if seen + count > job.piece_capacity {
            return DPSM_NO_TEXELS;
        }
        let swap = atomicCompareExchangeWeak(&args[word], seen, seen + count);
        if swap.exchanged {
            return job.piece_first + seen;
        }
        seen = swap.old_value;
    }
    return DPSM_NO_TEXELS;
}

// Cuts the triangle (a, b, c), whose bound holds `held` texel centres, into pieces: tests the
// small ones directly and records the others, each with the whole triangle as its test. False
// when the pieces' records do not fit (the caller records the whole triangle instead; the
// direct hits already kept are right either way).
fn split(m: DpsmHemisphereParams, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, held: f32) -> bool {
    let n = clamp(u32(ceil(sqrt(held / f32(job.split_texels)))), 2u, DPSM_SPLIT_MAX);
    var wanted = 0u;
    for (var p = 0u; p < n * n; p++) {
        let r = piece_range(m, piece(a, b, c, p, n));
        if r.x > r.z {
            continue;
        }
        if is_direct(m, r) {
            direct(m, r, a, b, c, no_mask());
        } else {
            wanted += 1u;
        }
    }
    if wanted == 0u {
        return true;
    }
    var index = reserve_pieces(wanted);
    if index == DPSM_NO_TEXELS {
        return false;
    }
    for (var p = 0u; p < n * n; p++) {
        let v = piece(a, b, c, p, n);
        let r = piece_range(m, v);
        if r.x > r.z || is_direct(m, r) {
            continue;
        }
        // The piece's covering strip where it is smaller than the piece's box.
        let small = dpsm_exact_quick_bound(v[0], v[1], v[2], m.guard_scale, dpsm_exact_margin(m.guard_scale, m.tile_size), m.range).state == DPSM_EXACT_DONE;
        if write_piece_cover(index, m, dpsm_exact_range_box(r, m.guard_scale, m.tile_size), v, a, b, c, small) {
            count_record(r);
        } else {
            record_range(index, m, r, a, b, c);
        }
        index += 1u;
    }
    return true;
}

// The world position w relative to a light at `light` turned by `turn`, in hemisphere h's
// frame (metres).
fn to_local(light: vec3<f32>, turn: vec4<f32>, h: u32, w: vec3<f32>) -> vec3<f32> {
    return dpsm_to_hemisphere(dpsm_rotate_inverse(turn, w - light), h);
}

// One (triangle, map) pair: the triangle with world corners (wa, wb, wc) of a caster of cull
// sign `cull_sign` against map `map`, read through the dispatch's window. Most pairs end at
// the facing test or the bound, so a pair reads its map's fields as it needs them rather than
// the whole record at once: loads were most of a rejected pair's cost on lavapipe
// (docs/benchmarks.md).
// A masked pair is shared by its triangle's `lanes` threads (this one is `sub`); every other
// pair has one.
fn setup_pair(wa: vec3<f32>, wb: vec3<f32>, wc: vec3<f32>, map: u32, cull_sign: i32, mask: DpsmTriangleMask, sub: u32, lanes: u32, masked: bool) {
    let w = map - job.window_first;
    let light = map_window[w].light_position;
    let turn = map_window[w].orientation;
    let h = map_window[w].hemisphere;
    let a = to_local(light, turn, h, wa);
    let b = to_local(light, turn, h, wb);
    let c = to_local(light, turn, h, wc);
    if dpsm_pull_faces_away(cull_sign, a, b, c) {
        return;
    }
    let s = map_window[w].guard_scale;
    let side = map_window[w].tile_size;
    let quick = dpsm_exact_quick_bound(a, b, c, s, dpsm_exact_margin(s, side), map_window[w].range);
    let r = dpsm_exact_snap(quick.bx, s, side);
    if quick.state == DPSM_EXACT_DONE && r.x > r.z {
        return;
    }
    let m = map_window[w];
    if masked && mask.on != 0u {
        // A masked triangle is tested here over its whole bound (the quick one, or the
        // general one where it is too large for that), never recorded: the records' depth
        // pass and refine read no masks. The CPU gives masked casters only maps with texel
        // entries.
        // Its threads share it where it has more centres than one's direct test.
        // (The clamped bound keeps the clip's code out of this stage, where lavapipe paid for
        // its size in every thread.)
        let whole = select(r, dpsm_exact_texel_range_clamped(a, b, c, s, side, m.range), quick.state != DPSM_EXACT_DONE);
        if whole.x <= whole.z {
            if job.count_work != 0u && sub == 0u {
                tally(WORK_PAIRS, 1u);
            }
            if range_texels(whole) > f32(job.direct_texels) {
                direct_share(m, whole, a, b, c, mask, sub, lanes);
            } else if sub == 0u {
                direct(m, whole, a, b, c, mask);
            }
        }
        return;
    }
    if quick.state == DPSM_EXACT_DONE {
        if job.count_work != 0u {
            tally(WORK_PAIRS, 1u);
        }
        if is_direct(m, r) {
            direct(m, r, a, b, c, no_mask());
            return;
        }
    }
    // The rest is refine's: list the triangle in the next slot and grow refine's dispatch to
    // reach it. (The batch's records are packed in the order their threads arrive; the atlas
    // does not depend on it, since the depth test keeps the nearest.)
    let words = batch_words();
    let index = atomicAdd(&args[words + SLOT_INSTANCES], 1u);
    if index >= job.slot_capacity {
        // The slots are full (the CPU sizes batches so that only a map with texel entries gets
        // here): test every centre the triangle may reach, its quick bound's or the tile's.
        let tile = vec4<f32>(0.0, 0.0, m.tile_size - 1.0, m.tile_size - 1.0);
        direct(m, select(r, tile, quick.state != DPSM_EXACT_DONE), a, b, c, no_mask());
        if job.count_work != 0u {
            tally(WORK_OVERFLOWED, 1u);
        }
        return;
    }
    atomicMax(&args[words + REFINE_GROUPS], index / GROUP + 1u);
    records[index].a = vec4<f32>(a, bitcast<f32>(map));
    records[index].b = vec4<f32>(b, 0.0);
    records[index].c = vec4<f32>(c, 0.0);
}

// What the first thread of a workgroup looked up for all of it: the workgroup's run and its
// caster (each run starts at a workgroup, see `main`).
var<workgroup> group_run: DpsmRun;
var<workgroup> group_caster: DpsmPullParams;
// The GPU-driven update's culling (job.cull_on_gpu): the maps of the run that the caster's
// bounding sphere reaches, in no particular order (the atlas does not depend on it), and how
// many there are.
var<workgroup> group_maps: array<u32, DPSM_MAP_WINDOW>;
var<workgroup> group_reached: atomic<u32>;

// A thread per triangle of each run (`lanes` of them for a masked caster's big triangles): it
// pulls the triangle once (lavapipe pays for a pull's
// scattered loads in every lane, and a pull per pair was most of the setup's time there) and
// sets it up against each of the run's maps in turn. Every run starts at a workgroup (the CPU
// rounds each run's first thread up to a multiple of GROUP), so one thread finds the run and
// reads the caster for the whole workgroup, which reads them back from workgroup memory at one
// address: the run table and the 20-odd words of the caster were otherwise loaded in each lane,
// most of a triangle's pull on lavapipe. In the GPU-driven update a run is a caster against
// every map of a window, and the workgroup culls those maps once for all its triangles, a
// GROUP-th of them per lane, before any triangle is pulled: a test per (workgroup, map) where
// a test per (triangle, map) cost the rooms' update about as much as the pairs' setup.
// Threads past their run's triangles only take part in the barriers.
//
// Two entry points: `main` for dispatches of opaque casters, `main_masked` for masked ones (a
// dispatch's casters share one geometry binding, mask included). They differ only in the
// constant `masked`, which takes the mask's code out of `main` altogether: lavapipe runs every
// branch of a kernel under masks in every thread, and the mask's sampling and shared direct
// test were a third of the 100 k-triangle update there.
@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lane: u32, @builtin(num_workgroups) groups: vec3<u32>) {
    setup_threads(wid, lane, groups, false);
}

@compute @workgroup_size(64)
fn main_masked(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lane: u32, @builtin(num_workgroups) groups: vec3<u32>) {
    setup_threads(wid, lane, groups, true);
}

fn setup_threads(wid: vec3<u32>, lane: u32, groups: vec3<u32>, masked: bool) {
    let first = (wid.x + wid.y * groups.x) * GROUP;
    if lane == 0u {
        // The last run that starts at or before this workgroup: run_table[first_run + lo].start
        // <= first < run_table[first_run + hi].start (hi = runs stands for the end). A
        // workgroup past the dispatch's threads (a two-dimensional dispatch rounds up) finds
        // the last run, past its triangles.
        var lo = 0u;
        var hi = job.runs;
        while hi - lo > 1u {
            let mid = (lo + hi) / 2u;
            if run_table[job.first_run + mid].start <= first {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        group_run = run_table[job.first_run + lo];
        group_caster = casters[group_run.caster];
        atomicStore(&group_reached, 0u);
    }
    let run = workgroupUniformLoad(&group_run);
    let pull = workgroupUniformLoad(&group_caster);
    var count = run.count;
    if job.cull_on_gpu != 0u {
        for (var step = lane; step < run.count; step += GROUP) {
            let map = run.first + step;
            if dpsm_map_reaches(pull.bounds.xyz, pull.bounds.w, map_window[map - job.window_first]) {
                group_maps[atomicAdd(&group_reached, 1u)] = map;
            }
        }
        workgroupBarrier();
        count = atomicLoad(&group_reached);
    }
    // A masked caster's triangle may have several threads (run.lanes), `sub` this one.
    let lanes = max(run.lanes, 1u);
    let tri = (first + lane - run.start) / lanes;
    let sub = (first + lane - run.start) % lanes;
    if tri < run.triangles && count > 0u {
        let va = dpsm_pull_vertex(pull, tri, 0u);
        let vb = dpsm_pull_vertex(pull, tri, 1u);
        let vc = dpsm_pull_vertex(pull, tri, 2u);
        let wa = dpsm_pull_position(pull, va);
        let wb = dpsm_pull_position(pull, vb);
        let wc = dpsm_pull_position(pull, vc);
        var mask = no_mask();
        if masked && pull.uv_format != 0u {
            mask = DpsmTriangleMask(dpsm_pull_uv(pull, va), dpsm_pull_uv(pull, vb), dpsm_pull_uv(pull, vc), pull.cutoff, 1u);
        }
        for (var step = 0u; step < count; step++) {
            var map = run.first + step;
            if job.cull_on_gpu != 0u {
                map = group_maps[step];
            }
            setup_pair(wa, wb, wc, map, pull.cull_sign, mask, sub, lanes, masked);
        }
    }
}

@compute @workgroup_size(64)
fn refine(@builtin(global_invocation_id) gid: vec3<u32>) {
    let index = gid.x;
    let words = batch_words();
    // The setup's count runs past the slots where they overflowed: the draw takes no more.
    if index == 0u {
        atomicMin(&args[words + SLOT_INSTANCES], job.slot_capacity);
    }
    if index >= min(atomicLoad(&args[words + SLOT_INSTANCES]), job.slot_capacity) {
        return;
    }
    let listed = records[index];
    let a = listed.a.xyz;
    let b = listed.b.xyz;
    let c = listed.c.xyz;
    let m = maps[bitcast<u32>(listed.a.w)];
    let r = dpsm_exact_texel_range(a, b, c, m.guard_scale, m.tile_size, m.range);
    // An empty quad, unless the whole triangle gets its own record below.
    records[index].p01 = vec4<f32>(-2.0, -2.0, -2.0, -2.0);
    // Whether the triangle is small enough for the quick bound (`main` left it for having too
    // many centres) or not (it needs the general bound).
    let small = dpsm_exact_quick_bound(a, b, c, m.guard_scale, dpsm_exact_margin(m.guard_scale, m.tile_size), m.range).state == DPSM_EXACT_DONE;
    if job.count_work != 0u {
        tally(WORK_LISTED, 1u);
        // `main` counted the pairs it bounded; not those it left to the general bound.
        if !small && r.x <= r.z {
            tally(WORK_PAIRS, 1u);
        }
    }
    if r.x > r.z {
        return;
    }
    if is_direct(m, r) {
        direct(m, r, a, b, c, no_mask());
        return;
    }
    if range_texels(r) > f32(job.split_texels) && split(m, a, b, c, range_texels(r)) {
        return;
    }
    // A triangle small enough for the quick bound, or in front, gets its covering triangle
    // or band where one is smaller than its box.
    if write_cover(index, m, dpsm_exact_range_box(r, m.guard_scale, m.tile_size), a, b, c, small) {
        count_record(r);
        return;
    }
    record_range(index, m, r, a, b, c);
}
