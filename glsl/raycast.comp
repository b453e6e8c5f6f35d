#version 460
// raycast: one ray per pixel through the pixel centre (plus optional jitter), front-to-back
// compositing with early ray termination, empty-space skipping by the box of non-empty
// macro cells and by the macro-cell grid itself. Both skips are exact: a skipped sample
// would have had opacity 0. Gradient shading only when SHADING is set.
#extension GL_GOOGLE_include_directive : require

layout(constant_id = 2) const bool HARDWARE_FILTER = false;
// Sub-pixel jitter (an effect: compiled in only when the scene asks for an amplitude).
layout(constant_id = 3) const bool JITTER = false;
// The volume is read from `volume_words` (a buffer) instead of the image, its voxels
// VOXEL_BYTES wide (1: unorm8, 2: unorm16, 4: f32).
layout(constant_id = 4) const bool VOLUME_BUFFER = false;
layout(constant_id = 5) const uint VOXEL_BYTES = 1u;
// The buffer holds each voxel packed with its x (and, for 8-bit voxels, y) neighbours.
layout(constant_id = 6) const bool VOLUME_NEIGHBOURS = false;
// The packed neighbours in bricks (their slots: `brick_slots`, volume_bindings.glsl).
layout(constant_id = 7) const bool BRICKED = false;
// Bricks streamed in as samples need them (a volume larger than the device holds): the
// marks of the bricks read and missed (`brick_marks`).
layout(constant_id = 8) const bool STREAMED = false;
// A streamed atlas in ATLAS_PAGES pages of ATLAS_PAGE_SLOTS slots (a storage buffer each):
// page 0 is `volume_words`, pages 1 to 3 `atlas_page_1` to `atlas_page_3`.
layout(constant_id = 9) const uint ATLAS_PAGES = 1u;
layout(constant_id = 10) const uint ATLAS_PAGE_SLOTS = 1u;
// Count the trilinear samples each brick serves (a measurement for `frameless bench --only
// scaling`: the per-brick cost of sort-last); bricked volumes only.
layout(constant_id = 11) const bool BRICK_STEPS = false;
layout(std430, set = 0, binding = 12) buffer BrickSteps { uint brick_steps[]; };
#define COUNTS_BRICK_STEPS
// Streamed (STREAMED): per pixel, whether the ray took a missing brick's mean in the last pass
// (all set before a render's first pass). A ray that did not keeps its colour:
// every brick it read stayed resident (`stream` never evicts a brick read in the pass before),
// so casting it again would give the same colour.
layout(std430, set = 0, binding = 13) buffer RayPending { uint ray_pending[]; };
// The transfer-function table in half pairs (lut.glsl).
layout(constant_id = 12) const bool LUT_HALF = false;
// Each step's segment through the pre-integrated table (march.glsl, `preintegrate`).
layout(constant_id = 13) const bool PREINTEGRATED = false;
// Steps lengthened where the macro cell allows (march.glsl, `MacroCells::strides`).
layout(constant_id = 14) const bool ADAPTIVE = false;
// Sort-last: the march clipped to one part's box of the volume (march.glsl, `framed::part`).
layout(constant_id = 15) const bool CLIPPED = false;

#include "volume_bindings.glsl"
#include "raycast_common.glsl"

#define RAYCAST_GROUP_X 8
#define RAYCAST_GROUP_Y 8
layout(local_size_x = RAYCAST_GROUP_X, local_size_y = RAYCAST_GROUP_Y, local_size_z = 1) in;

layout(constant_id = 0) const bool SHADING = false;
layout(constant_id = 1) const bool EMPTY_SPACE_SKIPPING = true;

#include "lut.glsl"
// Its own bindings, after the volume's (VOLUME_BINDINGS).
layout(std430, set = 0, binding = 10) writeonly buffer ColourBlock { vec4 colour[]; };
// bit 31: the ray hit the volume box; bits 0..30: samples taken.
layout(std430, set = 0, binding = 11) writeonly buffer RayInfoBlock { uint ray_info[]; };

#include "march.glsl"

void main() {
    uvec2 pixel = gl_GlobalInvocationID.xy;
    if (pixel.x >= params.image.x || pixel.y >= params.image.y) return;
    uint index = pixel.y * params.image.x + pixel.x;
    if (STREAMED && ray_pending[index] == 0u) return;
    vec2 offset = vec2(0.5);
    if (JITTER && params.jitter > 0.0) {
        uint h = index * 2u + params.jitter_seed * 0x9E3779B9u;
        offset += params.jitter * (2.0 * vec2(hash_unit(h), hash_unit(h + 1u)) - 1.0);
    }
    bool hit;
    uint steps;
    float distance;
    colour[index] = march_ray(vec2(pixel) + offset, hit, steps, distance);
    ray_info[index] = (hit ? 0x80000000u : 0u) | min(steps, 0x7FFFFFFFu);
    if (STREAMED) ray_pending[index] = brick_estimated ? 1u : 0u;
}
