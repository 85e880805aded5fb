// theta_diff of the manifold perturbation learned in a pilot run (mutation/manifold.h,
// MANIFOLD.md Sec. 1.7).

#include "speculum/mutation/manifold.h"

#include "speculum/bsdf/bsdf.h"
#include "speculum/geometry/shape.h"
#include "speculum/manifold/constraint.h"
#include "speculum/pathspace/path_sampler.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"

#include <algorithm>
#include <cmath>

namespace speculum {

namespace {

/// Generalized half vector of interior surface vertex b of y in its local shading frame,
/// oriented to the upper hemisphere; false if undefined.
bool local_half_vector(const Path &y, int b, Vec3 &h) {
    using namespace manifold;
    if (b < 1 || b + 1 >= y.n || y.x[b].kind != VertexKind::Surface) return false;
    ManifoldChain chain(3);
    chain[0] = pinned_position(y.x[b - 1].p);
    if (!surface_vertex(y.x[b].si, chain[1])) return false;
    chain[2] = movable(y.x[b + 1].p, Vec3(0, 0, 1));
    if (y.x[b - 1].infinite) chain[0].p = y.x[b].p - y.x[b - 1].n;
    if (y.x[b + 1].infinite) chain[2].p = y.x[b].p - y.x[b + 1].n;
    if (!classify(chain)) return false;
    const Vec3 hw = half_vector(chain, 1);
    const Float len = norm(hw);
    if (!(len > 0) || !std::isfinite(len)) return false;
    h = y.x[b].si.to_local(hw / len);
    if (h.z < 0) h = -h;
    return true;
}

/// Whether some shape's BSDF has a smooth lobe of finite nonzero roughness: a vertex the
/// perturbation may treat as specular with 0 < P_ns < 1 (else theta_diff is never used).
bool scene_has_glossy(const Scene &scene) {
    for (const auto &shape : scene.shapes()) {
        const BSDF *bsdf = shape->bsdf();
        if (!bsdf) continue;
        for (const BSDFLobe &l : bsdf->lobes())
            if ((l.flags & BSDFFlags::Smooth) && !(l.flags & BSDFFlags::Diffuse) &&
                l.roughness > 0 && std::isfinite(l.roughness))
                return true;
    }
    return false;
}

/// Mitsuba's initial guess and its weight in pseudo-samples.
constexpr Float InitialDegrees = 1;
constexpr double InitialWeight = 50;
/// Proposals between updates of the pilot mutator's theta_diff.
constexpr uint64_t UpdateEvery = 1000;

} // namespace

Float ManifoldPerturbation::half_vector_change(const Path &x, const Path &y, int b) {
    Vec3 hx, hy;
    if (x.n != y.n || !local_half_vector(x, b, hx) || !local_half_vector(y, b, hy)) return -1;
    return std::acos(std::clamp(dot(hx, hy), Float(-1), Float(1)));
}

AngleChangePilot learn_avg_angle_change(const Scene &scene, const BidirPathSampler &ps,
                                        const MutatorSettings &ms, uint64_t seed,
                                        uint64_t max_samples, uint64_t max_measured) {
    AngleChangePilot out;
    if (!(out.needed = scene_has_glossy(scene))) return out;
    ManifoldPerturbation mut(scene, ms.lambda, InitialDegrees);
    auto ws = ps.make_workspace();
    IndependentSampler replay(1), rng(1);
    std::vector<PathSampleRecord> records;
    Path x, y;
    double sum = InitialWeight * InitialDegrees, weight = InitialWeight;
    const uint64_t proposal_seed = mix_bits(seed ^ 0x70696c6fULL);
    for (uint64_t i = 0; i < max_samples && out.measured < max_measured; ++i) {
        ++out.samples;
        // --- A seed sample and its paths (as erpt's seeds) -----------------------------------
        seed_sampler_start(replay, seed, i);
        ps.sample(replay, ws, records);
        rng.start(proposal_seed, Vec2i(int(i & 0x7fffffff), int(i >> 31)), 0);
        for (const PathSampleRecord &rec : records) {
            if (out.measured >= max_measured) break;
            seed_sampler_start(replay, seed, i);
            const int n = ps.rebuild(replay, ws, rec.s, rec.t);
            if (n < 3 || !x.assign(scene, ws.full.data(), n) || !(mut.suitability(x) > 0))
                continue;
            // --- One perturbation, its half-vector change at x_b --------------------------------
            MutationRecord mr;
            if (!mut.sample(scene, rng, x, y, mr)) continue;
            const Float angle = ManifoldPerturbation::half_vector_change(x, y, mr.added_light);
            if (!(angle >= 0)) continue;
            sum += angle * 180 / Pi;
            weight += 1;
            if (++out.measured % UpdateEvery == 0) mut.set_avg_angle_change_deg(sum / weight);
        }
    }
    out.degrees = std::clamp(Float(sum / weight), Float(1e-6), Float(179));
    return out;
}

} // namespace speculum
