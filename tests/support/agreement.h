#pragma once
// The cross-integrator agreement machinery (issue 4), shared by the integrator test suites
// (path/ptracer/bdpt agreement, pssmlt, mlt, erpt): small scene generators with awkward cases
// (point light, glass caustic, glossy interreflection, thin lens, shading normals, emitters at
// infinity), and a per-region comparison of two integrators. Each integrator renders K
// independent seeds; per 4x4 region the difference of the means is tested with Student's t
// (Welch's degrees of freedom, variances from the K seeds) at a Sidak-corrected family-wise level
// (as Mitsuba 3's test_renders.py), and the image means must agree within 4.5 standard errors.

#include "speculum/integrator/integrator.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/pathspace/vertex.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

namespace speculum::test {

// --- Scenes -----------------------------------------------------------------------------------
// Every generator takes the integrator XML block (e.g. integrator_block("bdpt", 5), or any
// `<integrator type="...">...</integrator>` text) and the film size in pixels; the sensor uses
// an independent sampler with sampleCount 4 and a box filter.

/// The scene header: `<scene>`, the integrator block and the sensor.
std::string header(const std::string &integrator, int w, int h, const std::string &sensor_extra,
                   const std::string &sensor_type = "perspective",
                   const std::string &origin = "0, 0, -3.4", const std::string &target = "0, 0, 0");
/// An open-fronted box [-1, 1]^3 with coloured diffuse walls.
std::string box_walls();
/// A square area light of half-size `size` under the box ceiling (radiance per channel).
std::string area_light(double size = 0.35, double radiance = 12);

std::string cornell_scene(const std::string &integ, int w = 32, int h = 32);
/// `xml` with its hdrfilm cropped to the window at (x, y) of w x h pixels (Mitsuba's
/// cropOffsetX/Y, cropWidth/Height).
std::string crop_film(std::string xml, int x, int y, int w, int h);
/// cornell_scene on a 2w x 2h film cropped to its central w x h window (Mitsuba's hdrfilm
/// cropOffsetX/Y, cropWidth/Height): the render is the window, w x h pixels.
std::string cropped_cornell_scene(const std::string &integ, int w = 16, int h = 16);
std::string point_light_scene(const std::string &integ, int w = 32, int h = 32);
/// A glass sphere (eta 1.5) over a diffuse plane, lit from above: caustics.
std::string glass_scene(const std::string &integ, int w = 32, int h = 32);
/// The box with its ceiling light, a second area light on the back wall and a glass sphere in
/// front of it: the back light is seen through the sphere (E S S L, specular chains).
std::string light_behind_glass_scene(const std::string &integ, int w = 32, int h = 32);
/// The sensor end's density-ratio scene: a mirror sphere reflecting a large ceiling light (its
/// image near the sphere's top, a band of pixels that camera rays cover well) and a small
/// light in front of it (a glint within one pixel), over a diffuse floor.
std::string two_glint_scene(const std::string &integ, int w = 16, int h = 16);
/// Rough gold and rough plastic spheres in the box, plus a small sphere light.
std::string glossy_scene(const std::string &integ, int w = 32, int h = 32);
std::string thinlens_scene(const std::string &integ, int w = 32, int h = 32);
/// A coarse UV sphere as an OBJ with vertex normals (written once to the temp directory).
std::string write_sphere_obj(int nu = 10, int nv = 6);
std::string mesh_scene(const std::string &integ, int w = 32, int h = 32);
/// A very coarse smooth-shaded sphere: shading normals up to ~45 degrees off the facets.
std::string coarse_mesh_scene(const std::string &integ, int w = 32, int h = 32);
std::string glass_mesh_scene(const std::string &integ, int w = 32, int h = 32);
/// Spheres on a plane seen from above, lit by `emitter` (an infinite one); `smooth` adds a
/// smooth plastic sphere.
std::string outdoor_scene(const std::string &integ, int w, int h, const std::string &emitter,
                          bool smooth = true);
std::string constant_scene(const std::string &integ, int w = 32, int h = 32);
/// A 16x8 latitude-longitude map with a bright patch (written once).
std::string write_envmap();
std::string envmap_scene(const std::string &integ, int w = 32, int h = 32);
std::string directional_scene(const std::string &integ, int w = 32, int h = 32);

using SceneFn = std::string (*)(const std::string &, int, int);

/// `<integrator type="TYPE"><integer name="maxDepth" value="MAX_DEPTH"/></integrator>`.
std::string integrator_block(const std::string &type, int max_depth);

// --- Statistics -------------------------------------------------------------------------------

/// Per-region means over K seeds: the mean of the K estimates and the variance of that mean
/// (regions of 4x4 pixels, value = channel average).
struct RegionStats {
    int rw = 0, rh = 0;
    std::vector<double> mean, var;
    double image_mean = 0, image_var = 0;
};

/// Gathers RegionStats from K per-seed region images: add() one seed's region values (rw * rh,
/// row-major), finish() the mean of the K estimates and the variance of that mean per region and
/// for the image mean.
class RegionAccumulator {
public:
    RegionAccumulator(int rw, int rh);
    void add(const std::vector<double> &region);
    RegionStats finish() const;

private:
    int m_rw, m_rh, m_k = 0;
    std::vector<double> m_sum, m_sum2;
    double m_isum = 0, m_isum2 = 0;
};

/// Renders `scene_fn(integrator_xml, w, h)` with K seeds (seed0 + 7919 k) at `spp` samples per
/// pixel (for the MCMC integrators: mutations per pixel) on `threads` threads (0 = all) and
/// gathers the region statistics; adds the integrators' invalid-sample counts to `*invalid`.
RegionStats render_stats_xml(SceneFn scene_fn, const std::string &integrator_xml, int spp, int K,
                             int w, int h, uint64_t seed0, uint64_t *invalid = nullptr,
                             int threads = 0);
/// One render of the scene `xml` with its integrator at `spp` samples per pixel (mutations per
/// pixel for the MCMC integrators), `seed`, on `threads` threads (0 = all), no progress output.
RenderResult render_once(const std::string &xml, uint64_t spp, uint64_t seed, int threads);
/// render_stats_xml with integrator_block(type, max_depth).
RegionStats render_stats(SceneFn scene_fn, const std::string &type, int max_depth, int spp, int K,
                         int w, int h, uint64_t seed0, uint64_t *invalid = nullptr);

/// Relative difference |a - b| / max(|a|, |b|).
double relative_difference(double a, double b);
/// The tolerance for comparing a path's cached (walk / connect()) densities with a recomputation
/// from its geometry (path_densities): the walks trace directions from offset origins (eps), so
/// relative 1e-3 (grazing cosines) plus the angular error eps / shortest edge, amplified by 100.
double density_tolerance(const PathVertex *full, int n);

/// The consistency of one connect() result for strategy (s, t) (n = s + t vertices `full`, MIS
/// records `x` as connect() assembled them): the densities equal a recomputation from the
/// geometry (path_densities; x_{n-1}'s light-side density belongs to no strategy) within
/// density_tolerance; when f(x) is not black (then `contributed` is set), the unweighted estimate
/// `value` is f(x) / p_s(x) with the roulette factors; the MIS weights of all strategies sum to
/// 1 (1e-6). Reports the first violation.
::testing::AssertionResult connection_consistent(const Scene &scene, const PathVertex *full,
                                                 const MisVertex *x, int s, int t,
                                                 const StrategyOptions &opts, const Spectrum &value,
                                                 bool &contributed);

/// Two-sided normal quantile: z with P(|Z| > z) = p.
double normal_quantile_two_sided(double p);
/// Two-sided tail P(|T| > z) of Student's t with nu degrees of freedom.
double t_tail_two_sided(double z, double nu);

/// Per-region t-test with Sidak correction at family-wise level alpha, and the image means
/// within 4.5 standard errors; records GoogleTest failures and prints a summary line.
void expect_agree(const RegionStats &a, const RegionStats &b, int K, const char *what,
                  double alpha = 0.01);

// --- Scenes with participating media (issue 7) ------------------------------------------------

/// The box with a null-bounded cube of coloured isotropic fog below the light and a diffuse
/// sphere half inside it (camera and light in vacuum).
std::string fog_box_scene(const std::string &integ, int w = 32, int h = 32);
/// fog_box_scene with a forward-scattering Henyey-Greenstein phase function (g = 0.9).
std::string hg_box_scene(const std::string &integ, int w = 32, int h = 32);
/// The box in unbounded forward-scattering fog (HG g = 0.9): sensor medium, the light's and the
/// walls' exterior.
std::string hg_fog_scene(const std::string &integ, int w = 32, int h = 32);
/// A glass sphere focusing a small area light into a null-bounded fog cube over a floor.
std::string volumetric_caustic_scene(const std::string &integ, int w = 32, int h = 32);
/// A dielectric sphere filled with HG fog (g = 0.5) in the box with a small area light: medium
/// vertices behind a refracting (not index-matched) boundary.
std::string glass_fog_scene(const std::string &integ, int w = 32, int h = 32);
/// `base` (fog_box_scene or hg_box_scene) with its homogeneous fog replaced by a heterogeneous
/// medium over the fog cube's bounds: a random 6^3 density grid in [0.1, 1.5], scale 1.5,
/// coloured albedo, tracking `method` ("woodcock", "simpson"), phase function XML `phase`.
std::string heterogeneous_box(SceneFn base, const std::string &integ, int w, int h,
                              const char *method, const char *phase);
/// glass_fog_scene with strongly forward-scattering fog (HG g = 0.9).
std::string hg_glass_fog_scene(const std::string &integ, int w = 32, int h = 32);

// --- Orthographic sensor ----------------------------------------------------------------------

/// `xml` (a scene with one `<sensor>` block) with that block replaced by an orthographic sensor
/// at `origin` looking at `target` (up +Y), toWorld's scale `extent` (the film spans
/// [-extent, extent] x [-extent / aspect, extent / aspect] world units), an independent sampler
/// (sampleCount 4) and a w x h hdrfilm with a box filter.
std::string with_ortho_sensor(const std::string &xml, int w, int h, const std::string &origin,
                              const std::string &target, double extent);

} // namespace speculum::test
