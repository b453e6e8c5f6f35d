// The transfer-function table of the kernels that march (raycast, sample), binding 2, and
// `lut_entry`, the one way the march reads it. Built twice (build.rs `// also: NO_INT64`):
// by default the entry is read as two 64-bit words, which a CPU device (llvmpipe) loads lane by
// lane in two loads where four 32-bit components take four (the table's reads were 29% of a
// ray-marching step there); the same bytes, so the same floats. Devices without shaderInt64
// get the build with NO_INT64 defined, which reads the four floats. The kernel enables
// GL_EXT_shader_explicit_arithmetic_types_int64 unless NO_INT64 (an #extension must come
// before any declaration).
#ifndef LUT_GLSL
#define LUT_GLSL

#ifdef NO_INT64
layout(std140, set = 0, binding = 2) uniform LutBlock { vec4 lut[LUT_ENTRIES]; };

vec4 lut_entry(uint i) {
    return lut[i];
}
#else
layout(std140, set = 0, binding = 2) uniform LutBlock { u64vec2 lut_words[LUT_ENTRIES]; };

vec4 lut_entry(uint i) {
    u64vec2 w = lut_words[i];
    return uintBitsToFloat(uvec4(unpackUint2x32(w.x), unpackUint2x32(w.y)));
}
#endif

#endif
