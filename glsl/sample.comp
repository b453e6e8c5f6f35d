#version 460
// sample: one frameless sample per invocation (thesis 3.1, 3.2.5, 3.3): choose a pixel by the
// sampling distribution, march its ray through a jittered sub-pixel position, push the sample
// into the deep buffer, and feed the tree: the leaf's hit state and its sample count.
// Only what the scene asks for is compiled in: ring work for DEPTH > 1, feedback. (Gradients
// are a stage of their own, `gradients`, which reads the finished deep buffer.)
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_KHR_shader_subgroup_vote : require

layout(constant_id = 0) const bool SHADING = false;
layout(constant_id = 1) const bool EMPTY_SPACE_SKIPPING = true;
layout(constant_id = 2) const bool HARDWARE_FILTER = false;
// 0: random (Bishop et al.), 1: tiles (every tile equally likely), 2: coherent (one tile per subgroup).
layout(constant_id = 3) const uint DISTRIBUTION = 1u;
layout(constant_id = 4) const uint DEPTH = 1u;
layout(constant_id = 6) const bool HIT_FEEDBACK = false;
layout(constant_id = 7) const bool SAMPLE_COUNTS = false;
// 0: random jitter, 1: a regular 4x4 pattern cycled by iteration.
layout(constant_id = 8) const uint JITTER_PATTERN = 0u;
// Count SIMD utilisation exactly: per subgroup the sum and the maximum of its lanes' ray steps.
layout(constant_id = 9) const bool COHERENCE = false;
// Deep-buffer colours as f16 instead of f32.
layout(constant_id = 10) const bool HALF_COLOUR = false;
// Hit feedback: a ray hits when it meets visible matter (accumulated opacity above 0), not
// just the volume's box.
layout(constant_id = 11) const bool HIT_MATTER = false;
// Coherent sampling: invocations share a tile in runs of this many, counted in
// gl_LocalInvocationIndex within a workgroup. The host sets the width the device delivers
// (probed, `frameless::subgroups`), so that on a device that numbers its lanes in invocation
// order a run is a subgroup; the choice never depends on how lanes are really grouped.
layout(constant_id = 12) const uint COHERENT_LANES = 8u;
// Sub-pixel jitter (an effect: compiled in only when the scene asks for an amplitude).
layout(constant_id = 13) const bool JITTER = false;
// The volume in a storage buffer instead of the image (see raycast.comp).
layout(constant_id = 14) const bool VOLUME_BUFFER = false;
layout(constant_id = 15) const uint VOXEL_BYTES = 1u;
layout(constant_id = 16) const bool VOLUME_NEIGHBOURS = false;
// Keep each sample's distance from the eye (what `reproject` warps it by; only when the
// scene asks for reprojection).
layout(constant_id = 17) const bool DISTANCES = false;
// The packed neighbours in bricks (their slots: `brick_slots`, volume_bindings.glsl).
layout(constant_id = 18) const bool BRICKED = false;
// Coherent runs shared among the leaves by `allocate` (sampler.allocation = "score"): the
// first run of each leaf (`run_starts`); otherwise every leaf gets the same number.
layout(constant_id = 19) const bool ALLOCATE = false;
// Bricks streamed in as samples need them (a volume larger than the device holds): the marks
// of the bricks read and missed (`brick_marks`); a leaf whose sample took a missing brick's
// mean is marked pending with the iteration + 1 (`leaf_pending`, read by `assess`).
layout(constant_id = 20) const bool STREAMED = false;
// A streamed atlas in pages (see raycast.comp).
layout(constant_id = 21) const uint ATLAS_PAGES = 1u;
layout(constant_id = 22) const uint ATLAS_PAGE_SLOTS = 1u;
// Holes first (coherent sampling after reprojection): a sample looks at up to HOLE_TRIES
// places of its tile that no other sample of the iteration takes and goes to the first whose
// pixel holds no valid sample (a hole the warp left, or a pixel never sampled), else to its
// own place.
layout(constant_id = 23) const bool HOLES_FIRST = false;
// Modelled warps (`sampler.model_lanes`): each invocation writes its ray steps and its pixel
// (`invocations`), from which `model_warps` forms warps of any width; coherent runs are then
// laid out for that width (COHERENT_LANES), as a device of that width would run them.
layout(constant_id = 26) const bool MODEL_WARPS = false;
// The transfer-function table in half pairs (lut.glsl).
layout(constant_id = 24) const bool LUT_HALF = false;
// Each step's segment through the pre-integrated table (march.glsl, `preintegrate`).
layout(constant_id = 27) const bool PREINTEGRATED = false;
// Steps lengthened where the macro cell allows (march.glsl, `MacroCells::strides`).
layout(constant_id = 28) const bool ADAPTIVE = false;
// Frameless samples are never clipped to a part of the volume (sort-last is framed).
const bool CLIPPED = false;
// The order of a coherent run's places in its tile: 0 a permutation of the tile's pixels drawn
// for the tile and iteration (a run's lanes anywhere in the tile); 1 strata: the tile's pixels
// along bands of STRATA_BAND rows, column by column, cut into as many strata as the leaf has
// samples, each sample a pixel of its own stratum (a run's lanes on neighbouring strata).
layout(constant_id = 25) const uint ORDER = 0u;
// Sort-first (`distributed::sort_first`): this renderer samples only the leaves `leaf_owned`
// marks, every sample with the index, pixel and offset the single renderer gives it, and
// lists every sample it stores (`shared_list`), which the display rank's `gather` stage
// writes into its deep buffer. Coherent sampling dispatches only the owned leaves' runs
// (`owned_runs`, push.owned_run_count of them; each invocation takes the index it has in the
// whole budget's dispatch); elsewhere the invocations of the others' leaves return at once.
layout(constant_id = 29) const bool SHARED = false;

#include "volume_bindings.glsl"
#include "raycast_common.glsl"
#include "tree.glsl"
#include "deep_buffer.glsl"

// The workgroup size; build.rs also builds the sizes of the sweep in `frameless bench`.
// variants: SAMPLE_GROUP=32,48,128,256
#ifndef SAMPLE_GROUP
#define SAMPLE_GROUP DEFAULT_SAMPLE_GROUP
#endif
layout(local_size_x = SAMPLE_GROUP) in;

#include "lut.glsl"
// Its own bindings, after the volume's (VOLUME_BINDINGS).
// The tree's node pool (TreeNode, TREE_NODE_WORDS words each) and leaf array, read as words
// through texel views (on a CPU device a gather, not a bounds-checked load per lane).
layout(set = 0, binding = 10) uniform usamplerBuffer node_quads;
layout(set = 0, binding = 11) uniform usamplerBuffer leaf_words;
layout(std430, set = 0, binding = 12) buffer DeepColour { vec4 deep_colour[]; };
layout(std430, set = 0, binding = 13) buffer DeepMeta { uvec2 deep_meta[]; };
layout(std430, set = 0, binding = 14) buffer Ring { uint ring[]; };
layout(std430, set = 0, binding = 15) buffer LeafState { uint leaf_state[]; };
layout(std430, set = 0, binding = 16) buffer LeafSamples { uint leaf_samples[]; };
#define COHERENCE_BINDING 17
#include "coherence.glsl"
layout(std430, set = 0, binding = 18) buffer DeepColourHalf { uvec2 deep_colour_half[]; };
layout(std430, set = 0, binding = 19) buffer DeepDistance { float deep_distance[]; };
layout(set = 0, binding = 20) uniform usamplerBuffer run_starts;
layout(std430, set = 0, binding = 21) buffer LeafPending { uint leaf_pending[]; };
// Per pixel, who may write it this iteration (CLAIM_STAMP_MASK in interface.glsl).
layout(std430, set = 0, binding = 22) buffer Claim { uint claim[]; };
// Per invocation of the dispatch (modelled warps only): (ray steps, pixel or NONE where
// the invocation holds no sample, the sub-pixel offset's x and y as float bits: what
// `model_lines` replays the ray from).
layout(std430, set = 0, binding = 23) writeonly buffer Invocations { uvec4 invocations[]; };
// Sort-first only: per leaf position 1 where this renderer samples the leaf, and the list of
// the samples it stored: a count, then two quads a sample, (pixel, meta.x, meta.y, 0) and
// its colour's f32 bits (SHARED_SAMPLE_QUADS in interface.glsl).
layout(set = 0, binding = 24) uniform usamplerBuffer leaf_owned;
layout(std430, set = 0, binding = 25) buffer SharedList { uint shared_count; uint shared_pad[3]; uvec4 shared_samples[]; };
// Sort-first, coherent: the owned leaves' runs by their index in the whole budget's dispatch.
layout(set = 0, binding = 26) uniform usamplerBuffer owned_runs;

layout(push_constant) uniform Push {
    uint iteration;
    uint sample_count;
    uint leaf_count;
    uint seed;
    // Coherent runs shared equally, the same for every invocation (`RunShares` on the host):
    // runs a leaf, leaves with one more, the first of those.
    uint run_share;
    uint run_extra;
    uint run_rotation;
    // Sort-first, coherent: the runs `owned_runs` holds; NONE where the whole budget is
    // dispatched (and otherwise unused).
    uint owned_run_count;
} push;

#include "march.glsl"

// Whether this sample may be stored: at most DEPTH samples of one iteration write a pixel,
// each a layer of its own, so that no two interleave their colour, meta and distance writes
// (random sampling can put several samples on one pixel; which are kept is first come).
bool claim_pixel(uint pixel) {
    uint stamp = (push.iteration & CLAIM_STAMP_MASK) << CLAIM_COUNT_BITS;
    if (DEPTH == 1u) return atomicExchange(claim[pixel], stamp) != stamp;
    uint expected = claim[pixel];
    while (true) {
        uint count = expected & CLAIM_COUNT_MASK;
        bool ours = (expected & ~CLAIM_COUNT_MASK) == stamp && count != CLAIM_COUNT_MASK;
        if (ours && count + 1u >= DEPTH) return false;
        uint next = ours ? expected + 1u : stamp;
        uint seen = atomicCompSwap(claim[pixel], expected, next);
        if (seen == expected) return true;
        expected = seen;
    }
}

void store_colour(uint index, vec4 colour) {
    if (HALF_COLOUR) {
        deep_colour_half[index] = uvec2(packHalf2x16(colour.rg), packHalf2x16(colour.ba));
    } else {
        deep_colour[index] = colour;
    }
}

// The bounds of the tile of leaf `position` (TreeNode.bounds, its first four words).
uvec4 leaf_bounds(uint position) {
    // Nodes are TREE_NODE_WORDS words, read as texels of four: the bounds are one fetch.
    return texelFetch(node_quads, int(texelFetch(leaf_words, int(position)).r * (TREE_NODE_WORDS / 4u)));
}

// Uniform integer in [0, n) from a 32-bit hash: the high word of hash * n.
uint below(uint hash, uint n) {
    uint high, low;
    umulExtended(hash, n, high, low);
    return high;
}

// A permutation of [0, n) chosen by `hash`: an affine bijection of the next power of two,
// walked along its cycle until it lands below n (on average under two steps).
uint permute(uint x, uint n, uint hash) {
    uint mask = n > 1u ? (0xFFFFFFFFu >> (31 - findMSB(n - 1u))) : 0u;
    uint multiplier = hash | 1u;
    uint increment = pcg_hash(hash);
    uint y = x;
    do {
        y = (multiplier * y + increment) & mask;
    } while (y >= n);
    return y;
}

// The strata order: the tile's pixels walked along bands of STRATA_BAND rows, each band column
// by column, from a start drawn for the tile and iteration, are cut into as many strata of
// consecutive pixels as the leaf has samples (`taken`; the first area % taken one longer), the
// sample of rank r taking a pixel of the r-th, drawn from `order` and r: no two samples of an
// iteration share a pixel while taken <= area (with more samples than pixels the ranks wrap),
// and neighbouring ranks (the lanes of a run) land in neighbouring strata.
// The stratum of rank `rank` (its first step along the walk and its length) and the sample's
// step in it.
void stratum(uint rank, uint taken, uint area, uint order, out uint first, out uint size, out uint step) {
    // At least as many samples as pixels: the ranks wrap, a pixel a stratum. No samples (a run
    // past the live ones, whose choice is never used): the same.
    if (taken >= area || taken == 0u) {
        first = remainder(rank, area);
        size = 1u;
        step = 0u;
    } else {
        uint shortest = quotient(area, taken);
        uint longer = area - shortest * taken;
        first = rank * shortest + min(rank, longer);
        size = shortest + (rank < longer ? 1u : 0u);
        step = below(pcg_hash(order ^ rank), size);
    }
}

// The place (row-major in the `width` x `height` tile) of step `along` of the walk.
uint walk_place(uint along, uint area, uint width, uint height, uint order) {
    along = remainder(along + below(order, area), area);
    uint band_pixels = STRATA_BAND * width;
    uint band = quotient(along, band_pixels);
    uint rows = min(STRATA_BAND, height - band * STRATA_BAND);
    uint j = along - band * band_pixels;
    uint column = quotient(j, rows);
    uint row = band * STRATA_BAND + j - column * rows;
    return row * width + column;
}

// Whether `pixel`'s newest sample is missing (the ring's layer; after a warp, layer 0).
bool is_hole(uint pixel, uint pixels) {
    uint layer = DEPTH > 1u ? ring[pixel] : 0u;
    return (deep_meta[layer * pixels + pixel].y & SAMPLE_VALID) == 0u;
}

// `is_hole` of place `place` (row-major) of the tile with bounds `b`, `width` pixels wide.
bool is_tile_hole(uint place, uvec4 b, uint width, uint pixels) {
    uint row = quotient(place, width);
    return is_hole((b.y + row) * params.image.x + b.x + place - row * width, pixels);
}

// Whether the dispatch holds only the owned leaves' runs (sort-first, coherent, where runs
// fill whole workgroups; push.owned_run_count is NONE where the whole budget is dispatched).
bool compact_runs() {
    return SHARED && DISTRIBUTION == DISTRIBUTION_COHERENT && push.owned_run_count != NONE;
}

// The run of coherent sampling an invocation takes: its own in the whole budget's dispatch,
// or in sort-first the owned run its place in the compact dispatch names.
uint coherent_run(uint runs_per_group) {
    uint run = gl_WorkGroupID.x * runs_per_group + gl_LocalInvocationIndex / COHERENT_LANES;
    if (compact_runs()) {
        run = run < push.owned_run_count ? texelFetch(owned_runs, int(run)).r : NONE;
    }
    return run;
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    uint runs_per_group = (SAMPLE_GROUP + COHERENT_LANES - 1u) / COHERENT_LANES;
    if (compact_runs()) {
        // The index this lane has in the whole budget's dispatch (its run's workgroup, the
        // run's first lane there, its lane); the host compacts only where runs fill whole
        // workgroups (SAMPLE_GROUP a multiple of COHERENT_LANES).
        uint run = coherent_run(runs_per_group);
        if (run == NONE) return;
        uint group = run / runs_per_group;
        i = group * SAMPLE_GROUP + (run - group * runs_per_group) * COHERENT_LANES + gl_LocalInvocationIndex % COHERENT_LANES;
    }
    bool live = i < push.sample_count;
    uint pixels = params.image.x * params.image.y;
    uint seed = pcg_hash(push.iteration * 0x9E3779B9u + push.seed);
    uint h1 = pcg_hash(i ^ seed);
    uint h2 = pcg_hash(h1);
    uint h3 = pcg_hash(h2);

    // Which pixel, and in which leaf (NONE for random sampling).
    uint pixel;
    uvec2 xy;
    uint leaf_position = NONE;
    if (DISTRIBUTION == DISTRIBUTION_RANDOM) {
        pixel = below(h1, pixels);
        uint row = quotient(pixel, params.image.x);
        xy = uvec2(pixel - row * params.image.x, row);
    } else if (DISTRIBUTION == DISTRIBUTION_TILES) {
        leaf_position = below(h1, push.leaf_count);
        uvec4 b = leaf_bounds(leaf_position);
        xy = uvec2(b.x + below(h2, b.z - b.x), b.y + below(h3, b.w - b.y));
        pixel = xy.y * params.image.x + xy.x;
    } else {
        // One tile per run of COHERENT_LANES invocations (a subgroup), tiles rotating with the
        // iteration when there are more tiles than runs in a dispatch. A tile's k-th run takes
        // its samples k * lanes + lane of the iteration, each that place of an order of the
        // tile's pixels drawn for the tile and iteration: without replacement, no pixel twice
        // until every pixel of the tile had its sample. (Keeping a run's lanes on a row segment
        // of the tile instead was tried: it did not measurably speed sampling up at 1024
        // leaves, and the hit filter lost its measured gain after a shift in
        // tests/reconstruct_gpu.rs, so it was taken out.)
        uint leaves_n = push.leaf_count;
        uint run = coherent_run(runs_per_group);
        uint rank;
        // The leaf's runs in this iteration (holes first only).
        uint leaf_runs = 0u;
        if (ALLOCATE) {
            // The leaf whose runs hold this one: the last whose first run is not after it
            // (a leaf given no run has the same start as the next and is passed over).
            uint lo = 0u;
            uint hi = leaves_n;
            while (hi - lo > 1u) {
                uint mid = (lo + hi) >> 1u;
                if (texelFetch(run_starts, int(mid)).r <= run) lo = mid; else hi = mid;
            }
            leaf_position = lo;
            uint first = texelFetch(run_starts, int(lo)).r;
            rank = (run - first) * COHERENT_LANES + gl_LocalInvocationIndex % COHERENT_LANES;
            if (HOLES_FIRST || ORDER == ORDER_STRATA) leaf_runs = texelFetch(run_starts, int(lo + 1u)).r - first;
        } else {
            // Each leaf an equal share of the runs that hold a live sample, q or q + 1, the
            // extra ones rotating with the iteration; a leaf's runs are consecutive, so the
            // runs of a workgroup march neighbouring rays (CPU devices run a workgroup's
            // subgroups one after another, through the same caches).
            uint q = push.run_share;
            uint r = push.run_extra;
            uint rotation = push.run_rotation;
            uint big = r * (q + 1u);
            uint p, k;
            if (run < big) {
                p = quotient(run, q + 1u);
                k = run - p * (q + 1u);
            } else if (q > 0u) {
                uint m = quotient(run - big, q);
                p = r + m;
                k = run - big - m * q;
            } else {
                // A run past the live ones (no sample).
                p = run;
                k = 0u;
            }
            // p < leaves_n for a live run, rotation < leaves_n.
            leaf_position = remainder(p + rotation, leaves_n);
            rank = k * COHERENT_LANES + gl_LocalInvocationIndex % COHERENT_LANES;
            leaf_runs = p < r ? q + 1u : q;
        }
        uvec4 b = leaf_bounds(leaf_position);
        uint tile_width = b.z - b.x;
        uint area = tile_width * (b.w - b.y);
        uint order = pcg_hash(seed ^ pcg_hash(leaf_position));
        // The leaf's samples take ranks below `taken`.
        uint taken = leaf_runs * COHERENT_LANES;
        uint tile_height = b.w - b.y;
        uint place;
        if (ORDER == ORDER_STRATA) {
            uint first, size, step;
            stratum(rank, taken, area, order, first, size, step);
            place = walk_place(first + step, area, tile_width, tile_height, order);
            // Holes first: the places of its stratum are this sample's alone; it looks at up to
            // HOLE_TRIES of them, from its own on.
            if (HOLES_FIRST && live) {
                for (uint j = 0u; j < min(size, HOLE_TRIES); j++) {
                    uint candidate = j == 0u ? place : walk_place(first + remainder(step + j, size), area, tile_width, tile_height, order);
                    if (is_tile_hole(candidate, b, tile_width, pixels)) {
                        place = candidate;
                        break;
                    }
                }
            }
        } else {
            place = permute(remainder(rank, area), area, order);
            // Where `taken` is less than the area, the places rank, rank + taken, ... (below
            // the area) are this sample's alone.
            if (HOLES_FIRST && live && taken < area) {
                uint at = rank;
                for (uint j = 0u; j < HOLE_TRIES; j++) {
                    uint candidate = j == 0u ? place : permute(at, area, order);
                    if (is_tile_hole(candidate, b, tile_width, pixels)) {
                        place = candidate;
                        break;
                    }
                    if (area - at <= taken) break;
                    at += taken;
                }
            }
        }
        uint row = quotient(place, tile_width);
        xy = uvec2(b.x + place - row * tile_width, b.y + row);
        pixel = xy.y * params.image.x + xy.x;
    }
    // Another renderer's leaf: it takes this sample.
    if (SHARED && leaf_position != NONE && texelFetch(leaf_owned, int(leaf_position)).r == 0u) return;

    vec2 offset = vec2(0.5);
    if (JITTER && params.jitter > 0.0) {
        vec2 unit;
        if (JITTER_PATTERN == JITTER_RANDOM) {
            unit = vec2(hash_unit(h3 ^ 0x68E31DA4u), hash_unit(h2 ^ 0xB5297A4Du));
        } else {
            uint cell = (push.iteration + pixel) & 15u;
            unit = (vec2(cell & 3u, cell >> 2u) + 0.5) / 4.0;
        }
        offset += params.jitter * (2.0 * unit - 1.0);
    }

    bool hit = false;
    uint steps = 0u;
    vec4 colour = vec4(0.0);
    if (live) {
        float distance;
        colour = march_ray(vec2(xy) + offset, hit, steps, distance);
        bool stored = claim_pixel(pixel);

        uint layer = 0u;
        if (stored && DEPTH > 1u) {
            // Claim the next layer; concurrent samples of one pixel each get their own.
            uint expected = ring[pixel];
            while (true) {
                uint next = (expected + 1u) % DEPTH;
                uint seen = atomicCompSwap(ring[pixel], expected, next);
                if (seen == expected) { layer = next; break; }
                expected = seen;
            }
        }
        if (stored) {
            store_colour(layer * pixels + pixel, colour);
            deep_meta[layer * pixels + pixel] = uvec2(push.iteration, pack_offset(offset));
            if (DISTANCES) deep_distance[layer * pixels + pixel] = distance;
            if (SHARED) {
                // Never past the list (the host refuses more samples than it holds).
                uint k = atomicAdd(shared_count, 1u);
                if (SHARED_SAMPLE_QUADS * k + 1u < uint(shared_samples.length())) {
                    shared_samples[SHARED_SAMPLE_QUADS * k] = uvec4(pixel, push.iteration, pack_offset(offset), 0u);
                    shared_samples[SHARED_SAMPLE_QUADS * k + 1u] = floatBitsToUint(colour);
                }
            }
        }
        if (HIT_MATTER) hit = colour.a > 0.0;
        // A missing brick's mean went into this sample: its leaf is not converged.
        if (STREAMED && brick_estimated && leaf_position != NONE) leaf_pending[leaf_position] = push.iteration + 1u;
    }
    if (HIT_FEEDBACK && leaf_position != NONE) {
        uint state = live ? (hit ? LEAF_HIT : LEAF_MISS) : LEAF_UNDEFINED;
        if (DISTRIBUTION == DISTRIBUTION_COHERENT && subgroupAllEqual(leaf_position)) {
            // The whole subgroup shares its tile: one atomic per subgroup (atomics are dear,
            // and scalar on a CPU device).
            uint most = subgroupMax(state);
            if (subgroupElect() && most != LEAF_UNDEFINED) atomicMax(leaf_state[leaf_position], most);
        } else if (live) {
            atomicMax(leaf_state[leaf_position], state);
        }
    }
    if (COHERENCE) {
        // Every lane of the subgroup takes part (dead lanes with 0 steps: they idle too).
        uint sum = subgroupAdd(steps);
        uint most = subgroupMax(steps);
        // Slots at the advertised width: what a SIMD unit of that width spends, the lanes a
        // partial subgroup did not launch included (the CPU count takes the probed layout).
        if (subgroupElect()) count_warp(sum, most, gl_SubgroupSize);
        // Memory divergence, which utilisation does not see: the spread of the subgroup's
        // pixels around their centroid (neighbouring rays read neighbouring texels).
        uint lanes = subgroupAdd(live ? 1u : 0u);
        uvec2 middle = lanes > 0u ? uvec2(subgroupAdd(live ? xy.x : 0u), subgroupAdd(live ? xy.y : 0u)) / lanes : uvec2(0u);
        uvec2 d = max(xy, middle) - min(xy, middle);
        uint spread = subgroupAdd(live ? d.x + d.y : 0u);
        if (subgroupElect() && lanes > 0u) add_spread(spread, lanes);
    }
    if (MODEL_WARPS) invocations[i] = uvec4(steps, live ? pixel : NONE, floatBitsToUint(offset));
    if (SAMPLE_COUNTS && leaf_position != NONE) {
        if (DISTRIBUTION == DISTRIBUTION_COHERENT && subgroupAllEqual(leaf_position)) {
            // The whole subgroup shares its tile (as it does where runs are subgroups): one
            // atomic per subgroup.
            uint count = subgroupBallotBitCount(subgroupBallot(live));
            if (subgroupElect() && count > 0u) atomicAdd(leaf_samples[leaf_position], count);
        } else if (live) {
            atomicAdd(leaf_samples[leaf_position], 1u);
        }
    }
}
