#include "speculum/sampler/sampler.h"

#include <bit>

namespace speculum {

namespace {

uint64_t pixel_key(uint64_t seed, Vec2i pixel) {
    return mix_bits(seed * 0x9e3779b97f4a7c15ULL ^ (uint64_t(uint32_t(pixel.x)) << 32) ^
                    uint64_t(uint32_t(pixel.y)));
}

uint32_t reverse_bits(uint32_t x) {
    x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
    x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
    x = ((x >> 4) & 0x0f0f0f0fu) | ((x & 0x0f0f0f0fu) << 4);
    x = ((x >> 8) & 0x00ff00ffu) | ((x & 0x00ff00ffu) << 8);
    return (x >> 16) | (x << 16);
}

// [Burley 2020, Listing 2]: the Laine-Karras hash permutes low bits based on higher ones.
uint32_t laine_karras_permutation(uint32_t x, uint32_t seed) {
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return x;
}

/// Owen scrambling of a 32-bit binary fraction (most significant bit first).
uint32_t nested_uniform_scramble(uint32_t x, uint32_t seed) {
    return reverse_bits(laine_karras_permutation(reverse_bits(x), seed));
}

/// The first two Sobol dimensions: van der Corput and the Pascal-matrix generator.
uint32_t sobol_dim0(uint32_t i) { return reverse_bits(i); }
uint32_t sobol_dim1(uint32_t i) {
    uint32_t r = 0;
    for (uint32_t v = 1u << 31; i; i >>= 1, v ^= v >> 1)
        if (i & 1) r ^= v;
    return r;
}

uint32_t hash_dim(uint64_t pixel_seed, uint32_t dim, uint32_t salt) {
    return uint32_t(mix_bits(pixel_seed ^ (uint64_t(dim) << 40) ^ (uint64_t(salt) << 20)));
}

Float to_unit(uint32_t x) {
    return std::min(Float(x) * 0x1.0p-32, Float(1) - 0x1.0p-53);
}

} // namespace

void IndependentSampler::start(uint64_t seed, Vec2i pixel, uint32_t index) {
    m_rng.set_sequence(pixel_key(seed, pixel), mix_bits(index + 0x51ed27ULL));
}

void SobolSampler::start(uint64_t seed, Vec2i pixel, uint32_t index) {
    m_pixel_seed = pixel_key(seed, pixel);
    m_index = index;
    m_dim = 0;
}

Float SobolSampler::next_1d() {
    const uint32_t d = m_dim++;
    const uint32_t i = nested_uniform_scramble(m_index, hash_dim(m_pixel_seed, d, 1));
    return to_unit(nested_uniform_scramble(sobol_dim0(i), hash_dim(m_pixel_seed, d, 2)));
}

Vec2 SobolSampler::next_2d() {
    const uint32_t d = m_dim++;
    const uint32_t i = nested_uniform_scramble(m_index, hash_dim(m_pixel_seed, d, 1));
    return {to_unit(nested_uniform_scramble(sobol_dim0(i), hash_dim(m_pixel_seed, d, 2))),
            to_unit(nested_uniform_scramble(sobol_dim1(i), hash_dim(m_pixel_seed, d, 3)))};
}

} // namespace speculum
