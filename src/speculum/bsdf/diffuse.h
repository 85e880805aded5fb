#pragma once
// Mitsuba's `diffuse` (Lambertian, one-sided) and the `twosided` wrapper.

#include "speculum/bsdf/bsdf.h"
#include "speculum/texture/texture.h"

namespace speculum {

class Diffuse final : public BSDF {
public:
    explicit Diffuse(TexturePtr reflectance);
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override {
        return m_reflectance->eval(si);
    }
    std::string to_string() const override;

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &,
                        const Vec3 &, Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    TexturePtr m_reflectance;
};

/// Makes a one-sided BSDF two-sided: below the surface, both directions are mirrored to the
/// upper side (or a second BSDF is used for the back face, as Mitsuba allows).
class TwoSided final : public CompositeBSDF {
public:
    TwoSided(BSDFPtr front, BSDFPtr back);
    Float eta() const override { return m_front->eta(); }
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override {
        return m_front->diffuse_reflectance(si);
    }
    std::string to_string() const override;

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &,
                        const Vec3 &, Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    BSDFPtr m_front, m_back;
};

} // namespace speculum
