#pragma once
// Renders a shared third-party scene with a given integrator and compares it with the Mitsuba
// 0.6 reference in ../shared/refs (refs/README.md): mean luminance within 3 % and relative MSE
// below twice Mitsuba's own 64-spp figure, scaled by 64 / spp (variance-dominated error).
// Skips when ../shared is absent or the scene still needs unimplemented plugins.

#include "speculum/core/vector.h"

#include <cstdint>
#include <string>

namespace speculum::test {

struct ReferenceCase {
    const char *scene;
    int max_depth;
    Vec2i size;
    /// Mitsuba 0.6's own 64-spp relMSE against the reference, for this integrator.
    double mitsuba_rel_mse_64;
};

void check_reference(const std::string &integrator, const ReferenceCase &ref, uint64_t spp,
                     uint64_t seed = 0);

} // namespace speculum::test
