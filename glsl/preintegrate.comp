#version 460
// preintegrate: the pre-integrated transfer-function table (Engel, Kraus and Ertl 2001) the
// march classifies by with `raycast.classification = preintegrated`: entry (f, b) of the
// N x N table (front-major) is the colour (premultiplied) and opacity of a ray segment of
// `step` voxels whose value moves linearly from position f to position b of the 1-D table
// (N entries: RGB and opacity per voxel length, linear between them). The model, the closed
// form of the depth on each piece of the 1-D table and the colour by parts are those of
// `frameless::reference::preintegrate` (in f64), whose one integral, ∫0^1 e^-D(t) dt over a
// piece, is two-point Gauss-Legendre here: the test states the difference.
// One invocation an entry; run once when a renderer is made (the table depends on the
// transfer function and the step only).

#define PREINTEGRATE_GROUP 64u
layout(local_size_x = PREINTEGRATE_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer Tf { vec4 tf[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Table { vec4 table[]; };

layout(push_constant) uniform Push {
    uint entries;   // N
    float step;     // the segment's length, voxels
} push;

// `reference::preintegrate::MOST_OPACITY`: 1 - 2^-20.
const float MOST_OPACITY = 1.0 - 1.0 / 1048576.0;
// Past this depth the rest of a segment adds under 2e-9 of its colour.
const float DEEPEST = 20.0;

float transmittance_of(uint k) {
    return 1.0 - clamp(tf[k].a, 0.0, MOST_OPACITY);
}

// The mean of -ln w over w linear from w0 to w1 (`reference::preintegrate::mean_depth`), the
// series about the middle within 1e-2 of each other here (f32 cancels sooner; the next term
// is below 4e-11 there).
float mean_depth(float w0, float w1) {
    float dw = w1 - w0;
    float mid = 0.5 * (w0 + w1);
    if (abs(dw) < 1e-2 * mid) return -log(mid) + dw * dw / (24.0 * mid * mid);
    return -((w1 * log(w1) - w1) - (w0 * log(w0) - w0)) / dw;
}

void main() {
    uint n = push.entries;
    uint id = gl_GlobalInvocationID.x;
    if (id >= n * n) return;
    uint front = id / n;
    uint back = id % n;
    float step = push.step;
    if (front == back) {
        float depth = step * -log(transmittance_of(front));
        float alpha = 1.0 - exp(-depth);
        table[id] = vec4(tf[front].rgb * alpha, alpha);
        return;
    }
    uint pieces = front > back ? front - back : back - front;
    float scale = step / float(pieces);
    // Two-point Gauss-Legendre on [0, 1].
    const float G0 = 0.5 - 0.5 / sqrt(3.0);
    const float G1 = 0.5 + 0.5 / sqrt(3.0);
    vec3 colour = vec3(0.0);
    float depth = 0.0;
    for (uint p = 0u; p < pieces && depth < DEEPEST; ++p) {
        uint k0 = back > front ? front + p : front - p;
        uint k1 = back > front ? k0 + 1u : k0 - 1u;
        float w0 = transmittance_of(k0);
        float w1 = transmittance_of(k1);
        float end = depth + scale * mean_depth(w0, w1);
        float d0 = depth + scale * G0 * mean_depth(w0, mix(w0, w1, G0));
        float d1 = depth + scale * G1 * mean_depth(w0, mix(w0, w1, G1));
        float integral = 0.5 * (exp(-d0) + exp(-d1));
        vec3 c0 = tf[k0].rgb;
        vec3 c1 = tf[k1].rgb;
        colour += c0 * exp(-depth) - c1 * exp(-end) + (c1 - c0) * integral;
        depth = end;
    }
    float alpha = 1.0 - exp(-depth);
    table[id] = vec4(clamp(colour, vec3(0.0), vec3(alpha)), alpha);
}
