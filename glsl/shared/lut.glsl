// The transfer-function table of the kernels that march (raycast, sample; `lut_quads`,
// volume_bindings.glsl), and
// `lut_entry`, the one way the march reads it: a uniform texel buffer of four-word texels, an
// entry a fetch. On a CPU device (llvmpipe) that is one gather an entry, where the table as a
// uniform block of vec4 took four per-lane loads and as 64-bit words two (the table's reads
// were 29% of a ray-marching step there; the texel buffer made the framed ch2 case 0.92-0.93x
// the time of the 64-bit words, paired); on a GPU, a texture-cache read at a per-lane index,
// which a uniform block serialises. The same bytes, so the same floats.
#ifndef LUT_GLSL
#define LUT_GLSL

// With LUT_HALF (a specialization constant of the kernel), texel i holds entry i and entry
// min(i + 1, last) as eight halves (`raycast::lut_texels`): the two entries a sample mixes in
// one fetch; on llvmpipe a fetch is eight per-lane loads and a transpose, and the second one
// was about a sixth of the framed ch2 render's time.
vec4 lut_entry(uint i) {
    return uintBitsToFloat(texelFetch(lut_quads, int(i)));
}

// Entries i0 and i1 = min(i0 + 1, last) of the table.
void lut_pair(uint i0, uint i1, out vec4 a, out vec4 b) {
    if (LUT_HALF) {
        uvec4 w = texelFetch(lut_quads, int(i0));
        a = vec4(unpackHalf2x16(w.x), unpackHalf2x16(w.y));
        b = vec4(unpackHalf2x16(w.z), unpackHalf2x16(w.w));
    } else {
        a = lut_entry(i0);
        b = lut_entry(i1);
    }
}

// The pre-integrated table (PREINTEGRATED): entry (f, b) of `last` + 1 a side, front-major,
// the colour (premultiplied) and opacity of a step whose value moves from table position f to
// b, read bilinearly at the positions `front` and `back` (in [0, last]): two pairs of entries,
// each one fetch with LUT_HALF (a texel holds entry (f, b) beside (f, b + 1) there).
vec4 lut_segment(float front, float back, uint last) {
    uint f0 = uint(min(int(front), int(last)));
    uint b0 = uint(min(int(back), int(last)));
    uint f1 = min(f0 + 1u, last);
    uint b1 = min(b0 + 1u, last);
    uint side = last + 1u;
    vec4 a00, a01, a10, a11;
    lut_pair(f0 * side + b0, f0 * side + b1, a00, a01);
    lut_pair(f1 * side + b0, f1 * side + b1, a10, a11);
    float t = back - float(int(b0));
    return mix(mix(a00, a01, t), mix(a10, a11, t), front - float(int(f0)));
}

#endif
