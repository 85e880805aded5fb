#pragma once
// Triangle meshes: world-space flat arrays (positions padded for Embree, optional per-vertex
// normals and uvs), area sampling by triangle, and exact differential geometry of the
// interpolated surface, including the derivative of the *normalised* interpolated normal.

#include "speculum/core/distribution.h"
#include "speculum/core/transform.h"
#include "speculum/geometry/mesh_data.h"
#include "speculum/geometry/shape.h"

namespace speculum {

struct MeshOptions {
    Transform to_world;
    /// Ignore vertex normals: the shading normal is the face normal (Mitsuba's faceNormals).
    bool face_normals = false;
    /// Invert the orientation of every normal (Mitsuba's flipNormals).
    bool flip_normals = false;
};

class TriangleMesh : public Shape {
public:
    /// Builds the mesh in world space. Without vertex normals (and without face_normals),
    /// smooth normals are computed with angle weights [Thürmer & Wüthrich 1998], as Mitsuba
    /// 0.6 does. Throws SceneError for non-finite positions or out-of-range indices.
    TriangleMesh(MeshData data, const MeshOptions &opts);

    Bounds3 bounds() const override { return m_bounds; }
    Float surface_area() const override { return m_area; }
    size_t primitive_count() const override { return m_data.triangle_count(); }
    const MeshBuffers *mesh_buffers() const override { return &m_buffers; }
    void compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                             SurfaceInteraction &si) const override;
    PositionSample sample_position(const Vec2 &u) const override;
    std::string to_string() const override;

    const MeshData &data() const { return m_data; }
    bool has_vertex_normals() const { return !m_data.normals.empty(); }
    Vec3 vertex(size_t i) const {
        return {m_pos[3 * i], m_pos[3 * i + 1], m_pos[3 * i + 2]};
    }
    /// Number of triangles whose area is zero (they are never sampled nor hit).
    size_t degenerate_count() const { return m_degenerate; }

private:
    MeshData m_data;          // world space; positions duplicated in m_pos for Embree
    std::vector<float> m_pos; // 3 floats per vertex + 1 padding
    MeshBuffers m_buffers;
    DiscreteDistribution m_area_distr;
    Bounds3 m_bounds;
    Float m_area = 0;
    size_t m_degenerate = 0;
    bool m_flip = false;
};

/// Mitsuba's `rectangle`: [-1, 1]^2 in the xy plane, normal +z, uv in [0, 1]^2.
MeshData make_rectangle_mesh();
/// Mitsuba's `cube`: [-1, 1]^3 with per-face normals and uvs.
MeshData make_cube_mesh();

} // namespace speculum
