#include "speculum/bsdf/diffuse.h"
#include "speculum/core/warp.h"

namespace speculum {

// --- diffuse --------------------------------------------------------------------------------

Diffuse::Diffuse(TexturePtr reflectance) : m_reflectance(std::move(reflectance)) {
    add_lobe(BSDFFlags::DiffuseReflection);
}

std::string Diffuse::to_string() const { return "diffuse (" + m_reflectance->to_string() + ")"; }

Spectrum Diffuse::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                             const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || !ctx.is_enabled(BSDFFlags::DiffuseReflection, 0) ||
        wi.z <= 0 || wo.z <= 0)
        return {};
    return m_reflectance->eval(si) * (InvPi * wo.z);
}

Float Diffuse::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &, const Vec3 &wi,
                         const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || !ctx.is_enabled(BSDFFlags::DiffuseReflection, 0) ||
        wi.z <= 0 || wo.z <= 0)
        return 0;
    return warp::square_to_cosine_hemisphere_pdf(wo);
}

std::optional<BSDFSample> Diffuse::sample_model(const BSDFContext &ctx,
                                                const SurfaceInteraction &si, const Vec3 &wi,
                                                Float, const Vec2 &u) const {
    if (!ctx.is_enabled(BSDFFlags::DiffuseReflection, 0) || wi.z <= 0) return std::nullopt;
    BSDFSample s;
    s.wo = warp::square_to_cosine_hemisphere(u);
    s.pdf = warp::square_to_cosine_hemisphere_pdf(s.wo);
    if (!(s.pdf > 0)) return std::nullopt;
    s.weight = m_reflectance->eval(si);
    s.sampled_flags = BSDFFlags::DiffuseReflection;
    s.sampled_component = 0;
    return s;
}

// --- twosided -------------------------------------------------------------------------------

TwoSided::TwoSided(BSDFPtr front, BSDFPtr back) : m_front(std::move(front)), m_back(std::move(back)) {
    for (auto &l : m_front->lobes()) add_lobe(l.flags, l.roughness);
    if (m_back != m_front)
        for (auto &l : m_back->lobes()) add_lobe(l.flags, l.roughness);
}

std::string TwoSided::to_string() const { return "twosided (" + m_front->to_string() + ")"; }

namespace {
Vec3 flip_z(const Vec3 &v) { return {v.x, v.y, -v.z}; }
} // namespace

Spectrum TwoSided::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                              const Vec3 &wi, const Vec3 &wo, Measure m) const {
    if (wi.z > 0) return nested_eval(*m_front, ctx, si, wi, wo, m);
    return nested_eval(*m_back, ctx, si, flip_z(wi), flip_z(wo), m);
}

Float TwoSided::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                          const Vec3 &wo, Measure m) const {
    if (wi.z > 0) return nested_pdf(*m_front, ctx, si, wi, wo, m);
    return nested_pdf(*m_back, ctx, si, flip_z(wi), flip_z(wo), m);
}

std::optional<BSDFSample> TwoSided::sample_model(const BSDFContext &ctx,
                                                 const SurfaceInteraction &si, const Vec3 &wi,
                                                 Float ul, const Vec2 &u) const {
    if (wi.z > 0) return nested_sample(*m_front, ctx, si, wi, ul, u);
    auto s = nested_sample(*m_back, ctx, si, flip_z(wi), ul, u);
    if (s) s->wo = flip_z(s->wo);
    return s;
}

} // namespace speculum

