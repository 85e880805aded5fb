#pragma once
// Linear algebra of the specular-manifold constraint Jacobian [Jakob12, Sec. 4.2 and App. A]:
// 2x2 matrices, the block-tridiagonal (block Thomas) solve that yields the tangent map of a
// chain, and a small dense Gaussian-elimination solver used as a reference in tests and for the
// offset-manifold determinant with mixed Dirac/glossy chains.
//
// Conventions. A chain has vertices 0..n; vertex 0 is the fixed end (pinned position or pinned
// direction), vertex n the movable endpoint. Block row i (i = 0..n-1) holds the derivatives of
// constraint c_i with respect to the local (u, v) coordinates of vertices i-1 (A_i), i (B_i) and
// i+1 (C_i), each in that vertex's orthonormal tangent frame. The endpoint has no row: it is the
// free parameter. The tangent map Tp_i (2x2) maps an endpoint displacement (du, dv) in the
// endpoint's frame to the first-order displacement of vertex i in its own frame:
//     (x_0..x_{n-1})' = -M^{-1} [0 .. 0 C_{n-1}]^T,  Tp_n = I,
// with M the n x n block-tridiagonal matrix of the rows.
//
// Failure: a 2x2 block whose determinant is zero or negligible relative to its entries
// ("non-manifold" configuration, the implicit function theorem does not apply) makes the
// solve return false; no NaN or Inf is ever written to the outputs.

#include "speculum/core/vector.h"

#include <vector>

namespace speculum::manifold {

/// Row-major 2x2 matrix: m[row][col].
struct Mat2 {
    Float m[2][2] = {{0, 0}, {0, 0}};

    Mat2() = default;
    Mat2(Float a00, Float a01, Float a10, Float a11) : m{{a00, a01}, {a10, a11}} {}
    static Mat2 identity() { return Mat2(1, 0, 0, 1); }
    static Mat2 zero() { return Mat2(); }

    Float operator()(int r, int c) const { return m[r][c]; }
    Float &operator()(int r, int c) { return m[r][c]; }
    Mat2 operator+(const Mat2 &o) const;
    Mat2 operator-(const Mat2 &o) const;
    Mat2 operator-() const;
    Mat2 operator*(const Mat2 &o) const;
    Mat2 operator*(Float s) const;
    Vec2 operator*(const Vec2 &v) const;
    Float det() const { return m[0][0] * m[1][1] - m[0][1] * m[1][0]; }
    /// Largest absolute entry.
    Float max_abs() const;
    /// Inverse into `out`. False (and `out` untouched) if the determinant is not finite or
    /// |det| <= 1e-12 * max_abs()^2, i.e. the matrix is singular to double precision.
    bool invert(Mat2 &out) const;
    bool is_finite() const;
};

/// One block row of the constraint Jacobian: dc_i/dx_{i-1}, dc_i/dx_i, dc_i/dx_{i+1}
/// (rows: the two constraint components; columns: u, v of the differentiated vertex).
struct BlockRow {
    Mat2 A, B, C;
};

/// Block Thomas recursion (block LU of a block-tridiagonal matrix specialised to a right-hand
/// side that is non-zero only in the last block row) [Jakob12, App. A]; Mitsuba 0.6's
/// `SpecularManifold::computeTangents` does the same. `rows.size()` = n >= 1; on success
/// `Tp` has n+1 entries, Tp[n] = I. O(n) 2x2 inversions. False on a singular pivot block.
bool solve_tangents(const std::vector<BlockRow> &rows, std::vector<Mat2> &Tp);

/// Dense row-major matrix for the reference solves (small sizes only).
struct DenseMatrix {
    int rows = 0, cols = 0;
    std::vector<Float> a;
    DenseMatrix() = default;
    DenseMatrix(int r, int c) : rows(r), cols(c), a(size_t(r) * size_t(c), 0) {}
    Float &operator()(int r, int c) { return a[size_t(r) * cols + c]; }
    Float operator()(int r, int c) const { return a[size_t(r) * cols + c]; }
};

/// Assembles the 2n x 2n matrix M of the block rows (block (i, i-1) = A_i, (i, i) = B_i,
/// (i, i+1) = C_i for i+1 < n).
DenseMatrix assemble_dense(const std::vector<BlockRow> &rows);

/// Solves A X = B by Gaussian elimination with partial pivoting (A square). False if a pivot
/// is zero or below 1e-13 times the largest entry of A (singular); X is then unchanged.
bool dense_solve(const DenseMatrix &A, const DenseMatrix &B, DenseMatrix &X);

/// Determinant by Gaussian elimination with partial pivoting (0 for a singular matrix).
Float dense_determinant(const DenseMatrix &A);

/// Inverse by Gaussian elimination; false if singular.
bool dense_inverse(const DenseMatrix &A, DenseMatrix &inv);

/// Reference for `solve_tangents`: Tp = -M^{-1} B_n with a dense solve (tests). Same contract.
bool dense_tangents(const std::vector<BlockRow> &rows, std::vector<Mat2> &Tp);

} // namespace speculum::manifold
