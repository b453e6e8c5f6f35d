// Deep-buffer reads, for the kernels that only read the deep buffer. Colours are f32 (four
// words) or f16 (two words of packed halves), chosen by the kernel's HALF_COLOUR
// specialization constant. The kernel declares its colours, meta words and ring as uniform
// texel buffers of words (`deep_colour_words`, `deep_colour_half_words`, `deep_meta_words`,
// and `deep_ring_words` unless DEEP_NO_RING): on a CPU device a texel fetch is a gather, where
// a storage-buffer read at a per-lane address is a bounds-checked load per lane.
#ifndef DEEP_COLOUR_GLSL
#define DEEP_COLOUR_GLSL

uint deep_word(usamplerBuffer words, uint index) {
    return texelFetch(words, int(index)).r;
}

vec4 load_colour(uint index) {
    if (HALF_COLOUR) {
        return vec4(unpackHalf2x16(deep_word(deep_colour_half_words, 2u * index)), unpackHalf2x16(deep_word(deep_colour_half_words, 2u * index + 1u)));
    }
    uint w = 4u * index;
    return uintBitsToFloat(uvec4(deep_word(deep_colour_words, w), deep_word(deep_colour_words, w + 1u),
                                 deep_word(deep_colour_words, w + 2u), deep_word(deep_colour_words, w + 3u)));
}

// The sample's (iteration, packed offset and validity) words.
uvec2 load_meta(uint index) {
    return uvec2(deep_word(deep_meta_words, 2u * index), deep_word(deep_meta_words, 2u * index + 1u));
}

#ifndef DEEP_NO_RING
// The newest layer of `pixel` (DEPTH > 1).
uint load_ring(uint pixel) {
    return deep_word(deep_ring_words, pixel);
}
#endif

#endif
