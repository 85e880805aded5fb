#pragma once
// Shared helpers of the manifold tests: small scenes from XML strings, hits, chains.

#include "speculum/bsdf/bsdf.h"
#include "speculum/core/rng.h"
#include "speculum/manifold/constraint.h"
#include "speculum/manifold/walk.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

namespace speculum::manifold::test {

/// A scene with a pinhole sensor and the given shapes (XML fragments).
inline std::unique_ptr<Scene> make_scene(const std::string &shapes, const char *name = "m.xml") {
    return load_scene_string(R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="45"/></sensor>
  )" + shapes + "</scene>",
                             name);
}

inline std::string glass(Float int_ior = 1.5, Float ext_ior = 1.0) {
    return "<bsdf type=\"dielectric\"><float name=\"intIOR\" value=\"" + std::to_string(int_ior) +
           "\"/><float name=\"extIOR\" value=\"" + std::to_string(ext_ior) + "\"/></bsdf>";
}
inline std::string mirror() {
    return R"(<bsdf type="conductor"><string name="material" value="none"/></bsdf>)";
}

/// Writes a UV sphere of radius r at the origin with per-vertex normals = position / r
/// (smooth shading over flat triangles) and UVs, as OBJ; returns the path.
inline std::string write_smooth_sphere_obj(int n_theta = 10, int n_phi = 20) {
    const auto path = std::filesystem::temp_directory_path() /
                      ("speculum_manifold_sphere_" + std::to_string(n_theta) + ".obj");
    std::ofstream f(path);
    for (int i = 0; i <= n_theta; ++i)
        for (int j = 0; j <= n_phi; ++j) {
            const double th = M_PI * i / n_theta, ph = 2 * M_PI * j / n_phi;
            const double x = std::sin(th) * std::cos(ph), y = std::sin(th) * std::sin(ph),
                         z = std::cos(th);
            f << "v " << x << " " << y << " " << z << "\n";
            f << "vn " << x << " " << y << " " << z << "\n";
            f << "vt " << double(j) / n_phi << " " << 1 - double(i) / n_theta << "\n";
        }
    auto id = [&](int i, int j) { return i * (n_phi + 1) + j + 1; };
    for (int i = 0; i < n_theta; ++i)
        for (int j = 0; j < n_phi; ++j) {
            const int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
            if (i > 0)
                f << "f " << a << "/" << a << "/" << a << " " << b << "/" << b << "/" << b << " "
                  << d << "/" << d << "/" << d << "\n";
            if (i + 1 < n_theta)
                f << "f " << b << "/" << b << "/" << b << " " << c << "/" << c << "/" << c << " "
                  << d << "/" << d << "/" << d << "\n";
        }
    return path.string();
}

/// Displaces vertex j of the chain by (du, dv) in its local frame, linear model: surface normals
/// move linearly (the model in which the analytic constraint blocks are exact); medium frames are
/// recomputed from the positions by `constraint_raw`, so nothing else changes for them.
inline ManifoldChain displaced_linear(ManifoldChain chain, size_t j, Float du, Float dv) {
    ManifoldVertex &v = chain[j];
    v.p += v.dpdu * du + v.dpdv * dv;
    if (v.is_surface()) v.n = normalize(v.n + v.dndu * du + v.dndv * dv);
    return chain;
}

/// Numerical 2x2 block dc_i / d(u,v)_j by central differences of step eps, displacing vertex j
/// with `displace(chain, j, du, dv)`.
template <typename Displace>
Mat2 fd_block(const ManifoldChain &chain, size_t i, size_t j, Float eps, Displace displace) {
    Mat2 m;
    for (int col = 0; col < 2; ++col) {
        const Float du = col == 0 ? eps : 0, dv = col == 1 ? eps : 0;
        const Vec2 cp = constraint_raw(displace(chain, j, du, dv), i);
        const Vec2 cm = constraint_raw(displace(chain, j, -du, -dv), i);
        m(0, col) = (cp.x - cm.x) / (2 * eps);
        m(1, col) = (cp.y - cm.y) / (2 * eps);
    }
    return m;
}

/// Nearest hit of a ray (asserts it exists).
inline SurfaceInteraction hit(const Scene &scene, const Vec3 &o, const Vec3 &d) {
    SurfaceInteraction si;
    const bool ok = scene.intersect(Ray(o, normalize(d)), si);
    EXPECT_TRUE(ok) << "ray missed";
    return si;
}

/// Surface vertex of a hit.
inline ManifoldVertex vertex_of(const SurfaceInteraction &si) {
    ManifoldVertex v;
    EXPECT_TRUE(surface_vertex(si, v));
    return v;
}

/// A free point with a random orthonormal frame (as a neighbour in constraint tests).
inline ManifoldVertex free_point(const Vec3 &p, PCG32 &rng) {
    ManifoldVertex v;
    v.type = VertexType::PinnedPosition;
    v.p = p;
    const Float z = 2 * rng.next_double() - 1, phi = 2 * M_PI * rng.next_double();
    const Float r = std::sqrt(std::max(0.0, 1 - z * z));
    v.n = Vec3(r * std::cos(phi), r * std::sin(phi), z);
    coordinate_system(v.n, v.dpdu, v.dpdv);
    return v;
}

inline Vec3 random_dir(PCG32 &rng) {
    const Float z = 2 * rng.next_double() - 1, phi = 2 * M_PI * rng.next_double();
    const Float r = std::sqrt(std::max(0.0, 1 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
}

/// Traces a specular chain from `o` in direction `d`: at each hit, 'R' reflects and 'T' refracts
/// about the shading normal (eta from the BSDF); the last ray is intersected with the plane
/// (plane_p, plane_n). Returns the hits and the endpoint; false on a miss, total internal
/// reflection or a ray parallel to / away from the plane.
inline bool trace_specular(const Scene &scene, const Vec3 &o, const Vec3 &d,
                           const std::string &types, const Vec3 &plane_p, const Vec3 &plane_n,
                           std::vector<SurfaceInteraction> &hits, Vec3 &end) {
    hits.clear();
    Ray ray(o, normalize(d));
    for (char c : types) {
        SurfaceInteraction si;
        if (!intersect_precise(scene, ray, si)) return false;
        const Vec3 wi = -ray.d, n = si.sh_frame.n;
        Vec3 wo;
        if (c == 'R') {
            wo = reflect(wi, n);
        } else {
            const Float eta = si.bsdf()->eta();
            if (!refract(wi, n, dot(wi, si.n_g) >= 0 ? eta : 1 / eta, wo)) return false;
        }
        hits.push_back(si);
        wo = normalize(wo);
        ray = Ray(si.p, wo, 2 * si.offset_eps / std::max(std::abs(dot(wo, si.n_g)), 1e-2));
    }
    const Float dp = dot(ray.d, plane_n);
    if (std::abs(dp) < 1e-12) return false;
    const Float t = dot(plane_p - ray.o, plane_n) / dp;
    if (!(t > 0)) return false;
    end = ray.o + ray.d * t;
    return true;
}

/// A classified chain with stored offsets from a pinned vertex, traced hits and an endpoint.
inline bool make_chain(const ManifoldVertex &first, const std::vector<SurfaceInteraction> &hits,
                       const Vec3 &end, const Vec3 &end_n, ManifoldChain &chain) {
    chain = {first};
    for (const SurfaceInteraction &si : hits) {
        ManifoldVertex v;
        if (!surface_vertex(si, v)) return false;
        chain.push_back(v);
    }
    chain.push_back(movable(end, end_n));
    if (!classify(chain)) return false;
    store_offsets(chain);
    return true;
}

} // namespace speculum::manifold::test
