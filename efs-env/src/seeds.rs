//! Seed derivation shared by every stage: the one SplitMix64 of the workspace.

/// SplitMix64's increment (the golden-ratio constant 2⁶⁴/φ).
pub const SPLITMIX_GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// One SplitMix64 output (Steele, Lea & Flood 2014) for the state `z` *before* its increment:
/// a bijective 64-bit mixer. The stream `z, z + γ, z + 2γ, ...` gives
/// `splitmix(z), splitmix(z + γ), ...`, which is SplitMix64's sequence from state `z`.
pub fn splitmix(z: u64) -> u64 {
    let mut z = z.wrapping_add(SPLITMIX_GAMMA);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_reference_sequence() {
        // splitmix64.c (Vigna) from state 0: the first three outputs.
        let mut z = 0u64;
        let mut next = || {
            let v = splitmix(z);
            z = z.wrapping_add(SPLITMIX_GAMMA);
            v
        };
        assert_eq!(next(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(next(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(next(), 0x06c4_5d18_8009_454f);
    }
}
