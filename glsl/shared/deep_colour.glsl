// Deep-buffer colours in f32 (`deep_colour`, vec4) or in f16 (`deep_colour_half`, two words
// of packed halves), chosen by the kernel's HALF_COLOUR specialization constant. The kernel
// declares both blocks over the same buffer; only the chosen one is touched.
#ifndef DEEP_COLOUR_GLSL
#define DEEP_COLOUR_GLSL

vec4 load_colour(uint index) {
    if (HALF_COLOUR) {
        uvec2 words = deep_colour_half[index];
        return vec4(unpackHalf2x16(words.x), unpackHalf2x16(words.y));
    }
    return deep_colour[index];
}

#endif
