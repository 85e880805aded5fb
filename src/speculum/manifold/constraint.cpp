#include "speculum/manifold/constraint.h"

#include "speculum/bsdf/bsdf.h"

#include <cmath>

namespace speculum::manifold {

const char *to_string(VertexType t) {
    switch (t) {
    case VertexType::PinnedPosition:
        return "pinned-position";
    case VertexType::PinnedDirection:
        return "pinned-direction";
    case VertexType::Movable:
        return "movable";
    case VertexType::Reflection:
        return "reflection";
    case VertexType::Refraction:
        return "refraction";
    case VertexType::IndexMatched:
        return "index-matched";
    case VertexType::Medium:
        return "medium";
    }
    return "?";
}

bool orthonormalize(ManifoldVertex &v) {
    // Gram-Schmidt on dp/du, dp/dv; the same linear map carries dn/du, dn/dv [Mitsuba init]
    const Float lu = norm(v.dpdu);
    if (!(lu > 0) || !std::isfinite(lu)) return false;
    v.dpdu = v.dpdu / lu;
    v.dndu = v.dndu / lu;
    const Float proj = dot(v.dpdu, v.dpdv);
    const Vec3 dpdv = v.dpdv - v.dpdu * proj;
    const Vec3 dndv = v.dndv - v.dndu * proj;
    const Float lv = norm(dpdv);
    if (!(lv > 1e-12 * norm(v.dpdv)) || !std::isfinite(lv)) return false;
    v.dpdv = dpdv / lv;
    v.dndv = dndv / lv;
    return true;
}

bool surface_vertex(const SurfaceInteraction &si, ManifoldVertex &v) {
    v = ManifoldVertex();
    v.type = VertexType::Reflection;
    v.p = si.p;
    v.n_g = si.n_g;
    v.n = si.sh_frame.n;
    v.dpdu = si.dpdu;
    v.dpdv = si.dpdv;
    v.dndu = si.dndu;
    v.dndv = si.dndv;
    v.shape = si.shape;
    v.bsdf = si.shape ? si.bsdf() : nullptr;
    v.eta = v.bsdf ? v.bsdf->eta() : 1;
    v.offset_eps = si.offset_eps;
    return orthonormalize(v);
}

ManifoldVertex pinned_position(const Vec3 &p, const Vec3 &n, Float offset_eps) {
    ManifoldVertex v;
    v.offset_eps = offset_eps;
    v.type = VertexType::PinnedPosition;
    v.p = p;
    v.n = n;
    if (squared_norm(n) > 0) coordinate_system(n, v.dpdu, v.dpdv);
    return v;
}

ManifoldVertex pinned_direction(const Vec3 &p, const Vec3 &d) {
    ManifoldVertex v;
    v.type = VertexType::PinnedDirection;
    v.p = p;
    v.n = d;
    coordinate_system(d, v.dpdu, v.dpdv);
    return v;
}

ManifoldVertex movable(const Vec3 &p, const Vec3 &n) {
    ManifoldVertex v;
    v.type = VertexType::Movable;
    v.p = p;
    v.n = n;
    coordinate_system(n, v.dpdu, v.dpdv);
    return v;
}

int medium_frame(const Vec3 &w, Vec3 &s, Vec3 &t) {
    // Mitsuba 0.6 `coordinateSystem`: the branch construction (not Duff et al.'s)
    int branch;
    if (std::abs(w.x) > std::abs(w.y)) {
        t = Vec3(w.z, 0, -w.x) / std::sqrt(w.x * w.x + w.z * w.z);
        branch = 0;
    } else {
        t = Vec3(0, w.z, -w.y) / std::sqrt(w.y * w.y + w.z * w.z);
        branch = 1;
    }
    s = cross(t, w);
    return branch;
}

void medium_frame_derivative(const Vec3 &w, const Vec3 &dw, Vec3 &ds, Vec3 &dt) {
    // t = q / |q| with q linear in w: dt = (dq - t (t . dq)) / |q|; s = t x w
    Vec3 q, dq;
    if (std::abs(w.x) > std::abs(w.y)) {
        q = Vec3(w.z, 0, -w.x);
        dq = Vec3(dw.z, 0, -dw.x);
    } else {
        q = Vec3(0, w.z, -w.y);
        dq = Vec3(0, dw.z, -dw.y);
    }
    const Float inv_len = 1 / norm(q);
    const Vec3 t = q * inv_len;
    dt = (dq - t * dot(t, dq)) * inv_len;
    ds = cross(dt, w) + cross(t, dw);
}

bool medium_vertex(const Vec3 &p, const Vec3 &pred, ManifoldVertex &v) {
    v = ManifoldVertex();
    v.type = VertexType::Medium;
    v.p = p;
    Vec3 wi = pred - p;
    const Float d = norm(wi);
    if (!(d > 0) || !std::isfinite(d)) return false;
    wi = wi / d;
    v.frame_branch = medium_frame(wi, v.dpdu, v.dpdv);
    // Mitsuba stores these "normal derivatives" (the incident direction rotates by 1/d per
    // unit of sideways motion); the medium blocks differentiate the frame exactly instead
    v.dndu = v.dpdu / d;
    v.dndv = v.dpdv / d;
    v.degenerate = false;
    return true;
}

bool classify(ManifoldChain &chain) {
    for (size_t i = 1; i + 1 < chain.size(); ++i) {
        ManifoldVertex &v = chain[i];
        if (!v.is_surface()) continue;
        const Vec3 wp = chain[i - 1].p - v.p, ws = chain[i + 1].p - v.p;
        if (squared_norm(wp) == 0 || squared_norm(ws) == 0) return false;
        // Geometric-normal test [Mitsuba SpecularManifold::init]
        if (dot(v.n_g, wp) * dot(v.n_g, ws) < 0)
            v.type = v.eta == 1 ? VertexType::IndexMatched : VertexType::Refraction;
        else
            v.type = VertexType::Reflection;
    }
    return true;
}

Float relative_eta(const ManifoldVertex &v, const Vec3 &wi) {
    if (v.type != VertexType::Refraction) return 1;
    return dot(wi, v.n_g) >= 0 ? v.eta : 1 / v.eta;
}

namespace {

/// Unnormalised shading tangents s = dpdu - (dpdu.n) n, t = dpdv - (dpdv.n) n.
void shading_tangents(const ManifoldVertex &v, Vec3 &s, Vec3 &t) {
    s = v.dpdu - v.n * dot(v.dpdu, v.n);
    t = v.dpdv - v.n * dot(v.dpdv, v.n);
}

/// Unnormalised generalised half vector H and whether the constraint normalises it.
Vec3 raw_half_vector(const ManifoldChain &chain, size_t i, Vec3 &wi, Vec3 &wo, Float &di,
                     Float &d_o, Float &eta, bool &normalize_h) {
    const ManifoldVertex &v = chain[i];
    wi = chain[i - 1].p - v.p;
    wo = chain[i + 1].p - v.p;
    di = norm(wi);
    d_o = norm(wo);
    wi = wi / di;
    wo = wo / d_o;
    eta = relative_eta(v, wi);
    normalize_h = v.type != VertexType::IndexMatched;
    return wi + wo * eta;
}

} // namespace

Vec3 half_vector(const ManifoldChain &chain, size_t i) {
    Vec3 wi, wo;
    Float di, d_o, eta;
    bool normalize_h;
    const Vec3 H = raw_half_vector(chain, i, wi, wo, di, d_o, eta, normalize_h);
    return normalize_h ? H / norm(H) : H;
}

Vec2 constraint_raw(const ManifoldChain &chain, size_t i) {
    const ManifoldVertex &v = chain[i];
    if (v.type == VertexType::PinnedDirection) {
        const Vec3 w = normalize(chain[i + 1].p - v.p);
        return {dot(v.dpdu, w), dot(v.dpdv, w)};
    }
    if (v.type == VertexType::Medium) {
        if (i == 0 || i + 1 >= chain.size()) return {};
        const Vec3 wi = normalize(chain[i - 1].p - v.p), wo = normalize(chain[i + 1].p - v.p);
        Vec3 s, t;
        medium_frame(wi, s, t);
        return {dot(s, wo), dot(t, wo)};
    }
    if (!v.is_surface()) return {};
    const Vec3 h = half_vector(chain, i);
    Vec3 s, t;
    shading_tangents(v, s, t);
    return {dot(s, h), dot(t, h)};
}

Vec2 constraint(const ManifoldChain &chain, size_t i) {
    return constraint_raw(chain, i) - chain[i].o;
}

void store_offsets(ManifoldChain &chain) {
    for (size_t i = 1; i + 1 < chain.size(); ++i) {
        ManifoldVertex &v = chain[i];
        if (v.type == VertexType::Medium) {
            const Vec3 wi = normalize(chain[i - 1].p - v.p), wo = normalize(chain[i + 1].p - v.p);
            Vec3 s, t;
            medium_frame(wi, s, t);
            v.o = Vec2(dot(s, wo), dot(t, wo));
            v.m = Vec3(v.o.x, v.o.y, dot(wi, wo));
            continue;
        }
        if (!v.is_surface()) continue;
        v.o = constraint_raw(chain, i);
        if (v.type == VertexType::IndexMatched) {
            v.m = Vec3(0, 0, 1);
            continue;
        }
        // Microfacet normal in the orthonormal shading frame, oriented towards n_g
        const Vec3 h = half_vector(chain, i);
        const Frame f = Frame::from_normal_and_tangent(v.n, v.dpdu);
        v.m = f.to_local(h);
        if (dot(h, v.n_g) < 0) v.m = -v.m;
    }
}

ScatterResult offset_scatter(const ManifoldVertex &v, const Vec3 &wi, Vec3 &wo) {
    if (v.type == VertexType::Medium) {
        // The scattering angle is preserved rigidly in the frame of the new wi (Mitsuba project)
        Vec3 s, t;
        medium_frame(wi, s, t);
        wo = normalize(s * v.m.x + t * v.m.y + wi * v.m.z);
        return ScatterResult::Ok;
    }
    if (v.type == VertexType::IndexMatched) {
        wo = -wi;
        return ScatterResult::Ok;
    }
    const Frame f = Frame::from_normal_and_tangent(v.n, v.dpdu);
    Vec3 m = f.to_world(v.m);
    if (dot(m, v.n_g) < 0) m = -m;
    if (v.type == VertexType::Reflection) {
        wo = reflect(wi, m);
    } else if (!refract(wi, m, relative_eta(v, wi), wo)) {
        return ScatterResult::TotalInternalReflection;
    }
    // The reflection/refraction type must be preserved [SMS post-check]
    const bool refraction = dot(v.n_g, wi) * dot(v.n_g, wo) < 0;
    if (refraction != (v.type == VertexType::Refraction)) return ScatterResult::TypeChanged;
    wo = normalize(wo);
    return ScatterResult::Ok;
}

namespace {

/// Blocks of the direction-space constraint c = (s(wi) . wo, t(wi) . wo) - o of medium vertex i
/// (MANIFOLD.md Sec. 1.2; Mitsuba `computeTangents`, EMedium). Exact derivatives: x_{i-1} moves
/// wi (and with it the frame), x_i moves wi and wo, x_{i+1} moves wo.
bool medium_blocks(const ManifoldChain &chain, size_t i, BlockRow &row) {
    const ManifoldVertex &pv = chain[i - 1], &v = chain[i], &nv = chain[i + 1];
    Vec3 wi = pv.p - v.p, wo = nv.p - v.p;
    const Float di = norm(wi), d_o = norm(wo);
    if (!(di > 0) || !(d_o > 0)) return false;
    wi = wi / di;
    wo = wo / d_o;
    Vec3 s, t;
    medium_frame(wi, s, t);
    // Derivative of a unit direction w = unit(x - y) along a displacement delta of x
    auto dw = [](const Vec3 &w, Float len, const Vec3 &delta) {
        return (delta - w * dot(w, delta)) / len;
    };
    // Column of d c / d(coordinate) for changes dwi of wi and dwo of wo
    auto column = [&](const Vec3 &dwi, const Vec3 &dwo) {
        Vec3 ds, dt;
        medium_frame_derivative(wi, dwi, ds, dt);
        return Vec2(dot(ds, wo) + dot(s, dwo), dot(dt, wo) + dot(t, dwo));
    };
    const Vec3 zero(0, 0, 0);
    const Vec2 a_u = column(dw(wi, di, pv.dpdu), zero), a_v = column(dw(wi, di, pv.dpdv), zero);
    const Vec2 b_u = column(-dw(wi, di, v.dpdu), -dw(wo, d_o, v.dpdu)),
               b_v = column(-dw(wi, di, v.dpdv), -dw(wo, d_o, v.dpdv));
    const Vec2 c_u = Vec2(dot(s, dw(wo, d_o, nv.dpdu)), dot(t, dw(wo, d_o, nv.dpdu))),
               c_v = Vec2(dot(s, dw(wo, d_o, nv.dpdv)), dot(t, dw(wo, d_o, nv.dpdv)));
    row.A = Mat2(a_u.x, a_v.x, a_u.y, a_v.y);
    row.B = Mat2(b_u.x, b_v.x, b_u.y, b_v.y);
    row.C = Mat2(c_u.x, c_v.x, c_u.y, c_v.y);
    return row.A.is_finite() && row.B.is_finite() && row.C.is_finite();
}

} // namespace

bool constraint_blocks(const ManifoldChain &chain, size_t i, BlockRow &row) {
    const ManifoldVertex &v = chain[i];
    row = BlockRow();
    if (i + 1 >= chain.size()) return false;

    // Row 0: the fixed end
    if (v.type == VertexType::PinnedPosition) {
        row.B = Mat2::identity();
        return true;
    }
    if (v.type == VertexType::PinnedDirection) {
        // d/dx of w = unit(x_1 - x_0), projected on x_0's plane frame
        const ManifoldVertex &nx = chain[i + 1];
        Vec3 w = nx.p - v.p;
        const Float d = norm(w);
        if (!(d > 0)) return false;
        w = w / d;
        const Vec3 dnext_u = (nx.dpdu - w * dot(w, nx.dpdu)) / d;
        const Vec3 dnext_v = (nx.dpdv - w * dot(w, nx.dpdv)) / d;
        const Vec3 dcur_u = (w * dot(w, v.dpdu) - v.dpdu) / d;
        const Vec3 dcur_v = (w * dot(w, v.dpdv) - v.dpdv) / d;
        row.B = Mat2(dot(v.dpdu, dcur_u), dot(v.dpdu, dcur_v), dot(v.dpdv, dcur_u),
                     dot(v.dpdv, dcur_v));
        row.C = Mat2(dot(v.dpdu, dnext_u), dot(v.dpdu, dnext_v), dot(v.dpdv, dnext_u),
                     dot(v.dpdv, dnext_v));
        return true;
    }
    if (v.type == VertexType::Medium && i > 0) return medium_blocks(chain, i, row);
    if (!v.is_surface() || i == 0) return false;

    // Half vector and its projector P_h = I - h h^T (skipped when index-matched)
    Vec3 wi, wo;
    Float di, d_o, eta;
    bool normalize_h;
    const Vec3 H = raw_half_vector(chain, i, wi, wo, di, d_o, eta, normalize_h);
    if (!(di > 0) || !(d_o > 0)) return false;
    const Float inv_h = normalize_h ? 1 / norm(H) : Float(1);
    if (!std::isfinite(inv_h)) return false;
    const Vec3 h = H * inv_h;
    auto project_h = [&](const Vec3 &dH) {
        const Vec3 d = dH * inv_h;
        return normalize_h ? d - h * dot(h, d) : d;
    };
    // Derivatives of wi and wo along a displacement delta of a vertex
    auto dw = [](const Vec3 &w, Float len, const Vec3 &delta) {
        return (delta - w * dot(w, delta)) / len;
    };

    Vec3 s, t;
    shading_tangents(v, s, t);
    const ManifoldVertex &pv = chain[i - 1], &nv = chain[i + 1];

    // A_i: x_{i-1} moves wi only [Jakob12, App. A]
    const Vec3 a_u = project_h(dw(wi, di, pv.dpdu)), a_v = project_h(dw(wi, di, pv.dpdv));
    row.A = Mat2(dot(s, a_u), dot(s, a_v), dot(t, a_u), dot(t, a_v));

    // C_i: x_{i+1} moves wo only, scaled by eta
    const Vec3 c_u = project_h(dw(wo, d_o, nv.dpdu) * eta),
               c_v = project_h(dw(wo, d_o, nv.dpdv) * eta);
    row.C = Mat2(dot(s, c_u), dot(s, c_v), dot(t, c_u), dot(t, c_v));

    // B_i: x_i moves both directions, and the tangent frame rotates with the normal:
    // d s/du = -(dpdu . dndu) n - (dpdu . n) dndu (second derivatives of p neglected)
    const Vec3 b_u = project_h(-(dw(wi, di, v.dpdu) + dw(wo, d_o, v.dpdu) * eta));
    const Vec3 b_v = project_h(-(dw(wi, di, v.dpdv) + dw(wo, d_o, v.dpdv) * eta));
    const Float h_n = dot(h, v.n), h_dndu = dot(h, v.dndu), h_dndv = dot(h, v.dndv);
    const Float u_n = dot(v.dpdu, v.n), v_n = dot(v.dpdv, v.n);
    row.B = Mat2(dot(s, b_u) - dot(v.dpdu, v.dndu) * h_n - u_n * h_dndu,
                 dot(s, b_v) - dot(v.dpdu, v.dndv) * h_n - u_n * h_dndv,
                 dot(t, b_u) - dot(v.dpdv, v.dndu) * h_n - v_n * h_dndu,
                 dot(t, b_v) - dot(v.dpdv, v.dndv) * h_n - v_n * h_dndv);
    return row.A.is_finite() && row.B.is_finite() && row.C.is_finite();
}

bool assemble_rows(const ManifoldChain &chain, std::vector<BlockRow> &rows) {
    if (chain.size() < 2) return false;
    rows.resize(chain.size() - 1);
    for (size_t i = 0; i + 1 < chain.size(); ++i)
        if (!constraint_blocks(chain, i, rows[i])) return false;
    return true;
}

namespace {

/// True if a medium vertex follows a vertex that moves with the endpoint (anything but a pinned
/// position): only then does its distance coupling change the tangent map.
bool has_distance_coupling(const ManifoldChain &chain) {
    for (size_t i = 1; i + 1 < chain.size(); ++i)
        if (chain[i].type == VertexType::Medium &&
            (i >= 2 || chain[0].type != VertexType::PinnedPosition))
            return true;
    return false;
}

/// Tangent map with the medium vertices' distance constraint: the projection keeps
/// |x_m - x_{m-1}| fixed, so to first order a medium vertex moves by S_m q_m (its frame
/// coordinates) plus w_m (w_m . dx_{m-1}) along its incoming direction w_m. That along-ray part
/// is a linear function alpha_m of the coordinates of earlier vertices, which couples rows
/// beyond the tridiagonal band; the system is small and solved densely.
bool coupled_tangents(const ManifoldChain &chain, const std::vector<BlockRow> &rows,
                      std::vector<Mat2> &Tp) {
    const int n = int(chain.size()) - 1;
    const int cols = 2 * (n + 1);
    DenseMatrix J(2 * n, cols);
    auto add_block = [&](int k, int m, const Mat2 &b) {
        if (m < 0 || m > n) return;
        for (int r = 0; r < 2; ++r)
            for (int c = 0; c < 2; ++c) J(2 * k + r, 2 * m + c) += b(r, c);
    };
    for (int k = 0; k < n; ++k) {
        add_block(k, k - 1, rows[size_t(k)].A);
        add_block(k, k, rows[size_t(k)].B);
        add_block(k, k + 1, rows[size_t(k)].C);
    }
    // alpha_m: along-ray amplitude of medium vertex m as a row over all coordinates
    std::vector<std::vector<Float>> alpha(size_t(n + 1), std::vector<Float>(size_t(cols), 0));
    std::vector<Vec3> w(size_t(n + 1));
    for (int m = 1; m < n; ++m) {
        const ManifoldVertex &v = chain[size_t(m)], &pv = chain[size_t(m - 1)];
        if (v.type != VertexType::Medium) continue;
        w[size_t(m)] = normalize(pv.p - v.p);
        std::vector<Float> &a = alpha[size_t(m)];
        a[size_t(2 * (m - 1))] += dot(w[size_t(m)], pv.dpdu);
        a[size_t(2 * (m - 1) + 1)] += dot(w[size_t(m)], pv.dpdv);
        if (pv.type == VertexType::Medium) {
            const Float c = dot(w[size_t(m)], w[size_t(m - 1)]);
            for (int j = 0; j < cols; ++j) a[size_t(j)] += c * alpha[size_t(m - 1)][size_t(j)];
        }
        // Derivatives of the neighbouring rows along w_m: the first column of the blocks with
        // x_m's first tangent replaced by w_m
        ManifoldChain along = chain;
        along[size_t(m)].dpdu = w[size_t(m)];
        for (int k = m - 1; k <= m + 1; ++k) {
            if (k < 0 || k >= n) continue;
            BlockRow row;
            if (!constraint_blocks(along, size_t(k), row)) return false;
            const Mat2 &b = k == m - 1 ? row.C : k == m ? row.B : row.A;
            for (int r = 0; r < 2; ++r)
                for (int j = 0; j < cols; ++j) J(2 * k + r, j) += b(r, 0) * a[size_t(j)];
        }
    }
    DenseMatrix M(2 * n, 2 * n), rhs(2 * n, 2), X;
    for (int r = 0; r < 2 * n; ++r) {
        for (int c = 0; c < 2 * n; ++c) M(r, c) = J(r, c);
        rhs(r, 0) = -J(r, 2 * n);
        rhs(r, 1) = -J(r, 2 * n + 1);
    }
    if (!dense_solve(M, rhs, X)) return false;
    Tp.assign(size_t(n + 1), Mat2());
    for (int i = 0; i < n; ++i) {
        Tp[size_t(i)] = Mat2(X(2 * i, 0), X(2 * i, 1), X(2 * i + 1, 0), X(2 * i + 1, 1));
        if (!Tp[size_t(i)].is_finite()) return false;
    }
    Tp[size_t(n)] = Mat2::identity();
    return true;
}

} // namespace

bool compute_tangents(const ManifoldChain &chain, std::vector<Mat2> &Tp) {
    std::vector<BlockRow> rows;
    if (!assemble_rows(chain, rows)) return false;
    if (has_distance_coupling(chain)) return coupled_tangents(chain, rows, Tp);
    return solve_tangents(rows, Tp);
}

bool refract(const Vec3 &wi, Vec3 m, Float eta_rel, Vec3 &wo) {
    Float cos_i = dot(wi, m);
    if (cos_i < 0) {
        m = -m;
        cos_i = -cos_i;
    }
    const Float inv_eta = 1 / eta_rel;
    const Float sin2_t = (1 - cos_i * cos_i) * inv_eta * inv_eta;
    if (sin2_t >= 1) return false;
    const Float cos_t = std::sqrt(1 - sin2_t);
    wo = -wi * inv_eta + m * (cos_i * inv_eta - cos_t);
    return true;
}

} // namespace speculum::manifold
