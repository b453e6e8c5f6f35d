// Deep-buffer reads, for the kernels that only read the deep buffer. Colours are f32 (four
// words) or f16 (two words of packed halves), chosen by the kernel's HALF_COLOUR
// specialization constant. The kernel declares its colours, meta words and ring as uniform
// texel buffers: f32 colours as texels of four words (`deep_colour_quads`), packed halves and
// the ring as words (`deep_colour_half_words`, `deep_ring_words` unless DEEP_NO_RING), the meta
// words as texels of two (`deep_meta_pairs`). On a CPU device a texel fetch is a gather, where a
// storage-buffer read at a per-lane address is a bounds-checked load per lane, and one fetch
// of a four-word texel costs far less than four of words (pull_push's pass at 512x512 on
// llvmpipe: 11-13 ms with its pyramid read as words, 8.4-9.7 as four-word texels).
#ifndef DEEP_COLOUR_GLSL
#define DEEP_COLOUR_GLSL

uint deep_word(usamplerBuffer words, uint index) {
    return texelFetch(words, int(index)).r;
}

vec4 load_colour(uint index) {
    if (HALF_COLOUR) {
        return vec4(unpackHalf2x16(deep_word(deep_colour_half_words, 2u * index)), unpackHalf2x16(deep_word(deep_colour_half_words, 2u * index + 1u)));
    }
    return uintBitsToFloat(texelFetch(deep_colour_quads, int(index)));
}

// The sample's (iteration, packed offset and validity) words.
uvec2 load_meta(uint index) {
    return texelFetch(deep_meta_pairs, int(index)).xy;
}

#ifndef DEEP_NO_RING
// The newest layer of `pixel` (DEPTH > 1).
uint load_ring(uint pixel) {
    return deep_word(deep_ring_words, pixel);
}
#endif

#endif
