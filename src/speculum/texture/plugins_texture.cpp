// Scene-file plugins of this family (see scene/plugins.h): Mitsuba 0.6's bitmap, checkerboard
// and scale textures, with Mitsuba's parameter names and defaults.
#include "speculum/scene/plugins.h"
#include "speculum/texture/bitmap.h"
#include "speculum/texture/checkerboard.h"
#include "speculum/texture/scale.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>

namespace speculum {

namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
}

WrapMode read_wrap_mode(const Properties &p, const std::string &name, const std::string &def) {
    const std::string v = p.get_string(name, def);
    if (auto m = parse_wrap_mode(v)) return *m;
    p.raise(name,
            fmt::format("has unknown value '{}' (expected repeat, mirror, clamp, zero or one)", v));
}

ObjectPtr make_bitmap(const Properties &p, const PluginContext &ctx) {
    const auto file = ctx.resolve_file(p, "filename");

    // --- Filtering and wrap modes -------------------------------------------------------
    const std::string filter = lower(p.get_string("filterType", "ewa"));
    if (filter != "ewa" && filter != "trilinear" && filter != "nearest")
        p.raise("filterType",
                fmt::format("has unknown value '{}' (expected ewa, trilinear or nearest)", filter));
    const Float max_aniso = p.get_float("maxAnisotropy", 20);
    if (!(max_aniso >= 1)) p.raise("maxAnisotropy", fmt::format("must be >= 1, got {}", max_aniso));
    p.get_bool("cache", false); // MIP map cache files: nothing to cache here
    const std::string wrap = p.get_string("wrapMode", "repeat");
    read_wrap_mode(p, "wrapMode", wrap); // validates the shortcut
    const WrapMode wrap_u = read_wrap_mode(p, "wrapModeU", wrap);
    const WrapMode wrap_v = read_wrap_mode(p, "wrapModeV", wrap);
    const UVTransform uv = UVTransform::from_properties(p);

    // --- The image, in linear colour ------------------------------------------------------
    const Float gamma = p.get_float("gamma", 0);
    if (!std::isfinite(gamma) || (gamma <= 0 && gamma != 0 && gamma != -1))
        p.raise("gamma", fmt::format("must be positive, or -1 for sRGB, got {}", gamma));
    Image img;
    try {
        img = read_linear_image(file.string(), gamma);
    } catch (const SceneError &e) {
        throw SceneError(p.location_of("filename"), "bitmap: " + e.bare_message());
    }
    return std::make_shared<BitmapTexture>(std::move(img), wrap_u, wrap_v,
                                           filter == "nearest" ? TextureFilter::Nearest
                                                               : TextureFilter::Bilinear,
                                           uv, file.filename().string());
}

Spectrum read_colour(const Properties &p, const std::string &name, const Spectrum &def) {
    const Spectrum v = p.get_spectrum(name, def);
    if (!v.is_finite()) p.raise(name, "must be finite");
    return v;
}

ObjectPtr make_checkerboard(const Properties &p, const PluginContext &) {
    const Spectrum c0 = read_colour(p, "color0", Spectrum(0.4));
    const Spectrum c1 = read_colour(p, "color1", Spectrum(0.2));
    return std::make_shared<CheckerboardTexture>(c0, c1, UVTransform::from_properties(p));
}

ObjectPtr make_scale(const Properties &p, const PluginContext &) {
    // --- The scaled value: a nested texture of any name, or the spectrum `value` ----------
    TexturePtr nested;
    for (const auto &o : p.objects()) {
        if (!o.object || o.object->kind() != ObjectKind::Texture) continue;
        if (nested) throw_scene_error(o.location, "scale: expects one nested texture, got several");
        nested = std::dynamic_pointer_cast<Texture>(o.object);
    }
    p.mark_objects_used(ObjectKind::Texture);
    if (p.type_of("value")) {
        if (nested) p.raise("value", "cannot be given together with a nested texture");
        nested = std::make_shared<ConstantTexture>(read_colour(p, "value", Spectrum(1)));
    }
    if (!nested) throw_scene_error(p.location(), "scale: needs a nested texture or a 'value'");

    // --- The factor (Mitsuba asserts a positive scale) ------------------------------------
    const Spectrum s = read_colour(p, "scale", Spectrum(1));
    if (!(std::min(s.r, std::min(s.g, s.b)) > 0))
        p.raise("scale", fmt::format("must be positive, got [{}, {}, {}]", s.r, s.g, s.b));
    return std::make_shared<ScaleTexture>(nested, s);
}

} // namespace

std::vector<PluginEntry> texture_plugins() {
    return {
        {"bitmap", PluginFactory(make_bitmap), true},
        {"checkerboard", PluginFactory(make_checkerboard), true},
        {"scale", PluginFactory(make_scale), true},
    };
}

} // namespace speculum
