// The agreement suite's scenes and statistics (see agreement.h).

#include "support/agreement.h"
#include "support/volume_grid.h"

#include "speculum/image/image.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

namespace speculum::test {

// --- Scenes -----------------------------------------------------------------------------------

std::string header(const std::string &integrator, int w, int h, const std::string &sensor_extra,
                   const std::string &sensor_type, const std::string &origin,
                   const std::string &target) {
    return fmt::format(R"(<scene version="0.6.0">
  {0}
  <sensor type="{4}">
    <float name="fov" value="45"/>{3}
    <transform name="toWorld"><lookat origin="{5}" target="{6}" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{1}"/><integer name="height" value="{2}"/>
      <rfilter type="box"/></film>
  </sensor>
)",
                       integrator, w, h, sensor_extra, sensor_type, origin, target);
}

/// An open-fronted box [-1, 1]^3 with coloured diffuse walls.
std::string box_walls() {
    return R"(
  <shape type="rectangle"><transform name="toWorld"><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><rotate x="1" angle="90"/><translate y="1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><rotate y="1" angle="180"/><translate z="1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><rotate y="1" angle="90"/><translate x="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.2, 0.2"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><rotate y="1" angle="-90"/><translate x="1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.7, 0.2"/></bsdf></shape>
)";
}

std::string area_light(double size, double radiance) {
    return fmt::format(R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="{0}" y="{0}"/><rotate x="1" angle="90"/><translate y="0.99"/></transform>
    <emitter type="area"><rgb name="radiance" value="{1}, {1}, {1}"/></emitter></shape>
)",
                       size, radiance);
}

std::string cornell_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "") + box_walls() + area_light() + R"(
  <shape type="sphere"><point name="center" x="-0.35" y="-0.6" z="0.2"/><float name="radius" value="0.4"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.5"/></bsdf></shape>
</scene>)";
}

std::string crop_film(std::string xml, int x, int y, int w, int h) {
    const std::string film = R"(<film type="hdrfilm">)";
    const size_t at = xml.find(film);
    if (at == std::string::npos) throw std::runtime_error("crop_film: no hdrfilm");
    xml.insert(at + film.size(),
               fmt::format(R"(<integer name="cropOffsetX" value="{}"/><integer name="cropOffsetY" )"
                           R"(value="{}"/><integer name="cropWidth" value="{}"/>)"
                           R"(<integer name="cropHeight" value="{}"/>)",
                           x, y, w, h));
    return xml;
}

std::string cropped_cornell_scene(const std::string &integ, int w, int h) {
    return crop_film(cornell_scene(integ, 2 * w, 2 * h), w / 2, h / 2, w, h);
}

std::string point_light_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "") + box_walls() + R"(
  <emitter type="point"><point name="position" x="0.3" y="0.7" z="0"/><rgb name="intensity" value="3, 3, 3"/></emitter>
  <shape type="sphere"><point name="center" x="-0.3" y="-0.55" z="0.1"/><float name="radius" value="0.45"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.6, 0.8"/></bsdf></shape>
</scene>)";
}

std::string glass_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "", "perspective", "0, 1.2, -3.2", "0, -0.5, 0") + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0" y="-0.45" z="0"/><float name="radius" value="0.55"/>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.5" y="0.5"/><rotate x="1" angle="90"/><translate x="0.2" y="1.6" z="0.1"/></transform>
    <emitter type="area"><rgb name="radiance" value="10, 10, 10"/></emitter></shape>
</scene>)";
}

std::string light_behind_glass_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "") + box_walls() + area_light(0.3, 10) + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="0.35" y="0.35"/><rotate y="1" angle="180"/><translate z="0.98"/></transform>
    <emitter type="area"><rgb name="radiance" value="6, 6, 6"/></emitter></shape>
  <shape type="sphere"><point name="center" x="0" y="0" z="0"/><float name="radius" value="0.5"/>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf></shape>
</scene>)";
}

std::string two_glint_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "") + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0" y="0" z="0"/><float name="radius" value="0.5"/>
    <bsdf type="conductor"><string name="material" value="none"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.6" y="0.6"/><rotate x="1" angle="90"/><translate y="1"/></transform>
    <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.03" y="0.03"/><lookat origin="0.6, 0.5, -1.5" target="0, 0, 0" up="0, 1, 0"/></transform>
    <emitter type="area"><rgb name="radiance" value="400, 400, 400"/></emitter></shape>
</scene>)";
}

std::string glossy_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "") + box_walls() + area_light() + R"(
  <shape type="sphere"><point name="center" x="-0.45" y="-0.6" z="0.25"/><float name="radius" value="0.4"/>
    <bsdf type="roughconductor"><string name="material" value="Au"/><float name="alpha" value="0.15"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0.45" y="-0.6" z="-0.1"/><float name="radius" value="0.4"/>
    <bsdf type="roughplastic"><float name="alpha" value="0.1"/><rgb name="diffuseReflectance" value="0.2, 0.3, 0.6"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0.5" y="0.3" z="0.5"/><float name="radius" value="0.08"/>
    <emitter type="area"><rgb name="radiance" value="20, 15, 10"/></emitter></shape>
</scene>)";
}

std::string thinlens_scene(const std::string &integ, int w, int h) {
    return header(
               integ, w, h,
               R"(<float name="apertureRadius" value="0.15"/><float name="focusDistance" value="3.2"/>)",
               "thinlens") +
           box_walls() + area_light() + R"(
  <shape type="sphere"><point name="center" x="0.3" y="-0.5" z="-0.4"/><float name="radius" value="0.4"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.8"/></bsdf></shape>
</scene>)";
}

/// A coarse UV sphere as an OBJ with vertex normals: shading normals differ from the facets.
std::string write_sphere_obj(int nu, int nv) {
    const auto path = std::filesystem::temp_directory_path() /
                      fmt::format("speculum_agreement_sphere_{}_{}.obj", nu, nv);
    std::ofstream f(path);
    for (int j = 0; j <= nv; ++j)
        for (int i = 0; i <= nu; ++i) {
            const double th = M_PI * j / nv, ph = 2 * M_PI * i / nu;
            const double x = std::sin(th) * std::cos(ph), y = std::cos(th),
                         z = std::sin(th) * std::sin(ph);
            f << fmt::format("v {} {} {}\nvn {} {} {}\n", x, y, z, x, y, z);
        }
    auto id = [&](int i, int j) { return j * (nu + 1) + i + 1; };
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
            if (j > 0) f << fmt::format("f {0}//{0} {1}//{1} {2}//{2}\n", a, b, c);
            if (j < nv - 1) f << fmt::format("f {0}//{0} {1}//{1} {2}//{2}\n", a, c, d);
        }
    return path.string();
}

std::string mesh_scene(const std::string &integ, int w, int h) {
    static const std::string obj = write_sphere_obj();
    return header(integ, w, h, "") + box_walls() + area_light() +
           fmt::format(R"(
  <shape type="obj"><string name="filename" value="{}"/>
    <transform name="toWorld"><scale value="0.5"/><translate x="0.1" y="-0.45" z="0.1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.7, 0.6"/></bsdf></shape>
</scene>)",
                       obj);
}

/// A very coarse smooth-shaded sphere: shading normals up to ~45 degrees off the facets.
std::string coarse_mesh_scene(const std::string &integ, int w, int h) {
    static const std::string obj = write_sphere_obj(5, 3);
    return header(integ, w, h, "") + box_walls() + area_light() +
           fmt::format(R"(
  <shape type="obj"><string name="filename" value="{}"/>
    <transform name="toWorld"><scale value="0.6"/><translate x="0.1" y="-0.4" z="0.1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.9, 0.9, 0.9"/></bsdf></shape>
</scene>)",
                       obj);
}

std::string glass_mesh_scene(const std::string &integ, int w, int h) {
    static const std::string obj = write_sphere_obj();
    return header(integ, w, h, "") + box_walls() + area_light() +
           fmt::format(R"(
  <shape type="obj"><string name="filename" value="{}"/>
    <transform name="toWorld"><scale value="0.5"/><translate x="0.1" y="-0.45" z="0.1"/></transform>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/></bsdf></shape>
</scene>)",
                       obj);
}

/// A diffuse sphere on a diffuse plane, seen from above, with a glossy sphere and (`smooth`) a
/// smooth plastic one, lit by `emitter` (an infinite one). Under a directional light the smooth
/// coating is left out: its caustics of a delta light are out of the path tracer's reach, and its
/// mirror image out of light tracing's.
std::string outdoor_scene(const std::string &integ, int w, int h, const std::string &emitter,
                          bool smooth) {
    return header(integ, w, h, "", "perspective", "0, 1.6, -3.0", "0, -0.3, 0") + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="2" y="2"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0.1" y="-0.45" z="0.1"/><float name="radius" value="0.55"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.5, 0.3"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="-0.8" y="-0.8" z="-0.5"/><float name="radius" value="0.2"/>
    <bsdf type="roughplastic"><float name="alpha" value="0.15"/><rgb name="diffuseReflectance" value="0.2, 0.3, 0.6"/></bsdf></shape>
)" +
           std::string(smooth ? R"(
  <shape type="sphere"><point name="center" x="0.75" y="-0.7" z="-0.6"/><float name="radius" value="0.3"/>
    <bsdf type="plastic"><boolean name="nonlinear" value="true"/><rgb name="diffuseReflectance" value="0.9, 0.9, 0.9"/></bsdf></shape>
)"
                              : "") +
           emitter + "\n</scene>";
}

std::string constant_scene(const std::string &integ, int w, int h) {
    return outdoor_scene(
        integ, w, h,
        R"(<emitter type="constant"><rgb name="radiance" value="1.5, 1.2, 1"/></emitter>)");
}

/// A 16x8 latitude-longitude map with a bright patch and a coloured gradient, written once.
std::string write_envmap() {
    const auto path = std::filesystem::temp_directory_path() / "speculum_agreement_envmap.exr";
    Image img(16, 8);
    for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 16; ++x) {
            Spectrum v(0.2 + 0.1 * x / 16.0, 0.3, 0.2 + 0.5 * y / 8.0);
            if (y == 2 && (x == 5 || x == 6)) v = Spectrum(30, 28, 20);
            img.set_rgb(x, y, v);
        }
    write_exr(img, path.string());
    return path.string();
}

std::string envmap_scene(const std::string &integ, int w, int h) {
    static const std::string file = write_envmap();
    return outdoor_scene(integ, w, h,
                         fmt::format(R"(<emitter type="envmap"><string name="filename" value="{}"/>
    <transform name="toWorld"><rotate y="1" angle="30"/></transform></emitter>)",
                                     file));
}

std::string directional_scene(const std::string &integ, int w, int h) {
    return outdoor_scene(
        integ, w, h,
        R"(<emitter type="directional"><vector name="direction" x="0.4" y="-1" z="0.5"/>
    <rgb name="irradiance" value="3, 3, 2.5"/></emitter>)",
        false);
}

std::string integrator_block(const std::string &type, int max_depth) {
    return fmt::format(
        R"(<integrator type="{}"><integer name="maxDepth" value="{}"/></integrator>)", type,
        max_depth);
}

// --- Statistics -------------------------------------------------------------------------------

RegionStats render_stats(SceneFn scene_fn, const std::string &type, int max_depth, int spp, int K,
                         int w, int h, uint64_t seed0, uint64_t *invalid) {
    return render_stats_xml(scene_fn, integrator_block(type, max_depth), spp, K, w, h, seed0,
                            invalid);
}

RenderResult render_once(const std::string &xml, uint64_t spp, uint64_t seed, int threads) {
    const auto scene = load_scene_string(xml, "render_once.xml");
    RenderOptions o;
    o.spp = spp;
    o.seed = seed;
    o.threads = threads;
    o.progress = false;
    return scene->integrator()->render(*scene, o);
}

RegionStats render_stats_xml(SceneFn scene_fn, const std::string &integrator_xml, int spp, int K,
                             int w, int h, uint64_t seed0, uint64_t *invalid, int threads) {
    auto scene = load_scene_string(scene_fn(integrator_xml, w, h), "agree.xml");
    constexpr int R = 4;
    RegionStats st;
    st.rw = w / R;
    st.rh = h / R;
    RegionAccumulator acc(st.rw, st.rh);
    for (int k = 0; k < K; ++k) {
        RenderOptions opts;
        opts.seed = seed0 + 7919 * k;
        opts.spp = spp;
        opts.progress = false;
        opts.threads = threads;
        const RenderResult r = scene->integrator()->render(*scene, opts);
        if (invalid) *invalid += r.invalid_samples;
        std::vector<double> region(size_t(st.rw) * st.rh);
        for (int ry = 0; ry < st.rh; ++ry)
            for (int rx = 0; rx < st.rw; ++rx) {
                double v = 0;
                for (int y = 0; y < R; ++y)
                    for (int x = 0; x < R; ++x) v += r.image.rgb(rx * R + x, ry * R + y).average();
                region[ry * st.rw + rx] = v / (R * R);
            }
        acc.add(region);
    }
    return acc.finish();
}

RegionAccumulator::RegionAccumulator(int rw, int rh)
    : m_rw(rw), m_rh(rh), m_sum(size_t(rw) * rh), m_sum2(size_t(rw) * rh) {}

void RegionAccumulator::add(const std::vector<double> &region) {
    double im = 0;
    for (size_t r = 0; r < m_sum.size(); ++r) {
        m_sum[r] += region[r];
        m_sum2[r] += region[r] * region[r];
        im += region[r];
    }
    im /= m_sum.size();
    m_isum += im;
    m_isum2 += im * im;
    ++m_k;
}

RegionStats RegionAccumulator::finish() const {
    const int K = m_k;
    RegionStats st;
    st.rw = m_rw;
    st.rh = m_rh;
    st.mean.resize(m_sum.size());
    st.var.resize(m_sum.size());
    for (size_t i = 0; i < m_sum.size(); ++i) {
        st.mean[i] = m_sum[i] / K;
        st.var[i] = std::max(0.0, (m_sum2[i] - K * st.mean[i] * st.mean[i]) / (K - 1)) / K;
    }
    st.image_mean = m_isum / K;
    st.image_var = std::max(0.0, (m_isum2 - K * st.image_mean * st.image_mean) / (K - 1)) / K;
    return st;
}

double relative_difference(double a, double b) {
    return std::abs(a - b) / std::max({std::abs(a), std::abs(b), 1e-300});
}

double density_tolerance(const PathVertex *full, int n) {
    double min_len = INFINITY, max_eps = 0;
    for (int k = 0; k < n; ++k) {
        max_eps = std::max<double>(max_eps, full[k].eps());
        if (k > 0) min_len = std::min<double>(min_len, norm(full[k].p - full[k - 1].p));
    }
    return 1e-3 + 100 * max_eps / min_len;
}

::testing::AssertionResult connection_consistent(const Scene &scene, const PathVertex *full,
                                                 const MisVertex *x, int s, int t,
                                                 const StrategyOptions &opts, const Spectrum &value,
                                                 bool &contributed) {
    const int n = s + t;
    contributed = false;
    std::vector<MisVertex> fresh(n);
    path_densities(scene, full, n, opts, fresh.data());
    const double tol = density_tolerance(full, n);
    const auto where = [&] { return fmt::format(" s {} t {} tol {}", s, t, tol); };
    for (int k = 0; k < n; ++k) {
        if (k < n - 1 && !(relative_difference(x[k].pdf_light, fresh[k].pdf_light) < tol))
            return ::testing::AssertionFailure() << "pdf_light x" << k << ": " << x[k].pdf_light
                                                 << " vs " << fresh[k].pdf_light << where();
        if (!(relative_difference(x[k].pdf_camera, fresh[k].pdf_camera) < tol))
            return ::testing::AssertionFailure() << "pdf_camera x" << k << ": " << x[k].pdf_camera
                                                 << " vs " << fresh[k].pdf_camera << where();
    }
    if (!(relative_difference(x[0].pdf_direct, fresh[0].pdf_direct) < tol))
        return ::testing::AssertionFailure()
               << "pdf_direct: " << x[0].pdf_direct << " vs " << fresh[0].pdf_direct << where();
    const Spectrum f = path_contribution(scene, full, n);
    if (!f.is_black()) {
        double q = 1;
        for (int i = 0; i + 1 < s; ++i) q *= full[i].rr;
        for (int j = 0; j + 1 < t; ++j) q *= full[n - 1 - j].rr;
        const double expected = f.average() / (strategy_density(x, n, s, opts) * q);
        if (!(relative_difference(value.average(), expected) < tol))
            return ::testing::AssertionFailure()
                   << "estimate " << value.average() << " vs f / p_s " << expected << where();
        contributed = true;
    }
    double sum = 0;
    for (int k = 0; k <= n; ++k) sum += mis_weight(x, n, k, opts);
    if (!(std::abs(sum - 1.0) <= 1e-6))
        return ::testing::AssertionFailure() << "MIS weights sum to " << sum << where();
    return ::testing::AssertionSuccess();
}

/// Two-sided normal quantile: z with P(|Z| > z) = p.
double normal_quantile_two_sided(double p) {
    double lo = 0, hi = 40;
    for (int i = 0; i < 200; ++i) {
        const double mid = (lo + hi) / 2;
        (std::erfc(mid / std::sqrt(2.0)) > p ? lo : hi) = mid;
    }
    return lo;
}

/// Two-sided tail P(|T| > z) of Student's t with nu degrees of freedom (Simpson's rule).
double t_tail_two_sided(double z, double nu) {
    const double c =
        std::exp(std::lgamma((nu + 1) / 2) - std::lgamma(nu / 2)) / std::sqrt(nu * M_PI);
    auto f = [&](double x) { return c * std::pow(1 + x * x / nu, -(nu + 1) / 2); };
    const int n = 4000;
    const double h = z / n;
    double s = f(0) + f(z);
    for (int i = 1; i < n; ++i) s += f(i * h) * (i % 2 ? 4 : 2);
    return std::max(0.0, 1 - 2 * s * h / 3);
}

/// Z-test per region with Sidak correction at family-wise level alpha, and the image means.
void expect_agree(const RegionStats &a, const RegionStats &b, int K, const char *what,
                  double alpha) {
    const size_t n = a.mean.size();
    const double p = 1 - std::pow(1 - alpha, 1.0 / n);
    // Each region's p-value comes from Student's t with Welch's degrees of freedom (the
    // variances are estimated from K seeds), compared with the Sidak-corrected level p.
    double worst = 0, worst_p = 1;
    size_t worst_i = 0;
    for (size_t i = 0; i < n; ++i) {
        const double va = a.var[i], vb = b.var[i];
        const double s = std::sqrt(va + vb);
        const double d = std::abs(a.mean[i] - b.mean[i]);
        const double z = s > 0 ? d / s : (d > 1e-12 ? INFINITY : 0);
        const double nu = s > 0 ? (va + vb) * (va + vb) / ((va * va + vb * vb) / (K - 1)) : 1e9;
        const double pv = std::isfinite(z) ? t_tail_two_sided(z, std::max(nu, double(K - 1))) : 0;
        if (pv < worst_p) {
            worst_p = pv;
            worst = z;
            worst_i = i;
        }
    }
    const double z_max = normal_quantile_two_sided(p);
    const double zi = std::abs(a.image_mean - b.image_mean) / std::sqrt(a.image_var + b.image_var);
    std::printf("%s: image means %.5f vs %.5f (z %.2f); worst region z %.2f, p %.2g (level %.2g, "
                "normal bound %.2f) at %zu: %.5f vs %.5f\n",
                what, a.image_mean, b.image_mean, zi, worst, worst_p, p, z_max, worst_i,
                a.mean[worst_i], b.mean[worst_i]);
    EXPECT_GT(worst_p, p) << what << ": region " << worst_i << " differs: " << a.mean[worst_i]
                          << " vs " << b.mean[worst_i];
    EXPECT_LT(zi, 4.5) << what << ": image means " << a.image_mean << " vs " << b.image_mean;
}

} // namespace speculum::test

// --- Scenes with participating media (issue 7) ------------------------------------------------

namespace speculum::test {

namespace {

/// The fog box with the given phase function block.
std::string fog_box_with_phase(const std::string &integ, int w, int h, const std::string &phase) {
    // A null-bounded cube of coloured fog inside the box (the light above it, in vacuum); a
    // diffuse sphere half inside the fog (it declares no media: it keeps the current medium).
    return header(integ, w, h, "") + box_walls() + area_light(0.6, 5) + R"(
  <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="0.9, 0.7, 0.5"/>
    <rgb name="sigmaA" value="0.1, 0.2, 0.3"/>)" +
           phase + R"(</medium>
  <shape type="cube"><transform name="toWorld"><scale x="0.85" y="0.7" z="0.85"/><translate y="-0.25"/></transform>
    <ref name="interior" id="fog"/></shape>
  <shape type="sphere"><point name="center" x="0.3" y="-0.6" z="0.2"/><float name="radius" value="0.35"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.7"/></bsdf></shape>
</scene>)";
}

} // namespace

std::string fog_box_scene(const std::string &integ, int w, int h) {
    return fog_box_with_phase(integ, w, h, R"(<phase type="isotropic"/>)");
}

std::string hg_box_scene(const std::string &integ, int w, int h) {
    return fog_box_with_phase(integ, w, h,
                              R"(<phase type="hg"><float name="g" value="0.9"/></phase>)");
}

std::string hg_fog_scene(const std::string &integ, int w, int h) {
    // Everything in forward-scattering fog (HG g = 0.9): the sensor's medium, the walls'
    // exterior, both sides of the light (a shape without a BSDF that declares media is a null
    // boundary: with fog on one side only, the gap between it and the ceiling would be vacuum
    // seen from the light but fog seen from the ceiling); rays leaving the open box travel on
    // through the unbounded fog.
    std::string walls = box_walls();
    for (size_t pos = 0; (pos = walls.find("</bsdf></shape>", pos)) != std::string::npos;) {
        walls.replace(pos, 15, R"(</bsdf><ref name="exterior" id="fog"/></shape>)");
        pos += 20;
    }
    std::string head = header(integ, w, h, R"(<ref id="fog"/>)");
    const std::string medium = R"(
  <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="0.5, 0.5, 0.5"/>
    <rgb name="sigmaA" value="0.05, 0.05, 0.05"/><phase type="hg"><float name="g" value="0.9"/></phase></medium>
)";
    head.insert(head.find("<scene version=\"0.6.0\">") + 23, medium);
    return head + walls + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="0.6" y="0.6"/><rotate x="1" angle="90"/><translate y="0.99"/></transform>
    <emitter type="area"><rgb name="radiance" value="5, 5, 5"/></emitter>
    <ref name="exterior" id="fog"/><ref name="interior" id="fog"/></shape>
</scene>)";
}

std::string volumetric_caustic_scene(const std::string &integ, int w, int h) {
    // A glass sphere (eta 1.5, fog outside) under a small area light focuses it into a
    // null-bounded fog cube over a diffuse floor: a volumetric caustic.
    // The view looks down at the fog under the sphere, which stays just outside the frame: a
    // pinhole cannot be reached by light tracing through glass it sees directly, and ptracer
    // must be able to sample every path of the image.
    return header(integ, w, h, "", "perspective", "0, -0.3, -2.2", "0, -1.25, 0") + R"(
  <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="0.4, 0.4, 0.4"/>
    <rgb name="sigmaA" value="0.05, 0.05, 0.05"/><phase type="isotropic"/></medium>
  <shape type="rectangle"><transform name="toWorld"><scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf></shape>
  <shape type="cube"><transform name="toWorld"><scale x="1.2" y="0.99" z="1.2"/></transform>
    <ref name="interior" id="fog"/></shape>
  <shape type="sphere"><point name="center" x="0" y="0.2" z="0"/><float name="radius" value="0.4"/>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>
    <ref name="exterior" id="fog"/></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.12" y="0.12"/><rotate x="1" angle="90"/><translate y="1.5"/></transform>
    <emitter type="area"><rgb name="radiance" value="150, 150, 150"/></emitter></shape>
</scene>)";
}

namespace {
/// A dielectric sphere (eta 1.5) filled with HG fog of anisotropy `g` in the box under a small
/// area light: the camera sees the fog through a refracting boundary (E S M).
std::string glass_fog_with_g(const std::string &integ, int w, int h, const char *g) {
    return header(integ, w, h, "") + box_walls() + area_light(0.3, 10) + R"(
  <medium type="homogeneous" id="milk"><rgb name="sigmaS" value="1.2, 1.0, 0.8"/>
    <rgb name="sigmaA" value="0.05, 0.1, 0.15"/><phase type="hg"><float name="g" value=")" +
           std::string(g) + R"("/></phase></medium>
  <shape type="sphere"><point name="center" x="0" y="-0.45" z="0.1"/><float name="radius" value="0.5"/>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>
    <ref name="interior" id="milk"/></shape>
</scene>)";
}
} // namespace

std::string heterogeneous_box(SceneFn base, const std::string &integ, int w, int h,
                              const char *method, const char *phase) {
    // The fog cube: scale (0.85, 0.7, 0.85), translated by y -0.25 (support/agreement.cpp).
    static const std::string grid = write_density_grid(
        "heterogeneous-box", 6, Vec3(-0.85, -0.95, -0.85), Vec3(0.85, 0.45, 0.85), 0.1f, 1.5f, 17);
    std::string xml = base(integ, w, h);
    const size_t a = xml.find("<medium type=\"homogeneous\" id=\"fog\">");
    const size_t b = xml.find("</medium>", a);
    EXPECT_NE(a, std::string::npos);
    EXPECT_NE(b, std::string::npos);
    const std::string medium = fmt::format(
        R"(<medium type="heterogeneous" id="fog"><string name="method" value="{}"/>
    <volume name="density" type="gridvolume"><string name="filename" value="{}"/></volume>
    <volume name="albedo" type="constvolume"><rgb name="value" value="0.9, 0.75, 0.6"/></volume>
    <float name="scale" value="1.5"/>{}</medium>)",
        method, grid, phase);
    return xml.substr(0, a) + medium + xml.substr(b + 9);
}

std::string glass_fog_scene(const std::string &integ, int w, int h) {
    return glass_fog_with_g(integ, w, h, "0.5");
}

std::string hg_glass_fog_scene(const std::string &integ, int w, int h) {
    return glass_fog_with_g(integ, w, h, "0.9");
}

std::string with_ortho_sensor(const std::string &xml, int w, int h, const std::string &origin,
                              const std::string &target, double extent) {
    const size_t a = xml.find("<sensor"), b = xml.find("</sensor>");
    if (a == std::string::npos || b == std::string::npos)
        throw std::runtime_error("with_ortho_sensor: no sensor");
    const std::string sensor = fmt::format(R"(<sensor type="orthographic">
    <transform name="toWorld"><scale x="{4}" y="{4}"/><lookat origin="{2}" target="{3}" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{0}"/><integer name="height" value="{1}"/>
      <rfilter type="box"/></film>
  )",
                                           w, h, origin, target, extent);
    return xml.substr(0, a) + sensor + xml.substr(b);
}

} // namespace speculum::test
