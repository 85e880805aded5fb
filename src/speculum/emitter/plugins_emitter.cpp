// Scene-file plugins of this family (see scene/plugins.h): Mitsuba 0.6's spot, directional,
// constant and envmap emitters, with Mitsuba's parameter names and defaults. (`area` and `point`
// are in scene/plugins.cpp.)
#include "speculum/emitter/constant.h"
#include "speculum/emitter/directional.h"
#include "speculum/emitter/envmap.h"
#include "speculum/emitter/spot.h"
#include "speculum/scene/plugins.h"
#include "speculum/texture/bitmap.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

namespace {

Spectrum read_power(const Properties &p, const std::string &name, const Spectrum &def) {
    const Spectrum v = p.get_spectrum(name, def);
    if (!v.is_finite() || v.has_negative())
        p.raise(name,
                fmt::format("must be finite and non-negative, got [{}, {}, {}]", v.r, v.g, v.b));
    return v;
}

void read_sampling_weight(const Properties &p, Emitter &e) {
    const Float w = p.get_float("samplingWeight", 1);
    if (!(w >= 0) || !std::isfinite(w))
        p.raise("samplingWeight", fmt::format("must be finite and non-negative, got {}", w));
    e.set_sampling_weight(w);
}

/// True if the linear part of `t` is a rotation (or reflection): orthonormal columns.
bool is_rotation(const Transform &t, Float tol = 1e-3) {
    const Vec3 a = t.vector(Vec3(1, 0, 0)), b = t.vector(Vec3(0, 1, 0)),
               c = t.vector(Vec3(0, 0, 1));
    return std::abs(norm(a) - 1) < tol && std::abs(norm(b) - 1) < tol &&
           std::abs(norm(c) - 1) < tol && std::abs(dot(a, b)) < tol && std::abs(dot(a, c)) < tol &&
           std::abs(dot(b, c)) < tol;
}

ObjectPtr make_spot(const Properties &p, const PluginContext &) {
    Transform to_world = p.get_transform("toWorld", Transform());
    if (p.has("position")) // as `point`: an extra origin in the light's frame
        to_world = to_world * Transform::translate(p.get_vector("position"));
    const Spectrum I = read_power(p, "intensity", Spectrum(1));
    const Float cutoff = p.get_float("cutoffAngle", 20);
    if (!(cutoff > 0 && cutoff < 180))
        p.raise("cutoffAngle", fmt::format("must lie in (0, 180) degrees, got {}", cutoff));
    const Float beam = p.get_float("beamWidth", cutoff * 3 / 4);
    if (!(beam >= 0 && beam <= cutoff))
        p.raise("beamWidth",
                fmt::format("must lie in [0, cutoffAngle = {}] degrees, got {}", cutoff, beam));
    // A projected texture; a plain spectrum `texture` is ignored, as Mitsuba does.
    TexturePtr texture;
    if (ObjectPtr obj = p.get_object("texture")) {
        texture = std::dynamic_pointer_cast<Texture>(obj);
        if (!texture) p.raise("texture", "must be a texture");
    } else if (p.has("texture")) {
        p.get_spectrum("texture");
    }
    auto e = std::make_shared<SpotEmitter>(to_world, I, cutoff, beam, texture);
    read_sampling_weight(p, *e);
    return e;
}

ObjectPtr make_directional(const Properties &p, const PluginContext &) {
    const Spectrum E = read_power(p, "irradiance", Spectrum(1));
    Vec3 d(0, 0, 1);
    if (p.has("direction")) {
        if (p.has("toWorld"))
            p.raise("direction", "cannot be given together with 'toWorld' (use one of them)");
        d = p.get_vector("direction");
        if (!(norm(d) > 0) || !is_finite(d)) p.raise("direction", "must be a non-zero vector");
    } else {
        const Transform t = p.get_transform("toWorld", Transform());
        if (!is_rotation(t))
            p.raise("toWorld", "must not contain scale factors (Mitsuba's rule for directional)");
        d = t.vector(Vec3(0, 0, 1));
    }
    auto e = std::make_shared<DirectionalEmitter>(normalize(d), E);
    read_sampling_weight(p, *e);
    return e;
}

ObjectPtr make_constant(const Properties &p, const PluginContext &) {
    auto e = std::make_shared<ConstantEmitter>(read_power(p, "radiance", Spectrum(1)));
    read_sampling_weight(p, *e);
    return e;
}

ObjectPtr make_envmap(const Properties &p, const PluginContext &ctx) {
    const auto file = ctx.resolve_file(p, "filename");
    const Transform to_world = p.get_transform("toWorld", Transform());
    if (!is_rotation(to_world))
        p.raise("toWorld", "must be a rotation (Mitsuba: a linear emitter-to-world rotation)");
    const Float scale = p.get_float("scale", 1);
    if (!(scale >= 0) || !std::isfinite(scale))
        p.raise("scale", fmt::format("must be finite and non-negative, got {}", scale));
    const Float gamma = p.get_float("gamma", 0);
    if (!std::isfinite(gamma) || (gamma <= 0 && gamma != 0 && gamma != -1))
        p.raise("gamma", fmt::format("must be positive, or -1 for sRGB, got {}", gamma));
    p.get_bool("cache", false); // MIP map cache files: nothing to cache here
    if (p.has("intensityScale"))
        p.raise("intensityScale", "has been renamed 'scale' (as in Mitsuba 0.6)");

    // --- The image: readable, finite, not black --------------------------------------------
    Image img;
    try {
        img = read_linear_image(file.string(), gamma);
    } catch (const SceneError &e) {
        throw SceneError(p.location_of("filename"), "envmap: " + e.bare_message());
    }
    if (img.count_nonfinite() > 0)
        p.raise("filename",
                fmt::format("names an image with NaN or infinite values ('{}')", file.string()));
    auto e =
        std::make_shared<EnvironmentMap>(std::move(img), to_world, scale, file.filename().string());
    if (!e->distribution().valid() && scale > 0)
        p.raise("filename",
                fmt::format("names a completely black environment map ('{}')", file.string()));
    read_sampling_weight(p, *e);
    return e;
}

} // namespace

std::vector<PluginEntry> emitter_plugins() {
    return {
        {"spot", PluginFactory(make_spot), true},
        {"directional", PluginFactory(make_directional), true},
        {"constant", PluginFactory(make_constant), true},
        {"envmap", PluginFactory(make_envmap), true},
    };
}

} // namespace speculum
