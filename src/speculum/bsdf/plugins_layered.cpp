// Scene-file plugins of this family (see scene/plugins.h): plastic, roughplastic, coating,
// roughcoating, difftrans, null.
// Parameter names and defaults are Mitsuba 0.6's.
#include "speculum/bsdf/coating.h"
#include "speculum/bsdf/difftrans.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/bsdf/null.h"
#include "speculum/bsdf/plastic.h"
#include "speculum/core/log.h"
#include "speculum/scene/plugins.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

namespace {

/// An index of refraction given as a number or a Mitsuba material name ("bk7", "water").
Float read_ior(const Properties &p, const std::string &name, const char *default_name) {
    if (!p.has(name)) return *lookup_ior(default_name);
    if (p.type_of(name) == Properties::Type::String) {
        const std::string v = p.get_string(name);
        if (auto ior = lookup_ior(v)) return *ior;
        p.raise(name, fmt::format("names an unknown material '{}'", v));
    }
    const Float v = p.get_float(name);
    if (!(v > 0) || !std::isfinite(v)) p.raise(name, fmt::format("must be positive, got {}", v));
    return v;
}

/// intIOR / extIOR. Mitsuba's rough models and coatings also require the two to differ.
Float read_eta(const Properties &p, const char *int_default, bool must_differ) {
    const Float int_ior = read_ior(p, "intIOR", int_default),
                ext_ior = read_ior(p, "extIOR", "air");
    if (must_differ && int_ior == ext_ior)
        p.raise("intIOR", fmt::format("must differ from extIOR (both are {})", int_ior));
    return int_ior / ext_ior;
}


/// The one nested BSDF of a coating.
BSDFPtr read_nested(const Properties &p) {
    auto nested = p.take_objects(ObjectKind::BSDF);
    if (nested.size() != 1)
        throw_scene_error(p.location(), "{}: expects exactly one nested BSDF, got {}",
                          p.plugin_type(), nested.size());
    auto b = std::dynamic_pointer_cast<BSDF>(nested[0]);
    if (!b)
        throw_scene_error(p.location(), "{}: the nested BSDF is not supported by this build",
                          p.plugin_type());
    return b;
}

/// `thickness` and `sigmaA` of a coating layer.
void read_layer(const Properties &p, Float &thickness, TexturePtr &sigma_a) {
    thickness = p.get_float("thickness", 1);
    if (!(thickness >= 0) || !std::isfinite(thickness))
        p.raise("thickness", fmt::format("must be finite and non-negative, got {}", thickness));
    sigma_a = texture_or_constant(p, "sigmaA", Spectrum(0));
    if (sigma_a->is_constant()) {
        const Spectrum s = sigma_a->mean();
        if (!s.is_finite() || s.has_negative())
            p.raise("sigmaA", fmt::format("must be finite and non-negative, got ({}, {}, {})", s.r,
                                          s.g, s.b));
    }
}

ObjectPtr make_plastic(const Properties &p, const PluginContext &) {
    const Float eta = read_eta(p, "polypropylene", false);
    auto spec = read_albedo(p, "specularReflectance", Spectrum(1));
    auto diff = read_albedo(p, "diffuseReflectance", Spectrum(0.5));
    return std::make_shared<SmoothPlastic>(eta, spec, diff, p.get_bool("nonlinear", false));
}

/// The isotropic microfacet parameters of roughplastic / roughcoating.
MicrofacetParams read_isotropic_microfacet(const Properties &p) {
    MicrofacetParams mf = read_microfacet(p, 0.1);
    if (mf.is_anisotropic())
        p.raise("alphaU",
                "must equal alphaV: anisotropic roughness is not supported by this plugin "
                "(as in Mitsuba)");
    return mf;
}

ObjectPtr make_roughplastic(const Properties &p, const PluginContext &) {
    const Float eta = read_eta(p, "polypropylene", true);
    MicrofacetParams mf = read_isotropic_microfacet(p);
    auto spec = read_albedo(p, "specularReflectance", Spectrum(1));
    auto diff = read_albedo(p, "diffuseReflectance", Spectrum(0.5));
    return std::make_shared<RoughPlastic>(eta, std::move(mf), spec, diff,
                                          p.get_bool("nonlinear", false));
}

ObjectPtr make_coating(const Properties &p, const PluginContext &) {
    const Float eta = read_eta(p, "bk7", true);
    Float thickness;
    TexturePtr sigma_a;
    read_layer(p, thickness, sigma_a);
    auto spec = read_albedo(p, "specularReflectance", Spectrum(1));
    return std::make_shared<SmoothCoating>(eta, thickness, sigma_a, spec, read_nested(p));
}

ObjectPtr make_roughcoating(const Properties &p, const PluginContext &) {
    const Float eta = read_eta(p, "bk7", true);
    MicrofacetParams mf = read_isotropic_microfacet(p);
    Float thickness;
    TexturePtr sigma_a;
    read_layer(p, thickness, sigma_a);
    auto spec = read_albedo(p, "specularReflectance", Spectrum(1));
    return std::make_shared<RoughCoating>(eta, std::move(mf), thickness, sigma_a, spec,
                                          read_nested(p));
}

ObjectPtr make_difftrans(const Properties &p, const PluginContext &) {
    return std::make_shared<DiffuseTransmitter>(read_albedo(p, "transmittance", Spectrum(0.5)));
}

ObjectPtr make_null(const Properties &, const PluginContext &) {
    return std::make_shared<NullBSDF>();
}

} // namespace

std::vector<PluginEntry> layered_bsdf_plugins() {
    return {{"plastic", make_plastic, true},     {"roughplastic", make_roughplastic, true},
            {"coating", make_coating, true},     {"roughcoating", make_roughcoating, true},
            {"difftrans", make_difftrans, true}, {"null", make_null, true}};
}

} // namespace speculum
