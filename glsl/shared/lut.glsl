// The transfer-function table of the kernels that march (raycast, sample), binding 2, and
// `lut_entry`, the one way the march reads it: a uniform texel buffer of four-word texels, an
// entry a fetch. On a CPU device (llvmpipe) that is one gather an entry, where the table as a
// uniform block of vec4 took four per-lane loads and as 64-bit words two (the table's reads
// were 29% of a ray-marching step there; the texel buffer made the framed ch2 case 0.92-0.93x
// the time of the 64-bit words, paired); on a GPU, a texture-cache read at a per-lane index,
// which a uniform block serialises. The same bytes, so the same floats.
#ifndef LUT_GLSL
#define LUT_GLSL

layout(set = 0, binding = 2) uniform usamplerBuffer lut_quads;

vec4 lut_entry(uint i) {
    return uintBitsToFloat(texelFetch(lut_quads, int(i)));
}

#endif
