// Parameters of one framed ray-casting dispatch. Mirrored in Rust by
// `frameless::types::RaycastParams`, whose size and offsets are asserted at compile time.
// Positions are in voxel space: the volume box is [0, dims]; voxel centres lie at i + 0.5.
// The ray parameter t is measured in world units from the eye.
#ifndef RAYCAST_PARAMS_GLSL
#define RAYCAST_PARAMS_GLSL

struct RaycastParams {
    vec4 eye_voxel;        // xyz: eye in voxel space
    vec4 forward;          // xyz: camera forward (world, unit)
    vec4 right;            // xyz: camera right (world), scaled by tan(fov/2) * aspect
    vec4 up;               // xyz: camera up (world), scaled by tan(fov/2)
    vec4 world_to_voxel;   // xyz: voxels per world unit along each axis
    vec4 dims;             // xyz: volume size in voxels (box is [0, dims])
    vec4 skip_box_min;     // xyz: voxel-space box holding every non-empty macro cell
    vec4 skip_box_max;
    vec4 background;       // rgb: background colour
    uvec4 cell_dims;       // xyz: macro-cell grid size; w: macro-cell edge in voxels
    uvec4 image;           // x: width, y: height, z: lut entries, w: unused
    float step_world;      // sample distance along the ray, world units
    float ert_threshold;   // early ray termination once accumulated opacity reaches it
    float value_offset;    // transfer-function coordinate = (value - offset) * scale
    float value_scale;
    float jitter;          // sub-pixel jitter amplitude in pixels, 0 .. 0.5
    uint jitter_seed;
    uint max_steps;        // bound on loop iterations per ray (host: lattice length + 4)
    uint pad0;
    vec4 part_eye;         // sort-last (CLIPPED): xyz the eye in the whole volume's voxel space
    vec4 part_min;         // xyz: the part's box in the whole volume's voxel space
    vec4 part_max;
};

#endif
