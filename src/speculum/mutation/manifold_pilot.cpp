// theta_diff of the manifold perturbation learned in a pilot run (mutation/manifold.h,
// MANIFOLD.md Sec. 1.7).

#include "speculum/mutation/manifold.h"

#include "speculum/bsdf/bsdf.h"
#include "speculum/geometry/shape.h"
#include "speculum/manifold/constraint.h"
#include "speculum/medium/medium.h"
#include "speculum/pathspace/path_sampler.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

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

/// Whether some medium of the scene (inside or outside a shape, or the sensor's) has an
/// anisotropic phase function: a medium vertex with 0 < P_ns < 1.
bool scene_has_anisotropic_media(const Scene &scene) {
    auto aniso = [](const Medium *m) { return m && m->phase().mean_cosine() != 0; };
    if (aniso(scene.sensor().medium())) return true;
    for (const auto &shape : scene.shapes())
        if (aniso(shape->interior()) || aniso(shape->exterior())) return true;
    return false;
}

/// Angle (radians) between the directions from vertex i of y to its neighbours; -1 if
/// undefined (Mitsuba's statistic of a medium x_b is the change of this angle).
Float scattering_angle(const Path &y, int i) {
    if (i < 1 || i + 1 >= y.n || y.x[i].kind != VertexKind::Medium) return -1;
    const Vec3 wi = y.x[i - 1].p - y.x[i].p, wo = y.x[i + 1].p - y.x[i].p;
    const Float l = norm(wi) * norm(wo);
    if (!(l > 0) || !std::isfinite(l)) return -1;
    return std::acos(std::clamp(dot(wi, wo) / l, Float(-1), Float(1)));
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

Float ManifoldPerturbation::scattering_angle_change(const Path &x, const Path &y, int b) {
    if (x.n != y.n) return -1;
    const Float ax = scattering_angle(x, b), ay = scattering_angle(y, b);
    return ax >= 0 && ay >= 0 ? std::abs(ax - ay) : -1;
}

AngleChangePilot learn_avg_angle_change(const Scene &scene, const BidirPathSampler &ps,
                                        const MutatorSettings &ms, uint64_t seed,
                                        uint64_t max_samples, uint64_t max_measured) {
    AngleChangePilot out;
    // Each angle is learned if it is not given (0) and can matter in this scene
    const bool surface = !(ms.avg_angle_change_surface > 0);
    const bool medium = !(ms.avg_angle_change_medium > 0);
    out.needed = surface && scene_has_glossy(scene);
    out.medium_needed = medium && ms.specular_media && scene_has_anisotropic_media(scene);
    if (!surface) out.degrees = ms.avg_angle_change_surface;
    if (!medium) out.medium_degrees = ms.avg_angle_change_medium;
    if (!out.needed && !out.medium_needed) return out;
    ManifoldPerturbation mut(scene, ms.lambda, out.degrees, out.medium_degrees, ms.specular_media);
    auto ws = ps.make_workspace();
    IndependentSampler replay(1), rng(1);
    std::vector<PathSampleRecord> records;
    Path x, y;
    // Running means of the angle changes in degrees, from Mitsuba's guess with its weight
    struct Mean {
        double sum = InitialWeight * InitialDegrees, weight = InitialWeight;
        /// Adds an angle (radians; ignored if negative); true when the count reaches a multiple
        /// of UpdateEvery (the pilot mutator then takes the running mean).
        bool add(Float angle, uint64_t &count) {
            if (!(angle >= 0)) return false;
            sum += angle * 180 / Pi;
            weight += 1;
            return ++count % UpdateEvery == 0;
        }
        Float degrees() const { return std::clamp(Float(sum / weight), Float(1e-6), Float(179)); }
    } surf, med;
    const uint64_t proposal_seed = mix_bits(seed ^ 0x70696c6fULL);
    auto done = [&] {
        return (!out.needed || out.measured >= max_measured) &&
               (!out.medium_needed || out.medium_measured >= max_measured);
    };
    for (uint64_t i = 0; i < max_samples && !done(); ++i) {
        ++out.samples;
        // --- A seed sample and its paths (as erpt's seeds) -----------------------------------
        seed_sampler_start(replay, seed, i);
        ps.sample(replay, ws, records);
        rng.start(proposal_seed, Vec2i(int(i & 0x7fffffff), int(i >> 31)), 0);
        for (const PathSampleRecord &rec : records) {
            if (done()) break;
            seed_sampler_start(replay, seed, i);
            const int n = ps.rebuild(replay, ws, rec.s, rec.t);
            if (n < 3 || !x.assign(scene, ws.full.data(), n) || !(mut.suitability(x) > 0))
                continue;
            // --- One perturbation, its half-vector change at x_b --------------------------------
            MutationRecord mr;
            if (!mut.sample(scene, rng, x, y, mr)) continue;
            const int b = mr.added_light;
            if (out.needed && out.measured < max_measured &&
                surf.add(ManifoldPerturbation::half_vector_change(x, y, b), out.measured))
                mut.set_avg_angle_change_deg(surf.degrees());
            if (out.medium_needed && out.medium_measured < max_measured &&
                med.add(ManifoldPerturbation::scattering_angle_change(x, y, b), out.medium_measured))
                mut.set_avg_angle_change_medium_deg(med.degrees());
        }
    }
    if (out.needed) out.degrees = surf.degrees();
    if (out.medium_needed) out.medium_degrees = med.degrees();
    return out;
}

} // namespace speculum
