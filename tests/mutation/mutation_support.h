#pragma once
// Helpers of the mutation tests: scenes, a pool of BDPT paths (the chain states the MLT
// integrator starts from), and an independent recomputation of vertex densities.

#include "speculum/mutation/mutation.h"
#include "speculum/pathspace/path.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"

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

/// Runs `samples` BDPT samples (strategies of Path::strategy_options(), at most max_depth
/// edges, -1 unbounded) and returns every valid connected full path.
std::vector<PooledPath> path_pool(const Scene &scene, int samples, int max_depth, uint64_t seed);

/// Density of vertex i of y sampled from the light side (light_origin_pdf / vertex_pdf of its
/// predecessors), recomputed directly from the geometry.
double light_density(const Scene &scene, const Path &y, int i);
/// Density of vertex i sampled from the camera side.
double camera_density(const Scene &scene, const Path &y, int i);

/// Luminance of path_contribution (area measure; paths without delta vertices).
double area_contribution(const Scene &scene, const Path &y);

/// Relative difference |a - b| / max(|a|, |b|).
double rel_diff(double a, double b);

} // namespace speculum::test
