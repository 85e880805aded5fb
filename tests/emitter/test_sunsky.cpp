// Daylight emitters (`sky`, `sun`, `sunsky`): the solar position against an independent
// ephemeris (the NOAA solar calculator's algorithm, after Meeus); the Hosek-Wilkie coefficients
// against the published tables and the model's formula; positivity and orientation of the
// rasterised sky; the solar radiance's magnitude and trends; power preservation of the solar
// disk; chi-square of the envmap sampling of the rasterised sunsky; a diffuse plane under
// `sunsky` rendered by the path tracer against the numerically integrated irradiance; XML
// parameter names, defaults and bad input.

#include "speculum/core/error.h"
#include "speculum/emitter/directional.h"
#include "speculum/emitter/envmap.h"
#include "speculum/emitter/hosek_wilkie_data.h"
#include "speculum/emitter/sky_model.h"
#include "speculum/emitter/sun_model.h"
#include "speculum/image/image.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "support/chi2.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

using namespace speculum;
using namespace speculum::test;

namespace {

// --- An independent ephemeris: NOAA's solar calculator (general solar position, Meeus) --------

struct Ephemeris {
    double zenith_deg, azimuth_deg; // azimuth clockwise from north
};

Ephemeris noaa_position(int year, int month, int day, double hour, double minute, double second,
                        double lat, double lon, double tz) {
    const double local_min = hour * 60 + minute + second / 60;
    const double ut_hours = local_min / 60 - tz;
    const int a = (14 - month) / 12, y = year + 4800 - a, m = month + 12 * a - 3;
    const long jdn = day + (153 * m + 2) / 5 + 365L * y + y / 4 - y / 100 + y / 400 - 32045;
    const double jd = jdn - 0.5 + ut_hours / 24;
    const double T = (jd - 2451545.0) / 36525;
    auto rad = [](double d) { return d * M_PI / 180; };
    auto deg = [](double r) { return r * 180 / M_PI; };
    const double L0 = std::fmod(280.46646 + T * (36000.76983 + T * 0.0003032), 360);
    const double M = 357.52911 + T * (35999.05029 - 0.0001537 * T);
    const double e = 0.016708634 - T * (0.000042037 + 0.0000001267 * T);
    const double C = std::sin(rad(M)) * (1.914602 - T * (0.004817 + 0.000014 * T)) +
                     std::sin(rad(2 * M)) * (0.019993 - 0.000101 * T) +
                     std::sin(rad(3 * M)) * 0.000289;
    const double omega = 125.04 - 1934.136 * T;
    const double lambda = L0 + C - 0.00569 - 0.00478 * std::sin(rad(omega));
    const double eps0 =
        23 + (26 + (21.448 - T * (46.815 + T * (0.00059 - T * 0.001813))) / 60) / 60;
    const double eps = eps0 + 0.00256 * std::cos(rad(omega));
    const double decl = std::asin(std::sin(rad(eps)) * std::sin(rad(lambda)));
    const double yy = std::pow(std::tan(rad(eps / 2)), 2);
    const double eq_time =
        4 * deg(yy * std::sin(2 * rad(L0)) - 2 * e * std::sin(rad(M)) +
                4 * e * yy * std::sin(rad(M)) * std::cos(2 * rad(L0)) -
                0.5 * yy * yy * std::sin(4 * rad(L0)) - 1.25 * e * e * std::sin(2 * rad(M)));
    double tst = std::fmod(local_min + eq_time + 4 * lon - 60 * tz, 1440);
    if (tst < 0) tst += 1440;
    const double ha = tst / 4 < 0 ? tst / 4 + 180 : tst / 4 - 180;
    const double cz = std::sin(rad(lat)) * std::sin(decl) +
                      std::cos(rad(lat)) * std::cos(decl) * std::cos(rad(ha));
    const double zen = std::acos(std::clamp(cz, -1.0, 1.0));
    const double ca = (std::sin(rad(lat)) * std::cos(zen) - std::sin(decl)) /
                      (std::cos(rad(lat)) * std::sin(zen));
    const double acos_a = deg(std::acos(std::clamp(ca, -1.0, 1.0)));
    const double az = ha > 0 ? std::fmod(acos_a + 180, 360) : std::fmod(540 - acos_a, 360);
    return {deg(zen), az};
}

double angle_diff_deg(double a, double b) {
    double d = std::fmod(std::abs(a - b), 360.0);
    return std::min(d, 360 - d);
}

std::unique_ptr<Scene> scene_with(const std::string &emitter_xml,
                                  const std::string &name = "sunsky.xml") {
    const std::string xml = R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="45"/></sensor>
  <shape type="sphere"><point name="center" x="0" y="0.5" z="0"/><float name="radius" value="1"/></shape>
  )" + emitter_xml + "\n</scene>";
    return load_scene_string(xml, name);
}

void expect_error(const std::string &emitter_xml, std::initializer_list<std::string> parts) {
    try {
        scene_with(emitter_xml, "bad.xml");
        FAIL() << "expected a SceneError for " << emitter_xml;
    } catch (const SceneError &e) {
        for (auto &p : parts)
            EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
                << "message '" << e.what() << "' lacks '" << p << "'";
    }
}

const EnvironmentMap &envmap_of(const Scene &s) {
    auto *e = dynamic_cast<const EnvironmentMap *>(s.environment());
    if (!e) throw std::runtime_error("no envmap environment");
    return *e;
}

/// Integral of L cos(theta_n) over directions around n (or of L over a cone when `cone_cos` >
/// -1 and cosine = false), by a midpoint rule on the lat-long grid at `sub` times the map's
/// pixel density.
Spectrum integrate_env(const EnvironmentMap &env, const std::function<double(const Vec3 &)> &w,
                       int sub) {
    const int W = env.image().width() * sub, H = env.image().height() * sub;
    Spectrum sum;
    for (int y = 0; y < H; ++y) {
        const double v = (y + 0.5) / H, sin_t = std::sin(M_PI * v);
        const double dA = (2 * M_PI / W) * (M_PI / H) * sin_t;
        for (int x = 0; x < W; ++x) {
            const Vec2 uv((x + 0.5) / W, v);
            const Vec3 d = env.direction_of(uv);
            const double weight = w(d);
            if (weight != 0) sum += env.lookup(uv) * (weight * dA);
        }
    }
    return sum;
}

} // namespace

// --- Solar position --------------------------------------------------------------------------

TEST(SunPosition, MatchesNoaaEphemeris) {
    struct Case {
        int year, month, day;
        double hour, minute, second, lat, lon, tz;
    };
    const Case cases[] = {
        {2010, 7, 10, 15, 0, 0, 35.6894, 139.6917, 9}, // Mitsuba's default: Tokyo
        {2020, 3, 20, 12, 0, 0, 40.015, -105.27, -7},  // Boulder, equinox
        {2015, 12, 21, 9, 30, 0, -33.87, 151.21, 10},  // Sydney, solstice morning
        {2005, 6, 21, 18, 0, 0, 51.5, -0.13, 0},       // London, summer evening
        {2012, 9, 5, 7, 45, 30, -33.9, 18.4, 2},       // Cape Town, early morning
        {1999, 1, 31, 13, 20, 0, 64.13, -21.9, 0},     // Reykjavik, winter
        {2030, 11, 2, 10, 5, 0, 1.35, 103.82, 8},      // Singapore, near the equator
    };
    for (const Case &c : cases) {
        DateTime date;
        date.year = c.year;
        date.month = c.month;
        date.day = c.day;
        date.hour = c.hour;
        date.minute = c.minute;
        date.second = c.second;
        const SphericalCoordinates s = sun_coordinates(date, Location{c.lat, c.lon, c.tz});
        const Ephemeris ref =
            noaa_position(c.year, c.month, c.day, c.hour, c.minute, c.second, c.lat, c.lon, c.tz);
        EXPECT_NEAR(rad_to_deg(s.theta), ref.zenith_deg, 0.1) << c.year << "-" << c.month;
        EXPECT_LT(angle_diff_deg(rad_to_deg(s.phi), ref.azimuth_deg), 0.1)
            << c.year << "-" << c.month << ": " << rad_to_deg(s.phi) << " vs " << ref.azimuth_deg;
    }
    // Plain facts: Tokyo at 3 PM in July has the sun in the south-west, ~45 degrees up.
    const SphericalCoordinates tokyo = sun_coordinates(DateTime{}, Location{});
    EXPECT_GT(rad_to_deg(tokyo.phi), 225);
    EXPECT_LT(rad_to_deg(tokyo.phi), 290);
    EXPECT_NEAR(rad_to_deg(tokyo.theta), 45, 10);
}

TEST(SunPosition, LocalFrameConvention) {
    // Azimuth 0 (north) is -Z, 90 degrees (east) is +X, the zenith +Y (Mitsuba's toSphere).
    const Vec3 north = spherical_to_direction({Pi / 2, 0});
    const Vec3 east = spherical_to_direction({Pi / 2, Pi / 2});
    EXPECT_NEAR(north.z, -1, 1e-12);
    EXPECT_NEAR(east.x, 1, 1e-12);
    EXPECT_NEAR(spherical_to_direction({0, 1}).y, 1, 1e-12);
    const Vec3 d = normalize(Vec3(0.3, 0.5, -0.8));
    const Vec3 back = spherical_to_direction(direction_to_spherical(d));
    EXPECT_NEAR(norm(back - d), 0, 1e-12);
}

// --- Hosek-Wilkie sky ------------------------------------------------------------------------

TEST(HosekWilkie, ControlPointsAreTheTableEntries) {
    // At the Bezier curve's ends only one control point counts; integer turbidity and albedo
    // 0 or 1 select one table entry.
    const struct {
        double turbidity, albedo, elevation;
        int entry, point;
    } cases[] = {{3, 0, Pi / 2, 2, 5}, {3, 0, 0, 2, 0}, {10, 1, Pi / 2, 19, 5}, {1, 1, 0, 10, 0}};
    for (auto &c : cases) {
        const HosekWilkieSky sky(c.turbidity, Spectrum(c.albedo), c.elevation);
        for (int ch = 0; ch < 3; ++ch) {
            for (int i = 0; i < 9; ++i)
                EXPECT_NEAR(sky.config(ch)[i],
                            hosek_wilkie::rgb_params[ch][(c.entry * 6 + c.point) * 9 + i], 1e-12);
            EXPECT_NEAR(sky.radiance_scale(ch),
                        hosek_wilkie::rgb_radiance[ch][c.entry * 6 + c.point], 1e-12);
        }
    }
    // Spot checks of the transcribed tables against the published header.
    EXPECT_EQ(hosek_wilkie::rgb_params[0][0], -1.099459e+000);
    EXPECT_EQ(hosek_wilkie::rgb_params[2][1079], 6.966285e-001);
    EXPECT_EQ(hosek_wilkie::rgb_radiance[1][0], 1.590330e+000);
    EXPECT_EQ(hosek_wilkie::rgb_radiance[2][119], 2.893432e+001);
}

TEST(HosekWilkie, InterpolatesLinearlyInTurbidityAndAlbedo) {
    const double elev = 0.4;
    const HosekWilkieSky a(3, Spectrum(0), elev), b(4, Spectrum(0), elev), c(3, Spectrum(1), elev),
        d(4, Spectrum(1), elev);
    const HosekWilkieSky mid(3.25, Spectrum(0.6), elev);
    for (int ch = 0; ch < 3; ++ch) {
        for (int i = 0; i < 9; ++i) {
            const double want = 0.4 * (0.75 * a.config(ch)[i] + 0.25 * b.config(ch)[i]) +
                                0.6 * (0.75 * c.config(ch)[i] + 0.25 * d.config(ch)[i]);
            EXPECT_NEAR(mid.config(ch)[i], want, 1e-10 * (1 + std::abs(want)));
        }
    }
}

TEST(HosekWilkie, RadianceFollowsTheModelFormula) {
    // Sun at the zenith, turbidity 3, albedo 0: the configuration is control point 5 of entry 2.
    // At the zenith view (theta = gamma = 0) [Hosek12, Eq. 9] reduces to
    //   (1 + A e^(B / 1.01)) (C + D + F + 2 G / |1 - H|^3 + I) L_M.
    const HosekWilkieSky sky(3, Spectrum(0), Pi / 2);
    for (int ch = 0; ch < 3; ++ch) {
        const double *p = hosek_wilkie::rgb_params[ch] + (2 * 6 + 5) * 9;
        const double LM = hosek_wilkie::rgb_radiance[ch][2 * 6 + 5];
        const double A = p[0], B = p[1], C = p[2], D = p[3], F = p[5], G = p[6], I = p[7], H = p[8];
        const double want = (1 + A * std::exp(B / 1.01)) *
                            (C + D + F + 2 * G / std::pow(std::abs(1 - H), 3) + I) * LM;
        EXPECT_NEAR(sky.eval(ch, 0, 0), want, 1e-9 * want);
        EXPECT_NEAR(sky.radiance(0, 0)[ch], want / 106.856980, 1e-9 * want);
    }
    // A clear sky is blue: at the zenith view under a high sun, blue > green > red.
    const Spectrum z = HosekWilkieSky(3, Spectrum(0.2), 1.0).radiance(0, Pi / 2 - 1.0);
    EXPECT_GT(z.b, z.g);
    EXPECT_GT(z.g, z.r);
}

TEST(HosekWilkie, PositiveAndBrightestNearTheSun) {
    for (double T : {1.0, 2.5, 6.0, 10.0})
        for (double elev : {0.02, 0.3, 1.2})
            for (double alb : {0.0, 0.5, 1.0}) {
                const HosekWilkieSky sky(T, Spectrum(alb), elev);
                const double theta_s = Pi / 2 - elev;
                for (int i = 0; i < 20; ++i)
                    for (int j = 0; j < 24; ++j) {
                        const double theta = (i + 0.5) / 20 * (Pi / 2), dphi = j * 2 * Pi / 24;
                        const double cg = std::cos(theta) * std::cos(theta_s) +
                                          std::sin(theta) * std::sin(theta_s) * std::cos(dphi);
                        const double g = std::acos(std::clamp(cg, -1.0, 1.0));
                        for (int ch = 0; ch < 3; ++ch)
                            EXPECT_GT(sky.eval(ch, theta, g), 0) << T << " " << elev;
                    }
                // Circumsolar brightening: near the sun brighter than 90 degrees away at the
                // same view zenith angle.
                const double th = std::min(theta_s, 1.3);
                const double g_far = std::acos(std::cos(th) * std::cos(theta_s));
                EXPECT_GT(sky.eval(1, th, std::abs(theta_s - th) + 0.05), sky.eval(1, th, g_far));
            }
}

TEST(SkyEmitter, RasterisedInLocalFrameAndRotatedByToWorld) {
    // Sun due east (+X), 30 degrees up; the map is zero below the horizon and brightest near the
    // sun. With toWorld rotating +X to +Z the bright region follows.
    const std::string sun = R"(<vector name="sunDirection" x="0.8660254" y="0.5" z="0"/>)";
    for (const bool rotate : {false, true}) {
        const std::string xml = fmt::format(
            R"(<emitter type="sky">{}<integer name="resolution" value="128"/>{}</emitter>)",
            rotate ? R"(<vector name="sunDirection" x="0" y="0.5" z="0.8660254"/>)" : sun,
            rotate ? R"(<transform name="toWorld"><rotate y="1" angle="-90"/></transform>)" : "");
        auto scene = scene_with(xml);
        const EnvironmentMap &env = envmap_of(*scene);
        const Vec3 to_sun = rotate ? Vec3(0, 0.5, 0.8660254) : Vec3(0.8660254, 0.5, 0);
        const Vec3 away = Vec3(-to_sun.x, 0.5, -to_sun.z);
        EXPECT_GT(env.eval_environment(normalize(to_sun + Vec3(0, 0.05, 0))).g,
                  3 * env.eval_environment(normalize(away)).g);
        EXPECT_EQ(env.eval_environment(Vec3(0, -1, 0)).g, 0);
        EXPECT_EQ(env.eval_environment(normalize(Vec3(0.3, -0.2, 0.1))).max_component(), 0);
    }
}

// --- Sun --------------------------------------------------------------------------------------

TEST(SunRadiance, MagnitudeAndTrends) {
    // Luminance 683 lm/W * integral(y-bar) * Y of a clear-sky sun near the zenith: ~1.6e9 cd/m^2.
    const Spectrum z2 = sun_radiance(0.1, 2);
    const double cd = 683 * 106.857 * z2.luminance();
    EXPECT_GT(cd, 1.2e9);
    EXPECT_LT(cd, 2.0e9);
    // More air mass or more aerosols: dimmer and redder.
    const Spectrum low = sun_radiance(deg_to_rad(80), 2), hazy = sun_radiance(0.1, 8);
    EXPECT_LT(low.luminance(), 0.7 * z2.luminance());
    EXPECT_LT(hazy.luminance(), z2.luminance());
    EXPECT_GT(low.r / low.b, 1.2 * z2.r / z2.b);
    EXPECT_GT(z2.r, 0);
    EXPECT_GT(z2.b, 0);
}

TEST(SunEmitter, DiskPowerIsPreservedAndRadiusScaleZeroIsDirectional) {
    // The map integrates to L_sun * Omega_sun (unscaled solid angle) around the sun for any
    // sunRadiusScale; scale multiplies it.
    const Vec3 to_sun = normalize(Vec3(0.3, 0.6, -0.5));
    const Float omega = 2 * Pi * (1 - std::cos(sun_angular_radius()));
    const Spectrum L = sun_radiance(std::acos(to_sun.y), 3);
    for (const double radius_scale : {4.0, 10.0}) {
        auto scene = scene_with(fmt::format(
            R"(<emitter type="sun"><vector name="sunDirection" x="{}" y="{}" z="{}"/>
               <float name="sunRadiusScale" value="{}"/><float name="scale" value="2"/>
               <integer name="resolution" value="256"/></emitter>)",
            to_sun.x, to_sun.y, to_sun.z, radius_scale));
        const EnvironmentMap &env = envmap_of(*scene);
        const double cone = std::cos(sun_angular_radius() * radius_scale + 0.06);
        const Spectrum P = integrate_env(
            env, [&](const Vec3 &d) { return dot(d, to_sun) > cone ? 1.0 : 0.0; }, 8);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(P[c], 2 * L[c] * omega, 0.01 * 2 * L[c] * omega);
        // Nothing elsewhere.
        EXPECT_EQ(env.eval_environment(-to_sun).max_component(), 0);
    }
    auto dir = scene_with(fmt::format(
        R"(<emitter type="sun"><vector name="sunDirection" x="{}" y="{}" z="{}"/>
           <float name="sunRadiusScale" value="0"/></emitter>)",
        to_sun.x, to_sun.y, to_sun.z));
    ASSERT_EQ(dir->emitters().size(), 1u);
    auto *d = dynamic_cast<const DirectionalEmitter *>(dir->emitters()[0].get());
    ASSERT_NE(d, nullptr);
    auto ds = d->sample_direct(Vec3(0, 0, 0), Vec2(0.5, 0.5));
    ASSERT_TRUE(ds);
    EXPECT_NEAR(dot(ds->d, to_sun), 1, 1e-9);
    EXPECT_NEAR(ds->value.g, L.g * omega, 1e-6 * L.g * omega);
}

// --- Sampling --------------------------------------------------------------------------------

/// Chi-square of `sample_direct` directions against `pdf_environment`: on the sphere in
/// (cos theta, phi) cells, and in the map's (u, v) square (cells aligned with pixels, density
/// pdf_w 2 pi^2 sin theta), which resolves the solar disk exactly.
void check_direct_sampling(const EnvironmentMap &e, bool on_sphere, bool in_uv) {
    const Vec3 ref(0.1, 0.2, 0.3);
    int checked = 0;
    auto draw = [&](PCG32 &rng) -> std::optional<Vec3> {
        auto ds = e.sample_direct(ref, Vec2(rng.next_double(), rng.next_double()));
        if (!ds) return std::nullopt;
        if (checked < 2000) {
            ++checked;
            const Float pdf = e.pdf_environment(ref, ds->d);
            EXPECT_NEAR(ds->pdf_w, pdf, 1e-6 * pdf);
            const Spectrum L = e.eval_environment(ds->d), got = ds->value * ds->pdf_w;
            EXPECT_NEAR(got.g, L.g, 1e-5 * (1 + L.g));
        }
        return ds->d;
    };
    Chi2Options o;
    o.samples = 200000;
    o.res_x = 16;
    o.res_y = 32;
    o.integration_res = 96;
    o.test_count = int(on_sphere) + int(in_uv);
    if (on_sphere) {
        const Chi2Result r = chi2_directions(
            [&](PCG32 &rng) -> std::optional<DirectionSample> {
                auto d = draw(rng);
                if (!d) return std::nullopt;
                return DirectionSample{*d};
            },
            [&](const Vec3 &d) { return e.pdf_environment(ref, d); }, {}, o);
        EXPECT_TRUE(r.passed) << r.message;
    }
    if (in_uv) {
        o.res_x = 32; // 4 x 4 pixels of a 128 x 64 map per cell
        o.res_y = 16;
        o.integration_res = 16;
        const Chi2Result r = chi2_square(
            [&](PCG32 &rng) -> std::optional<Vec2> {
                auto d = draw(rng);
                if (!d) return std::nullopt;
                return e.uv_of(*d);
            },
            [&](const Vec2 &uv) {
                const Vec3 d = e.direction_of(uv);
                return e.pdf_environment(ref, d) * 2 * Pi * Pi * std::sin(Pi * uv.y);
            },
            o);
        EXPECT_TRUE(r.passed) << r.message;
    }
}

TEST(SunSkyEmitter, DirectSamplingMatchesPdf) {
    // The sky alone on the sphere; sun and sky together in the map's square.
    auto sky =
        scene_with(R"(<emitter type="sky"><vector name="sunDirection" x="0.4" y="0.5" z="0.6"/>
        <integer name="resolution" value="128"/></emitter>)");
    check_direct_sampling(envmap_of(*sky), true, false);
    auto sunsky =
        scene_with(R"(<emitter type="sunsky"><vector name="sunDirection" x="0.4" y="0.5" z="0.6"/>
        <float name="sunRadiusScale" value="6"/><integer name="resolution" value="128"/></emitter>)");
    check_direct_sampling(envmap_of(*sunsky), false, true);
    // Most samples go to the sun, whose disk covers a few pixels.
    const EnvironmentMap &e = envmap_of(*sunsky);
    PCG32 rng;
    const Vec3 to_sun = normalize(Vec3(0.4, 0.5, 0.6));
    int near = 0;
    for (int i = 0; i < 10000; ++i)
        if (auto ds = e.sample_direct(Vec3(0, 0, 0), Vec2(rng.next_double(), rng.next_double())))
            near += dot(ds->d, to_sun) > std::cos(0.15);
    EXPECT_GT(near, 3000);
}

// --- Irradiance of a diffuse plane through the path tracer -----------------------------------

TEST(SunSkyEmitter, DiffusePlaneIrradianceMatchesIntegration) {
    // A large white-ish diffuse plane facing +Y seen from above: every pixel estimates
    // rho E / pi, E the irradiance from the upper hemisphere (nothing else in the scene).
    const double rho = 0.5;
    const std::string emitter =
        R"(<emitter type="sunsky"><vector name="sunDirection" x="0.5" y="0.6" z="-0.3"/>
        <float name="sunRadiusScale" value="4"/><float name="skyScale" value="3"/>
        <integer name="resolution" value="256"/></emitter>)";
    const std::string xml = fmt::format(R"(<scene version="0.6.0">
  <integrator type="path"><integer name="maxDepth" value="2"/></integrator>
  <sensor type="perspective"><float name="fov" value="20"/>
    <transform name="toWorld"><lookat origin="0, 4, 0" target="0, 0, 0" up="0, 0, 1"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="64"/></sampler>
    <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/>
      <rfilter type="box"/></film></sensor>
  <shape type="rectangle"><transform name="toWorld"><scale value="50"/><rotate x="1" angle="-90"/></transform>
    <bsdf type="diffuse"><spectrum name="reflectance" value="{}"/></bsdf></shape>
  {}
</scene>)",
                                        rho, emitter);
    auto scene = load_scene_string(xml, "plane.xml");
    const EnvironmentMap &env = envmap_of(*scene);
    const Spectrum E = integrate_env(
        env, [](const Vec3 &d) { return std::max(0.0, d.y); }, 4);
    RenderOptions opts;
    opts.seed = 5;
    opts.progress = false;
    const RenderResult r = scene->integrator()->render(*scene, opts);
    for (int c = 0; c < 3; ++c) {
        double sum = 0, sum2 = 0;
        const int n = r.image.width() * r.image.height();
        for (int y = 0; y < r.image.height(); ++y)
            for (int x = 0; x < r.image.width(); ++x) {
                const double v = r.image.rgb(x, y)[c];
                sum += v;
                sum2 += v * v;
            }
        const double mean = sum / n, se = std::sqrt((sum2 / n - mean * mean) / (n - 1));
        const double want = rho * E[c] / Pi;
        EXPECT_NEAR(mean, want, 4.5 * se + 1e-3 * want) << "channel " << c;
        EXPECT_LT(se, 0.02 * want); // enough power to see a few per cent of bias
    }
}

// --- XML: names, defaults, bad input ----------------------------------------------------------

TEST(SunSkyLoader, DefaultsScalesAndComposition) {
    // Defaults: Tokyo, 2010-07-10 15:00, turbidity 3, albedo 0.2 (Mitsuba's code), 512 x 256.
    auto def = scene_with(R"(<emitter type="sky"/>)");
    auto expl = scene_with(R"(<emitter type="sky"><float name="turbidity" value="3"/>
        <rgb name="albedo" value="0.2"/><integer name="year" value="2010"/>
        <integer name="month" value="7"/><integer name="day" value="10"/>
        <float name="hour" value="15"/><float name="minute" value="0"/><float name="second" value="0"/>
        <float name="latitude" value="35.6894"/><float name="longitude" value="139.6917"/>
        <float name="timezone" value="9"/><float name="stretch" value="1"/>
        <integer name="resolution" value="512"/><float name="scale" value="1"/>
        <float name="samplingWeight" value="1"/></emitter>)");
    const EnvironmentMap &a = envmap_of(*def), &b = envmap_of(*expl);
    EXPECT_EQ(a.image().width(), 512);
    EXPECT_EQ(a.image().height(), 256);
    for (const Vec3 d :
         {Vec3(0, 1, 0), normalize(Vec3(0.3, 0.2, -0.7)), normalize(Vec3(-1, 0.1, 0))})
        EXPECT_EQ(a.eval_environment(d), b.eval_environment(d));
    // sunsky = sky (skyScale) + sun (sunScale); `scale` is the default of both.
    const std::string pos = R"(<vector name="sunDirection" x="0.2" y="0.7" z="0.3"/>
        <integer name="resolution" value="64"/><float name="sunRadiusScale" value="8"/>)";
    auto sky = scene_with(R"(<emitter type="sky">)" + pos.substr(0, pos.find("<float")) +
                          R"(<float name="scale" value="3"/></emitter>)");
    auto sun = scene_with(R"(<emitter type="sun">)" + pos +
                          R"(<float name="scale" value="0.5"/></emitter>)");
    auto both = scene_with(
        R"(<emitter type="sunsky">)" + pos +
        R"(<float name="skyScale" value="3"/><float name="sunScale" value="0.5"/></emitter>)");
    auto scaled = scene_with(R"(<emitter type="sunsky">)" + pos +
                             R"(<float name="scale" value="2"/></emitter>)");
    auto plain = scene_with(R"(<emitter type="sunsky">)" + pos + R"(</emitter>)");
    const EnvironmentMap &es = envmap_of(*sky), &eu = envmap_of(*sun), &eb = envmap_of(*both),
                         &e2 = envmap_of(*scaled), &e1 = envmap_of(*plain);
    for (int y = 0; y < 32; y += 3)
        for (int x = 0; x < 64; x += 5) {
            const Vec2 uv((x + 0.5) / 64, (y + 0.5) / 32);
            const Spectrum want = es.lookup(uv) + eu.lookup(uv), got = eb.lookup(uv);
            EXPECT_NEAR(got.g, want.g, 1e-4 * (1 + want.g));
            EXPECT_NEAR(e2.lookup(uv).b, 2 * e1.lookup(uv).b, 1e-4 * (1 + e1.lookup(uv).b));
        }
}

TEST(SunSkyLoader, BadParameters) {
    expect_error(R"(<emitter type="sunsky"><float name="turbidity" value="11"/></emitter>)",
                 {"bad.xml:4", "turbidity", "11"});
    expect_error(R"(<emitter type="sky"><float name="turbidity" value="0.5"/></emitter>)",
                 {"turbidity", "0.5"});
    expect_error(R"(<emitter type="sun"><float name="turbidity" value="nan"/></emitter>)",
                 {"turbidity"});
    expect_error(R"(<emitter type="sky"><float name="stretch" value="3"/></emitter>)",
                 {"stretch", "3"});
    expect_error(R"(<emitter type="sky"><rgb name="albedo" value="0.5, 1.5, 0"/></emitter>)",
                 {"albedo", "1.5"});
    expect_error(R"(<emitter type="sunsky"><vector name="sunDirection" x="0" y="1" z="0"/>
        <float name="latitude" value="10"/></emitter>)",
                 {"latitude", "sunDirection"});
    expect_error(
        R"(<emitter type="sky"><vector name="sunDirection" x="0" y="-1" z="0.2"/></emitter>)",
        {"sunDirection", "below the horizon"});
    expect_error(R"(<emitter type="sky"><float name="hour" value="23"/></emitter>)",
                 {"hour", "below the horizon"});
    expect_error(R"(<emitter type="sunsky"><integer name="resolution" value="0"/></emitter>)",
                 {"resolution", "0"});
    expect_error(R"(<emitter type="sun"><float name="sunRadiusScale" value="-1"/></emitter>)",
                 {"sunRadiusScale", "-1"});
    expect_error(R"(<emitter type="sunsky"><float name="sunRadiusScale" value="0"/></emitter>)",
                 {"sunRadiusScale"});
    expect_error(R"(<emitter type="sunsky"><float name="skyScale" value="-2"/></emitter>)",
                 {"skyScale", "-2"});
    expect_error(R"(<emitter type="sky"><integer name="month" value="13"/></emitter>)",
                 {"month", "13"});
    expect_error(
        R"(<emitter type="sky"><transform name="toWorld"><scale value="2"/></transform></emitter>)",
        {"toWorld"});
    expect_error(R"(<emitter type="sky"><float name="sunScale" value="2"/></emitter>)",
                 {"sunScale"}); // not a `sky` parameter
}
