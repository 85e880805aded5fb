#include "speculum/manifold/solver.h"

#include <cmath>

namespace speculum::manifold {

Mat2 Mat2::operator+(const Mat2 &o) const {
    return Mat2(m[0][0] + o.m[0][0], m[0][1] + o.m[0][1], m[1][0] + o.m[1][0], m[1][1] + o.m[1][1]);
}

Mat2 Mat2::operator-(const Mat2 &o) const {
    return Mat2(m[0][0] - o.m[0][0], m[0][1] - o.m[0][1], m[1][0] - o.m[1][0], m[1][1] - o.m[1][1]);
}

Mat2 Mat2::operator-() const {
    return Mat2(-m[0][0], -m[0][1], -m[1][0], -m[1][1]);
}

Mat2 Mat2::operator*(const Mat2 &o) const {
    return Mat2(
        m[0][0] * o.m[0][0] + m[0][1] * o.m[1][0], m[0][0] * o.m[0][1] + m[0][1] * o.m[1][1],
        m[1][0] * o.m[0][0] + m[1][1] * o.m[1][0], m[1][0] * o.m[0][1] + m[1][1] * o.m[1][1]);
}

Mat2 Mat2::operator*(Float s) const {
    return Mat2(m[0][0] * s, m[0][1] * s, m[1][0] * s, m[1][1] * s);
}

Vec2 Mat2::operator*(const Vec2 &v) const {
    return {m[0][0] * v.x + m[0][1] * v.y, m[1][0] * v.x + m[1][1] * v.y};
}

Float Mat2::max_abs() const {
    return std::max(std::max(std::abs(m[0][0]), std::abs(m[0][1])),
                    std::max(std::abs(m[1][0]), std::abs(m[1][1])));
}

bool Mat2::is_finite() const {
    return std::isfinite(m[0][0]) && std::isfinite(m[0][1]) && std::isfinite(m[1][0]) &&
           std::isfinite(m[1][1]);
}

bool Mat2::invert(Mat2 &out) const {
    const Float d = det();
    const Float scale = max_abs();
    if (!std::isfinite(d) || !is_finite() || !(std::abs(d) > 1e-12 * scale * scale)) return false;
    const Float inv = 1 / d;
    out = Mat2(m[1][1] * inv, -m[0][1] * inv, -m[1][0] * inv, m[0][0] * inv);
    return out.is_finite();
}

bool solve_tangents(const std::vector<BlockRow> &rows, std::vector<Mat2> &Tp) {
    const size_t n = rows.size();
    if (n == 0) return false;

    // Forward elimination: U_i = L_i C_i with L_0 = B_0^{-1}, L_{i+1} = (B_{i+1} - A_{i+1}
    // U_i)^{-1}
    std::vector<Mat2> U(n);
    Mat2 L;
    if (!rows[0].B.invert(L)) return false;
    for (size_t i = 0; i + 1 < n; ++i) {
        U[i] = L * rows[i].C;
        if (!(rows[i + 1].B - rows[i + 1].A * U[i]).invert(L)) return false;
    }

    // Back substitution with the right-hand side -C_{n-1} in the last block row
    std::vector<Mat2> out(n + 1);
    out[n] = Mat2::identity();
    out[n - 1] = -(L * rows[n - 1].C);
    for (size_t i = n - 1; i-- > 0;) out[i] = -(U[i] * out[i + 1]);
    for (const Mat2 &m : out)
        if (!m.is_finite()) return false;
    Tp = std::move(out);
    return true;
}

DenseMatrix assemble_dense(const std::vector<BlockRow> &rows) {
    const int n = int(rows.size());
    DenseMatrix M(2 * n, 2 * n);
    auto put = [&](int bi, int bj, const Mat2 &b) {
        for (int r = 0; r < 2; ++r)
            for (int c = 0; c < 2; ++c) M(2 * bi + r, 2 * bj + c) = b(r, c);
    };
    for (int i = 0; i < n; ++i) {
        if (i > 0) put(i, i - 1, rows[i].A);
        put(i, i, rows[i].B);
        if (i + 1 < n) put(i, i + 1, rows[i].C);
    }
    return M;
}

namespace {

/// In-place LU with partial pivoting of a square matrix; returns false if singular. `perm`
/// receives the row permutation, `sign` its parity.
bool lu_decompose(DenseMatrix &A, std::vector<int> &perm, int &sign) {
    const int n = A.rows;
    Float scale = 0;
    for (Float v : A.a) scale = std::max(scale, std::abs(v));
    if (!std::isfinite(scale) || scale == 0) return false;
    perm.resize(n);
    for (int i = 0; i < n; ++i) perm[i] = i;
    sign = 1;
    for (int k = 0; k < n; ++k) {
        // Pivot: the largest entry of column k at or below the diagonal
        int p = k;
        for (int i = k + 1; i < n; ++i)
            if (std::abs(A(i, k)) > std::abs(A(p, k))) p = i;
        if (!(std::abs(A(p, k)) > 1e-13 * scale)) return false;
        if (p != k) {
            for (int c = 0; c < n; ++c) std::swap(A(p, c), A(k, c));
            std::swap(perm[p], perm[k]);
            sign = -sign;
        }
        // Eliminate below the pivot, storing the multipliers in the lower triangle
        for (int i = k + 1; i < n; ++i) {
            const Float f = A(i, k) / A(k, k);
            A(i, k) = f;
            for (int c = k + 1; c < n; ++c) A(i, c) -= f * A(k, c);
        }
    }
    return true;
}

} // namespace

bool dense_solve(const DenseMatrix &A, const DenseMatrix &B, DenseMatrix &X) {
    if (A.rows != A.cols || B.rows != A.rows) return false;
    DenseMatrix lu = A;
    std::vector<int> perm;
    int sign;
    if (!lu_decompose(lu, perm, sign)) return false;
    const int n = A.rows;
    DenseMatrix out(n, B.cols);
    for (int c = 0; c < B.cols; ++c) {
        // Forward substitution (unit lower triangle) on the permuted column, then backward
        std::vector<Float> y(n);
        for (int i = 0; i < n; ++i) {
            Float s = B(perm[i], c);
            for (int k = 0; k < i; ++k) s -= lu(i, k) * y[k];
            y[i] = s;
        }
        for (int i = n - 1; i >= 0; --i) {
            Float s = y[i];
            for (int k = i + 1; k < n; ++k) s -= lu(i, k) * out(k, c);
            out(i, c) = s / lu(i, i);
        }
    }
    for (Float v : out.a)
        if (!std::isfinite(v)) return false;
    X = std::move(out);
    return true;
}

Float dense_determinant(const DenseMatrix &A) {
    if (A.rows != A.cols) return 0;
    DenseMatrix lu = A;
    std::vector<int> perm;
    int sign;
    if (!lu_decompose(lu, perm, sign)) return 0;
    Float d = sign;
    for (int i = 0; i < A.rows; ++i) d *= lu(i, i);
    return d;
}

bool dense_inverse(const DenseMatrix &A, DenseMatrix &inv) {
    DenseMatrix I(A.rows, A.rows);
    for (int i = 0; i < A.rows; ++i) I(i, i) = 1;
    return dense_solve(A, I, inv);
}

bool dense_tangents(const std::vector<BlockRow> &rows, std::vector<Mat2> &Tp) {
    const int n = int(rows.size());
    if (n == 0) return false;
    const DenseMatrix M = assemble_dense(rows);
    // Right-hand side -B_n: only the last block row is non-zero (-C_{n-1})
    DenseMatrix rhs(2 * n, 2);
    for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 2; ++c) rhs(2 * (n - 1) + r, c) = -rows[n - 1].C(r, c);
    DenseMatrix X;
    if (!dense_solve(M, rhs, X)) return false;
    std::vector<Mat2> out(n + 1);
    for (int i = 0; i < n; ++i)
        out[i] = Mat2(X(2 * i, 0), X(2 * i, 1), X(2 * i + 1, 0), X(2 * i + 1, 1));
    out[n] = Mat2::identity();
    Tp = std::move(out);
    return true;
}

} // namespace speculum::manifold
