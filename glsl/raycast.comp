#version 460
// raycast: one ray per pixel through the pixel centre (plus optional jitter), front-to-back
// compositing with early ray termination, empty-space skipping by the box of non-empty
// macro cells and by the macro-cell grid itself. Both skips are exact: a skipped sample
// would have had opacity 0. Gradient shading only when SHADING is set.
#extension GL_GOOGLE_include_directive : require

layout(constant_id = 2) const bool HARDWARE_FILTER = false;

#include "raycast_params.glsl"
#include "raycast_common.glsl"

#define RAYCAST_GROUP_X 8
#define RAYCAST_GROUP_Y 8
layout(local_size_x = RAYCAST_GROUP_X, local_size_y = RAYCAST_GROUP_Y, local_size_z = 1) in;

layout(constant_id = 0) const bool SHADING = false;
layout(constant_id = 1) const bool EMPTY_SPACE_SKIPPING = true;

layout(std430, set = 0, binding = 0) readonly buffer ParamsBlock { RaycastParams params; };
layout(set = 0, binding = 1) uniform sampler3D volume;
layout(std430, set = 0, binding = 2) readonly buffer LutBlock { vec4 lut[]; };
layout(std430, set = 0, binding = 3) readonly buffer CellBlock { uint cell_empty[]; };
layout(std430, set = 0, binding = 4) writeonly buffer ColourBlock { vec4 colour[]; };
// bit 31: the ray hit the volume box; bits 0..30: samples taken.
layout(std430, set = 0, binding = 5) writeonly buffer RayInfoBlock { uint ray_info[]; };

const float AMBIENT = 0.3;
const float DIFFUSE = 0.7;
const float SPECULAR = 0.2;
const float SHININESS = 20.0;

vec4 transfer(float value) {
    float x = clamp((value - params.value_offset) * params.value_scale, 0.0, 1.0);
    uint last = params.image.z - 1u;
    float position = x * float(last);
    uint i0 = min(uint(position), last);
    uint i1 = min(i0 + 1u, last);
    return mix(lut[i0], lut[i1], position - float(i0));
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

bool cell_is_empty(vec3 p, out uvec3 cell) {
    uint edge = params.cell_dims.w;
    cell = min(uvec3(max(p, vec3(0.0))) / edge, params.cell_dims.xyz - 1u);
    uint index = (cell.z * params.cell_dims.y + cell.y) * params.cell_dims.x + cell.x;
    return cell_empty[index] != 0u;
}

// World-space t at which the ray leaves the macro cell `cell`.
float cell_exit(vec3 origin, vec3 dir, uvec3 cell) {
    vec3 lo = vec3(cell * params.cell_dims.w);
    vec3 hi = lo + float(params.cell_dims.w);
    float t_exit = 3.0e38;
    for (int axis = 0; axis < 3; ++axis) {
        if (dir[axis] > 0.0) t_exit = min(t_exit, (hi[axis] - origin[axis]) / dir[axis]);
        else if (dir[axis] < 0.0) t_exit = min(t_exit, (lo[axis] - origin[axis]) / dir[axis]);
    }
    return t_exit;
}

void main() {
    uvec2 pixel = gl_GlobalInvocationID.xy;
    uint width = params.image.x;
    uint height = params.image.y;
    if (pixel.x >= width || pixel.y >= height) return;
    uint index = pixel.y * width + pixel.x;

    vec2 offset = vec2(0.5);
    if (params.jitter > 0.0) {
        uint h = index * 2u + params.jitter_seed * 0x9E3779B9u;
        offset += params.jitter * (2.0 * vec2(hash_unit(h), hash_unit(h + 1u)) - 1.0);
    }
    vec2 ndc = vec2(2.0 * (float(pixel.x) + offset.x) / float(width) - 1.0,
                    1.0 - 2.0 * (float(pixel.y) + offset.y) / float(height));
    vec3 dir_world = normalize(params.forward.xyz + ndc.x * params.right.xyz + ndc.y * params.up.xyz);
    vec3 origin = params.eye_voxel.xyz;
    vec3 dir = dir_world * params.world_to_voxel.xyz;
    ivec3 dims = ivec3(params.dims.xyz);

    float t_near, t_far;
    bool hit = slab_test(origin, dir, vec3(0.0), params.dims.xyz, t_near, t_far) && t_far >= 0.0;
    vec3 rgb_acc = vec3(0.0);
    float alpha_acc = 0.0;
    uint steps = 0u;
    float skip_near, skip_far;
    if (hit && slab_test(origin, dir, params.skip_box_min.xyz, params.skip_box_max.xyz, skip_near, skip_far)) {
        float dt = params.step_world;
        float t_begin = max(max(t_near, skip_near), 0.0);
        float t_end = min(t_far, skip_far);
        // Samples sit on the lattice t_k = (k + 0.5) dt anchored at the eye, so skipping
        // never shifts the samples that are taken.
        float k = max(ceil(t_begin / dt - 0.5), 0.0);
        // Samples before t_checked lie in a macro cell already known to be non-empty.
        float t_checked = -1.0;
        for (uint iteration = 0u; iteration < params.max_steps; ++iteration) {
            float t = (k + 0.5) * dt;
            if (t > t_end) break;
            vec3 p = origin + t * dir;
            if (EMPTY_SPACE_SKIPPING && t >= t_checked) {
                uvec3 cell;
                bool empty = cell_is_empty(p, cell);
                float t_exit = cell_exit(origin, dir, cell);
                if (empty) {
                    k = max(k + 1.0, ceil(t_exit / dt - 0.5));
                    continue;
                }
                t_checked = t_exit;
            }
            steps += 1u;
            vec4 s = transfer(sample_trilinear(volume, p, dims));
            if (s.a > 0.0) {
                vec3 rgb = SHADING ? shade(s.rgb, p, dims, -dir_world) : s.rgb;
                float weight = (1.0 - alpha_acc) * s.a;
                rgb_acc += weight * rgb;
                alpha_acc += weight;
                if (alpha_acc >= params.ert_threshold) break;
            }
            k += 1.0;
        }
    }
    colour[index] = vec4(rgb_acc + (1.0 - alpha_acc) * params.background.rgb, alpha_acc);
    ray_info[index] = (hit ? 0x80000000u : 0u) | min(steps, 0x7FFFFFFFu);
}
