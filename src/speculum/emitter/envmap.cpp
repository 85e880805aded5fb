#include "speculum/emitter/envmap.h"
#include "speculum/core/frame.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

EnvironmentMap::EnvironmentMap(Image image, const Transform &to_world, Float scale,
                               std::string name)
    : m_image(std::move(image)), m_to_world(to_world), m_to_local(to_world.inverse()),
      m_scale(scale), m_name(std::move(name)) {
    m_flags = EmitterFlags::Infinite;
    const int w = m_image.width(), h = m_image.height();

    // --- Luminance integrated over each pixel of the bilinear reconstruction -------------
    // In 1D, the linear interpolant between pixel centres integrates over pixel i to
    // (L[i-1] + 6 L[i] + L[i+1]) / 8; the 2D weights are the tensor product (u repeats,
    // v clamps, as the lookup).
    std::vector<Float> lum(size_t(w) * h), row_filtered(size_t(w) * h), weights(size_t(w) * h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            lum[size_t(y) * w + x] = std::max(0.0, m_image.rgb(x, y).luminance());
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const Float l = lum[size_t(y) * w + (x + w - 1) % w], c = lum[size_t(y) * w + x],
                        r = lum[size_t(y) * w + (x + 1) % w];
            row_filtered[size_t(y) * w + x] = (l + 6 * c + r) / 8;
        }
    for (int y = 0; y < h; ++y) {
        const Float sin_theta = std::sin((y + 0.5) * Pi / h);
        for (int x = 0; x < w; ++x) {
            const Float t = row_filtered[size_t(std::max(y - 1, 0)) * w + x],
                        c = row_filtered[size_t(y) * w + x],
                        b = row_filtered[size_t(std::min(y + 1, h - 1)) * w + x];
            weights[size_t(y) * w + x] = (t + 6 * c + b) / 8 * sin_theta;
        }
    }
    m_distr = Distribution2D(weights, w, h);
}

void EnvironmentMap::set_scene_bounds(const Bounds3 &bounds) {
    m_geo_sphere = BoundingSphere::of(bounds);
    m_scene_sphere = m_geo_sphere;
    m_scene_sphere.radius *= 1.5; // as Mitsuba's createShape
}

Vec2 EnvironmentMap::uv_of(const Vec3 &d) const {
    const Vec3 v = normalize(m_to_local.vector(d));
    Float u = std::atan2(v.x, -v.z) * Inv2Pi;
    if (u < 0) u += 1;
    if (u >= 1) u = 0;
    return Vec2(u, std::acos(std::clamp(v.y, Float(-1), Float(1))) * InvPi);
}

Vec3 EnvironmentMap::direction_of(const Vec2 &uv) const {
    const Float phi = 2 * Pi * uv.x, theta = Pi * uv.y;
    const Float sin_theta = std::sin(theta);
    const Vec3 local(std::sin(phi) * sin_theta, std::cos(theta), -std::cos(phi) * sin_theta);
    return normalize(m_to_world.vector(local));
}

Spectrum EnvironmentMap::texel(int x, int y) const {
    const int w = m_image.width(), h = m_image.height();
    x = ((x % w) + w) % w;
    y = std::clamp(y, 0, h - 1);
    return m_image.rgb(x, y);
}

Spectrum EnvironmentMap::lookup(const Vec2 &uv) const {
    if (!std::isfinite(uv.x) || !std::isfinite(uv.y)) return {};
    const Float x = uv.x * m_image.width() - 0.5, y = uv.y * m_image.height() - 0.5;
    const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
    const Float fx = x - x0, fy = y - y0;
    const Spectrum v = texel(x0, y0) * ((1 - fx) * (1 - fy)) + texel(x0 + 1, y0) * (fx * (1 - fy)) +
                       texel(x0, y0 + 1) * ((1 - fx) * fy) + texel(x0 + 1, y0 + 1) * (fx * fy);
    return v * m_scale;
}

Spectrum EnvironmentMap::eval_environment(const Vec3 &d) const {
    return lookup(uv_of(d));
}

Float EnvironmentMap::pdf_environment(const Vec3 &, const Vec3 &d) const {
    const Vec2 uv = uv_of(d);
    const Float sin_theta = std::sin(uv.y * Pi);
    if (!(sin_theta > 0)) return 0;
    return m_distr.pdf(uv) / (2 * Pi * Pi * sin_theta);
}

std::optional<DirectSample> EnvironmentMap::sample_direct(const Vec3 &ref, const Vec2 &u) const {
    const Distribution2D::Sample s = m_distr.sample(u);
    const Float sin_theta = std::sin(s.p.y * Pi);
    if (!(s.pdf > 0) || !(sin_theta > 0)) return std::nullopt;
    DirectSample ds;
    ds.d = direction_of(s.p);
    ds.pdf_w = s.pdf / (2 * Pi * Pi * sin_theta);
    ds.value = lookup(s.p) / ds.pdf_w;
    ds.dist = Infinity;
    ds.p = ref + ds.d;
    if (m_scene_sphere.valid())
        if (auto t = m_scene_sphere.exit_distance(ref, ds.d)) ds.p = ref + ds.d * *t;
    ds.n = -ds.d;
    return ds;
}

std::optional<EmitterRaySample> EnvironmentMap::sample_ray(const Vec2 &u_pos,
                                                           const Vec2 &u_dir) const {
    if (!m_geo_sphere.valid()) return std::nullopt;
    const Distribution2D::Sample s = m_distr.sample(u_dir);
    const Float sin_theta = std::sin(s.p.y * Pi);
    if (!(s.pdf > 0) || !(sin_theta > 0)) return std::nullopt;
    const Vec3 d = -direction_of(s.p); // travels from the environment into the scene
    const Float r = m_geo_sphere.radius;
    const Vec2 disk = warp::square_to_uniform_disk_concentric(u_pos);
    EmitterRaySample rs;
    rs.p = m_geo_sphere.center + (Frame(d).to_world(Vec3(disk.x, disk.y, 0)) - d) * r;
    rs.n = d;
    rs.d = d;
    rs.pdf_a = 1 / (Pi * r * r);
    rs.pdf_dir = s.pdf / (2 * Pi * Pi * sin_theta);
    rs.weight = lookup(s.p) / (rs.pdf_a * rs.pdf_dir); // L cos / (pdf_a pdf_dir), cos = 1
    return rs;
}

std::string EnvironmentMap::to_string() const {
    return fmt::format("envmap ('{}', {}x{}, scale {})", m_name, m_image.width(), m_image.height(),
                       m_scale);
}

} // namespace speculum
