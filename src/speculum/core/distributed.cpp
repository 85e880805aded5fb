// The parts of core/distributed.h that do not depend on MPI (both builds).
#include "speculum/core/distributed.h"
#include "speculum/core/rng.h"
#include "speculum/image/image.h"

#include <algorithm>

namespace speculum::dist {

uint64_t rank_seed(uint64_t seed, int r) {
    if (r == 0) return seed;
    return mix_bits(seed ^ mix_bits(0x72616e6b00000000ULL + uint64_t(r)));
}

std::pair<uint64_t, uint64_t> share(uint64_t count, int r) {
    const uint64_t n = uint64_t(size()), q = count / n, rem = count % n, ur = uint64_t(r);
    const uint64_t begin = ur * q + std::min(ur, rem);
    return {begin, begin + q + (ur < rem ? 1 : 0)};
}

double sum(double x) {
    allreduce_sum(&x, 1);
    return x;
}

uint64_t sum(uint64_t x) {
    double d = double(x);
    allreduce_sum(&d, 1);
    return uint64_t(d);
}

Image combine_partials(const Image &own, double own_weight, const std::vector<Partial> &others) {
    Image out(own.width(), own.height(), 3);
    double total = own_weight;
    for (const Partial &p : others)
        if (p.weight > 0 && p.width == own.width() && p.height == own.height()) total += p.weight;
    if (!(total > 0)) return own;
    for (int y = 0; y < own.height(); ++y)
        for (int x = 0; x < own.width(); ++x) {
            Spectrum v = own.rgb(x, y) * (own_weight / total);
            for (const Partial &p : others) {
                if (!(p.weight > 0) || p.width != own.width() || p.height != own.height()) continue;
                const float *d = &p.rgb[(size_t(y) * p.width + x) * 3];
                v += Spectrum(d[0], d[1], d[2]) * (p.weight / total);
            }
            out.set_rgb(x, y, v);
        }
    return out;
}

} // namespace speculum::dist
