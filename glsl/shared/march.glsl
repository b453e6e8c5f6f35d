// The ray march shared by `raycast` (one ray per pixel) and `sample` (frameless samples).
// Expects before its inclusion: the specialization constants SHADING, EMPTY_SPACE_SKIPPING and
// HARDWARE_FILTER, and the bindings `params` (RaycastParams), `volume`, the table of lut.glsl and
// `cell_empty`.
#ifndef MARCH_GLSL
#define MARCH_GLSL

const float AMBIENT = 0.3;
const float DIFFUSE = 0.7;
const float SPECULAR = 0.2;
const float SHININESS = 20.0;
// A ray's distance where it met no matter: any negative value means none (`reproject` warps
// such a sample as a direction, a point at infinity).
const float NO_DISTANCE = -1.0;

// The transfer-function lookup; `offset`, `scale` and `last` are the loop-invariant
// params.value_offset, params.value_scale and params.image.z - 1 (see `march_ray`).
// Conversions between floats and integers here and in the cell lookup are signed (the values
// are non-negative and far below 2^31, so the result is the same): a CPU device without
// unsigned vector conversions (AVX2) emulates each unsigned one with several instructions, and
// these run every step of the march.
vec4 transfer(float value, float offset, float scale, uint last) {
    float x = clamp((value - offset) * scale, 0.0, 1.0);
    float position = x * float(last);
    uint i0 = uint(min(int(position), int(last)));
    uint i1 = min(i0 + 1u, last);
    vec4 a, b;
    lut_pair(i0, i1, a, b);
    return mix(a, b, position - float(int(i0)));
}

vec3 shade(vec3 rgb, vec3 p, ivec3 dims, vec3 view_dir) {
    vec3 g = vec3(
        sample_trilinear(volume, p + vec3(1, 0, 0), dims) - sample_trilinear(volume, p - vec3(1, 0, 0), dims),
        sample_trilinear(volume, p + vec3(0, 1, 0), dims) - sample_trilinear(volume, p - vec3(0, 1, 0), dims),
        sample_trilinear(volume, p + vec3(0, 0, 1), dims) - sample_trilinear(volume, p - vec3(0, 0, 1), dims));
    vec3 g_world = 0.5 * g * params.world_to_voxel.xyz;
    float len = length(g_world);
    if (!(len > 1e-6)) return rgb;
    vec3 n = g_world / len;
    float lambert = abs(dot(n, view_dir));
    return clamp(rgb * (AMBIENT + DIFFUSE * lambert) + SPECULAR * pow(lambert, SHININESS), 0.0, 1.0);
}

// The reach of the macro cell `cell` holding p (`MacroCells::empty_reach`): 0 where a sample
// in it may be visible, else r + 1 where every cell within r cells of it (Chebyshev) is empty.
uint cell_reach(vec3 p, uvec3 cell_dims, uint cell_shift, out uvec3 cell) {
    cell = uvec3(min(ivec3(max(p, vec3(0.0))) >> int(cell_shift), ivec3(cell_dims) - 1));
    uint index = (cell.z * cell_dims.y + cell.y) * cell_dims.x + cell.x;
    return texelFetch(cell_empty, int(index)).r;
}

// World-space t at which the ray leaves the cube of 2 radius + 1 macro cells around `cell`,
// never later: `inverse` is 1 / dir (a multiplication a step instead of three divisions),
// whose two roundings can put t up to 2^-23 (relative) past the true exit, so t is taken
// 2^-21 short of it. A t short of the exit only costs a second look at the same empty cells;
// a t past it could skip a sample.
// Without a branch (a CPU device runs both sides of every branch, and this runs every
// iteration of the march): `forward` is 1 on the axes the ray moves forward on, 0 elsewhere,
// `still` the axes it does not move on (the face it leaves by is at infinity).
float cell_exit(vec3 origin, vec3 forward, vec3 inverse, bvec3 still, uvec3 cell, uint cell_edge, uint radius) {
    // The face the ray leaves by on each axis: the far one where it moves forward on it.
    float r = float(int(radius));
    vec3 face = (vec3(ivec3(cell)) + mix(-vec3(r), vec3(r + 1.0), forward)) * float(int(cell_edge));
    vec3 t = mix((face - origin) * inverse, vec3(3.0e38), still);
    return min(min(t.x, t.y), t.z) * (1.0 - 1.0 / 2097152.0);
}

// Marches the ray through image position `position` (pixels, (0, 0) the top-left corner):
// RGB composited over the background and the accumulated opacity; `hit` says whether the
// ray met the volume box, `steps` how many samples it took, `distance` how far from the eye
// (world units along the ray) its matter lies: the opacity-weighted mean of the samples' t,
// or NO_DISTANCE where it met none (what `reproject` warps a sample by; unused, it is
// compiled out).
vec4 march_ray(vec2 position, out bool hit, out uint steps, out float distance) {
    uint width = params.image.x;
    uint height = params.image.y;
    vec2 ndc = vec2(2.0 * position.x / float(width) - 1.0,
                    1.0 - 2.0 * position.y / float(height));
    vec3 dir_world = normalize(params.forward.xyz + ndc.x * params.right.xyz + ndc.y * params.up.xyz);
    vec3 origin = params.eye_voxel.xyz;
    vec3 dir = dir_world * params.world_to_voxel.xyz;
    ivec3 dims = ivec3(params.dims.xyz);

    float t_near, t_far;
    hit = slab_test(origin, dir, vec3(0.0), params.dims.xyz, t_near, t_far) && t_far >= 0.0;
    vec3 rgb_acc = vec3(0.0);
    float alpha_acc = 0.0;
    float t_acc = 0.0;
    steps = 0u;
    float skip_near, skip_far;
    if (hit && slab_test(origin, dir, params.skip_box_min.xyz, params.skip_box_max.xyz, skip_near, skip_far)) {
        // Every parameter the loop reads, read once: on a CPU device each read of the
        // parameter buffer is a load per lane, and the loop would repeat them every step.
        float dt = params.step_world;
        uint max_steps = params.max_steps;
        float ert_threshold = params.ert_threshold;
        uvec3 cell_dims = params.cell_dims.xyz;
        uint cell_edge = params.cell_dims.w;
        uint cell_shift = uint(findLSB(cell_edge));
        float value_offset = params.value_offset;
        float value_scale = params.value_scale;
        uint lut_last = params.image.z - 1u;
        // Zero components give infinities, whose products cell_exit replaces (`still`).
        vec3 inverse = 1.0 / dir;
        // A multiplication a skip instead of a division: its two roundings stay far inside the
        // 2^-21 by which cell_exit's t falls short of the exit.
        float inverse_dt = 1.0 / dt;
        vec3 forward = vec3(greaterThan(dir, vec3(0.0)));
        bvec3 still = equal(dir, vec3(0.0));
        float t_begin = max(max(t_near, skip_near), 0.0);
        float t_end = min(t_far, skip_far);
        // Samples sit on the lattice t_k = (k + 0.5) dt anchored at the eye, so skipping
        // never shifts the samples that are taken.
        float k = max(ceil(t_begin / dt - 0.5), 0.0);
        // Samples before t_checked lie in a macro cell already known to be non-empty.
        float t_checked = -1.0;
        for (uint iteration = 0u; iteration < max_steps; ++iteration) {
            float t = (k + 0.5) * dt;
            if (t > t_end) break;
            vec3 p = origin + t * dir;
            if (EMPTY_SPACE_SKIPPING) {
                // Looked up every iteration, used where the sample left the cells known to be
                // non-empty: without a branch, which a CPU device would run whole anyway.
                bool check = t >= t_checked;
                uvec3 cell;
                uint reach = cell_reach(p, cell_dims, cell_shift, cell);
                bool empty = check && reach != 0u;
                float t_exit = cell_exit(origin, forward, inverse, still, cell, cell_edge, empty ? reach - 1u : 0u);
                t_checked = check ? t_exit : t_checked;
                if (empty) {
                    // Past the empty cube around the cell at once.
                    k = max(k + 1.0, ceil(t_exit * inverse_dt - 0.5));
                    continue;
                }
            }
            steps += 1u;
            vec4 s = transfer(sample_trilinear(volume, p, dims), value_offset, value_scale, lut_last);
            if (s.a > 0.0) {
                vec3 rgb = SHADING ? shade(s.rgb, p, dims, -dir_world) : s.rgb;
                float weight = (1.0 - alpha_acc) * s.a;
                rgb_acc += weight * rgb;
                alpha_acc += weight;
                t_acc += weight * t;
                if (alpha_acc >= ert_threshold) break;
            }
            k += 1.0;
        }
    }
    distance = alpha_acc > 0.0 ? t_acc / alpha_acc : NO_DISTANCE;
    return vec4(rgb_acc + (1.0 - alpha_acc) * params.background.rgb, alpha_acc);
}

#endif
