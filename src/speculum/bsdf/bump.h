#pragma once
// Shading-frame modifiers: Mitsuba's `bumpmap` (a height field's gradient tilts the shading
// normal [Blinn78]) and `normalmap` (a texture gives the tangent-space normal). Both evaluate
// the nested BSDF in the perturbed frame: directions are carried through world space into it,
// and the nested model sees a SurfaceInteraction whose sh_frame is the perturbed one. A sampled
// or evaluated wo on different sides of the two frames' surfaces scatters nothing.

#include "speculum/bsdf/bsdf.h"
#include "speculum/texture/texture.h"

namespace speculum {

class PerturbedFrameBSDF : public CompositeBSDF {
public:
    explicit PerturbedFrameBSDF(BSDFPtr nested);
    Float eta() const override { return m_nested->eta(); }
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override {
        return m_nested->diffuse_reflectance(si);
    }
    const BSDFPtr &nested() const { return m_nested; }
    /// The perturbed shading frame at `si`, world space (n on the side of si.n_g).
    virtual Frame perturbed_frame(const SurfaceInteraction &si) const = 0;

protected:
    // In importance mode these also carry the ratio that turns the public wrapper's adjoint
    // correction (written with si.sh_frame) into the one for the perturbed normal n':
    // |wi.n'| |wo.ng| / (|wi.ng| |wo.n'|) [Veach97, Eq. 5.19].
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    BSDFPtr m_nested;
};

/// Mitsuba's `bumpmap`: the luminance of `displacement` is a height h(u, v) along the shading
/// normal; the frame is built from dp/du + (dh/du) n and dp/dv + (dh/dv) n, ignoring the
/// normal's own derivative (as Mitsuba), so constant offsets of h change nothing. `scale`
/// multiplies the height (a Mitsuba 3 parameter; Mitsuba 0.6 scenes use a `scale` texture).
class BumpMap final : public PerturbedFrameBSDF {
public:
    BumpMap(TexturePtr displacement, BSDFPtr nested, Float scale = 1);
    Frame perturbed_frame(const SurfaceInteraction &si) const override;
    std::string to_string() const override;

private:
    TexturePtr m_displacement;
    Float m_scale;
};

/// `normalmap`: the texture's RGB value v encodes the normal n = 2 v - 1 relative to the
/// shading frame; the tangent is dp/du made orthogonal to it.
class NormalMap final : public PerturbedFrameBSDF {
public:
    NormalMap(TexturePtr normals, BSDFPtr nested);
    Frame perturbed_frame(const SurfaceInteraction &si) const override;
    std::string to_string() const override;

private:
    TexturePtr m_normals;
};

} // namespace speculum
