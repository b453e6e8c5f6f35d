// The deep buffer (thesis 3.1.2): DEPTH samples per pixel, newest first by a per-pixel ring
// index instead of shifting DEPTH - 1 samples. Layer l of pixel p is at l * pixels + p.
// meta.x: iteration the sample was taken (ages use wrapping subtraction);
// meta.y: bit 31 valid, bits 0..14 / 15..29 the sub-pixel offset in x / y (unorm).
#ifndef DEEP_BUFFER_GLSL
#define DEEP_BUFFER_GLSL

#extension GL_GOOGLE_include_directive : require
#include "interface.glsl"

uint pack_offset(vec2 offset) {
    uvec2 q = uvec2(clamp(offset, 0.0, 1.0) * 32767.0 + 0.5);
    return SAMPLE_VALID | q.x | (q.y << 15u);
}

vec2 unpack_offset(uint packed) {
    return vec2(float(packed & 0x7FFFu), float((packed >> 15u) & 0x7FFFu)) / 32767.0;
}

// Iterations between `then` and `now`, correct across the wrap of the 32-bit counter.
uint sample_age(uint now, uint then) {
    return now - then;
}

float luminance(vec3 rgb) {
    return dot(rgb, vec3(0.2126, 0.7152, 0.0722));
}

#endif
