#pragma once
// PCG32 random number generator [O'Neill 2014, "PCG: A Family of Simple Fast Space-Efficient
// Statistically Good Algorithms for Random Number Generation"], the XSH-RR variant.

#include <cstdint>

namespace speculum {

class PCG32 {
public:
    static constexpr uint64_t DefaultState = 0x853c49e6748fea9bULL;
    static constexpr uint64_t DefaultStream = 0xda3e39cb94b95bdbULL;
    static constexpr uint64_t Mult = 0x5851f42d4c957f2dULL;

    PCG32() = default;
    PCG32(uint64_t seq_index, uint64_t seed) { set_sequence(seq_index, seed); }

    /// Selects the stream `seq_index` and seeds it; distinct streams are independent.
    void set_sequence(uint64_t seq_index, uint64_t seed) {
        m_state = 0u;
        m_inc = (seq_index << 1u) | 1u;
        next_u32();
        m_state += seed;
        next_u32();
    }

    uint32_t next_u32() {
        const uint64_t old = m_state;
        m_state = old * Mult + m_inc;
        const uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
        const uint32_t rot = uint32_t(old >> 59u);
        return (xorshifted >> rot) | (xorshifted << ((~rot + 1u) & 31));
    }

    /// Uniform in [0, 1) with 53 random bits.
    double next_double() {
        const uint64_t hi = next_u32(), lo = next_u32();
        const uint64_t bits = ((hi << 32) | lo) >> 11;
        return double(bits) * 0x1.0p-53;
    }

    /// Uniform integer in [0, bound) without modulo bias.
    uint32_t next_bounded(uint32_t bound) {
        const uint32_t threshold = (~bound + 1u) % bound;
        for (;;) {
            const uint32_t r = next_u32();
            if (r >= threshold) return r % bound;
        }
    }

    /// Skips `delta` steps ahead (or back for negative values) in O(log delta).
    void advance(int64_t idelta) {
        uint64_t cur_mult = Mult, cur_plus = m_inc, acc_mult = 1u, acc_plus = 0u;
        uint64_t delta = uint64_t(idelta);
        while (delta > 0) {
            if (delta & 1) {
                acc_mult *= cur_mult;
                acc_plus = acc_plus * cur_mult + cur_plus;
            }
            cur_plus = (cur_mult + 1) * cur_plus;
            cur_mult *= cur_mult;
            delta /= 2;
        }
        m_state = acc_mult * m_state + acc_plus;
    }

    bool operator==(const PCG32 &o) const = default;

private:
    uint64_t m_state = DefaultState;
    uint64_t m_inc = DefaultStream;
};

/// A 64-bit mix (SplitMix64 finaliser) to derive per-pixel, per-pass seeds.
inline uint64_t mix_bits(uint64_t v) {
    v ^= v >> 31;
    v *= 0x7fb5d329728ea185ULL;
    v ^= v >> 27;
    v *= 0x81dadef4bc2dd44dULL;
    v ^= v >> 33;
    return v;
}

/// Element i (< n) of a pseudo-random permutation of 0 .. n-1 chosen by `key`: a balanced
/// Feistel network of four rounds on 2h-bit integers (2^{2h} >= n), round function mix_bits of
/// the key, the round and the right half [Luby & Rackoff 1988: with random round functions
/// four rounds are a pseudo-random permutation], applied again while the result is >= n
/// ("cycle walking" [Black & Rogaway 2002]: the orbit of i returns to [0, n), so the
/// restriction is a permutation of 0 .. n-1; fewer than 4 rounds of it on average), then
/// rotated by an offset drawn from the key (as Kensler's permute() [Kensler 2013, Sec. 3]):
/// over uniform keys each element is uniform on 0 .. n-1 whatever the network's quality on
/// few bits (far from uniform there: without the offset element 0 of n = 10 fails Pearson).
inline uint32_t permute_index(uint32_t i, uint32_t n, uint64_t key) {
    if (n <= 1) return 0;
    int bits = 1;
    while (bits < 32 && (uint64_t(1) << bits) < n) ++bits;
    const int h = (bits + 1) / 2;
    const uint64_t half = (uint64_t(1) << h) - 1;
    uint64_t x = i;
    do {
        uint64_t l = x >> h, r = x & half;
        for (uint64_t round = 0; round < 4; ++round) {
            const uint64_t f = mix_bits(key ^ (round << 59) ^ (r * 0x9e3779b97f4a7c15ULL)) & half;
            const uint64_t t = l ^ f;
            l = r;
            r = t;
        }
        x = (l << h) | r;
    } while (x >= n);
    return uint32_t((x + mix_bits(key ^ 0x6f6666736574ULL) % n) % n);
}

} // namespace speculum
