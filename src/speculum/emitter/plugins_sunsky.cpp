// Scene-file plugins of this family (see scene/plugins.h): Mitsuba 0.6's daylight emitters
// `sky`, `sun` and `sunsky`, with Mitsuba's parameter names and defaults.
//
// As in Mitsuba (src/emitters/{sky,sun,sunsky}.cpp) each is rasterised once, at load time, into a
// latitude-longitude image of `resolution` x `resolution`/2 pixels in the emitter's local frame
// (+Y up, see sun_model.h), which becomes an ordinary `envmap` (EnvironmentMap) with the
// emitter's toWorld: the sky model is evaluated at the pixel centres, and the solar disk is
// splatted with QMC directions uniform in its cone, each adding
//     L_sun * Omega_sun * W H / (2 pi^2 N sin theta)
// to the pixel it falls in, so that the map's integral over the disk is L_sun * Omega_sun for the
// unscaled solar solid angle Omega_sun whatever `sunRadiusScale` (the power is preserved).
// `sunsky` merges both into one map. A `sun` with sunRadiusScale = 0 becomes a `directional`
// emitter of irradiance L_sun * Omega_sun, as Mitsuba's sunsky does for that case.

#include "speculum/core/frame.h"
#include "speculum/core/warp.h"
#include "speculum/emitter/directional.h"
#include "speculum/emitter/envmap.h"
#include "speculum/emitter/sky_model.h"
#include "speculum/emitter/sun_model.h"
#include "speculum/scene/plugins.h"

#include <fmt/format.h>

#include <cmath>
#include <optional>
#include <vector>

namespace speculum {

namespace {

/// The parameters every daylight plugin shares.
struct DaylightParams {
    Transform to_world;
    SphericalCoordinates sun; ///< Sun position in the local frame (theta from +Y).
    Float turbidity = 3;
    Float stretch = 1;
    int resolution = 512;
};

bool is_rotation(const Transform &t, Float tol = 1e-3) {
    const Vec3 a = t.vector(Vec3(1, 0, 0)), b = t.vector(Vec3(0, 1, 0)),
               c = t.vector(Vec3(0, 0, 1));
    return std::abs(norm(a) - 1) < tol && std::abs(norm(b) - 1) < tol &&
           std::abs(norm(c) - 1) < tol && std::abs(dot(a, b)) < tol && std::abs(dot(a, c)) < tol &&
           std::abs(dot(b, c)) < tol;
}

Float finite_float(const Properties &p, const std::string &name, Float def) {
    const Float v = p.get_float(name, def);
    if (!std::isfinite(v)) p.raise(name, fmt::format("must be finite, got {}", v));
    return v;
}

Float non_negative(const Properties &p, const std::string &name, Float def) {
    const Float v = p.get_float(name, def);
    if (!(v >= 0) || !std::isfinite(v))
        p.raise(name, fmt::format("must be finite and non-negative, got {}", v));
    return v;
}

/// Mitsuba's computeSunCoordinates(props): `sunDirection` (world space) or the date, time and
/// place, in the emitter's local frame.
SphericalCoordinates read_sun_position(const Properties &p, const Transform &to_world) {
    if (p.has("sunDirection")) {
        for (const char *other : {"latitude", "longitude", "timezone", "day", "time"})
            if (p.has(other))
                p.raise(other, "cannot be given together with 'sunDirection' (Mitsuba: only one "
                               "of the sun direction and the time/location may be specified)");
        const Vec3 d = p.get_vector("sunDirection");
        if (!(norm(d) > 0) || !is_finite(d))
            p.raise("sunDirection", "must be a finite non-zero vector");
        return direction_to_spherical(normalize(to_world.inverse().vector(d)));
    }
    Location where;
    where.latitude = finite_float(p, "latitude", where.latitude);
    where.longitude = finite_float(p, "longitude", where.longitude);
    where.timezone = finite_float(p, "timezone", where.timezone);
    if (std::abs(where.latitude) > 90)
        p.raise("latitude", fmt::format("must lie in [-90, 90] degrees, got {}", where.latitude));
    DateTime date;
    date.year = int(p.get_int("year", date.year));
    date.month = int(p.get_int("month", date.month));
    date.day = int(p.get_int("day", date.day));
    if (date.month < 1 || date.month > 12)
        p.raise("month", fmt::format("must lie in 1..12, got {}", date.month));
    if (date.day < 1 || date.day > 31)
        p.raise("day", fmt::format("must lie in 1..31, got {}", date.day));
    date.hour = finite_float(p, "hour", date.hour);
    date.minute = finite_float(p, "minute", date.minute);
    date.second = finite_float(p, "second", date.second);
    return sun_coordinates(date, where);
}

DaylightParams read_common(const Properties &p) {
    DaylightParams d;
    d.to_world = p.get_transform("toWorld", Transform());
    if (!is_rotation(d.to_world))
        p.raise("toWorld", "must be a rotation (Mitsuba: a linear emitter-to-world rotation)");
    d.sun = read_sun_position(p, d.to_world);
    d.turbidity = p.get_float("turbidity", 3);
    if (!(d.turbidity >= 1 && d.turbidity <= 10))
        p.raise("turbidity", fmt::format("must lie in [1, 10], got {}", d.turbidity));
    d.stretch = p.get_float("stretch", 1);
    if (!(d.stretch >= 1 && d.stretch <= 2))
        p.raise("stretch", fmt::format("must lie in [1, 2], got {}", d.stretch));
    const int64_t res = p.get_int("resolution", 512);
    if (res < 4 || res > 65536)
        p.raise("resolution", fmt::format("must lie in 4..65536, got {}", res));
    d.resolution = int(res);
    return d;
}

void read_sampling_weight(const Properties &p, Emitter &e) {
    const Float w = p.get_float("samplingWeight", 1);
    if (!(w >= 0) || !std::isfinite(w))
        p.raise("samplingWeight", fmt::format("must be finite and non-negative, got {}", w));
    e.set_sampling_weight(w);
}

/// A linear RGB accumulation buffer of the lat-long map (W x H, row-major, top row = +Y).
struct LatLong {
    int width, height;
    std::vector<Spectrum> px;
    LatLong(int w, int h) : width(w), height(h), px(size_t(w) * h) {}
    Image to_image() const {
        Image img(width, height, 3);
        for (int y = 0; y < height; ++y)
            for (int x = 0; x < width; ++x) img.set_rgb(x, y, px[size_t(y) * width + x]);
        return img;
    }
};

/// Mitsuba's SkyEmitter::getSkyRadiance for local spherical coordinates `c`.
struct SkyEvaluator {
    HosekWilkieSky model;
    SphericalCoordinates sun;
    Float stretch, scale;
    bool extend;

    Spectrum operator()(const SphericalCoordinates &c) const {
        Float theta = c.theta / stretch;
        if (std::cos(theta) <= 0) {
            if (!extend) return {};
            theta = Pi / 2 - 1e-4; // Mitsuba's "super-unrealistic mode"
        }
        const Float cos_gamma = std::cos(theta) * std::cos(sun.theta) +
                                std::sin(theta) * std::sin(sun.theta) * std::cos(c.phi - sun.phi);
        const Float gamma = std::acos(std::clamp(cos_gamma, Float(-1), Float(1)));
        Spectrum L = model.radiance(theta, gamma);
        if (extend) {
            const Float v = std::clamp(2 - 2 * c.theta * InvPi, Float(0), Float(1));
            L *= v * v * (3 - 2 * v); // smoothstep
        }
        return L * scale;
    }
};

SkyEvaluator make_sky_evaluator(const Properties &p, const DaylightParams &d, Float scale) {
    const Spectrum albedo = p.get_spectrum("albedo", Spectrum(0.2)); // Mitsuba's code default
    for (int c = 0; c < 3; ++c)
        if (!(albedo[c] >= 0 && albedo[c] <= 1))
            p.raise("albedo", fmt::format("must lie in [0, 1] per channel, got [{}, {}, {}]",
                                          albedo.r, albedo.g, albedo.b));
    const bool extend = p.get_bool("extend", false);
    const Float elevation = Pi / 2 - d.sun.theta;
    if (elevation < 0)
        p.raise(p.has("sunDirection") ? "sunDirection" : "hour",
                fmt::format("puts the sun {:.3f} degrees below the horizon, which the sky model "
                            "does not support",
                            rad_to_deg(-elevation)));
    return SkyEvaluator{HosekWilkieSky(d.turbidity, albedo, elevation), d.sun, d.stretch, scale,
                        extend};
}

/// Rasterises the sky at the pixel centres (Mitsuba's SkyEmitter::getElement).
void rasterize_sky(LatLong &map, const SkyEvaluator &sky) {
    for (int y = 0; y < map.height; ++y) {
        const Float theta = (y + 0.5) * Pi / map.height;
        for (int x = 0; x < map.width; ++x) {
            const Float phi = (x + 0.5) * 2 * Pi / map.width;
            map.px[size_t(y) * map.width + x] += sky({theta, phi});
        }
    }
}

/// Solar radiance (times `scale`) of a sun at local position `sun`, checked to be finite.
Spectrum solar_radiance(const Properties &p, const DaylightParams &d, Float scale) {
    const Spectrum L = sun_radiance(d.sun.theta, d.turbidity) * scale;
    if (!L.is_finite())
        p.raise(p.has("sunDirection") ? "sunDirection" : "hour",
                fmt::format("puts the sun {:.3f} degrees below the horizon, where the solar "
                            "radiance model is undefined",
                            rad_to_deg(d.sun.theta) - 90));
    return L;
}

/// Splats the solar disk into the map (Mitsuba's SunEmitter::getElement and SunSkyEmitter).
void rasterize_sun(LatLong &map, const DaylightParams &d, const Spectrum &radiance,
                   Float radius_scale) {
    SphericalCoordinates placed = d.sun;
    placed.theta *= d.stretch;
    const Frame frame(spherical_to_direction(placed));
    const Float theta = sun_angular_radius();
    const Float cos_theta = std::cos(theta * radius_scale);
    // A very conservative number of QMC samples: 1000 per covered pixel (at least 100).
    const size_t pixel_count = size_t(map.width) * map.height;
    const Float covered = 0.5 * (1 - cos_theta);
    const size_t n = size_t(std::max(Float(100), Float(pixel_count) * covered * 1000));
    const Spectrum value = radiance * (2 * Pi * (1 - std::cos(theta))) *
                           (Float(map.width) * map.height / (2 * Pi * Pi * Float(n)));
    for (size_t i = 0; i < n; ++i) {
        const Vec3 dir =
            frame.to_world(warp::square_to_uniform_cone(sample02(uint32_t(i)), cos_theta));
        const Float sin_theta = safe_sqrt(1 - dir.y * dir.y);
        const SphericalCoordinates c = direction_to_spherical(dir);
        const int x = std::clamp(int(c.phi * map.width / (2 * Pi)), 0, map.width - 1);
        const int y = std::clamp(int(c.theta * map.height / Pi), 0, map.height - 1);
        map.px[size_t(y) * map.width + x] += value / std::max(Float(1e-3), sin_theta);
    }
}

Float read_radius_scale(const Properties &p) {
    return non_negative(p, "sunRadiusScale", 1);
}

ObjectPtr finish(const Properties &p, const LatLong &map, const DaylightParams &d,
                 const char *name) {
    auto e = std::make_shared<EnvironmentMap>(map.to_image(), d.to_world, 1.0, name);
    read_sampling_weight(p, *e);
    return e;
}

ObjectPtr make_sky(const Properties &p, const PluginContext &) {
    const DaylightParams d = read_common(p);
    const SkyEvaluator sky = make_sky_evaluator(p, d, non_negative(p, "scale", 1));
    LatLong map(d.resolution, d.resolution / 2);
    rasterize_sky(map, sky);
    return finish(p, map, d, "sky");
}

ObjectPtr make_sun(const Properties &p, const PluginContext &) {
    const DaylightParams d = read_common(p);
    const Spectrum L = solar_radiance(p, d, non_negative(p, "scale", 1));
    const Float radius_scale = read_radius_scale(p);
    if (radius_scale == 0) {
        // A directional light of the disk's irradiance, travelling away from the sun.
        SphericalCoordinates placed = d.sun;
        placed.theta *= d.stretch;
        const Vec3 to_sun = normalize(d.to_world.vector(spherical_to_direction(placed)));
        const Float omega = 2 * Pi * (1 - std::cos(sun_angular_radius()));
        auto e = std::make_shared<DirectionalEmitter>(-to_sun, L * omega);
        read_sampling_weight(p, *e);
        return e;
    }
    LatLong map(d.resolution, d.resolution / 2);
    rasterize_sun(map, d, L, radius_scale);
    return finish(p, map, d, "sun");
}

ObjectPtr make_sunsky(const Properties &p, const PluginContext &) {
    const DaylightParams d = read_common(p);
    const Float scale = non_negative(p, "scale", 1);
    const Float sun_scale = non_negative(p, "sunScale", scale);
    const Float sky_scale = non_negative(p, "skyScale", scale);
    const Float radius_scale = read_radius_scale(p);
    if (radius_scale == 0)
        p.raise("sunRadiusScale", "0 (a separate directional sun) is not supported by `sunsky` "
                                  "here; use a `sky` and a `sun` with sunRadiusScale 0 instead");
    const SkyEvaluator sky = make_sky_evaluator(p, d, sky_scale);
    LatLong map(d.resolution, d.resolution / 2);
    rasterize_sky(map, sky);
    rasterize_sun(map, d, solar_radiance(p, d, sun_scale), radius_scale);
    return finish(p, map, d, "sunsky");
}

} // namespace

std::vector<PluginEntry> sunsky_plugins() {
    return {
        {"sky", PluginFactory(make_sky), true},
        {"sun", PluginFactory(make_sun), true},
        {"sunsky", PluginFactory(make_sunsky), true},
    };
}

} // namespace speculum
