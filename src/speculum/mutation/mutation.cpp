// The mutator factory and the perturbation distributions [Veach97, Sec. 11.4.2].

#include "speculum/mutation/mutation.h"

#include "speculum/core/frame.h"
#include "speculum/mutation/bidirectional.h"
#include "speculum/mutation/caustic.h"
#include "speculum/mutation/distance.h"
#include "speculum/mutation/lens.h"
#include "speculum/mutation/manifold.h"
#include "speculum/mutation/multichain.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <cmath>
#include <stdexcept>

namespace speculum {

Float LogRadius::sample(Float u) const {
    return r1 * std::pow(r2 / r1, u);
}

Float LogRadius::pdf(Float r) const {
    if (!(r >= r1 && r <= r2)) return 0;
    return 1 / (r * std::log(r2 / r1));
}

Float LogRadius::pdf_plane(Float r) const {
    const Float p = pdf(r);
    return p > 0 ? p / (2 * Pi * r) : 0;
}

Float LogRadius::pdf_sphere(Float theta) const {
    const Float p = pdf(theta);
    return p > 0 ? p / (2 * Pi * std::sin(theta)) : 0;
}

Vec3 perturb_direction(const Vec3 &axis, Float theta, Float phi) {
    const Frame f(axis);
    const Float st = std::sin(theta);
    return normalize(f.to_world(Vec3(st * std::cos(phi), st * std::sin(phi), std::cos(theta))));
}

Float angle_between(const Vec3 &a, const Vec3 &b) {
    // 2 atan2(|a - b|, |a + b|): accurate for small and large angles.
    return 2 * std::atan2(norm(a - b), norm(a + b));
}

namespace {

/// Veach's jump sizes: r1 = 0.1 pixel, r2 = sqrt(0.05 A_img / pi) (an offset disk covering 5% of
/// the image) [Veach97, Sec. 11.4.2.2]; angles via the angle of one pixel.
PerturbationSizes perturbation_sizes(const Scene &scene, const MutatorSettings &m) {
    PerturbationSizes s;
    s.max_depth = m.max_depth;
    s.exclude_direct = m.exclude_direct;
    s.exclude_chains = m.exclude_chains && !scene.has_media();
    const Vec2i size = scene.sensor().film().size();
    s.film = LogRadius{0.1, std::sqrt(0.05 * Float(size.x) * Float(size.y) / Pi)};
    // The angle of a pixel: the smaller of the horizontal and vertical ones [Mitsuba 0.6].
    Float fov_x = 45;
    if (auto *p = dynamic_cast<const PerspectiveCamera *>(&scene.sensor())) fov_x = p->fov_x();
    const Float aspect = Float(size.x) / Float(size.y);
    const Float fov_y = 2 * std::atan(std::tan(fov_x * Pi / 360) / aspect) * 180 / Pi;
    const Float pixel_angle = std::min(fov_x / Float(size.x), fov_y / Float(size.y)) * Pi / 180;
    s.angle = LogRadius{s.film.r1 * pixel_angle, s.film.r2 * pixel_angle};
    s.chain_angle = LogRadius{0.0001 * Pi / 180, 0.1 * Pi / 180};
    s.film_area = Float(size.x) * Float(size.y);
    return s;
}

} // namespace

std::unique_ptr<Mutator> make_mutator(const std::string &name, const Scene &scene,
                                      const MutatorSettings &s) {
    if (name == "bidirectional") {
        MutatorSettings b = s;
        b.media = scene.has_media();
        b.exclude_chains = s.exclude_chains && !b.media;
        return std::make_unique<BidirectionalMutation>(b);
    }
    if (name == "lens") return std::make_unique<LensPerturbation>(perturbation_sizes(scene, s));
    if (name == "caustic")
        return std::make_unique<CausticPerturbation>(perturbation_sizes(scene, s));
    if (name == "multichain")
        return std::make_unique<MultiChainPerturbation>(perturbation_sizes(scene, s));
    if (name == "distance")
        return std::make_unique<DistancePerturbation>(perturbation_sizes(scene, s));
    if (name == "manifold") {
        auto m = std::make_unique<ManifoldPerturbation>(
            scene, s.lambda, s.avg_angle_change_surface > 0 ? s.avg_angle_change_surface : 1,
            s.avg_angle_change_medium > 0 ? s.avg_angle_change_medium : 1, s.specular_media);
        m->set_depth_limits(s.max_depth, s.exclude_direct,
                            s.exclude_chains && !scene.has_media());
        return m;
    }
    throw std::invalid_argument(
        "unknown mutation \"" + name +
        "\" (valid: bidirectional, lens, caustic, multichain, distance, manifold)");
}

} // namespace speculum
