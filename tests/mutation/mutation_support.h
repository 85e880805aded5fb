#pragma once
// Helpers of the mutation tests: scenes, a pool of BDPT paths (the chain states the MLT
// integrator starts from), and an independent recomputation of vertex densities.

#include "speculum/mutation/mutation.h"
#include "speculum/pathspace/path.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"

#include <map>
#include <memory>
#include <string>
#include <vector>

namespace speculum::test {

/// A diffuse box with an area light, no occluders (every pair of points on the walls sees each
/// other): the bidirectional mutation's proposals almost always succeed.
std::string empty_box_scene(int w = 16, int h = 16);
/// The agreement suite's Cornell box (diffuse sphere).
std::string diffuse_box_scene(int w = 16, int h = 16);
/// A glass sphere (eta 1.5) above a diffuse plane, lit by a point light, seen by a pinhole:
/// caustics L S S D E and refracted views E S S D L.
std::string glass_point_scene(int w = 16, int h = 16);
/// A glass sphere inside the diffuse box with an area light: E D S S D L chains (multi-chain).
std::string glass_box_scene(int w = 16, int h = 16);

std::unique_ptr<Scene> load(const std::string &xml);

struct PooledPath {
    Path path;
    /// MIS-weighted BDPT contribution luminance of the sample that produced it (for seeding
    /// chains in proportion to contribution).
    double weight = 0;
    /// The BDPT strategy (light vertices) that produced it and its unweighted contribution.
    int s = 0;
    Spectrum value;
};

/// Runs `samples` BDPT samples (strategies of Path::strategy_options(), at most max_depth + 1
/// vertices; -1 unbounded) and returns every valid connected full path. In media a path may be
/// deeper than max_depth (Path::depth() counts the connection edge's index-matched crossings):
/// chains of a given maxDepth filter the pool by Path::depth().
std::vector<PooledPath> path_pool(const Scene &scene, int samples, int max_depth, uint64_t seed);

/// Density of vertex i of y sampled from the light side (light_origin_pdf / vertex_pdf of its
/// predecessors), recomputed directly from the geometry.
double light_density(const Scene &scene, const Path &y, int i);
/// Density of vertex i sampled from the camera side.
double camera_density(const Scene &scene, const Path &y, int i);

/// f_k(y) = C_k(y) p_k(y) (luminance) in a scene with media, p_k recomputed from vertex_pdf
/// (light_density / camera_density) and the edges' medium densities from edge_transport: a
/// light-side vertex x_i (i < k) takes edge i-1's walk density towards it, a camera-side vertex
/// x_i (i >= k) edge i's walk density from x_{i+1}.
double contribution_media(const Scene &scene, const Path &y, int k);

/// Luminance of path_contribution (area measure; paths without delta vertices).
double area_contribution(const Scene &scene, const Path &y);

/// The class of a path: its L/D/S/E pattern (S for delta vertices).
std::string path_class(const Path &p);
/// The class of a path in a scene with media: path_class with M for medium vertices, and for a
/// medium vertex next to an endpoint the length of that edge in 0.5-unit bins ("LME@6": the
/// camera sees the medium vertex 3.0 .. 3.5 away; the camera side's edge when x_{n-2} is a
/// medium vertex, else the light side's when x_1 is), so that a bias along camera / light rays
/// (distances in the medium), invisible in film regions and vertex patterns, shows.
std::string media_path_class(const Path &p);
using PathClassifier = std::string (*)(const Path &);

/// Luminance over 4x4-pixel film regions and over path classes, normalised to sum 1 (the
/// stationarity tests compare chains with BDPT through it).
struct ClassHistogram {
    int rw, rh;
    std::vector<double> v;
    std::map<std::string, double> classes;
    ClassHistogram(int w, int h) : rw(w / 4), rh(h / 4), v(size_t(rw * rh), 0) {}
    void splat(const Vec2 &p, double weight);
    void splat(const Vec2 &p, const std::string &cls, double weight) {
        splat(p, weight);
        classes[cls] += weight;
    }
    void splat(const Path &p, double weight) { splat(p.film_pos(), path_class(p), weight); }
    void normalise();
};

/// BDPT's luminance histogram with the path-space strategies (Path::strategy_options(), no
/// next-event estimation), `samples` samples of depth (Connection::depth, index-matched
/// crossings counted as in Path::depth()) at most max_depth (-1: unbounded, Russian roulette
/// from 5 vertices). Records whose full
/// path Path::assign() rejects count in the film regions but in no class, unless
/// `skip_unassignable`, which drops them entirely (as chains over Path states cannot reach them).
/// Paths of depth below min_vertices - 1 are left out (4: the chains of an integrator with a
/// separate direct pass, MutatorSettings::exclude_direct: depth <= 2; without media, paths of
/// fewer than `min_vertices` vertices).
/// `classify`: the class of a path (path_class, media_path_class).
ClassHistogram bdpt_class_histogram(const Scene &scene, int samples, int max_depth, uint64_t seed,
                                    bool skip_unassignable, int min_vertices = 2,
                                    PathClassifier classify = path_class);

/// Relative difference |a - b| / max(|a|, |b|).
double rel_diff(double a, double b);

} // namespace speculum::test
