//! Reference of the `sort` stage: a stable sort of (key, value) pairs by key, and the
//! order-preserving map from f32 to u32 keys.

/// Maps an f32 to a u32 whose unsigned order is the float order: negatives below -0.0 below
/// +0.0 below positives, infinities at the ends; NaNs land beyond the infinities of their sign,
/// deterministically.
pub fn ordered_key(value: f32) -> u32 {
    let bits = value.to_bits();
    if bits & 0x8000_0000 != 0 {
        !bits
    } else {
        bits | 0x8000_0000
    }
}

/// Stable sort by key.
pub fn sort_pairs(keys: &[u32], values: &[u32]) -> (Vec<u32>, Vec<u32>) {
    let mut pairs: Vec<(u32, u32)> = keys.iter().copied().zip(values.iter().copied()).collect();
    pairs.sort_by_key(|p| p.0);
    pairs.into_iter().unzip()
}
