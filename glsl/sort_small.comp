#version 460
// sort_small: the whole LSD radix sort of (key, value) pairs in one workgroup, four 8-bit
// passes ping-ponging between the pairs and the scratch pairs; the result ends in the pairs.
// For small inputs (the leaf array), where one dispatch beats four rounds of three.
#extension GL_GOOGLE_include_directive : require
#include "radix.glsl"

layout(local_size_x = SORT_GROUP) in;

layout(std430, set = 0, binding = 0) coherent buffer KeysA { uint keys_a[]; };
layout(std430, set = 0, binding = 1) coherent buffer ValuesA { uint values_a[]; };
layout(std430, set = 0, binding = 2) coherent buffer KeysB { uint keys_b[]; };
layout(std430, set = 0, binding = 3) coherent buffer ValuesB { uint values_b[]; };

layout(push_constant) uniform Push { uint count; } push;

void main() {
    uint tid = gl_LocalInvocationIndex;
    // Elements and bins are owned in slot order, the order in which ranks and scans are stable.
    uint slot = workgroup_slot();
    for (uint pass = 0u; pass < 4u; ++pass) {
        uint shift = pass * 8u;
        bool from_a = (pass & 1u) == 0u;
        for (uint d = tid; d < RADIX; d += SORT_GROUP) sort_running[d] = 0u;
        barrier();
        for (uint base = 0u; base < push.count; base += SORT_GROUP) {
            uint i = base + slot;
            uint digit = NO_DIGIT;
            if (i < push.count) digit = digit_of(from_a ? keys_a[i] : keys_b[i], shift);
            histogram_add(digit);
        }
        barrier();
        // Bin counts become bin starts.
        uint bins_per_thread = RADIX / SORT_GROUP;
        uint local_sum = 0u;
        uint counts[RADIX / SORT_GROUP];
        for (uint j = 0u; j < bins_per_thread; ++j) {
            counts[j] = sort_running[slot * bins_per_thread + j];
            local_sum += counts[j];
        }
        uint total;
        uint start = workgroup_exclusive_add(local_sum, total);
        for (uint j = 0u; j < bins_per_thread; ++j) {
            sort_running[slot * bins_per_thread + j] = start;
            start += counts[j];
        }
        barrier();
        for (uint base = 0u; base < push.count; base += SORT_GROUP) {
            uint i = base + slot;
            uint digit = NO_DIGIT;
            uint key = 0u;
            uint value = 0u;
            if (i < push.count) {
                key = from_a ? keys_a[i] : keys_b[i];
                value = from_a ? values_a[i] : values_b[i];
                digit = digit_of(key, shift);
            }
            uint destination = chunk_rank(digit);
            if (i < push.count) {
                if (from_a) { keys_b[destination] = key; values_b[destination] = value; }
                else { keys_a[destination] = key; values_a[destination] = value; }
            }
        }
        memoryBarrierBuffer();
        barrier();
    }
}
