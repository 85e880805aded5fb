#include "speculum/geometry/mesh.h"
#include "speculum/core/error.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

namespace speculum {

bool Shape::sample_direct(const Vec3 &ref, const Vec2 &u, PositionSample &ps, Float &pdf_w) const {
    ps = sample_position(u);
    const Vec3 d = ps.p - ref;
    const Float dist2 = squared_norm(d);
    if (!(dist2 > 0)) return false;
    const Float cos_e = std::abs(dot(ps.n, d)) / std::sqrt(dist2);
    if (!(cos_e > 0)) return false;
    pdf_w = ps.pdf_a * dist2 / cos_e;
    return std::isfinite(pdf_w);
}

Float Shape::pdf_direct(const Vec3 &ref, const Vec3 &p, const Vec3 &n) const {
    const Vec3 d = p - ref;
    const Float dist2 = squared_norm(d);
    const Float cos_e = std::abs(dot(n, d)) / std::sqrt(dist2);
    if (!(cos_e > 0)) return 0;
    return pdf_position(p) * dist2 / cos_e;
}

namespace {
Vec3 to_vec3(const Vec3f &v) { return {v.x, v.y, v.z}; }
Vec3f to_vec3f(const Vec3 &v) { return {float(v.x), float(v.y), float(v.z)}; }
} // namespace

TriangleMesh::TriangleMesh(MeshData data, const MeshOptions &opts)
    : m_data(std::move(data)), m_flip(opts.flip_normals) {
    const size_t nv = m_data.positions.size(), nt = m_data.triangle_count();
    const SourceLocation loc{m_data.name};
    if (m_data.indices.size() % 3 != 0)
        throw_scene_error(loc, "mesh index count {} is not a multiple of 3", m_data.indices.size());
    if (!m_data.normals.empty() && m_data.normals.size() != nv)
        throw_scene_error(loc, "mesh has {} normals for {} vertices", m_data.normals.size(), nv);
    if (!m_data.uvs.empty() && m_data.uvs.size() != nv)
        throw_scene_error(loc, "mesh has {} uvs for {} vertices", m_data.uvs.size(), nv);
    for (size_t i = 0; i < m_data.indices.size(); ++i)
        if (m_data.indices[i] >= nv)
            throw_scene_error(loc, "triangle {} refers to vertex {}, but the mesh has {} vertices",
                              i / 3, m_data.indices[i], nv);

    // --- Transform to world space ---------------------------------------------------------
    const Transform &T = opts.to_world;
    for (size_t i = 0; i < nv; ++i) {
        const Vec3 p = T.point(to_vec3(m_data.positions[i]));
        if (!is_finite(p))
            throw_scene_error(loc, "vertex {} has a non-finite position ({}, {}, {})", i,
                              m_data.positions[i].x, m_data.positions[i].y, m_data.positions[i].z);
        m_data.positions[i] = to_vec3f(p);
        m_bounds.expand(p);
    }
    if (opts.face_normals) m_data.normals.clear();
    for (auto &n : m_data.normals) {
        Vec3 nw = T.normal(to_vec3(n));
        const Float len = norm(nw);
        nw = len > 0 && std::isfinite(len) ? nw / len : Vec3(0, 0, 0);
        n = to_vec3f(nw);
    }

    // --- Smooth normals if the file has none [Thürmer & Wüthrich 1998] --------------------
    if (m_data.normals.empty() && !opts.face_normals) {
        std::vector<Vec3> acc(nv);
        for (size_t f = 0; f < nt; ++f) {
            const uint32_t *idx = &m_data.indices[3 * f];
            const Vec3 p[3] = {to_vec3(m_data.positions[idx[0]]), to_vec3(m_data.positions[idx[1]]),
                               to_vec3(m_data.positions[idx[2]])};
            Vec3 n = cross(p[1] - p[0], p[2] - p[0]);
            const Float len = norm(n);
            if (!(len > 0)) continue;
            n = n / len;
            for (int k = 0; k < 3; ++k) {
                const Vec3 e1 = p[(k + 1) % 3] - p[k], e2 = p[(k + 2) % 3] - p[k];
                const Float l1 = norm(e1), l2 = norm(e2);
                if (!(l1 > 0 && l2 > 0)) continue;
                const Float angle = std::acos(std::clamp(dot(e1, e2) / (l1 * l2), -1.0, 1.0));
                acc[idx[k]] += n * angle;
            }
        }
        m_data.normals.resize(nv);
        for (size_t i = 0; i < nv; ++i) {
            const Float len = norm(acc[i]);
            m_data.normals[i] = len > 0 ? to_vec3f(acc[i] / len) : Vec3f(0, 0, 0);
        }
    }

    // --- Embree arrays and area distribution ----------------------------------------------
    m_pos.resize(3 * nv + 1, 0.f);
    for (size_t i = 0; i < nv; ++i) {
        m_pos[3 * i] = m_data.positions[i].x;
        m_pos[3 * i + 1] = m_data.positions[i].y;
        m_pos[3 * i + 2] = m_data.positions[i].z;
    }
    std::vector<Float> areas(nt);
    for (size_t f = 0; f < nt; ++f) {
        const uint32_t *idx = &m_data.indices[3 * f];
        const Vec3 p0 = vertex(idx[0]), p1 = vertex(idx[1]), p2 = vertex(idx[2]);
        areas[f] = 0.5 * norm(cross(p1 - p0, p2 - p0));
        if (!(areas[f] > 0)) {
            areas[f] = 0;
            ++m_degenerate;
        }
        m_area += areas[f];
    }
    m_area_distr = DiscreteDistribution(areas);
    m_buffers = {m_pos.data(), nv, m_data.indices.data(), nt};
}

void TriangleMesh::compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                                       SurfaceInteraction &si) const {
    const uint32_t *idx = &m_data.indices[3 * size_t(hit.prim_index)];
    const Float b1 = hit.uv.x, b2 = hit.uv.y, b0 = 1 - b1 - b2;
    const Vec3 p0 = vertex(idx[0]), p1 = vertex(idx[1]), p2 = vertex(idx[2]);

    // --- Position and geometric normal ----------------------------------------------------
    si.p = p0 * b0 + p1 * b1 + p2 * b2;
    si.t = hit.t;
    const Vec3 e1 = p1 - p0, e2 = p2 - p0;
    Vec3 ng = normalize(cross(e1, e2));
    if (m_flip) ng = -ng;
    si.n_g = ng;

    // --- Parameterisation: uv and dp/du, dp/dv ---------------------------------------------
    // (b1, b2) -> uv is affine; invert its Jacobian to get d(b1, b2)/d(u, v).
    Vec2 uv0(0, 0), uv1(1, 0), uv2(0, 1);
    if (!m_data.uvs.empty()) {
        uv0 = Vec2(m_data.uvs[idx[0]]);
        uv1 = Vec2(m_data.uvs[idx[1]]);
        uv2 = Vec2(m_data.uvs[idx[2]]);
    }
    si.uv = uv0 * b0 + uv1 * b1 + uv2 * b2;
    const Vec2 duv1 = uv1 - uv0, duv2 = uv2 - uv0;
    const Float det = duv1.x * duv2.y - duv1.y * duv2.x;
    // db/du = (db1/du, db2/du), db/dv likewise.
    Vec2 db_du(1, 0), db_dv(0, 1);
    if (std::abs(det) > 1e-20) {
        const Float inv = 1 / det;
        db_du = Vec2(duv2.y * inv, -duv1.y * inv);
        db_dv = Vec2(-duv2.x * inv, duv1.x * inv);
    }
    si.dpdu = e1 * db_du.x + e2 * db_du.y;
    si.dpdv = e1 * db_dv.x + e2 * db_dv.y;
    if (!is_finite(si.dpdu) || squared_norm(cross(si.dpdu, si.dpdv)) == 0) {
        db_du = Vec2(1, 0);
        db_dv = Vec2(0, 1);
        si.dpdu = e1;
        si.dpdv = e2;
    }

    // --- Shading normal and its derivatives -----------------------------------------------
    // n = N / |N| with N = b0 n0 + b1 n1 + b2 n2, so dn = (I - n n^T) dN / |N|.
    Vec3 ns = ng;
    si.dndu = si.dndv = Vec3(0, 0, 0);
    if (!m_data.normals.empty()) {
        const Float sgn = m_flip ? -1 : 1;
        const Vec3 n0 = Vec3(m_data.normals[idx[0]]) * sgn, n1 = Vec3(m_data.normals[idx[1]]) * sgn,
                   n2 = Vec3(m_data.normals[idx[2]]) * sgn;
        const Vec3 N = n0 * b0 + n1 * b1 + n2 * b2;
        const Float len = norm(N);
        if (len > 1e-12) {
            ns = N / len;
            const Vec3 dN_db1 = n1 - n0, dN_db2 = n2 - n0;
            const Vec3 dNdu = dN_db1 * db_du.x + dN_db2 * db_du.y;
            const Vec3 dNdv = dN_db1 * db_dv.x + dN_db2 * db_dv.y;
            si.dndu = (dNdu - ns * dot(ns, dNdu)) / len;
            si.dndv = (dNdv - ns * dot(ns, dNdv)) / len;
        }
    }
    si.sh_frame = Frame::from_normal_and_tangent(ns, si.dpdu);
    si.wi = -ray.d;
    si.shape = this;
    si.prim_index = hit.prim_index;
    Float scale = max_component(vabs(si.p));
    for (const Vec3 &q : {p0, p1, p2}) scale = std::max(scale, max_component(vabs(q)));
    si.offset_eps = float_offset_eps(scale);
}

PositionSample TriangleMesh::sample_position(const Vec2 &u_) const {
    Float ux = u_.x;
    const size_t f = m_area_distr.sample_reuse(ux);
    const uint32_t *idx = &m_data.indices[3 * f];
    const Vec2 b = warp::square_to_uniform_triangle(Vec2(ux, u_.y));
    const Vec3 p0 = vertex(idx[0]), p1 = vertex(idx[1]), p2 = vertex(idx[2]);
    PositionSample ps;
    ps.p = p0 * (1 - b.x - b.y) + p1 * b.x + p2 * b.y;
    Vec3 ng = normalize(cross(p1 - p0, p2 - p0));
    ps.n = m_flip ? -ng : ng;
    if (!m_data.uvs.empty())
        ps.uv = Vec2(m_data.uvs[idx[0]]) * (1 - b.x - b.y) + Vec2(m_data.uvs[idx[1]]) * b.x +
                Vec2(m_data.uvs[idx[2]]) * b.y;
    else
        ps.uv = b;
    ps.pdf_a = 1 / m_area;
    Float scale = max_component(vabs(ps.p));
    for (const Vec3 &q : {p0, p1, p2}) scale = std::max(scale, max_component(vabs(q)));
    ps.offset_eps = float_offset_eps(scale);
    return ps;
}

std::string TriangleMesh::to_string() const {
    return fmt::format("mesh '{}' ({} vertices, {} triangles{})", m_data.name,
                       m_data.vertex_count(), m_data.triangle_count(),
                       m_degenerate ? fmt::format(", {} degenerate", m_degenerate) : "");
}

MeshData make_rectangle_mesh() {
    MeshData m;
    m.name = "rectangle";
    m.positions = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
    m.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
    m.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    m.indices = {0, 1, 2, 2, 3, 0};
    return m;
}

MeshData make_cube_mesh() {
    MeshData m;
    m.name = "cube";
    // For each face: outward normal and two in-plane axes with (a x b) = n.
    const Vec3f faces[6][3] = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}},  {{-1, 0, 0}, {0, 0, 1}, {0, 1, 0}},
                               {{0, 1, 0}, {0, 0, 1}, {1, 0, 0}},  {{0, -1, 0}, {1, 0, 0}, {0, 0, 1}},
                               {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}},  {{0, 0, -1}, {0, 1, 0}, {1, 0, 0}}};
    const float corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
    for (int f = 0; f < 6; ++f) {
        const Vec3f n = faces[f][0], a = faces[f][1], b = faces[f][2];
        const uint32_t base = uint32_t(m.positions.size());
        for (auto &c : corners) {
            m.positions.push_back(n + a * c[0] + b * c[1]);
            m.normals.push_back(n);
            m.uvs.push_back({(c[0] + 1) * 0.5f, (c[1] + 1) * 0.5f});
        }
        for (uint32_t k : {0u, 1u, 2u, 2u, 3u, 0u}) m.indices.push_back(base + k);
    }
    return m;
}

} // namespace speculum
