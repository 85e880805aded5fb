#include "speculum/emitter/emitter.h"
#include "speculum/core/frame.h"
#include "speculum/core/warp.h"
#include "speculum/geometry/shape.h"

#include <fmt/format.h>

namespace speculum {

// --- area -----------------------------------------------------------------------------------

AreaEmitter::AreaEmitter(const Spectrum &radiance)
    : AreaEmitter(std::make_shared<ConstantTexture>(radiance)) {}

AreaEmitter::AreaEmitter(TexturePtr radiance) : m_radiance(std::move(radiance)) {
    m_flags = EmitterFlags::Surface;
}

Spectrum AreaEmitter::eval(const SurfaceInteraction &si, const Vec3 &w) const {
    return dot(si.n_g, w) > 0 ? m_radiance->eval(si) : Spectrum();
}

Spectrum AreaEmitter::radiance_at(const PositionSample &ps) const {
    if (m_radiance->is_constant()) return m_radiance->mean();
    SurfaceInteraction si;
    si.p = ps.p;
    si.n_g = ps.n;
    si.sh_frame = Frame(ps.n);
    si.uv = ps.uv;
    si.shape = m_shape;
    return m_radiance->eval(si);
}

std::optional<DirectSample> AreaEmitter::sample_direct(const Vec3 &ref, const Vec2 &u) const {
    PositionSample ps;
    Float pdf_w = 0;
    if (!m_shape->sample_direct(ref, u, ps, pdf_w) || !(pdf_w > 0)) return std::nullopt;
    DirectSample ds;
    ds.p = ps.p;
    ds.n = ps.n;
    ds.offset_eps = ps.offset_eps;
    const Vec3 d = ps.p - ref;
    ds.dist = norm(d);
    if (!(ds.dist > 0)) return std::nullopt;
    ds.d = d / ds.dist;
    if (dot(ps.n, ds.d) >= 0) return std::nullopt; // the back side emits nothing
    ds.pdf_w = pdf_w;
    ds.value = radiance_at(ps) / pdf_w;
    return ds;
}

Float AreaEmitter::pdf_direct(const Vec3 &ref, const SurfaceInteraction &si) const {
    if (dot(si.n_g, si.p - ref) >= 0) return 0;
    return m_shape->pdf_direct(ref, si.p, si.n_g);
}

std::optional<EmitterRaySample> AreaEmitter::sample_ray(const Vec2 &u_pos, const Vec2 &u_dir) const {
    const PositionSample ps = m_shape->sample_position(u_pos);
    const Vec3 local = warp::square_to_cosine_hemisphere(u_dir);
    EmitterRaySample rs;
    rs.p = ps.p;
    rs.n = ps.n;
    rs.d = Frame(ps.n).to_world(local);
    rs.pdf_a = ps.pdf_a;
    rs.pdf_dir = warp::square_to_cosine_hemisphere_pdf(local);
    if (!(rs.pdf_dir > 0)) return std::nullopt;
    // Le cos / (pdf_a * cos / pi) = Le pi / pdf_a.
    rs.weight = radiance_at(ps) * (Pi / ps.pdf_a);
    rs.offset_eps = ps.offset_eps;
    rs.uv = ps.uv;
    return rs;
}

Spectrum AreaEmitter::eval_ray(const PositionSample &ps, const Vec3 &d) const {
    return dot(ps.n, d) > 0 ? radiance_at(ps) : Spectrum();
}

Float AreaEmitter::pdf_ray_position(const PositionSample &ps) const {
    return m_shape->pdf_position(ps.p);
}

Float AreaEmitter::pdf_ray_direction(const PositionSample &ps, const Vec3 &d) const {
    return std::max<Float>(0, dot(ps.n, d)) * InvPi;
}

std::string AreaEmitter::to_string() const {
    return fmt::format("area (radiance {})", m_radiance->to_string());
}

// --- point ----------------------------------------------------------------------------------

PointEmitter::PointEmitter(const Vec3 &position, const Spectrum &intensity)
    : m_position(position), m_intensity(intensity) {
    m_flags = EmitterFlags::DeltaPosition;
}

std::optional<DirectSample> PointEmitter::sample_direct(const Vec3 &ref, const Vec2 &) const {
    DirectSample ds;
    ds.p = m_position;
    const Vec3 d = m_position - ref;
    ds.dist = norm(d);
    if (!(ds.dist > 0)) return std::nullopt;
    ds.d = d / ds.dist;
    ds.pdf_w = 1;
    ds.delta = true;
    ds.value = m_intensity / (ds.dist * ds.dist);
    return ds;
}

std::optional<EmitterRaySample> PointEmitter::sample_ray(const Vec2 &, const Vec2 &u_dir) const {
    EmitterRaySample rs;
    rs.p = m_position;
    rs.d = warp::square_to_uniform_sphere(u_dir);
    rs.pdf_a = 1;
    rs.pdf_dir = warp::square_to_uniform_sphere_pdf();
    rs.weight = m_intensity * (4 * Pi);
    return rs;
}

std::string PointEmitter::to_string() const {
    return fmt::format("point ([{}, {}, {}])", m_position.x, m_position.y, m_position.z);
}

} // namespace speculum
