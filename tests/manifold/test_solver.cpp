// The block-tridiagonal (block Thomas) tangent solve against a dense Gaussian-elimination solve
// (MANIFOLD.md Sec. 5 item 3), singular blocks reported as failure without NaN, and the
// offset-manifold determinant recurrence against the dense determinant.

#include "manifold_util.h"
#include "speculum/manifold/geometric.h"

using namespace speculum;
using namespace speculum::manifold;
using namespace speculum::manifold::test;

namespace {

Mat2 random_mat(PCG32 &rng, Float scale = 1) {
    return Mat2(2 * rng.next_double() - 1, 2 * rng.next_double() - 1, 2 * rng.next_double() - 1,
                2 * rng.next_double() - 1) *
           scale;
}

/// A chain of `k` specular vertices between a pinned point and a movable endpoint: random free
/// points with random frames (curved normals: random dn/du, dn/dv tangent to n), random
/// reflection/refraction types (eta 1.5 or index-matched).
ManifoldChain random_chain(int k, PCG32 &rng, bool pinned_dir) {
    ManifoldChain chain;
    Vec3 p(0, 0, 0);
    const Vec3 d0 = random_dir(rng);
    chain.push_back(pinned_dir ? pinned_direction(p, d0) : pinned_position(p));
    for (int i = 0; i < k; ++i) {
        p += (i == 0 && pinned_dir ? d0 : random_dir(rng)) * (0.5 + rng.next_double());
        ManifoldVertex v = free_point(p, rng);
        v.n_g = v.n;
        Vec3 a, b;
        coordinate_system(v.n, a, b);
        v.dndu = a * (2 * rng.next_double() - 1) + b * (2 * rng.next_double() - 1);
        v.dndv = a * (2 * rng.next_double() - 1) + b * (2 * rng.next_double() - 1);
        const Float r = rng.next_double();
        v.type = r < 0.4   ? VertexType::Reflection
                 : r < 0.8 ? VertexType::Refraction
                           : VertexType::IndexMatched;
        v.eta = v.type == VertexType::IndexMatched ? 1 : 1.5;
        chain.push_back(v);
    }
    p += random_dir(rng) * (0.5 + rng.next_double());
    chain.push_back(movable(p, random_dir(rng)));
    return chain;
}

} // namespace

// Proves: on random chains of 2-6 specular vertices (pinned position and pinned direction
// starts) the block Thomas tangent map equals -M^{-1} B_n from the dense solve, and it solves
// M Tp = -B_n (residual check independent of both solvers).
TEST(ManifoldSolver, BlockThomasMatchesDenseOnRandomChains) {
    PCG32 rng(42, 1);
    Float worst = 0, worst_residual = 0;
    int tested = 0;
    for (int trial = 0; trial < 500; ++trial) {
        const int k = 2 + trial % 5;
        const ManifoldChain chain = random_chain(k, rng, trial % 4 == 3);
        std::vector<BlockRow> rows;
        ASSERT_TRUE(assemble_rows(chain, rows));
        std::vector<Mat2> tb, td;
        const bool ok_b = solve_tangents(rows, tb), ok_d = dense_tangents(rows, td);
        if (!ok_d) continue; // singular chain: the block solve may or may not see it
        ASSERT_TRUE(ok_b) << "block solve failed on a regular chain, k=" << k;
        ASSERT_EQ(tb.size(), chain.size());
        Float mag = 1;
        for (const Mat2 &m : td) mag = std::max(mag, m.max_abs());
        for (size_t i = 0; i < tb.size(); ++i) {
            const Float e = (tb[i] - td[i]).max_abs() / mag;
            worst = std::max(worst, e);
            EXPECT_LT(e, 1e-9) << "vertex " << i << " of " << chain.size();
        }
        // Residual of row i: A_i Tp_{i-1} + B_i Tp_i + C_i Tp_{i+1} = 0
        for (size_t i = 0; i < rows.size(); ++i) {
            Mat2 r = rows[i].B * tb[i] + rows[i].C * tb[i + 1];
            if (i > 0) r = r + rows[i].A * tb[i - 1];
            const Float scale =
                mag * (1 + rows[i].A.max_abs() + rows[i].B.max_abs() + rows[i].C.max_abs());
            worst_residual = std::max(worst_residual, r.max_abs() / scale);
            EXPECT_LT(r.max_abs() / scale, 1e-10);
        }
        EXPECT_EQ(tb.back().max_abs(), 1);
        ++tested;
    }
    EXPECT_GT(tested, 450);
    std::printf(
        "[solver] %d chains, worst |Tp_block - Tp_dense| / |Tp| = %.2e, worst residual %.2e\n",
        tested, worst, worst_residual);
}

// Proves: a singular block (B_0, or a pivot B_{i+1} - A_{i+1} U_i that vanishes) is reported
// as failure by the block solve, a singular matrix by both solvers, and the output is left
// untouched (no NaN).
TEST(ManifoldSolver, SingularBlockIsFailureNotNaN) {
    PCG32 rng(5, 9);
    std::vector<BlockRow> rows(3);
    for (BlockRow &r : rows) {
        r.A = random_mat(rng);
        r.B = random_mat(rng) + Mat2::identity() * 3;
        r.C = random_mat(rng);
    }
    std::vector<Mat2> Tp = {Mat2::identity() * 7};
    // Singular first block
    std::vector<BlockRow> bad = rows;
    bad[0].B = Mat2(1, 2, 2, 4);
    EXPECT_FALSE(solve_tangents(bad, Tp)); // no pivoting across blocks (as Mitsuba)
    ASSERT_EQ(Tp.size(), 1u);
    EXPECT_EQ(Tp[0](0, 0), 7);
    // A singular matrix (a zero block row) fails in both solvers
    bad = rows;
    bad[1] = BlockRow();
    EXPECT_FALSE(solve_tangents(bad, Tp));
    EXPECT_FALSE(dense_tangents(bad, Tp));
    ASSERT_EQ(Tp.size(), 1u);
    // A pivot that vanishes: B_1 = A_1 B_0^{-1} C_0 makes the Schur complement zero
    bad = rows;
    Mat2 inv_b0;
    ASSERT_TRUE(bad[0].B.invert(inv_b0));
    bad[1].B = bad[1].A * inv_b0 * bad[0].C;
    EXPECT_FALSE(solve_tangents(bad, Tp));
    EXPECT_EQ(Tp.size(), 1u);
    // NaN inputs fail as well
    bad = rows;
    bad[2].B(0, 0) = std::nan("");
    EXPECT_FALSE(solve_tangents(bad, Tp));
    EXPECT_FALSE(dense_tangents(bad, Tp));
    // A real degenerate chain: coincident vertices cannot form a row
    ManifoldChain chain = random_chain(3, rng, false);
    chain[2].p = chain[1].p;
    EXPECT_FALSE(compute_tangents(chain, Tp));
    EXPECT_EQ(Tp.size(), 1u);
    // 2x2 inversion itself
    Mat2 out(9, 9, 9, 9);
    EXPECT_FALSE(Mat2(1, 1, 1, 1 + 1e-15).invert(out));
    EXPECT_EQ(out(0, 0), 9);
}

// Proves: the dense LU determinant and inverse are right (against 2x2 formulas and A A^-1 = I).
TEST(ManifoldSolver, DenseDeterminantAndInverse) {
    PCG32 rng(8, 8);
    for (int trial = 0; trial < 50; ++trial) {
        const Mat2 m = random_mat(rng);
        DenseMatrix d(2, 2);
        d(0, 0) = m(0, 0);
        d(0, 1) = m(0, 1);
        d(1, 0) = m(1, 0);
        d(1, 1) = m(1, 1);
        EXPECT_NEAR(dense_determinant(d), m.det(), 1e-14);
        const int n = 2 + trial % 9;
        DenseMatrix a(n, n);
        for (Float &v : a.a) v = 2 * rng.next_double() - 1;
        DenseMatrix inv;
        ASSERT_TRUE(dense_inverse(a, inv));
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) {
                Float s = 0;
                for (int k = 0; k < n; ++k) s += a(i, k) * inv(k, j);
                EXPECT_NEAR(s, i == j ? 1 : 0, 1e-9);
            }
    }
}

// Proves: the offset-manifold determinant of an all-glossy chain (block LU recurrence) equals
// 1/|det M| from the dense determinant; it is 1 when b is the only glossy vertex; with Dirac
// vertices it equals |det| of the crossed-out inverse, which for a single Dirac vertex is the
// inverse Schur complement computed here independently.
TEST(ManifoldSolver, OffsetDeterminantRecurrenceMatchesDense) {
    PCG32 rng(17, 3);
    for (int trial = 0; trial < 200; ++trial) {
        const int k = 2 + trial % 5;
        ManifoldChain chain = random_chain(k, rng, false);
        for (size_t i = 1; i + 1 < chain.size(); ++i) chain[i].degenerate = false;
        const size_t b = 1 + trial % k;
        const Float rec = offset_determinant(chain, b), dense = offset_determinant_dense(chain, b);
        if (rec == 0 || dense == 0) continue;
        EXPECT_NEAR(rec / dense, 1, 1e-8) << "k=" << k << " b=" << b;

        // Only b glossy: 1
        ManifoldChain only_b = chain;
        for (size_t i = 1; i + 1 < only_b.size(); ++i) only_b[i].degenerate = i != b;
        EXPECT_EQ(offset_determinant(only_b, b), 1);
    }
    // One Dirac vertex d among glossy ones
    int tested = 0;
    for (int trial = 0; trial < 100; ++trial) {
        const int k = 3 + trial % 4;
        ManifoldChain chain = random_chain(k, rng, false);
        for (size_t i = 1; i + 1 < chain.size(); ++i) chain[i].degenerate = false;
        const size_t b = 1, d = 2 + trial % (k - 1);
        chain[d].degenerate = true;
        const Float got = offset_determinant(chain, b);
        if (got == 0) continue;
        // Interior matrix with b's row = identity, via the all-glossy dense path
        ManifoldChain glossy = chain;
        glossy[d].degenerate = false;
        const Float inv_det_m = offset_determinant_dense(glossy, b); // 1/|det M|
        // Jacobi: det((M^-1)[glossy, glossy]) = det(M[dirac, dirac]) / det M, and M[d, d] = B_d
        ManifoldChain frame = chain;
        coordinate_system(frame[b].n, frame[b].dpdu, frame[b].dpdv);
        BlockRow row_d;
        ASSERT_TRUE(constraint_blocks(frame, d, row_d));
        const Float expected = std::abs(row_d.B.det()) * inv_det_m;
        EXPECT_NEAR(got / expected, 1, 1e-7);
        ++tested;
    }
    EXPECT_GT(tested, 80);
}

// Proves: with surface vertices only, the fixed-end Jacobian of the two parts a .. b and b .. c
// (x_b fixed) multiplies to the offset determinant of the whole chain with b's row the identity
// (offset_determinant_fixed_ends, used when medium vertices are treated as specular), for
// all-glossy chains and chains with Dirac vertices; a part without non-Dirac interior is 1.
TEST(ManifoldSolver, FixedEndPartsMultiplyToOffsetDeterminant) {
    PCG32 rng(29, 5);
    int tested = 0;
    for (int trial = 0; trial < 200; ++trial) {
        const int k = 3 + trial % 5;
        ManifoldChain chain = random_chain(k, rng, false);
        for (size_t i = 1; i + 1 < chain.size(); ++i)
            chain[i].degenerate = trial % 2 == 1 && rng.next_double() < 0.3;
        const size_t b = 1 + size_t(trial) % size_t(k);
        chain[b].degenerate = false;
        const Float whole = offset_determinant_dense(chain, b);
        if (whole == 0) continue;
        const ManifoldChain left(chain.begin(), chain.begin() + long(b) + 1),
            right(chain.begin() + long(b), chain.end());
        const Float parts = offset_determinant_fixed_ends(left) * offset_determinant_fixed_ends(right);
        EXPECT_NEAR(parts / whole, 1, 1e-7) << "k=" << k << " b=" << b;
        ++tested;
        ManifoldChain dirac = left;
        for (size_t i = 1; i + 1 < dirac.size(); ++i) dirac[i].degenerate = true;
        EXPECT_EQ(offset_determinant_fixed_ends(dirac), 1);
    }
    EXPECT_GT(tested, 150);
}
