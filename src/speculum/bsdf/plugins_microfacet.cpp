// Scene-file plugins of this family (see scene/plugins.h): conductor, roughconductor,
// roughdielectric, thindielectric. Parameter names and defaults are Mitsuba 0.6's.
#include "speculum/bsdf/conductor.h"
#include "speculum/bsdf/conductor_data.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/bsdf/microfacet.h"
#include "speculum/bsdf/roughdielectric.h"
#include "speculum/bsdf/thindielectric.h"
#include "speculum/core/log.h"
#include "speculum/scene/plugins.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

namespace {

/// An index of refraction given as a number or a Mitsuba material name ("bk7", "air").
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


/// `material` (default "Cu"), then `eta` / `k` overriding it, all divided by `extEta` (default
/// "air"), as Mitsuba 0.6's conductor and roughconductor.
ConductorIOR read_conductor(const Properties &p) {
    const std::string material = p.get_string("material", "Cu");
    auto ior = lookup_conductor(material);
    if (!ior) {
        std::string valid;
        for (auto &n : conductor_names()) valid += (valid.empty() ? "" : ", ") + n;
        p.raise("material",
                fmt::format("names an unknown conductor '{}' (valid: {})", material, valid));
    }
    const Float ext_eta = read_ior(p, "extEta", "air");
    ConductorIOR out{p.get_spectrum("eta", ior->eta), p.get_spectrum("k", ior->k)};
    for (const char *name : {"eta", "k"}) {
        const Spectrum &v = std::string(name) == "eta" ? out.eta : out.k;
        if (!v.is_finite())
            p.raise(name, fmt::format("must be finite, got ({}, {}, {})", v.r, v.g, v.b));
    }
    out.eta = out.eta / ext_eta;
    out.k = out.k / ext_eta;
    return out;
}

/// intIOR (default "bk7") over extIOR (default "air"); Mitsuba requires the two to differ.
Float read_eta(const Properties &p, bool must_differ) {
    const Float int_ior = read_ior(p, "intIOR", "bk7"), ext_ior = read_ior(p, "extIOR", "air");
    if (must_differ && int_ior == ext_ior)
        p.raise("intIOR", fmt::format("must differ from extIOR (both are {})", int_ior));
    return int_ior / ext_ior;
}

ObjectPtr make_conductor(const Properties &p, const PluginContext &) {
    const ConductorIOR ior = read_conductor(p);
    return std::make_shared<SmoothConductor>(ior.eta, ior.k, read_albedo(p, "specularReflectance", Spectrum(1)));
}

ObjectPtr make_roughconductor(const Properties &p, const PluginContext &) {
    MicrofacetParams mp = read_microfacet(p);
    const ConductorIOR ior = read_conductor(p);
    return std::make_shared<RoughConductor>(std::move(mp), ior.eta, ior.k,
                                            read_albedo(p, "specularReflectance", Spectrum(1)));
}

ObjectPtr make_roughdielectric(const Properties &p, const PluginContext &) {
    MicrofacetParams mp = read_microfacet(p);
    const Float eta = read_eta(p, true);
    return std::make_shared<RoughDielectric>(std::move(mp), eta,
                                             read_albedo(p, "specularReflectance", Spectrum(1)),
                                             read_albedo(p, "specularTransmittance", Spectrum(1)));
}

ObjectPtr make_thindielectric(const Properties &p, const PluginContext &) {
    const Float eta = read_eta(p, false);
    return std::make_shared<ThinDielectric>(eta, read_albedo(p, "specularReflectance", Spectrum(1)),
                                            read_albedo(p, "specularTransmittance", Spectrum(1)));
}

} // namespace

std::vector<PluginEntry> microfacet_bsdf_plugins() {
    return {{"conductor", make_conductor, true},
            {"roughconductor", make_roughconductor, true},
            {"roughdielectric", make_roughdielectric, true},
            {"thindielectric", make_thindielectric, true}};
}

} // namespace speculum
