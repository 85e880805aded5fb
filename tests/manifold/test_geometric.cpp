// The generalized geometric term (MANIFOLD.md Sec. 5 item 5) against the measured area ratio of a
// bundle of traced rays: perturb the start direction at x_1 over a small square (a, b) of
// directions w(a, b) = unit(w0 + a s + b t), whose solid angle is da db at (0, 0), trace each
// through the specular chain and measure the image area on the endpoint plane by central
// differences: G_fd = |cos theta_1| / |dx_n/da x dx_n/db|. For a pinned direction the start
// point slides over a square of its plane instead: G_fd = 1 / |dx_n/da x dx_n/db|.

#include "manifold_util.h"
#include "speculum/manifold/geometric.h"

using namespace speculum;
using namespace speculum::manifold;
using namespace speculum::manifold::test;

namespace {

struct GCase {
    const char *label;
    std::string xml;
    Vec3 x1, n1, aim;
    std::string types;
    Vec3 plane_p, plane_n;
    bool pinned_dir = false;
};

std::string sphere_xml(const std::string &bsdf, Float r = 1) {
    return R"(<shape type="sphere"><float name="radius" value=")" + std::to_string(r) + "\"/>" +
           bsdf + "</shape>";
}

std::string mesh_xml(const std::string &bsdf) {
    return R"(<shape type="obj"><string name="filename" value=")" + write_smooth_sphere_obj(6, 10) +
           "\"/>" + bsdf + "</shape>";
}

std::string slab_xml() {
    // Two glass interfaces: z = 0 facing +z and z = -0.5 facing -z
    return R"(<shape type="rectangle"><transform name="toWorld"><scale x="5" y="5"/></transform>)" +
           glass() +
           R"(</shape><shape type="rectangle"><transform name="toWorld"><scale x="5" y="5"/><rotate x="1" angle="180"/><translate z="-0.5"/></transform>)" +
           glass() + "</shape>";
}

std::vector<GCase> cases() {
    const Vec3 up(0, 0, 1);
    return {
        {"glass sphere (TT)", sphere_xml(glass()), Vec3(0.2, 0.1, 3), Vec3(0, 0, -1),
         Vec3(0.1, 0.25, 0), "TT", Vec3(0, 0, -1.3), up},
        {"glass sphere, tilted receiver", sphere_xml(glass()), Vec3(0.2, 0.1, 3),
         normalize(Vec3(0.2, 0, -1)), Vec3(-0.3, 0.1, 0), "TT", Vec3(0, 0, -1.6),
         normalize(Vec3(0.3, -0.2, 1))},
        {"curved mirror (R)", sphere_xml(mirror()), Vec3(0.3, 0.2, 3), Vec3(0, 0, -1),
         Vec3(0.1, 0.05, 1), "R", Vec3(0, 0, 2), up},
        {"convex mirror, grazing", sphere_xml(mirror(), 0.7), Vec3(-1.5, 0.1, 1.0), Vec3(1, 0, 0),
         Vec3(0.4, 0, 0.4), "R", Vec3(0, 0, 2), up},
        {"two-interface slab (TT)", slab_xml(), Vec3(0, 0, 1), Vec3(0, 0, -1), Vec3(0.3, 0.1, 0),
         "TT", Vec3(0, 0, -1.5), up},
        {"glass sphere, pinned direction", sphere_xml(glass()), Vec3(0.1, 0.2, 3), Vec3(0, 0, -1),
         Vec3(), "TT", Vec3(0, 0, -1.3), up, true},
        {"slab, pinned direction", slab_xml(), Vec3(0, 0, 1), normalize(Vec3(0.3, 0.1, -1)), Vec3(),
         "TT", Vec3(0, 0, -1.5), up, true},
        // Coarse smooth-shaded meshes: shading normals several degrees off the facets, so the
        // cosine at x_1 must be the geometric one (dA(x_1) is true facet area); with the
        // shading normal these cases are off by cos_shading / cos_geometric (percent level).
        {"smooth mesh mirror (R)", mesh_xml(mirror()), Vec3(0.35, 0.15, 3), Vec3(0, 0, -1),
         Vec3(0.33, 0.12, 0.8), "R", Vec3(0, 0, 2.5), up},
        {"smooth mesh glass (TT)", mesh_xml(glass()), Vec3(0.25, 0.1, 3), Vec3(0, 0, -1),
         Vec3(0.2, 0.17, 0), "TT", Vec3(0, 0, -1.5), up},
    };
}

} // namespace

// Proves: G(x_1 <-> x_n) = G(x_1 <-> x_2) |det Tp_2| across reflection and refraction chains on
// curved and planar surfaces, with tilted start and receiver normals, and the pinned-direction
// area ratio, agrees with the traced ray-bundle area ratio to 1e-6.
TEST(ManifoldGeometric, GeneralizedGMatchesTracedBundleArea) {
    const Float delta = 1e-6;
    for (const GCase &gc : cases()) {
        auto scene = make_scene(gc.xml);
        const Vec3 w0 = gc.pinned_dir ? gc.n1 : normalize(gc.aim - gc.x1);
        Vec3 s, t;
        coordinate_system(w0, s, t);
        // Traced endpoint for a start perturbation (a, b)
        auto endpoint = [&](Float a, Float b, std::vector<SurfaceInteraction> &hits) {
            Vec3 end;
            const Vec3 o = gc.pinned_dir ? gc.x1 + s * a + t * b : gc.x1;
            const Vec3 d = gc.pinned_dir ? w0 : normalize(w0 + s * a + t * b);
            EXPECT_TRUE(trace_specular(*scene, o, d, gc.types, gc.plane_p, gc.plane_n, hits, end))
                << gc.label;
            return end;
        };
        std::vector<SurfaceInteraction> hits, tmp;
        const Vec3 end = endpoint(0, 0, hits);
        const Vec3 Ja = (endpoint(delta, 0, tmp) - endpoint(-delta, 0, tmp)) / (2 * delta);
        const Vec3 Jb = (endpoint(0, delta, tmp) - endpoint(0, -delta, tmp)) / (2 * delta);
        const Float area = norm(cross(Ja, Jb));
        const Float g_fd = (gc.pinned_dir ? 1 : abs_dot(w0, gc.n1)) / area;

        ManifoldChain chain;
        ASSERT_TRUE(
            make_chain(gc.pinned_dir ? pinned_direction(gc.x1, w0) : pinned_position(gc.x1, gc.n1),
                       hits, end, gc.plane_n, chain));
        const Float g = generalized_G(chain, gc.plane_n);
        std::printf("[G] %-32s G = %.9e, traced bundle %.9e, rel diff %.2e\n", gc.label, g, g_fd,
                    g / g_fd - 1);
        EXPECT_NEAR(g / g_fd, 1, 1e-6) << gc.label;
    }
}

// Proves: without a specular vertex the generalized G is the ordinary G = |cos||cos|/d^2, and a
// non-manifold configuration gives 0 rather than NaN.
TEST(ManifoldGeometric, OrdinaryGAndDegenerateChains) {
    const Vec3 a(0, 0, 1), b(0.3, 0.4, -1), na(0, 0, -1), nb = normalize(Vec3(0.1, 0, 1));
    ManifoldChain chain = {pinned_position(a, na), movable(b, nb)};
    const Vec3 w = normalize(b - a);
    const Float expected = abs_dot(w, na) * abs_dot(w, nb) / squared_norm(b - a);
    EXPECT_NEAR(generalized_G(chain, nb) / expected, 1, 1e-12);
    // A point light: no cosine at x_1
    chain[0] = pinned_position(a);
    EXPECT_NEAR(generalized_G(chain, nb) / (abs_dot(w, nb) / squared_norm(b - a)), 1, 1e-12);
    // Coincident vertices: non-manifold
    auto scene = make_scene(sphere_xml(glass()));
    std::vector<SurfaceInteraction> hits;
    Vec3 end;
    ASSERT_TRUE(trace_specular(*scene, Vec3(0.2, 0.1, 3), Vec3(-0.1, 0.15, -3), "TT",
                               Vec3(0, 0, -1.3), Vec3(0, 0, 1), hits, end));
    ASSERT_TRUE(make_chain(pinned_position(Vec3(0.2, 0.1, 3)), hits, end, Vec3(0, 0, 1), chain));
    chain[2].p = chain[1].p;
    const Float g = generalized_G(chain, Vec3(0, 0, 1));
    EXPECT_EQ(g, 0);
}
