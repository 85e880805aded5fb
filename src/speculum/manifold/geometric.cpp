#include "speculum/manifold/geometric.h"

#include <cmath>

namespace speculum::manifold {

Float generalized_G(const ManifoldChain &chain_in, const Vec3 &n_end) {
    if (chain_in.size() < 2) return 0;
    ManifoldChain chain = chain_in;
    ManifoldVertex &last = chain.back();
    last.type = VertexType::Movable;
    last.n = n_end;
    coordinate_system(n_end, last.dpdu, last.dpdv);

    std::vector<Mat2> Tp;
    if (!compute_tangents(chain, Tp)) return 0;

    const ManifoldVertex &v0 = chain[0];
    if (v0.type == VertexType::PinnedDirection) return std::abs(Tp[0].det());
    if (v0.type != VertexType::PinnedPosition) return 0;

    // [Jakob12, Eq. 9]: G(x_0 <-> x_1) times the area ratio dA(x_1)/dA(x_n)
    const ManifoldVertex &v1 = chain[1];
    const Vec3 d = v1.p - v0.p;
    const Float dist2 = squared_norm(d);
    if (!(dist2 > 0)) return 0;
    const Vec3 w = d / std::sqrt(dist2);
    Float g = std::abs(Tp[1].det()) / dist2;
    if (squared_norm(v0.n) > 0) g *= abs_dot(w, v0.n);
    // dA(x_1) in Tp[1] is true surface area (the orthonormalised dp/du, dp/dv frame lies in
    // the surface's tangent plane), so its cosine is the geometric normal's: on smooth-shaded
    // meshes the shading normal would measure a different area (Mitsuba 0.6 uses the shading
    // normal here; the two agree on analytic shapes).
    // A medium x_1 has no cosine: Tp[1] measures its displacement perpendicular to the ray,
    // dA_perp (Mitsuba `G`: the cosine only for vertices on a surface)
    if (chain.size() == 2)
        g *= abs_dot(w, n_end);
    else if (v1.type != VertexType::Medium)
        g *= abs_dot(w, v1.n_g);
    return std::isfinite(g) ? g : 0;
}

namespace {

/// Interior rows 1..n-1 of the chain with b's row replaced by the identity; false if a row
/// cannot be formed. Vertex b's frame is the coordinate system of its shading normal.
bool interior_rows(const ManifoldChain &chain_in, size_t b, std::vector<BlockRow> &rows,
                   std::vector<bool> &dirac, int &n_glossy) {
    const size_t n = chain_in.size() - 1;
    if (chain_in.size() < 3 || b < 1 || b >= n) return false;
    ManifoldChain chain = chain_in;
    // A medium vertex b keeps its frame: it already spans the plane perpendicular to its
    // incoming edge, which Mitsuba's `det` uses as b's "normal"
    if (chain[b].type != VertexType::Medium)
        coordinate_system(chain[b].n, chain[b].dpdu, chain[b].dpdv);
    rows.assign(n - 1, BlockRow());
    dirac.assign(n - 1, false);
    n_glossy = 0;
    for (size_t i = 1; i < n; ++i) {
        if (!chain[i].degenerate) ++n_glossy;
        dirac[i - 1] = chain[i].degenerate && i != b;
        if (i == b) {
            rows[i - 1].B = Mat2::identity();
            continue;
        }
        if (!constraint_blocks(chain, i, rows[i - 1])) return false;
    }
    return true;
}

} // namespace

Float offset_determinant(const ManifoldChain &chain, size_t b) {
    std::vector<BlockRow> rows;
    std::vector<bool> dirac;
    int n_glossy = 0;
    if (!interior_rows(chain, b, rows, dirac, n_glossy)) return 0;
    if (n_glossy <= 1) return 1;

    bool any_dirac = false;
    for (bool d : dirac) any_dirac |= d;
    if (any_dirac) return offset_determinant_dense(chain, b);

    // Block LU determinant recurrence: D_1 = B_1, D_i = B_i - A_i D_{i-1}^{-1} C_{i-1}
    Mat2 D = rows[0].B, Di;
    Float det = D.det();
    for (size_t i = 1; i < rows.size(); ++i) {
        if (!D.invert(Di)) return 0;
        D = rows[i].B - rows[i].A * Di * rows[i - 1].C;
        det *= D.det();
    }
    const Float r = std::abs(1 / det);
    return std::isfinite(r) ? r : 0;
}

Float offset_determinant_dense(const ManifoldChain &chain, size_t b) {
    std::vector<BlockRow> rows;
    std::vector<bool> dirac;
    int n_glossy = 0;
    if (!interior_rows(chain, b, rows, dirac, n_glossy)) return 0;
    if (n_glossy <= 1) return 1;

    // Invert the interior matrix, cross out the Dirac vertices, take |det| of the rest
    const DenseMatrix M = assemble_dense(rows);
    DenseMatrix Mi;
    if (!dense_inverse(M, Mi)) return 0;
    for (size_t k = 0; k < dirac.size(); ++k) {
        if (!dirac[k]) continue;
        for (int j = 0; j < Mi.rows; ++j)
            for (int r = 0; r < 2; ++r) {
                Mi(2 * int(k) + r, j) = 0;
                Mi(j, 2 * int(k) + r) = 0;
            }
        Mi(2 * int(k), 2 * int(k)) = 1;
        Mi(2 * int(k) + 1, 2 * int(k) + 1) = 1;
    }
    const Float r = std::abs(dense_determinant(Mi));
    return std::isfinite(r) ? r : 0;
}

Float offset_determinant_fixed_ends(const ManifoldChain &chain) {
    const int n = int(chain.size()) - 1;
    if (n < 2) return 1;
    // --- Layout: 2 coordinates / parameters per surface vertex, 3 per medium vertex -----------
    std::vector<int> off(size_t(n + 1), -1), dim(size_t(n + 1), 0);
    int size = 0;
    bool any_free = false;
    for (int i = 1; i < n; ++i) {
        const ManifoldVertex &v = chain[size_t(i)];
        if (v.type == VertexType::Medium) dim[size_t(i)] = 3;
        else if (v.is_surface()) dim[size_t(i)] = 2;
        else return 0;
        any_free |= v.type == VertexType::Medium || !v.degenerate;
        off[size_t(i)] = size;
        size += dim[size_t(i)];
    }
    if (!any_free) return 1;
    // The coordinate axes of vertex j: its orthonormal (dp/du, dp/dv), plus for a medium vertex
    // its incoming direction w_j = unit(x_{j-1} - x_j), which completes its frame
    auto axis = [&](int j, int k) -> Vec3 {
        const ManifoldVertex &v = chain[size_t(j)];
        if (k == 0) return v.dpdu;
        if (k == 1) return v.dpdv;
        return normalize(chain[size_t(j - 1)].p - v.p);
    };
    DenseMatrix M(size, size);
    // --- Offset rows: the constraint blocks; the third axis of a medium neighbour by the
    // blocks of a chain whose first tangent of that vertex is replaced by the axis -------------
    for (int i = 1; i < n; ++i) {
        BlockRow row;
        if (!constraint_blocks(chain, size_t(i), row)) return 0;
        for (int j = i - 1; j <= i + 1; ++j) {
            if (j < 1 || j >= n) continue;
            const Mat2 &blk = j == i - 1 ? row.A : j == i ? row.B : row.C;
            for (int r = 0; r < 2; ++r)
                for (int k = 0; k < 2; ++k) M(off[size_t(i)] + r, off[size_t(j)] + k) = blk(r, k);
            if (dim[size_t(j)] == 3) {
                ManifoldChain along = chain;
                along[size_t(j)].dpdu = axis(j, 2);
                BlockRow ra;
                if (!constraint_blocks(along, size_t(i), ra)) return 0;
                const Mat2 &b2 = j == i - 1 ? ra.A : j == i ? ra.B : ra.C;
                for (int r = 0; r < 2; ++r) M(off[size_t(i)] + r, off[size_t(j)] + 2) = b2(r, 0);
            }
        }
        // --- Distance row of a medium vertex: l_i = |x_i - x_{i-1}| ---------------------------
        if (dim[size_t(i)] == 3) {
            const Vec3 w = axis(i, 2); // unit(x_{i-1} - x_i): dl = -w . dx_i + w . dx_{i-1}
            const int r = off[size_t(i)] + 2;
            for (int k = 0; k < 3; ++k) M(r, off[size_t(i)] + k) = -dot(w, axis(i, k));
            if (i - 1 >= 1)
                for (int k = 0; k < dim[size_t(i - 1)]; ++k)
                    M(r, off[size_t(i - 1)] + k) = dot(w, axis(i - 1, k));
        }
    }
    // --- Invert, cross out the Dirac vertices, |det| of the rest -------------------------------
    DenseMatrix Mi;
    if (!dense_inverse(M, Mi)) return 0;
    for (int i = 1; i < n; ++i) {
        const ManifoldVertex &v = chain[size_t(i)];
        if (v.type == VertexType::Medium || !v.degenerate) continue;
        for (int k = 0; k < dim[size_t(i)]; ++k) {
            const int q = off[size_t(i)] + k;
            for (int j = 0; j < size; ++j) Mi(q, j) = Mi(j, q) = 0;
            Mi(q, q) = 1;
        }
    }
    const Float r = std::abs(dense_determinant(Mi));
    return std::isfinite(r) ? r : 0;
}

} // namespace speculum::manifold
