#include "speculum/bsdf/fresnel.h"

#include <algorithm>
#include <cctype>
#include <cmath>

namespace speculum {

Float fresnel_dielectric(Float cos_i, Float eta, Float &cos_t) {
    if (eta == 1) {
        cos_t = -cos_i;
        return 0;
    }
    // Snell's law: sin_t = sin_i / eta_rel with eta_rel = eta (entering) or 1 / eta (leaving).
    const Float scale = cos_i > 0 ? 1 / eta : eta;
    const Float cos_t2 = 1 - (1 - cos_i * cos_i) * (scale * scale);
    if (cos_t2 <= 0) {
        cos_t = 0;
        return 1;
    }
    const Float ci = std::abs(cos_i), ct = std::sqrt(cos_t2);
    cos_t = cos_i > 0 ? -ct : ct;
    // [Born & Wolf, Sec. 1.5.2]: amplitude ratios for s and p polarisation, with e the index
    // ratio across the interface in the direction of travel.
    const Float e = cos_i > 0 ? eta : 1 / eta;
    const Float rs = (ci - e * ct) / (ci + e * ct);
    const Float rp = (e * ci - ct) / (e * ci + ct);
    return 0.5 * (rs * rs + rp * rp);
}

std::optional<Float> lookup_ior(const std::string &name_) {
    std::string name = name_;
    std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
    // Mitsuba 0.6's table of named indices of refraction (at 589 nm).
    static const struct {
        const char *name;
        Float ior;
    } table[] = {{"vacuum", 1.0},           {"helium", 1.000036},      {"hydrogen", 1.000132},
                 {"air", 1.000277},         {"carbon dioxide", 1.00045}, {"water", 1.3330},
                 {"acetone", 1.36},         {"ethanol", 1.361},        {"carbon tetrachloride", 1.461},
                 {"glycerol", 1.4729},      {"benzene", 1.501},        {"silicone oil", 1.52045},
                 {"bromine", 1.661},        {"water ice", 1.31},       {"fused quartz", 1.458},
                 {"pyrex", 1.470},          {"acrylic glass", 1.49},   {"polypropylene", 1.49},
                 {"bk7", 1.5046},           {"sodium chloride", 1.544}, {"amber", 1.55},
                 {"pet", 1.5750},           {"diamond", 2.419}};
    for (auto &e : table)
        if (name == e.name) return e.ior;
    return std::nullopt;
}

} // namespace speculum
