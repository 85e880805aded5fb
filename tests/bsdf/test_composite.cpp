// Composite BSDFs: mask (pass-through delta lobe), blendbsdf and mixturebsdf (smooth and delta
// members, component offsets), bumpmap and normalmap (perturbed frames from procedural
// textures defined here), and their scene-file parameters.

#include "speculum/bsdf/blend.h"
#include "speculum/bsdf/bump.h"
#include "speculum/bsdf/dielectric.h"
#include "speculum/bsdf/diffuse.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/bsdf/mask.h"
#include "speculum/bsdf/phong.h"
#include "speculum/bsdf/roughdiffuse.h"
#include "speculum/core/error.h"
#include "speculum/core/rng.h"
#include "speculum/core/warp.h"
#include "speculum/scene/loader.h"
#include "support/bsdf_check.h"

#include "support/snippets.h"

#include <gtest/gtest.h>

using namespace speculum;
using test::expect_load_error;
using test::load_bsdf;

namespace {

TexturePtr constant(Float v) {
    return std::make_shared<ConstantTexture>(Spectrum(v));
}
TexturePtr constant(const Spectrum &v) {
    return std::make_shared<ConstantTexture>(v);
}
BSDFPtr diffuse(Float r) {
    return std::make_shared<Diffuse>(constant(r));
}
BSDFPtr glass(Float eta = 1.5) {
    return std::make_shared<SmoothDielectric>(eta, Spectrum(1), Spectrum(1));
}



Vec3 spherical(Float theta, Float phi) {
    return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

/// A height field h(u, v) = a u + b v^2 + c sin(2 pi u); exposes its exact gradient only if
/// `analytic` (else the finite-difference default is used).
class HeightTexture final : public Texture {
public:
    HeightTexture(Float a, Float b, Float c, bool analytic)
        : m_a(a), m_b(b), m_c(c), m_analytic(analytic) {}
    Spectrum eval(const SurfaceInteraction &si) const override { return Spectrum(height(si.uv)); }
    Spectrum mean() const override { return Spectrum(m_a / 2 + m_b / 3); }
    Vec2 eval_gradient(const SurfaceInteraction &si) const override {
        if (!m_analytic) return Texture::eval_gradient(si);
        return exact_gradient(si.uv);
    }
    Vec2 exact_gradient(const Vec2 &uv) const {
        return {m_a + 2 * Pi * m_c * std::cos(2 * Pi * uv.x), 2 * m_b * uv.y};
    }
    std::string to_string() const override { return "height"; }

private:
    Float height(const Vec2 &uv) const {
        return m_a * uv.x + m_b * uv.y * uv.y + m_c * std::sin(2 * Pi * uv.x);
    }
    Float m_a, m_b, m_c;
    bool m_analytic;
};

/// Tangent-space normals normalize(0.4 sin(2 pi u), 0.3 v, 1), encoded as (n + 1) / 2.
class NormalTexture final : public Texture {
public:
    static Vec3 normal(const Vec2 &uv) {
        return normalize(Vec3(0.4 * std::sin(2 * Pi * uv.x), 0.3 * uv.y, 1));
    }
    Spectrum eval(const SurfaceInteraction &si) const override {
        const Vec3 n = normal(si.uv);
        return {(n.x + 1) / 2, (n.y + 1) / 2, (n.z + 1) / 2};
    }
    Spectrum mean() const override { return Spectrum(0.5, 0.5, 1); }
    std::string to_string() const override { return "normals"; }
};

/// The adjoint identity for shading normals: importance-mode eval(wi, wo) |wi.ng| equals
/// radiance-mode eval(wo, wi) |wo.ng| for a reciprocal model (directions local to si).
void expect_adjoint_consistent(const BSDF &b, const SurfaceInteraction &si,
                               const std::string &label) {
    PCG32 rng(8, 8);
    int nonzero = 0;
    for (int i = 0; i < 500; ++i) {
        const Vec3 wi = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        const Vec3 wo = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        const Float wi_ng = std::abs(dot(si.to_world(wi), si.n_g)),
                    wo_ng = std::abs(dot(si.to_world(wo), si.n_g));
        const Spectrum imp = b.eval({TransportMode::Importance}, si, wi, wo) * wi_ng;
        const Spectrum rad = b.eval({TransportMode::Radiance}, si, wo, wi) * wo_ng;
        nonzero += !rad.is_black();
        for (int c = 0; c < 3; ++c)
            ASSERT_NEAR(imp[c], rad[c], 1e-9 * (1 + rad[c]))
                << label << " wi " << wi.x << "," << wi.y << "," << wi.z;
    }
    EXPECT_GT(nonzero, 100) << label;
}

} // namespace

// --- mask ----------------------------------------------------------------------------------

TEST(Mask, StandardChecks) {
    test::BSDFCheckOptions o;
    o.test_count = 3;
    o.incident_cos = {0.9, 0.5, -0.5};
    Mask over_diffuse(constant(0.3), diffuse(0.8));
    EXPECT_TRUE(test::check_bsdf(over_diffuse, "mask 0.3 over diffuse", o));
    Mask coloured(constant(Spectrum(0.2, 0.5, 0.9)),
                  std::make_shared<Phong>(constant(20.0), constant(0.3), constant(0.6)));
    EXPECT_TRUE(test::check_bsdf(coloured, "mask coloured over phong", o));
    o.reciprocal = false;
    Mask over_glass(constant(0.3), glass());
    EXPECT_TRUE(test::check_bsdf(over_glass, "mask 0.3 over dielectric", o));
}

TEST(Mask, PassThroughLobe) {
    const SurfaceInteraction si = test::flat_interaction();
    const Spectrum opacity(0.2, 0.5, 0.9);
    const Float prob = opacity.luminance();
    Mask m(constant(opacity), glass());
    ASSERT_EQ(m.component_count(), 3u);
    EXPECT_EQ(m.lobes()[2].flags, BSDFFlags::Null);
    for (TransportMode mode : {TransportMode::Radiance, TransportMode::Importance})
        for (const Vec3 &wi :
             {spherical(0.6, 0.4), spherical(2.5, 1.0)}) { // below: inside the critical angle
            // Discrete value and probability of -wi; nothing in solid angle.
            const Spectrum f = m.eval({mode}, si, wi, -wi, Measure::Discrete);
            for (int c = 0; c < 3; ++c) EXPECT_NEAR(f[c], 1 - opacity[c], 1e-12);
            EXPECT_NEAR(m.pdf({mode}, si, wi, -wi, Measure::Discrete), 1 - prob, 1e-12);
            EXPECT_TRUE(m.eval({mode}, si, wi, -wi).is_black());
            // Sampling it: weight (1 - opacity) / (1 - prob), no 1 / eta^2 although the nested
            // glass refracts.
            auto s = m.sample({mode}, si, wi, 0.999, {0.5, 0.5});
            ASSERT_TRUE(s);
            EXPECT_EQ(s->sampled_component, 2);
            EXPECT_EQ(s->measure, Measure::Discrete);
            EXPECT_EQ(s->wo, -wi);
            EXPECT_EQ(s->eta, 1);
            for (int c = 0; c < 3; ++c)
                EXPECT_NEAR(s->weight[c], (1 - opacity[c]) / (1 - prob), 1e-12);
            // The nested glass keeps its own radiance scaling, weighted by the opacity.
            BSDFContext only_t{mode};
            only_t.component = 1;
            auto t = m.sample(only_t, si, wi, 0.5, {0.5, 0.5});
            ASSERT_TRUE(t);
            Float cos_t;
            const Float F = fresnel_dielectric(wi.z, 1.5, cos_t);
            const Float eta_rel = wi.z > 0 ? 1.5 : 1 / 1.5;
            const Float expect =
                (1 - F) * (mode == TransportMode::Radiance ? 1 / (eta_rel * eta_rel) : 1);
            EXPECT_NEAR(t->weight.g, opacity.g * expect, 1e-12);
            EXPECT_EQ(t->sampled_component, 1);
        }
    // Normal incidence: the nested refraction coincides with the pass-through direction; the two
    // add up and the sample weight still equals eval / pdf.
    const Vec3 wi(0, 0, 1);
    PCG32 rng(1, 1);
    for (int i = 0; i < 100; ++i) {
        auto s = m.sample({}, si, wi, rng.next_double(), {0.5, 0.5});
        ASSERT_TRUE(s);
        const Spectrum f = m.eval({}, si, wi, s->wo, Measure::Discrete);
        const Float pdf = m.pdf({}, si, wi, s->wo, Measure::Discrete);
        EXPECT_NEAR(s->pdf, pdf, 1e-12);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(s->weight[c], f[c] / pdf, 1e-12);
    }
}

// --- blendbsdf / mixturebsdf ---------------------------------------------------------------

TEST(Blend, StandardChecks) {
    test::BSDFCheckOptions o;
    o.test_count = 3;
    o.incident_cos = {0.9, 0.4, -0.5};
    BlendBSDF blend(constant(0.3), diffuse(0.7), glass());
    EXPECT_TRUE(test::check_bsdf(blend, "blend 0.3 diffuse/dielectric", o));
    MixtureBSDF mix({0.3, 0.5, 0.2},
                    {diffuse(0.9), glass(1.33),
                     std::make_shared<RoughDiffuse>(constant(0.6), constant(0.5), false)});
    EXPECT_TRUE(test::check_bsdf(mix, "mixture diffuse/dielectric/roughdiffuse", o));
    // Weights summing to less than one absorb the rest.
    MixtureBSDF lossy({0.2, 0.3}, {glass(), std::make_shared<Phong>(constant(30.0), constant(0.4),
                                                                    constant(0.4))});
    EXPECT_TRUE(test::check_bsdf(lossy, "mixture 0.2/0.3 dielectric/phong", o));
}

TEST(Blend, ValuesAndComponentOffsets) {
    const SurfaceInteraction si = test::flat_interaction();
    auto ph = std::make_shared<Phong>(constant(30.0), constant(0.4), constant(0.4));
    auto gl = glass();
    const Float w = 0.25;
    BlendBSDF blend(constant(w), ph, gl);
    ASSERT_EQ(blend.component_count(), 4u);
    EXPECT_EQ(blend.component_offset(1), 2);
    EXPECT_EQ(blend.component_source(3), std::make_pair(1, 1));
    EXPECT_EQ(blend.eta(), 1.5);
    for (int k = 0; k < 4; ++k)
        EXPECT_EQ(blend.lobes()[size_t(k)].flags,
                  (k < 2 ? ph->lobes()[size_t(k)] : gl->lobes()[size_t(k - 2)]).flags);

    PCG32 rng(6, 2);
    for (int i = 0; i < 300; ++i) {
        const Vec3 wi = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        const Vec3 wo = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        // Smooth values: (1 - w) phong; densities: (1 - w) phong's.
        EXPECT_NEAR(blend.eval({}, si, wi, wo).r, (1 - w) * ph->eval({}, si, wi, wo).r, 1e-12);
        EXPECT_NEAR(blend.pdf({}, si, wi, wo), (1 - w) * ph->pdf({}, si, wi, wo), 1e-12);
        // One component: that nested component alone, weighted; its own density.
        BSDFContext c1;
        c1.component = 1;
        BSDFContext p1 = c1;
        EXPECT_NEAR(blend.eval(c1, si, wi, wo).r, (1 - w) * ph->eval(p1, si, wi, wo).r, 1e-12);
        EXPECT_NEAR(blend.pdf(c1, si, wi, wo), ph->pdf(p1, si, wi, wo), 1e-12);
        // The dielectric's delta lobes appear as components 2 and 3, in discrete measure.
        Float cos_t;
        const Float F = fresnel_dielectric(wi.z, 1.5, cos_t);
        BSDFContext c2, c3;
        c2.component = 2;
        c3.component = 3;
        auto r = blend.sample(c2, si, wi, rng.next_double(), {0.5, 0.5});
        ASSERT_TRUE(r);
        EXPECT_EQ(r->sampled_component, 2);
        EXPECT_EQ(r->sampled_flags, BSDFFlags::DeltaReflection);
        EXPECT_NEAR(r->weight.r, w * F, 1e-12);
        EXPECT_NEAR(blend.eval({}, si, wi, r->wo, Measure::Discrete).r, w * F, 1e-12);
        EXPECT_NEAR(blend.pdf({}, si, wi, r->wo, Measure::Discrete), w * F, 1e-12);
        auto t = blend.sample(c3, si, wi, rng.next_double(), {0.5, 0.5});
        ASSERT_TRUE(t);
        EXPECT_EQ(t->sampled_component, 3);
        EXPECT_NEAR(t->weight.r, w * (1 - F) / (1.5 * 1.5), 1e-12); // radiance mode: 1 / eta^2
        // Full sampling names a component whose flags match.
        auto s =
            blend.sample({}, si, wi, rng.next_double(), {rng.next_double(), rng.next_double()});
        if (s) {
            EXPECT_EQ(s->sampled_flags, blend.lobes()[size_t(s->sampled_component)].flags);
        }
    }
    // Weights outside [0, 1] are clamped.
    BlendBSDF all_second(constant(3.0), ph, gl);
    EXPECT_TRUE(all_second.eval({}, si, spherical(0.3, 0), spherical(0.5, 2)).is_black());
}

TEST(Mixture, WeightsAreNormalised) {
    auto a = diffuse(0.5), b = glass();
    MixtureBSDF m({0.6, 0.9}, {a, b}, true);
    EXPECT_NEAR(m.mixture_weights()[0], 0.4, 1e-12);
    EXPECT_NEAR(m.mixture_weights()[1], 0.6, 1e-12);
    EXPECT_NEAR(m.sampling_probabilities()[0], 0.4, 1e-12);
    MixtureBSDF kept({0.6, 0.9}, {a, b}, false);
    EXPECT_NEAR(kept.mixture_weights()[0], 0.6, 1e-12);
    EXPECT_NEAR(kept.sampling_probabilities()[1], 0.6, 1e-12);
    MixtureBSDF lossy({0.1, 0.3}, {a, b}, true);
    EXPECT_NEAR(lossy.mixture_weights()[0], 0.1, 1e-12);
    EXPECT_NEAR(lossy.sampling_probabilities()[0], 0.25, 1e-12);
    // Selection frequencies follow the probabilities.
    const SurfaceInteraction si = test::flat_interaction();
    PCG32 rng(2, 2);
    int from_glass = 0;
    const int n = 40000;
    for (int i = 0; i < n; ++i) {
        auto s = lossy.sample({}, si, spherical(0.5, 0.1), rng.next_double(),
                              {rng.next_double(), rng.next_double()});
        ASSERT_TRUE(s);
        from_glass += s->sampled_component >= 1;
    }
    EXPECT_NEAR(from_glass, 0.75 * n, 5 * std::sqrt(n * 0.75 * 0.25));
}

// --- bumpmap / normalmap -------------------------------------------------------------------

TEST(BumpMap, GradientAndFrame) {
    HeightTexture fd(0.4, 0.2, 0.05, false), exact(0.4, 0.2, 0.05, true);
    SurfaceInteraction si = test::flat_interaction();
    for (const Vec2 &uv : {Vec2(0.5, 0.5), Vec2(0.1, 0.9), Vec2(0.77, 0.2)}) {
        si.uv = uv;
        const Vec2 g = fd.eval_gradient(si), e = exact.exact_gradient(uv);
        // Forward differences with step 1e-4: error ~ step * |h''| / 2.
        EXPECT_NEAR(g.x, e.x, 2e-4);
        EXPECT_NEAR(g.y, e.y, 2e-4);
    }
    EXPECT_EQ(ConstantTexture(Spectrum(0.3)).eval_gradient(si), Vec2(0, 0));

    // Flat surface, exact gradient g: n' = normalize(-g.u, -g.v, 1), s' along dpdu made
    // orthogonal to n'.
    si = test::flat_interaction();
    BumpMap bump(std::make_shared<HeightTexture>(0.4, 0.2, 0.05, true), diffuse(0.8));
    const Vec2 g = exact.exact_gradient(si.uv);
    const Frame f = bump.perturbed_frame(si);
    const Vec3 n = normalize(Vec3(-g.x, -g.y, 1));
    EXPECT_NEAR(dot(f.n, n), 1, 1e-12);
    EXPECT_NEAR(dot(f.s, f.n), 0, 1e-12);
    EXPECT_NEAR(dot(f.s, cross(f.n, si.dpdu)), 0, 1e-12); // s in the plane of dpdu and n'
    EXPECT_GT(dot(f.s, si.dpdu), 0);
    // The `scale` parameter multiplies the height.
    BumpMap doubled(std::make_shared<HeightTexture>(0.4, 0.2, 0.05, true), diffuse(0.8), 2);
    EXPECT_NEAR(dot(doubled.perturbed_frame(si).n, normalize(Vec3(-2 * g.x, -2 * g.y, 1))), 1,
                1e-12);
    // Diffuse in the tilted frame: rho / pi max(0, wo.n'), only where wi and wo lie above both
    // surfaces.
    PCG32 rng(3, 5);
    for (int i = 0; i < 500; ++i) {
        const Vec3 wi = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        const Vec3 wo = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        const Float expect = dot(wi, n) > 0 && dot(wo, n) > 0 ? 0.8 * InvPi * dot(wo, n) : 0;
        EXPECT_NEAR(bump.eval({}, si, wi, wo).r, expect, 1e-12);
    }
    // A constant height changes nothing.
    BumpMap flat(constant(0.7), diffuse(0.8));
    for (int i = 0; i < 100; ++i) {
        const Vec3 wi = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        const Vec3 wo = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        EXPECT_NEAR(flat.eval({}, si, wi, wo).r, 0.8 * InvPi * wo.z, 1e-12);
    }
}

TEST(BumpMap, StandardChecksAndAdjoint) {
    // Shading normals make importance transport non-reciprocal and can exceed the geometric
    // energy bound, so those two checks are replaced by the adjoint identity and a
    // radiance-mode albedo bound below.
    test::BSDFCheckOptions o;
    o.test_count = 4;
    o.reciprocal = false;
    o.energy_bound = false;
    auto height = std::make_shared<HeightTexture>(0.4, 0.2, 0.05, false);
    BumpMap bump(height, diffuse(0.8));
    EXPECT_TRUE(test::check_bsdf(bump, "bumpmap over diffuse", o));
    BumpMap bump_phong(height,
                       std::make_shared<Phong>(constant(40.0), constant(0.4), constant(0.5)));
    EXPECT_TRUE(test::check_bsdf(bump_phong, "bumpmap over phong", o));
    NormalMap nmap(std::make_shared<NormalTexture>(), diffuse(0.8));
    EXPECT_TRUE(test::check_bsdf(nmap, "normalmap over diffuse", o));
    o.incident_cos = {0.9, 0.4, -0.6};
    NormalMap nmap_mix(std::make_shared<NormalTexture>(),
                       std::make_shared<BlendBSDF>(constant(0.5), diffuse(0.5), glass()));
    EXPECT_TRUE(test::check_bsdf(nmap_mix, "normalmap over blend(diffuse, dielectric)", o));

    // Adjoint identity, on a flat point and on one whose shading frame is already tilted.
    SurfaceInteraction tilted = test::flat_interaction();
    tilted.sh_frame = Frame::from_normal_and_tangent(normalize(Vec3(0.2, -0.1, 1)), tilted.dpdu);
    for (const SurfaceInteraction &si : {test::flat_interaction(), tilted}) {
        expect_adjoint_consistent(bump, si, "bumpmap/diffuse");
        expect_adjoint_consistent(bump_phong, si, "bumpmap/phong");
        expect_adjoint_consistent(nmap, si, "normalmap/diffuse");
        expect_adjoint_consistent(
            BumpMap(height, std::make_shared<RoughDiffuse>(constant(0.7), constant(0.6), false)),
            si, "bumpmap/roughdiffuse");
    }

    // Radiance-mode albedo at most one.
    const SurfaceInteraction si = test::flat_interaction();
    PCG32 rng(4, 4);
    for (const BSDF *b : {static_cast<const BSDF *>(&bump), static_cast<const BSDF *>(&nmap)})
        for (Float c : {0.9, 0.5, 0.15}) {
            const Vec3 wi = spherical(std::acos(c), 2.0);
            double sum = 0, sum2 = 0;
            const int n = 50000;
            for (int i = 0; i < n; ++i) {
                auto s = b->sample({}, si, wi, rng.next_double(),
                                   {rng.next_double(), rng.next_double()});
                const double w = s ? s->weight.r : 0;
                sum += w;
                sum2 += w * w;
            }
            const double mean = sum / n, se = std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n);
            EXPECT_LE(mean, 1 + 5 * se) << b->to_string() << " cos " << c;
            EXPECT_GT(mean, 0.1) << b->to_string() << " cos " << c;
        }
}

TEST(NormalMap, Frame) {
    NormalMap nmap(std::make_shared<NormalTexture>(), diffuse(0.6));
    SurfaceInteraction si = test::flat_interaction();
    // Relative to the shading frame: on a tilted frame the normal turns with it.
    si.sh_frame = Frame::from_normal_and_tangent(normalize(Vec3(0.3, 0, 1)), si.dpdu);
    for (const Vec2 &uv : {Vec2(0.5, 0.5), Vec2(0.2, 0.7)}) {
        si.uv = uv;
        const Frame f = nmap.perturbed_frame(si);
        const Vec3 expect = si.sh_frame.to_world(NormalTexture::normal(uv));
        EXPECT_NEAR(dot(f.n, expect), 1, 1e-9);
        EXPECT_NEAR(dot(f.s, f.n), 0, 1e-12);
        EXPECT_NEAR(dot(f.t, f.n), 0, 1e-12);
        EXPECT_GT(dot(f.s, si.dpdu), 0);
        // Diffuse against that normal: directions go through world space into the new frame.
        const Vec3 wi = spherical(0.5, 1.0), wo = spherical(0.8, 3.0);
        const Float cos_o = dot(si.to_world(wo), f.n), cos_i = dot(si.to_world(wi), f.n);
        const Float value = cos_i > 0 && cos_o > 0 ? 0.6 * InvPi * cos_o : 0;
        EXPECT_NEAR(nmap.eval({}, si, wi, wo).r, value, 1e-9);
    }
}

// --- Scene files ---------------------------------------------------------------------------

TEST(Composite, SceneParameters) {
    const char *inner = R"(<bsdf type="diffuse"/>)";
    // mask: opacity 0.5 by default; the nested BSDF is required.
    auto m = std::dynamic_pointer_cast<Mask>(
        load_bsdf(std::string(R"(<bsdf type="mask">)") + inner + "</bsdf>"));
    ASSERT_TRUE(m);
    const SurfaceInteraction si = test::flat_interaction();
    const Vec3 wi = spherical(0.4, 0.2);
    EXPECT_NEAR(m->pdf({}, si, wi, -wi, Measure::Discrete), 0.5, 1e-12);
    m = std::dynamic_pointer_cast<Mask>(
        load_bsdf(std::string(R"(<bsdf type="mask"><float name="opacity" value="0.3"/>)") + inner +
                  "</bsdf>"));
    ASSERT_TRUE(m);
    EXPECT_NEAR(m->pdf({}, si, wi, -wi, Measure::Discrete), 0.7, 1e-12);
    expect_load_error(R"(<bsdf type="mask"><float name="opacity" value="0.3"/></bsdf>)",
                      {"snippet.xml:", "mask", "nested BSDF"});
    expect_load_error(
        R"(<bsdf type="mask"><float name="opacity" value="-0.3"/><bsdf type="diffuse"/></bsdf>)",
        {"snippet.xml:", "opacity"});

    // blendbsdf: weight 0.5 by default, two nested BSDFs.
    auto b = std::dynamic_pointer_cast<BlendBSDF>(load_bsdf(
        R"(<bsdf type="blendbsdf"><bsdf type="diffuse"/><bsdf type="dielectric"/></bsdf>)"));
    ASSERT_TRUE(b);
    EXPECT_EQ(b->component_count(), 3u);
    EXPECT_NEAR(b->eval({}, si, wi, spherical(0.3, 2)).r, 0.5 * 0.5 * InvPi * std::cos(0.3), 1e-12);
    b = std::dynamic_pointer_cast<BlendBSDF>(load_bsdf(
        R"(<bsdf type="blendbsdf"><float name="weight" value="0.8"/><bsdf type="diffuse"/><bsdf type="dielectric"/></bsdf>)"));
    ASSERT_TRUE(b);
    EXPECT_NEAR(b->eval({}, si, wi, spherical(0.3, 2)).r, 0.2 * 0.5 * InvPi * std::cos(0.3), 1e-12);
    expect_load_error(R"(<bsdf type="blendbsdf"><bsdf type="diffuse"/></bsdf>)",
                      {"snippet.xml:", "blendbsdf", "2 nested BSDFs", "got 1"});

    // mixturebsdf: "0.3, 0.7"-style weights, one per nested BSDF.
    auto x = std::dynamic_pointer_cast<MixtureBSDF>(
        load_bsdf(R"(<bsdf type="mixturebsdf"><string name="weights" value="0.3, 0.7"/>
        <bsdf type="diffuse"/><bsdf type="dielectric"/></bsdf>)"));
    ASSERT_TRUE(x);
    EXPECT_EQ(x->mixture_weights(), (std::vector<Float>{0.3, 0.7}));
    x = std::dynamic_pointer_cast<MixtureBSDF>(
        load_bsdf(R"(<bsdf type="mixturebsdf"><string name="weights" value="1;1 2"/>
        <bsdf type="diffuse"/><bsdf type="dielectric"/><bsdf type="diffuse"/></bsdf>)"));
    ASSERT_TRUE(x);
    EXPECT_NEAR(x->mixture_weights()[2], 0.5, 1e-12);
    x = std::dynamic_pointer_cast<MixtureBSDF>(
        load_bsdf(R"(<bsdf type="mixturebsdf"><string name="weights" value="1, 1"/>
        <boolean name="ensureEnergyConservation" value="false"/><bsdf type="diffuse"/><bsdf type="diffuse"/></bsdf>)"));
    ASSERT_TRUE(x);
    EXPECT_EQ(x->mixture_weights(), (std::vector<Float>{1, 1}));
    expect_load_error(
        R"(<bsdf type="mixturebsdf"><string name="weights" value="0.3, 0.3, 0.4"/><bsdf type="diffuse"/><bsdf type="dielectric"/></bsdf>)",
        {"snippet.xml:", "weights", "3 weights for 2"});
    expect_load_error(
        R"(<bsdf type="mixturebsdf"><string name="weights" value="0.5, -0.5"/><bsdf type="diffuse"/><bsdf type="dielectric"/></bsdf>)",
        {"snippet.xml:", "weights", "-0.5"});
    expect_load_error(
        R"(<bsdf type="mixturebsdf"><string name="weights" value="0.5, half"/><bsdf type="diffuse"/><bsdf type="dielectric"/></bsdf>)",
        {"snippet.xml:", "weights", "half"});
    expect_load_error(R"(<bsdf type="mixturebsdf"><bsdf type="diffuse"/></bsdf>)",
                      {"snippet.xml:", "weights"});
    expect_load_error(
        R"(<bsdf type="mixturebsdf"><string name="weights" value="0, 0"/><bsdf type="diffuse"/><bsdf type="diffuse"/></bsdf>)",
        {"snippet.xml:", "weights", "positive"});

    // bumpmap / normalmap: one nested BSDF and one texture (unimplemented texture plugins load
    // as constants, which leave the frame unchanged).
    auto bm = std::dynamic_pointer_cast<BumpMap>(load_bsdf(
        R"(<bsdf type="bumpmap"><texture type="nosuchtexture"/><bsdf type="diffuse"/></bsdf>)"));
    ASSERT_TRUE(bm);
    EXPECT_NEAR(bm->eval({}, si, wi, spherical(0.3, 2)).r, 0.5 * InvPi * std::cos(0.3), 1e-12);
    EXPECT_TRUE(std::dynamic_pointer_cast<BumpMap>(load_bsdf(
        R"(<bsdf type="bumpmap"><float name="scale" value="10"/><texture name="map" type="nosuchtexture"/><bsdf type="diffuse"/></bsdf>)")));
    expect_load_error(R"(<bsdf type="bumpmap"><bsdf type="diffuse"/></bsdf>)",
                      {"snippet.xml:", "bumpmap", "texture"});
    expect_load_error(R"(<bsdf type="bumpmap"><texture type="nosuchtexture"/></bsdf>)",
                      {"snippet.xml:", "bumpmap", "nested BSDF"});
    expect_load_error(
        R"(<bsdf type="bumpmap"><texture type="nosuchtexture"/><texture type="nosuchtexture"/><bsdf type="diffuse"/></bsdf>)",
        {"snippet.xml:", "bumpmap", "got 2"});
    EXPECT_TRUE(std::dynamic_pointer_cast<NormalMap>(load_bsdf(
        R"(<bsdf type="normalmap"><texture name="normalmap" type="nosuchtexture"/><bsdf type="diffuse"/></bsdf>)")));
    EXPECT_TRUE(std::dynamic_pointer_cast<NormalMap>(load_bsdf(
        R"(<bsdf type="normalmap"><texture type="nosuchtexture"/><bsdf type="roughdiffuse"/></bsdf>)")));
    expect_load_error(R"(<bsdf type="normalmap"><bsdf type="diffuse"/></bsdf>)",
                      {"snippet.xml:", "normalmap", "texture"});
}
