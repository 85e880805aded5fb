#pragma once
// Raw triangle-mesh arrays as a mesh reader produces them, in object space. The shape layer
// (geometry/mesh.h) applies toWorld, computes missing normals and hands the arrays to Embree.

#include "speculum/core/vector.h"

#include <cstdint>
#include <string>
#include <vector>

namespace speculum {

struct MeshData {
    std::string name;
    std::vector<Vec3f> positions;
    /// Per-vertex shading normals; empty if the file has none.
    std::vector<Vec3f> normals;
    /// Per-vertex texture coordinates; empty if the file has none.
    std::vector<Vec2f> uvs;
    /// Three vertex indices per triangle, counter-clockwise seen from the front.
    std::vector<uint32_t> indices;

    size_t vertex_count() const { return positions.size(); }
    size_t triangle_count() const { return indices.size() / 3; }
};

} // namespace speculum
