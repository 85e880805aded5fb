// Scene-file plugins of this family (see scene/plugins.h): roughdiffuse, phong, ward, mask,
// blendbsdf, mixturebsdf, bumpmap, normalmap, with Mitsuba 0.6's parameter names and defaults.
#include "speculum/bsdf/blend.h"
#include "speculum/bsdf/bump.h"
#include "speculum/bsdf/mask.h"
#include "speculum/bsdf/phong.h"
#include "speculum/bsdf/roughdiffuse.h"
#include "speculum/bsdf/ward.h"
#include "speculum/core/log.h"
#include "speculum/scene/plugins.h"

#include <fmt/format.h>

#include <cctype>
#include <cstdlib>

namespace speculum {

namespace {

// --- Parameter helpers ----------------------------------------------------------------------

/// Mitsuba's BSDF base class reads this flag for every BSDF.
bool energy_flag(const Properties &p) {
    return p.get_bool("ensureEnergyConservation", true);
}

/// A texture parameter whose constant value must be finite and at least `min` (or above it,
/// if `strict`). Textures that vary are not checked here.
TexturePtr bounded_texture(const Properties &p, const std::string &name, const Spectrum &def,
                           Float min, bool strict) {
    TexturePtr t = texture_or_constant(p, name, def);
    if (t->is_constant()) {
        const Spectrum v = t->mean();
        for (int c = 0; c < 3; ++c)
            if (!std::isfinite(v[c]) || (strict ? !(v[c] > min) : !(v[c] >= min)))
                p.raise(name, fmt::format("must be {} {}, got {}",
                                          strict ? "greater than" : "at least", min, v[c]));
    }
    return t;
}

/// Mitsuba's single-parameter energy check: a constant reflectance above one in some channel
/// is scaled by 0.99 / max, with a warning.
TexturePtr energy_conserving(const Properties &p, const std::string &name, TexturePtr t,
                             bool enabled) {
    if (!enabled || !t->is_constant()) return t;
    const Float m = t->mean().max_component();
    if (!(m > 1)) return t;
    const Float scale = 0.99 / m;
    log_warn("{}: {} parameter '{}' has a channel-wise maximum of {} (> 1) and is scaled by {} "
             "to conserve energy (set ensureEnergyConservation=false to prevent this)",
             p.location_of(name).str(), p.plugin_type(), name, m, scale);
    return std::make_shared<ConstantTexture>(t->mean() * scale);
}

/// The unnamed nested BSDFs; `count` of them (or at least `count` if `at_least`).
std::vector<BSDFPtr> nested_bsdfs(const Properties &p, size_t count, bool at_least = false) {
    std::vector<BSDFPtr> out;
    for (auto &o : p.take_objects(ObjectKind::BSDF)) {
        auto b = std::dynamic_pointer_cast<BSDF>(o);
        if (!b)
            throw_scene_error(p.location(), "{}: a nested BSDF is not supported by this build",
                              p.plugin_type());
        out.push_back(b);
    }
    if (at_least ? out.size() < count : out.size() != count)
        throw_scene_error(p.location(), "{}: expects {}{} nested BSDF{}, got {}", p.plugin_type(),
                          at_least ? "at least " : "", count, count == 1 ? "" : "s", out.size());
    return out;
}

/// The one texture child of any name (bumpmap's height field, normalmap's normals); `preferred`
/// names the Mitsuba 3 parameter, which wins if present.
TexturePtr single_texture_child(const Properties &p, const std::string &preferred,
                                const char *what) {
    if (p.type_of(preferred)) p.raise(preferred, "must be a texture, not a value");
    if (auto obj = p.get_object(preferred)) {
        auto t = std::dynamic_pointer_cast<Texture>(obj);
        if (!t) p.raise(preferred, "must be a texture");
        p.mark_objects_used(ObjectKind::Texture);
        return t;
    }
    std::vector<TexturePtr> found;
    for (auto &o : p.objects())
        if (o.object && o.object->kind() == ObjectKind::Texture)
            found.push_back(std::dynamic_pointer_cast<Texture>(o.object));
    p.mark_objects_used(ObjectKind::Texture);
    if (found.size() != 1 || !found[0])
        throw_scene_error(p.location(), "{}: expects one nested texture ({}), got {}",
                          p.plugin_type(), what, found.size());
    return found[0];
}

// --- Factories ------------------------------------------------------------------------------

ObjectPtr make_roughdiffuse(const Properties &p, const PluginContext &) {
    const bool energy = energy_flag(p);
    // Mitsuba accepts `diffuseReflectance` as a synonym.
    const std::string refl = p.has("reflectance") ? "reflectance" : "diffuseReflectance";
    TexturePtr r =
        energy_conserving(p, refl, bounded_texture(p, refl, Spectrum(0.5), 0, false), energy);
    TexturePtr alpha = bounded_texture(p, "alpha", Spectrum(0.2), 0, false);
    return std::make_shared<RoughDiffuse>(r, alpha, p.get_bool("useFastApprox", false));
}

ObjectPtr make_phong(const Properties &p, const PluginContext &) {
    const bool energy = energy_flag(p);
    TexturePtr n = bounded_texture(p, "exponent", Spectrum(30), 0, false);
    TexturePtr ks = bounded_texture(p, "specularReflectance", Spectrum(0.2), 0, false);
    TexturePtr kd = bounded_texture(p, "diffuseReflectance", Spectrum(0.5), 0, false);
    return std::make_shared<Phong>(n, ks, kd, energy);
}

ObjectPtr make_ward(const Properties &p, const PluginContext &) {
    const bool energy = energy_flag(p);
    std::string v = p.get_string("variant", "balanced");
    for (char &c : v) c = char(std::tolower(static_cast<unsigned char>(c)));
    WardVariant variant;
    if (v == "ward")
        variant = WardVariant::Ward;
    else if (v == "ward-duer")
        variant = WardVariant::WardDuer;
    else if (v == "balanced")
        variant = WardVariant::Balanced;
    else
        p.raise("variant", fmt::format("has unknown value '{}' (expected ward, ward-duer or "
                                       "balanced)",
                                       p.get_string("variant")));
    TexturePtr alpha = bounded_texture(p, "alpha", Spectrum(0.1), 0, true);
    TexturePtr au = p.has("alphaU") ? bounded_texture(p, "alphaU", Spectrum(0.1), 0, true) : alpha;
    TexturePtr av = p.has("alphaV") ? bounded_texture(p, "alphaV", Spectrum(0.1), 0, true) : alpha;
    TexturePtr ks = bounded_texture(p, "specularReflectance", Spectrum(0.2), 0, false);
    TexturePtr kd = bounded_texture(p, "diffuseReflectance", Spectrum(0.5), 0, false);
    return std::make_shared<Ward>(variant, au, av, ks, kd, energy);
}

ObjectPtr make_mask(const Properties &p, const PluginContext &) {
    const bool energy = energy_flag(p);
    TexturePtr opacity = energy_conserving(
        p, "opacity", bounded_texture(p, "opacity", Spectrum(0.5), 0, false), energy);
    return std::make_shared<Mask>(opacity, nested_bsdfs(p, 1)[0]);
}

ObjectPtr make_blendbsdf(const Properties &p, const PluginContext &) {
    energy_flag(p);
    TexturePtr w = texture_or_constant(p, "weight", Spectrum(0.5));
    if (w->is_constant() && !std::isfinite(w->mean().average()))
        p.raise("weight", "must be finite");
    auto nested = nested_bsdfs(p, 2);
    return std::make_shared<BlendBSDF>(w, nested[0], nested[1]);
}

ObjectPtr make_mixturebsdf(const Properties &p, const PluginContext &) {
    const bool energy = energy_flag(p);
    // --- "0.3, 0.7": numbers separated by spaces, commas or semicolons ----------------------
    const std::string text = p.get_string("weights", "");
    std::vector<Float> weights;
    size_t pos = 0;
    while (pos < text.size()) {
        const size_t start = text.find_first_not_of(" ,;\t\n", pos);
        if (start == std::string::npos) break;
        size_t end = text.find_first_of(" ,;\t\n", start);
        if (end == std::string::npos) end = text.size();
        const std::string token = text.substr(start, end - start);
        char *stop = nullptr;
        const double w = std::strtod(token.c_str(), &stop);
        if (!stop || *stop != '\0' || !std::isfinite(w))
            p.raise("weights", fmt::format("has '{}', which is not a number", token));
        if (w < 0) p.raise("weights", fmt::format("has a negative weight {}", w));
        weights.push_back(w);
        pos = end;
    }
    if (weights.empty()) p.raise("weights", "must list one weight per nested BSDF");
    Float total = 0;
    for (Float w : weights) total += w;
    if (!(total > 0)) p.raise("weights", "must sum to a positive value");
    auto nested = nested_bsdfs(p, 1, true);
    if (nested.size() != weights.size())
        p.raise("weights", fmt::format("gives {} weight{} for {} nested BSDFs", weights.size(),
                                       weights.size() == 1 ? "" : "s", nested.size()));
    return std::make_shared<MixtureBSDF>(weights, nested, energy);
}

ObjectPtr make_bumpmap(const Properties &p, const PluginContext &) {
    energy_flag(p);
    const Float scale = p.get_float("scale", 1);
    if (!std::isfinite(scale)) p.raise("scale", "must be finite");
    TexturePtr height = single_texture_child(p, "texture", "the displacement");
    return std::make_shared<BumpMap>(height, nested_bsdfs(p, 1)[0], scale);
}

ObjectPtr make_normalmap(const Properties &p, const PluginContext &) {
    energy_flag(p);
    TexturePtr normals = single_texture_child(p, "normalmap", "the tangent-space normals");
    return std::make_shared<NormalMap>(normals, nested_bsdfs(p, 1)[0]);
}

} // namespace

std::vector<PluginEntry> misc_bsdf_plugins() {
    return {
        {"roughdiffuse", make_roughdiffuse, true},
        {"phong", make_phong, true},
        {"ward", make_ward, true},
        {"mask", make_mask, true},
        {"blendbsdf", make_blendbsdf, true},
        {"mixturebsdf", make_mixturebsdf, true},
        {"bumpmap", make_bumpmap, true},
        {"normalmap", make_normalmap, true},
    };
}

} // namespace speculum
