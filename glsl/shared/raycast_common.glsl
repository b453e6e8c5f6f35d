// Helpers shared by every kernel that marches rays: hashing, the robust slab test,
// trilinear sampling by texelFetch (exact f32 weights, no hardware filter precision loss)
// and the transfer-function lookup. The CPU reference (`src/reference.rs`) mirrors each one.
#ifndef RAYCAST_COMMON_GLSL
#define RAYCAST_COMMON_GLSL

// PCG hash (O'Neill); the same integer steps run in `reference::pcg_hash`.
uint pcg_hash(uint v) {
    uint state = v * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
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

// Value at voxel-space position p (voxel centres at i + 0.5), clamp-to-edge.
float sample_trilinear(sampler3D volume, vec3 p, ivec3 dims) {
    if (HARDWARE_FILTER) return texture(volume, p / vec3(dims)).r;
    vec3 q = p - 0.5;
    vec3 base = floor(q);
    vec3 f = q - base;
    ivec3 i0 = clamp(ivec3(base), ivec3(0), dims - 1);
    ivec3 i1 = clamp(ivec3(base) + 1, ivec3(0), dims - 1);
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
