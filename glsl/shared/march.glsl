// The ray march shared by `raycast` (one ray per pixel) and `sample` (frameless samples).
// Expects before its inclusion: the specialization constants SHADING, EMPTY_SPACE_SKIPPING,
// HARDWARE_FILTER, PREINTEGRATED, ADAPTIVE and CLIPPED, and the bindings `params` (RaycastParams), `volume`, the table of lut.glsl and
// `cell_empty`.
#ifndef MARCH_GLSL
#define MARCH_GLSL

// What `model_lines` records of each iteration (raycast_common.glsl): nothing elsewhere.
#ifndef MODEL_SITE
#define MODEL_SITE(site)
#define MODEL_CELL(index)
#endif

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

// The pre-integrated lookup (PREINTEGRATED) of the step whose value moves from `front` to
// `back`: its colour (premultiplied) and opacity, the table's side `last` + 1.
vec4 transfer_segment(float front, float back, float offset, float scale, uint last) {
    float f = clamp((front - offset) * scale, 0.0, 1.0) * float(last);
    float b = clamp((back - offset) * scale, 0.0, 1.0) * float(last);
    return lut_segment(f, b, last);
}

// The gradient's six samples are read sites 1 to 6 of a march iteration (`MODEL_SITE`).
float shade_sample(vec3 p, ivec3 dims, uint site) {
    MODEL_SITE(site);
    return sample_trilinear(volume, p, dims);
}

vec3 shade(vec3 rgb, vec3 p, ivec3 dims, vec3 view_dir) {
    vec3 g = vec3(
        shade_sample(p + vec3(1, 0, 0), dims, 1u) - shade_sample(p - vec3(1, 0, 0), dims, 2u),
        shade_sample(p + vec3(0, 1, 0), dims, 3u) - shade_sample(p - vec3(0, 1, 0), dims, 4u),
        shade_sample(p + vec3(0, 0, 1), dims, 5u) - shade_sample(p - vec3(0, 0, 1), dims, 6u));
    vec3 g_world = 0.5 * g * params.world_to_voxel.xyz;
    float len = length(g_world);
    if (!(len > 1e-6)) return rgb;
    vec3 n = g_world / len;
    float lambert = abs(dot(n, view_dir));
    return clamp(rgb * (AMBIENT + DIFFUSE * lambert) + SPECULAR * pow(lambert, SHININESS), 0.0, 1.0);
}

// The word of the macro cell `cell` holding p (`MacroCells::empty_reach`): its reach 0 where a
// sample in it may be visible, else r + 1 where every cell within r cells of it (Chebyshev) is
// empty; with ADAPTIVE its stride above CELL_STRIDE_SHIFT (`MacroCells::strides`).
uint cell_word(vec3 p, uvec3 cell_dims, uint cell_shift, out uvec3 cell) {
    cell = uvec3(min(ivec3(max(p, vec3(0.0))) >> int(cell_shift), ivec3(cell_dims) - 1));
    uint index = (cell.z * cell_dims.y + cell.y) * cell_dims.x + cell.x;
    MODEL_CELL(index);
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

// The opacity of a step `span` steps long (ADAPTIVE: 1, 2, 4 or 8) whose one step's opacity
// is `a`: 1 - (1 - a)^span, the power by squaring (a CPU device would run a pow for every lane
// of every iteration where any lane takes a long step).
float span_opacity(float a, float span) {
    float clear = max(1.0 - a, 0.0);
    clear = span >= 2.0 ? clear * clear : clear;
    clear = span >= 4.0 ? clear * clear : clear;
    clear = span >= 8.0 ? clear * clear : clear;
    return span > 1.0 ? 1.0 - clear : a;
}

// One ray's march, advanced one loop iteration at a time (`march_begin`, `march_next`,
// `march_end`): `march_ray` runs it to the end, and `model_lines` replays a workgroup's rays
// with them in lock step. Every parameter the loop reads is read once into it: on a CPU device
// each read of the parameter buffer is a load per lane, and the loop would repeat them every
// step.
struct March {
    vec3 origin;
    vec3 dir;
    vec3 dir_world;
    ivec3 dims;
    float dt;
    uint max_steps;
    float ert_threshold;
    uvec3 cell_dims;
    uint cell_edge;
    uint cell_shift;
    float value_offset;
    float value_scale;
    uint lut_last;
    // Zero components give infinities, whose products cell_exit replaces (`still`).
    vec3 inverse;
    // A multiplication a skip instead of a division: its two roundings stay far inside the
    // 2^-21 by which cell_exit's t falls short of the exit.
    float inverse_dt;
    vec3 forward;
    bvec3 still;
    float t_end;
    // Samples sit on the lattice t_k = (k + 0.5) dt anchored at the eye, so skipping never
    // shifts the samples that are taken.
    float k;
    // Samples before t_checked lie in a macro cell already known to be non-empty.
    float t_checked;
    uint iteration;
    // PREINTEGRATED: the lattice index and value of the last sample taken (a step's front),
    // the index its step led to, whether it lay in a macro cell not known to be empty, and
    // where the ray enters the volume's box (the first step's front is not taken before it).
    float k_last;
    float k_follow;
    float value_last;
    bool front_solid;
    float t_box;
    // CLIPPED: the first lattice index past the part's box (the march ends there).
    float k_stop;
    bool running;
    vec3 rgb;
    float alpha;
    float t_acc;
    uint steps;
};

// The march of the ray through image position `position` (pixels, (0, 0) the top-left
// corner), before its first iteration; `hit` says whether the ray meets the volume box.
March march_begin(vec2 position, out bool hit) {
    March m;
    uint width = params.image.x;
    uint height = params.image.y;
    vec2 ndc = vec2(2.0 * position.x / float(width) - 1.0,
                    1.0 - 2.0 * position.y / float(height));
    m.dir_world = normalize(params.forward.xyz + ndc.x * params.right.xyz + ndc.y * params.up.xyz);
    m.origin = params.eye_voxel.xyz;
    m.dir = m.dir_world * params.world_to_voxel.xyz;
    m.dims = ivec3(params.dims.xyz);
    m.rgb = vec3(0.0);
    m.alpha = 0.0;
    m.t_acc = 0.0;
    m.steps = 0u;
    m.iteration = 0u;
    m.k_last = -2.0;
    m.k_follow = -1.0;
    m.value_last = 0.0;
    m.front_solid = false;
    float t_near, t_far;
    hit = slab_test(m.origin, m.dir, vec3(0.0), params.dims.xyz, t_near, t_far) && t_far >= 0.0;
    m.t_box = max(t_near, 0.0);
    float skip_near, skip_far;
    m.running = hit && slab_test(m.origin, m.dir, params.skip_box_min.xyz, params.skip_box_max.xyz, skip_near, skip_far);
    if (m.running) {
        m.dt = params.step_world;
        m.max_steps = params.max_steps;
        m.ert_threshold = params.ert_threshold;
        m.cell_dims = params.cell_dims.xyz;
        m.cell_edge = params.cell_dims.w;
        m.cell_shift = uint(findLSB(m.cell_edge));
        m.value_offset = params.value_offset;
        m.value_scale = params.value_scale;
        m.lut_last = params.image.z - 1u;
        m.inverse = 1.0 / m.dir;
        m.inverse_dt = 1.0 / m.dt;
        m.forward = vec3(greaterThan(m.dir, vec3(0.0)));
        m.still = equal(m.dir, vec3(0.0));
        float t_begin = max(max(t_near, skip_near), 0.0);
        // Pre-integrated, the step out of the box of non-empty cells may still show (its front
        // lies inside): the march goes a step past it, where the unskipped march would.
        m.t_end = min(t_far, PREINTEGRATED ? skip_far + m.dt : skip_far);
        m.k_stop = 3.0e38;
        if (CLIPPED) {
            // Sort-last: the march takes only the lattice points in its part's box, k in
            // [ceil(near / dt - 0.5), ceil(far / dt - 0.5)). The box's t are computed from the
            // whole volume's eye and faces, the same floats in every part, so a face two parts
            // share gives both the same index and every lattice point belongs to one part.
            // A ray in the plane of a face between two parts (parallel to it) belongs to the
            // part above the face: the low part's face is open where part_max.w's bit of the
            // axis says another part lies beyond it.
            float part_near, part_far;
            bool crosses = slab_test(params.part_eye.xyz, m.dir, params.part_min.xyz, params.part_max.xyz, part_near, part_far) && part_far >= 0.0;
            uint inner = uint(params.part_max.w);
            vec3 shared_face = vec3(uvec3(inner, inner >> 1u, inner >> 2u) & 1u);
            vec3 in_face = vec3(equal(m.dir, vec3(0.0))) * vec3(greaterThanEqual(params.part_eye.xyz, params.part_max.xyz)) * shared_face;
            crosses = crosses && max(max(in_face.x, in_face.y), in_face.z) == 0.0;
            t_begin = max(max(part_near, skip_near), 0.0);
            m.k_stop = crosses ? ceil(part_far / m.dt - 0.5) : 0.0;
        }
        m.k = max(ceil(t_begin / m.dt - 0.5), 0.0);
        m.t_checked = -1.0;
    }
    return m;
}

// One iteration of the march of `m` (a sample, or a skip past empty macro cells), written
// once for both loops that run it: END where the ray ends (past the box, or opaque), SKIP
// where it skips past empty macro cells. `march_ray` runs it in a loop of its own, which
// breaks and continues (a flag-driven loop costs the sampler a sixth of its time on a CPU
// device); `march_next` one iteration at a time.
#define MARCH_ITERATION(m, END, SKIP) \
    float t = (m.k + 0.5) * m.dt; \
    if (t > m.t_end) END; \
    if (CLIPPED && m.k >= m.k_stop) END; \
    vec3 p = m.origin + t * m.dir; \
    bool step_out = false; \
    /* The lattice index of the next sample: the next one, or with ADAPTIVE a power of two on. */ \
    float k_next = m.k + 1.0; \
    if (EMPTY_SPACE_SKIPPING) { \
        /* Looked up every iteration, used where the sample left the cells known to be \
           non-empty: without a branch, which a CPU device would run whole anyway. */ \
        bool check = t >= m.t_checked; \
        uvec3 cell; \
        uint word = cell_word(p, m.cell_dims, m.cell_shift, cell); \
        uint reach = ADAPTIVE ? word & CELL_REACH_MASK : word; \
        bool empty = check && reach != 0u; \
        /* Pre-integrated, the step into an empty cell from a sample in a cell not known to be \
           empty may still show (its front is that sample's value): it is taken, and the next \
           lattice point looked up again. */ \
        step_out = PREINTEGRATED && empty && m.front_solid && m.k_follow == m.k; \
        empty = empty && !step_out; \
        float t_exit = cell_exit(m.origin, m.forward, m.inverse, m.still, cell, m.cell_edge, empty ? reach - 1u : 0u); \
        m.t_checked = step_out ? t : (check ? t_exit : m.t_checked); \
        if (ADAPTIVE) { \
            /* A power of two steps (`MacroCells::strides`): the cell's stride or the longest \
               that does not pass the first lattice point beyond the cell (t_exit, radius 0 \
               here), so a step spans no more than one step of another cell. */ \
            int to_exit = int(max(ceil(t_exit * m.inverse_dt - 0.5) - m.k, 1.0)); \
            k_next = m.k + float(1 << min(int(word >> CELL_STRIDE_SHIFT), findMSB(to_exit))); \
        } \
        if (empty) { \
            /* Past the empty cube around the cell at once. */ \
            m.k = max(m.k + 1.0, ceil(t_exit * m.inverse_dt - 0.5)); \
            SKIP; \
        } \
    } \
    m.steps += 1u; \
    MODEL_SITE(0u); \
    float value = sample_trilinear(volume, p, m.dims); \
    vec4 s; \
    if (PREINTEGRATED) { \
        /* The step from the sample before: its value where its step led here, else read a \
           step back (the first sample after a skip), or where the ray enters the box (the \
           ray's first sample: a shorter step). A step of `share` steps (shorter, or with \
           ADAPTIVE longer) has the opacity 1 - (1 - a)^share. */ \
        bool taken = m.k == m.k_follow; \
        float share = taken ? m.k - m.k_last : 1.0; \
        float t_front = taken ? t - share * m.dt : max(t - m.dt, m.t_box); \
        float front = taken ? m.value_last : sample_trilinear(volume, m.origin + t_front * m.dir, m.dims); \
        m.k_last = m.k; \
        m.k_follow = k_next; \
        m.value_last = value; \
        m.front_solid = !step_out; \
        s = transfer_segment(front, value, m.value_offset, m.value_scale, m.lut_last); \
        share = t_front > t - m.dt ? (t - t_front) * m.inverse_dt : share; \
        s.rgb = s.a > 0.0 ? s.rgb / s.a : vec3(0.0); \
        if (ADAPTIVE) { \
            s.a = share < 1.0 ? 1.0 - pow(max(1.0 - s.a, 0.0), share) : span_opacity(s.a, share); \
        } else { \
            s.a = share < 1.0 ? 1.0 - pow(1.0 - s.a, share) : s.a; \
        } \
    } else { \
        s = transfer(value, m.value_offset, m.value_scale, m.lut_last); \
        /* ADAPTIVE: the sample stands for its step on, k_next - k steps long. */ \
        if (ADAPTIVE) s.a = span_opacity(s.a, k_next - m.k); \
    } \
    if (s.a > 0.0) { \
        vec3 rgb = SHADING ? shade(s.rgb, p, m.dims, -m.dir_world) : s.rgb; \
        float weight = (1.0 - m.alpha) * s.a; \
        m.rgb += weight * rgb; \
        m.alpha += weight; \
        m.t_acc += weight * t; \
        if (m.alpha >= m.ert_threshold) END; \
    } \
    m.k = k_next;

// One iteration of the march; clears `running` where the ray ends: past the box, at the step
// limit, or opaque (`model_lines` replays rays with it in lock step).
void march_next(inout March m) {
    if (m.iteration >= m.max_steps) {
        m.running = false;
        return;
    }
    m.iteration += 1u;
    MARCH_ITERATION(m, { m.running = false; return; }, return)
}

// The march's result: RGB composited over the background and the accumulated opacity;
// `distance` how far from the eye (world units along the ray) its matter lies: the
// opacity-weighted mean of the samples' t, or NO_DISTANCE where it met none.
vec4 march_end(March m, out float distance) {
    distance = m.alpha > 0.0 ? m.t_acc / m.alpha : NO_DISTANCE;
    return vec4(m.rgb + (1.0 - m.alpha) * params.background.rgb, m.alpha);
}

// Marches the ray through image position `position` (pixels, (0, 0) the top-left corner):
// RGB composited over the background and the accumulated opacity; `hit` says whether the
// ray met the volume box, `steps` how many samples it took, `distance` how far from the eye
// (world units along the ray) its matter lies: the opacity-weighted mean of the samples' t,
// or NO_DISTANCE where it met none (what `reproject` warps a sample by; unused, it is
// compiled out).
vec4 march_ray(vec2 position, out bool hit, out uint steps, out float distance) {
    March m = march_begin(position, hit);
    if (m.running) {
        for (uint iteration = 0u; iteration < m.max_steps; ++iteration) {
            MARCH_ITERATION(m, break, continue)
        }
    }
    steps = m.steps;
    return march_end(m, distance);
}

#endif
