// The volume's bindings, slots 0 to VOLUME_BINDINGS - 1 of every kernel that marches rays
// (raycast, sample), described once: `frameless::framed::gpu_volume::VOLUME_BINDINGS` is the
// host's side (the kinds slot by slot) and `VolumeBindings` what it binds there. A kernel's own
// bindings follow from VOLUME_BINDINGS on.
#ifndef VOLUME_BINDINGS_GLSL
#define VOLUME_BINDINGS_GLSL

#extension GL_GOOGLE_include_directive : require
#include "interface.glsl"
#include "raycast_params.glsl"

layout(std140, set = 0, binding = 0) uniform ParamsBlock { RaycastParams params; };
// The volume as a 3-D image (a placeholder where it is read from `volume_words`).
layout(set = 0, binding = 1) uniform sampler3D volume;
// The transfer-function table, four-word texels (lut.glsl reads it).
layout(set = 0, binding = 2) uniform usamplerBuffer lut_quads;
// Each macro cell's reach: 0 where not empty, x fastest.
layout(set = 0, binding = 3) uniform usamplerBuffer cell_empty;
// The volume's words (VOLUME_BUFFER): plain voxels VOXEL_BYTES wide, packed neighbours
// (VOLUME_NEIGHBOURS) or bricks (BRICKED), page 0 of a streamed atlas.
layout(set = 0, binding = 4) uniform usamplerBuffer volume_words;
// Each brick's atlas slot (BRICKED; raycast_common.glsl).
layout(set = 0, binding = 5) uniform usamplerBuffer brick_slots;
// The bricks read and missed (STREAMED; raycast_common.glsl).
layout(std430, set = 0, binding = 6) buffer BrickMarks { uint brick_marks[]; };
// Pages 1 to 3 of a streamed atlas in ATLAS_PAGES pages of ATLAS_PAGE_SLOTS slots.
layout(set = 0, binding = 7) uniform usamplerBuffer atlas_page_1;
layout(set = 0, binding = 8) uniform usamplerBuffer atlas_page_2;
layout(set = 0, binding = 9) uniform usamplerBuffer atlas_page_3;

#endif
