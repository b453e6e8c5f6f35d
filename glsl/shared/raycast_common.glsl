// Helpers shared by every kernel that marches rays: hashing, the robust slab test,
// trilinear sampling by texelFetch or from the volume in a storage buffer (exact f32
// weights, no hardware filter precision loss) and the transfer-function lookup. The CPU
// reference (`src/reference/raycast.rs`) mirrors each one. Expects the specialization
// constants HARDWARE_FILTER, VOLUME_BUFFER, VOLUME_NEIGHBOURS, BRICKED, STREAMED, ATLAS_PAGES,
// ATLAS_PAGE_SLOTS and VOXEL_BYTES and the bindings `volume_words`, `brick_slots` and
// `atlas_page_1` to `atlas_page_3` (usamplerBuffers) and `brick_marks` (a storage buffer of
// uints, read only with STREAMED).
#ifndef RAYCAST_COMMON_GLSL
#define RAYCAST_COMMON_GLSL

#extension GL_GOOGLE_include_directive : require
#include "interface.glsl"

// What `model_lines` records of each volume read: the 64-byte line it falls in (nothing
// elsewhere).
#ifndef MODEL_READ
#define MODEL_READ(line)
#endif

// The line of texel `index` (x fastest) of the volume as an image of VOXEL_BYTES texels, laid
// out linearly.
uint texel_line(ivec3 texel, ivec3 dims) {
    uint index = (uint(texel.z) * uint(dims.y) + uint(texel.y)) * uint(dims.x) + uint(texel.x);
    return index >> (VOXEL_BYTES == 1u ? 6u : VOXEL_BYTES == 2u ? 5u : 4u);
}

// PCG hash (O'Neill); the same integer steps run in `reference::pcg_hash`.
uint pcg_hash(uint v) {
    uint state = v * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// n / d (d > 0) without an integer division, which a CPU device scalarizes lane by lane: the
// float quotient of operands below 2^24 (exact in f32, correctly rounded, so less than 1
// off) corrected by one either way; larger operands divide as integers.
uint quotient(uint n, uint d) {
    if (max(n, d) >= (1u << 24)) return n / d;
    uint q = uint(float(n) / float(d));
    if (q * d > n) {
        q -= 1u;
    } else if (n - q * d >= d) {
        q += 1u;
    }
    return q;
}

// n % d (d > 0), by `quotient`.
uint remainder(uint n, uint d) {
    return n - quotient(n, d) * d;
}

// Uniform in [0, 1) from the top 24 bits, exact in f32.
float hash_unit(uint v) {
    return float(pcg_hash(v) >> 8u) * (1.0 / 16777216.0);
}

// Ray/box slab test that never divides by a zero direction component: such an axis
// constrains nothing when the origin lies within the slab (faces inclusive) and
// rejects the ray otherwise. Returns false on a miss; t_near may be negative (origin inside).
bool slab_test(vec3 origin, vec3 dir, vec3 box_min, vec3 box_max, out float t_near, out float t_far) {
    t_near = -3.0e38;
    t_far = 3.0e38;
    for (int axis = 0; axis < 3; ++axis) {
        float o = origin[axis];
        float d = dir[axis];
        if (d == 0.0) {
            if (o < box_min[axis] || o > box_max[axis]) return false;
        } else {
            float t0 = (box_min[axis] - o) / d;
            float t1 = (box_max[axis] - o) / d;
            t_near = max(t_near, min(t0, t1));
            t_far = min(t_far, max(t0, t1));
        }
    }
    return t_near <= t_far;
}

// Word `index` of the volume kept in a buffer, read as a texel (a uniform texel buffer: on a
// CPU device a plain gather, where a storage-buffer read costs a bounds-checked load per lane).
// A streamed atlas in pages (ATLAS_PAGES > 1): the page the words are read from, set per
// sample from the brick's slot.
uint word_page = 0u;
uint volume_word(uint index) {
    // The line: 16 words of the page (pages apart).
    MODEL_READ((word_page << 28u) | (index >> 4u));
    if (ATLAS_PAGES > 1u) {
        if (word_page == 1u) return texelFetch(atlas_page_1, int(index)).r;
        if (word_page == 2u) return texelFetch(atlas_page_2, int(index)).r;
        if (word_page == 3u) return texelFetch(atlas_page_3, int(index)).r;
    }
    return texelFetch(volume_words, int(index)).r;
}

// The raw value of voxel `index` (x fastest) of the volume kept in a storage buffer
// (VOLUME_BUFFER): bytes, 16-bit words or floats packed into 32-bit words.
float voxel_word(uint index) {
    if (VOXEL_BYTES == 1u) return float((volume_word(index >> 2u) >> ((index & 3u) << 3u)) & 0xFFu);
    if (VOXEL_BYTES == 2u) return float((volume_word(index >> 1u) >> ((index & 1u) << 4u)) & 0xFFFFu);
    return uintBitsToFloat(volume_word(index));
}

// Streamed bricks (STREAMED): whether a sample of this invocation took a brick's mean for a
// brick not yet resident.
bool brick_estimated = false;

// Bricked (BRICKED): the brick the invocation's last sample read, its entry (the slot within
// its page, or the missing brick's entry) and page. A ray reads one brick for many steps in
// a row: the table, the marks and the page are looked at once per brick it enters.
uint cached_brick = NONE;
uint cached_entry = 0u;
uint cached_page = 0u;

// Marks brick `index` in `brick_marks`: needed and missing (`missing`) or read. An atomic only
// where the bit is not set yet.
void mark_brick(uint index, uint bricks, bool missing) {
    uint word = (index >> 5u) + (missing ? 0u : (bricks + 31u) >> 5u);
    uint bit = 1u << (index & 31u);
    if ((brick_marks[word] & bit) == 0u) atomicOr(brick_marks[word], bit);
}

// Field `shift` (bits) of width VOXEL_BYTES of a packed-neighbours word, as a float.
float neighbour(uint word, uint shift) {
    return float((word >> shift) & (VOXEL_BYTES == 1u ? 0xFFu : 0xFFFFu));
}

// Value at voxel-space position p (voxel centres at i + 0.5), clamp-to-edge.
float sample_trilinear(sampler3D volume, vec3 p, ivec3 dims) {
#ifdef MODEL_LINES
    if (HARDWARE_FILTER) {
        // The filter's footprint: the eight texels the manual path reads.
        ivec3 b = ivec3(floor(p - 0.5));
        for (uint corner = 0u; corner < 8u; corner++) {
            ivec3 c = clamp(b + ivec3(corner & 1u, (corner >> 1u) & 1u, corner >> 2u), ivec3(0), dims - 1);
            MODEL_READ(texel_line(c, dims));
        }
    }
#endif
    if (HARDWARE_FILTER) return texture(volume, p / vec3(dims)).r;
    vec3 q = p - 0.5;
    vec3 base = floor(q);
    vec3 f = q - base;
    ivec3 i0 = clamp(ivec3(base), ivec3(0), dims - 1);
    ivec3 i1 = clamp(ivec3(base) + 1, ivec3(0), dims - 1);
    if (VOLUME_BUFFER && VOLUME_NEIGHBOURS) {
        // Word i holds voxel i with the neighbours beside it that a sample needs, clamped at
        // the far edges (`GpuVolume`): 8-bit voxels as the 2x2 block (x, y) (x+1, y) (x, y+1)
        // (x+1, y+1), a byte each; 16-bit voxels as the pair (x, y) (x+1, y). So a sample
        // takes 2 or 4 loads instead of 8, and the same values, interpolated in the same
        // order, as the plain layout. Below the first voxel (base -1) the clamped neighbour is
        // the voxel itself: its own field is taken twice.
        //
        // Bricked (BRICKED), the words of (x0, y0, z0) and its neighbours in y and z lie in the
        // slot of the brick of (x0, y0, z0), at the same offsets within it whatever the brick.
        uint first, row, slice;
        if (BRICKED) {
            uvec3 voxel = uvec3(i0);
            uvec3 brick = voxel >> BRICK_SHIFT;
            uvec3 bricks = (uvec3(dims) + (BRICK_EDGE - 1u)) >> BRICK_SHIFT;
            uint index = (brick.z * bricks.y + brick.y) * bricks.x + brick.x;
#ifdef COUNTS_BRICK_STEPS
            if (BRICK_STEPS) atomicAdd(brick_steps[index], 1u);
#endif
            if (index != cached_brick) {
                cached_brick = index;
                cached_entry = texelFetch(brick_slots, int(index)).r;
                bool missing = STREAMED && (cached_entry & BRICK_NOT_RESIDENT) != 0u;
                if (STREAMED) mark_brick(index, bricks.x * bricks.y * bricks.z, missing);
                if (ATLAS_PAGES > 1u && !missing) {
                    cached_page = cached_entry / ATLAS_PAGE_SLOTS;
                    cached_entry -= cached_page * ATLAS_PAGE_SLOTS;
                }
            }
            if (STREAMED && (cached_entry & BRICK_NOT_RESIDENT) != 0u) {
                // Not resident yet: the brick's mean, until it arrives.
                brick_estimated = true;
                return float(cached_entry & 0xFFFFu) / (VOXEL_BYTES == 1u ? 255.0 : 65535.0);
            }
            uint slot = cached_entry;
            word_page = cached_page;
            uvec3 local = voxel & (BRICK_EDGE - 1u);
            row = BRICK_EDGE;
            slice = BRICK_EDGE * BRICK_APRON_EDGE;
            first = slot * BRICK_WORDS + local.z * slice + local.y * row + local.x;
        } else {
            // Unbricked, each slice in tiles of 4x4 words (one cache line of 64 bytes), tiles x
            // fastest, words x fastest within a tile (`tile_words`): the footprint of a block of
            // neighbouring rays in a slice lies in one or a few lines, where rows of the volume's
            // width put each of its rows in a line of its own.
            uint tiles_x = (uint(dims.x) + 3u) >> 2u;
            uint x = uint(i0.x), y = uint(i0.y), y1 = uint(i1.y);
            uint column = ((x >> 2u) << 4u) | (x & 3u);
            uint at = (((y >> 2u) * tiles_x) << 4u) + ((y & 3u) << 2u) + column;
            uint at1 = (((y1 >> 2u) * tiles_x) << 4u) + ((y1 & 3u) << 2u) + column;
            row = at1 - at;
            slice = (tiles_x * ((uint(dims.y) + 3u) >> 2u)) << 4u;
            first = uint(i0.z) * slice + at;
        }
        uint next_row = BRICKED ? uint(i1.y - i0.y) * row : row;
        uint next_slice = uint(i1.z - i0.z) * slice;
        uint bits = VOXEL_BYTES * 8u;
        uint sx = base.x < 0.0 ? 0u : bits;
        uint scale_bits = VOXEL_BYTES == 1u ? 255u : 65535u;
        float scale = 1.0 / float(scale_bits);
        if (VOXEL_BYTES == 1u) {
            uint sy = base.y < 0.0 ? 0u : 2u * bits;
            uint w0 = volume_word(first);
            uint w1 = volume_word(first + next_slice);
            float c00 = mix(neighbour(w0, 0u), neighbour(w0, sx), f.x);
            float c10 = mix(neighbour(w0, sy), neighbour(w0, sy + sx), f.x);
            float c01 = mix(neighbour(w1, 0u), neighbour(w1, sx), f.x);
            float c11 = mix(neighbour(w1, sy), neighbour(w1, sy + sx), f.x);
            return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z) * scale;
        }
        uint w00 = volume_word(first);
        uint w10 = volume_word(first + next_row);
        uint w01 = volume_word(first + next_slice);
        uint w11 = volume_word(first + next_slice + next_row);
        float c00 = mix(neighbour(w00, 0u), neighbour(w00, sx), f.x);
        float c10 = mix(neighbour(w10, 0u), neighbour(w10, sx), f.x);
        float c01 = mix(neighbour(w01, 0u), neighbour(w01, sx), f.x);
        float c11 = mix(neighbour(w11, 0u), neighbour(w11, sx), f.x);
        return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z) * scale;
    }
    if (VOLUME_BUFFER) {
        // Eight loads from a buffer cost far less than eight texel fetches on a CPU device;
        // the raw values are interpolated and scaled once (unorm: 1/255, 1/65535).
        uint row = uint(dims.x);
        uint slice = row * uint(dims.y);
        uint x0 = uint(i0.x), x1 = uint(i1.x);
        uint r00 = uint(i0.y) * row + uint(i0.z) * slice, r10 = uint(i1.y) * row + uint(i0.z) * slice;
        uint r01 = uint(i0.y) * row + uint(i1.z) * slice, r11 = uint(i1.y) * row + uint(i1.z) * slice;
        float c00 = mix(voxel_word(r00 + x0), voxel_word(r00 + x1), f.x);
        float c10 = mix(voxel_word(r10 + x0), voxel_word(r10 + x1), f.x);
        float c01 = mix(voxel_word(r01 + x0), voxel_word(r01 + x1), f.x);
        float c11 = mix(voxel_word(r11 + x0), voxel_word(r11 + x1), f.x);
        float scale = VOXEL_BYTES == 1u ? 1.0 / 255.0 : VOXEL_BYTES == 2u ? 1.0 / 65535.0 : 1.0;
        return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z) * scale;
    }
#ifdef MODEL_LINES
    for (uint corner = 0u; corner < 8u; corner++) {
        MODEL_READ(texel_line(ivec3((corner & 1u) != 0u ? i1.x : i0.x, (corner & 2u) != 0u ? i1.y : i0.y, (corner & 4u) != 0u ? i1.z : i0.z), dims));
    }
#endif
    float c000 = texelFetch(volume, ivec3(i0.x, i0.y, i0.z), 0).r;
    float c100 = texelFetch(volume, ivec3(i1.x, i0.y, i0.z), 0).r;
    float c010 = texelFetch(volume, ivec3(i0.x, i1.y, i0.z), 0).r;
    float c110 = texelFetch(volume, ivec3(i1.x, i1.y, i0.z), 0).r;
    float c001 = texelFetch(volume, ivec3(i0.x, i0.y, i1.z), 0).r;
    float c101 = texelFetch(volume, ivec3(i1.x, i0.y, i1.z), 0).r;
    float c011 = texelFetch(volume, ivec3(i0.x, i1.y, i1.z), 0).r;
    float c111 = texelFetch(volume, ivec3(i1.x, i1.y, i1.z), 0).r;
    float c00 = mix(c000, c100, f.x);
    float c10 = mix(c010, c110, f.x);
    float c01 = mix(c001, c101, f.x);
    float c11 = mix(c011, c111, f.x);
    return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z);
}

#endif
