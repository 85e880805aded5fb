// The medium, phase function and volume plugin families (Mitsuba 0.6 names and defaults).

#include "speculum/core/log.h"
#include "speculum/medium/medium.h"
#include "speculum/medium/phase.h"
#include "speculum/medium/volume.h"
#include "speculum/scene/plugins.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>

namespace speculum {

namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
}

// --- Phase functions -------------------------------------------------------------------------

ObjectPtr make_isotropic(const Properties &, const PluginContext &) {
    return std::make_shared<IsotropicPhase>();
}

ObjectPtr make_hg(const Properties &p, const PluginContext &) {
    const Float g = p.get_float("g", 0.8);
    if (!(g > -1 && g < 1)) p.raise("g", fmt::format("must lie in (-1, 1), got {}", g));
    return std::make_shared<HGPhase>(g);
}

ObjectPtr make_rayleigh(const Properties &, const PluginContext &) {
    return std::make_shared<RayleighPhase>();
}

/// The medium's nested phase function, isotropic when there is none.
PhaseFunctionPtr nested_phase(const Properties &p) {
    auto nested = p.take_objects(ObjectKind::Phase);
    if (nested.size() > 1)
        throw_scene_error(p.location(), "{}: more than one phase function", p.plugin_type());
    if (nested.empty()) return std::make_shared<IsotropicPhase>();
    if (auto phase = std::dynamic_pointer_cast<const PhaseFunction>(nested[0])) return phase;
    log_warn("{}: {}: the nested phase function is not supported by this build; using "
             "isotropic",
             p.location().str(), p.plugin_type());
    return std::make_shared<IsotropicPhase>();
}

// --- Homogeneous media -----------------------------------------------------------------------

/// Mitsuba's measured material presets: the fits of Jensen et al. 2001, "A Practical Model for
/// Subsurface Light Transport", reduced scattering and absorption in 1/mm (g = 0). Mitsuba
/// multiplies them by 100 before `scale`.
struct MediumPreset {
    const char *name;
    Spectrum sigma_s, sigma_a;
};

const MediumPreset presets[] = {
    {"apple", {2.29, 2.39, 1.97}, {0.0030, 0.0034, 0.046}},
    {"chicken1", {0.15, 0.21, 0.38}, {0.0015, 0.077, 0.19}},
    {"chicken2", {0.19, 0.25, 0.32}, {0.0018, 0.088, 0.20}},
    {"cream", {7.38, 5.47, 3.15}, {0.0002, 0.0028, 0.0163}},
    {"ketchup", {0.18, 0.07, 0.03}, {0.061, 0.97, 1.45}},
    {"marble", {2.19, 2.62, 3.00}, {0.0021, 0.0041, 0.0071}},
    {"potato", {0.68, 0.70, 0.55}, {0.0024, 0.0090, 0.12}},
    {"skimmilk", {0.70, 1.22, 1.90}, {0.0014, 0.0025, 0.0142}},
    {"skin1", {0.74, 0.88, 1.01}, {0.032, 0.17, 0.48}},
    {"skin2", {1.09, 1.59, 1.79}, {0.013, 0.070, 0.145}},
    {"spectralon", {11.6, 20.4, 14.9}, {0, 0, 0}},
    {"wholemilk", {2.55, 3.21, 3.77}, {0.0011, 0.0024, 0.014}},
};

void check_coefficient(const Properties &p, const std::string &name, const Spectrum &s) {
    if (!s.is_finite() || s.has_negative()) p.raise(name, "must be finite and non-negative");
}

ObjectPtr make_homogeneous(const Properties &p, const PluginContext &) {
    const bool has_as = p.has("sigmaS") || p.has("sigmaA");
    const bool has_ta = p.has("sigmaT") || p.has("albedo");
    if (p.has("densityMultiplier") || p.has("sizeMultiplier"))
        p.raise(p.has("densityMultiplier") ? "densityMultiplier" : "sizeMultiplier",
                "is deprecated: it is called 'scale' now");
    if ((has_as || has_ta) && p.has("material"))
        p.raise("material", "cannot be combined with scattering coefficients (give either a "
                            "preset or sigmaA/sigmaS or sigmaT/albedo)");
    if (has_as && has_ta)
        p.raise(p.has("sigmaT") ? "sigmaT" : "albedo",
                "cannot be combined with sigmaA/sigmaS (give sigmaA and sigmaS, or sigmaT and "
                "albedo)");

    // Start from the preset (Mitsuba's default "skin1"), then apply the explicit values.
    const std::string material = lower(p.get_string("material", "skin1"));
    const MediumPreset *preset = nullptr;
    for (const auto &m : presets)
        if (material == m.name) preset = &m;
    if (!preset) {
        std::string names;
        for (const auto &m : presets) names += (names.empty() ? "" : ", ") + std::string(m.name);
        p.raise("material", fmt::format("names an unknown medium preset '{}' (this build has: {}; "
                                        "the presets of Narasimhan et al. 2006 are not "
                                        "implemented)",
                                        material, names));
    }
    Spectrum sigma_s = preset->sigma_s * 100, sigma_a = preset->sigma_a * 100;
    if (has_as) {
        sigma_s = p.get_spectrum("sigmaS", sigma_s);
        sigma_a = p.get_spectrum("sigmaA", sigma_a);
        check_coefficient(p, "sigmaS", sigma_s);
        check_coefficient(p, "sigmaA", sigma_a);
    } else if (has_ta) {
        const Spectrum sigma_t = p.get_spectrum("sigmaT", sigma_a + sigma_s);
        const Spectrum albedo = p.get_spectrum("albedo", sigma_s / (sigma_s + sigma_a));
        check_coefficient(p, "sigmaT", sigma_t);
        if (!albedo.is_finite() || albedo.has_negative() || albedo.max_component() > 1)
            p.raise("albedo", "must lie in [0, 1]");
        sigma_s = albedo * sigma_t;
        sigma_a = sigma_t - sigma_s;
    }
    // Mitsuba: a medium-level `g` only turns sigma_s into the reduced coefficient
    // sigma_s (1 - g); the directional behaviour comes from the nested phase function.
    Spectrum g(0);
    if (p.has("g"))
        g = p.type_of("g") == Properties::Type::Spectrum ? p.get_spectrum("g")
                                                         : Spectrum(p.get_float("g"));
    for (int i = 0; i < 3; ++i)
        if (!(g[i] > -1 && g[i] < 1)) p.raise("g", "must lie in (-1, 1)");
    const Float scale = p.get_float("scale", 1);
    if (!(scale >= 0) || !std::isfinite(scale))
        p.raise("scale", fmt::format("must be finite and non-negative, got {}", scale));
    sigma_s = sigma_s * scale * (Spectrum(1) - g);
    sigma_a = sigma_a * scale;

    HomogeneousMedium::Params params;
    const std::string strategy = p.get_string("strategy", "balance");
    if (strategy == "balance") {
        params.strategy = DistanceStrategy::Balance;
    } else if (strategy == "single") {
        params.strategy = DistanceStrategy::Single;
        const Spectrum sigma_t = sigma_a + sigma_s;
        int smallest = 0;
        for (int i = 1; i < 3; ++i)
            if (sigma_t[i] < sigma_t[smallest]) smallest = i;
        const int64_t channel = p.get_int("channel", smallest);
        if (channel < 0 || channel > 2)
            p.raise("channel", fmt::format("must be 0, 1 or 2, got {}", channel));
        params.sampling_density = sigma_t[int(channel)];
        if (p.get_bool("monochromatic", false)) {
            sigma_a = Spectrum(sigma_a[int(channel)]);
            sigma_s = Spectrum(sigma_s[int(channel)]);
        }
    } else if (strategy == "manual") {
        params.strategy = DistanceStrategy::Manual;
        params.sampling_density = p.get_float("samplingDensity");
        if (!(params.sampling_density > 0) || !std::isfinite(params.sampling_density))
            p.raise("samplingDensity", "must be positive and finite");
    } else if (strategy == "maximum") {
        p.raise("strategy", "'maximum' (the maximum-of-exponentials distribution) is not "
                            "supported by this build; use balance, single or manual");
    } else {
        p.raise("strategy", fmt::format("has unknown value '{}' (expected balance, single, "
                                        "manual or maximum)",
                                        strategy));
    }
    params.medium_sampling_weight = p.get_float("mediumSamplingWeight", -1);
    if (params.medium_sampling_weight != -1 &&
        !(params.medium_sampling_weight >= 0 && params.medium_sampling_weight <= 1))
        p.raise("mediumSamplingWeight", "must lie in [0, 1] (or -1 for the default)");
    params.sigma_a = sigma_a;
    params.sigma_s = sigma_s;
    return std::make_shared<HomogeneousMedium>(params, nested_phase(p));
}

// --- Heterogeneous media ---------------------------------------------------------------------

VolumeDataPtr nested_volume(const Properties &p, const std::string &name, bool scalar) {
    ObjectPtr obj = p.get_object(name);
    if (!obj)
        throw_scene_error(p.location(),
                          "heterogeneous: no '{}' volume given (a nested <volume "
                          "name=\"{}\">)",
                          name, name);
    auto v = std::dynamic_pointer_cast<const VolumeData>(obj);
    if (!v) p.raise(name, "must be a volume data source");
    if (scalar && !v->supports_float())
        p.raise(name, fmt::format("must be a scalar volume (one channel), got {}", v->to_string()));
    return v;
}

ObjectPtr make_heterogeneous(const Properties &p, const PluginContext &) {
    if (p.has("sigmaS") || p.has("sigmaA"))
        p.raise(p.has("sigmaS") ? "sigmaS" : "sigmaA",
                "is only supported by homogeneous media; give nested density and albedo volumes");
    if (p.has("densityMultiplier"))
        p.raise("densityMultiplier", "is deprecated: it is called 'scale' now");
    const std::string method = lower(p.get_string("method", "woodcock"));
    if (method != "woodcock" && method != "simpson")
        p.raise("method",
                fmt::format("has unknown value '{}' (expected woodcock or simpson)", method));
    const Float step = p.get_float("stepSize", 0);
    if (!(step >= 0)) p.raise("stepSize", "must be non-negative");
    const Float scale = p.get_float("scale", 1);
    if (!(scale >= 0) || !std::isfinite(scale))
        p.raise("scale", fmt::format("must be finite and non-negative, got {}", scale));
    if (p.get_object("orientation"))
        p.raise("orientation", "is not supported by this build (no anisotropic phase "
                               "functions with particle orientations)");
    auto density = nested_volume(p, "density", true);
    auto albedo = nested_volume(p, "albedo", false);
    return std::make_shared<HeterogeneousMedium>(density, albedo, scale, nested_phase(p),
                                                 method == "simpson" ? TrackingMethod::Simpson
                                                                     : TrackingMethod::Woodcock);
}

// --- Volumes ---------------------------------------------------------------------------------

ObjectPtr make_constvolume(const Properties &p, const PluginContext &) {
    const auto type = p.type_of("value");
    if (type == Properties::Type::Vector)
        p.raise("value", "vector-valued volumes are not supported by this build");
    const bool scalar = type != Properties::Type::Spectrum;
    const Spectrum v = scalar ? Spectrum(p.get_float("value")) : p.get_spectrum("value");
    if (!v.is_finite()) p.raise("value", "must be finite");
    return std::make_shared<ConstVolume>(v, scalar);
}

bool is_vdb_file(const std::filesystem::path &file) {
    return lower(file.extension().string()) == ".vdb";
}

/// An OpenVDB grid (`.vdb`; `grid` names it, default the first float grid; `fieldname` as in
/// Bo Zhou's Mitsuba 0.5 `vdbvolume` plugin): its index-to-world transform, then `toWorld`.
ObjectPtr make_vdb_grid(const Properties &p, const PluginContext &ctx) {
    const auto file = ctx.resolve_file(p, "filename");
    const Transform to_world = p.get_transform("toWorld", Transform());
    p.get_bool("sendData", false);
    if (p.has("grid") && p.has("fieldname"))
        p.raise("fieldname", "cannot be combined with 'grid' (they name the same thing)");
    const std::string key = p.has("fieldname") ? "fieldname" : "grid";
    const std::string name = p.get_string(key, "");
    if (p.has("min") || p.has("max"))
        p.raise(p.has("min") ? "min" : "max",
                "is not supported for OpenVDB grids (their transform places them; use toWorld)");
    VdbGrid vdb;
    try {
        vdb = read_vdb(file, name);
    } catch (const SceneError &e) {
        throw SceneError(p.location_of(p.has(key) ? key : "filename"),
                         fmt::format("{}: {}", p.plugin_type(), e.what()));
    }
    return std::make_shared<GridVolume>(std::move(vdb.grid), to_world * vdb.index_to_world);
}

ObjectPtr make_gridvolume(const Properties &p, const PluginContext &ctx) {
    if (is_vdb_file(p.get_string("filename"))) return make_vdb_grid(p, ctx);
    const auto file = ctx.resolve_file(p, "filename");
    const Transform to_world = p.get_transform("toWorld", Transform());
    p.get_bool("sendData", false);
    VolGrid grid;
    try {
        grid = read_vol(file);
    } catch (const SceneError &e) {
        throw SceneError(p.location_of("filename"), fmt::format("gridvolume: {}", e.what()));
    }
    if (p.has("min") && p.has("max")) {
        grid.box.min = p.get_vector("min");
        grid.box.max = p.get_vector("max");
        const Vec3 e = grid.box.extent();
        if (!(e.x > 0 && e.y > 0 && e.z > 0)) p.raise("max", "must exceed 'min' on every axis");
    }
    return std::make_shared<GridVolume>(std::move(grid), to_world);
}

} // namespace

std::vector<PluginEntry> medium_plugins() {
    return {
        {"homogeneous", PluginFactory(make_homogeneous), true},
        {"heterogeneous", PluginFactory(make_heterogeneous), true},
    };
}

std::vector<PluginEntry> phase_plugins() {
    return {
        {"isotropic", PluginFactory(make_isotropic), true},
        {"hg", PluginFactory(make_hg), true},
        {"rayleigh", PluginFactory(make_rayleigh), true},
    };
}

std::vector<PluginEntry> volume_plugins() {
    return {
        {"constvolume", PluginFactory(make_constvolume), true},
        {"gridvolume", PluginFactory(make_gridvolume), true},
        {"vdbvolume", PluginFactory(make_vdb_grid), true},
    };
}

} // namespace speculum
