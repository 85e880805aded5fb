#include "speculum/bsdf/difftrans.h"
#include "speculum/core/warp.h"

namespace speculum {

DiffuseTransmitter::DiffuseTransmitter(TexturePtr transmittance)
    : m_transmittance(std::move(transmittance)) {
    add_lobe(BSDFFlags::DiffuseTransmission);
}

std::string DiffuseTransmitter::to_string() const {
    return "difftrans (" + m_transmittance->to_string() + ")";
}

Spectrum DiffuseTransmitter::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                        const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || !ctx.is_enabled(BSDFFlags::DiffuseTransmission, 0) ||
        wi.z * wo.z >= 0)
        return {};
    return m_transmittance->eval(si) * (InvPi * std::abs(wo.z));
}

Float DiffuseTransmitter::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &,
                                    const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || !ctx.is_enabled(BSDFFlags::DiffuseTransmission, 0) ||
        wi.z * wo.z >= 0)
        return 0;
    return InvPi * std::abs(wo.z);
}

std::optional<BSDFSample> DiffuseTransmitter::sample_model(const BSDFContext &ctx,
                                                           const SurfaceInteraction &si,
                                                           const Vec3 &wi, Float,
                                                           const Vec2 &u) const {
    if (!ctx.is_enabled(BSDFFlags::DiffuseTransmission, 0) || wi.z == 0) return std::nullopt;
    BSDFSample s;
    // Cosine-distributed on the side opposite to wi.
    s.wo = warp::square_to_cosine_hemisphere(u);
    if (wi.z > 0) s.wo.z = -s.wo.z;
    s.pdf = InvPi * std::abs(s.wo.z);
    if (!(s.pdf > 0)) return std::nullopt;
    s.weight = m_transmittance->eval(si);
    s.sampled_flags = BSDFFlags::DiffuseTransmission;
    s.sampled_component = 0;
    s.eta = 1;
    return s;
}

} // namespace speculum
