#pragma once
// 4x4 affine/projective transforms with cached inverse. Conventions as Mitsuba 0.6: column
// vectors, `a * b` applies b first, `lookat` builds a camera-to-world matrix looking along +Z.

#include "speculum/core/vector.h"

#include <array>
#include <string>

namespace speculum {

struct Matrix4 {
    std::array<std::array<Float, 4>, 4> m{};

    static Matrix4 identity() {
        Matrix4 r;
        for (int i = 0; i < 4; ++i) r.m[i][i] = 1;
        return r;
    }
    Matrix4 operator*(const Matrix4 &o) const {
        Matrix4 r;
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
                Float s = 0;
                for (int k = 0; k < 4; ++k) s += m[i][k] * o.m[k][j];
                r.m[i][j] = s;
            }
        return r;
    }
    Matrix4 transposed() const {
        Matrix4 r;
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) r.m[i][j] = m[j][i];
        return r;
    }
    bool operator==(const Matrix4 &o) const = default;
    /// Inverse by Gauss-Jordan elimination with partial pivoting; false if singular.
    bool invert(Matrix4 &out) const;
    /// Determinant of the upper-left 3x3 block (negative for mirroring transforms).
    Float det3x3() const;
};

class Transform {
public:
    Transform() : m_m(Matrix4::identity()), m_inv(Matrix4::identity()) {}
    /// Throws std::invalid_argument if the matrix is singular.
    explicit Transform(const Matrix4 &m);
    Transform(const Matrix4 &m, const Matrix4 &inv) : m_m(m), m_inv(inv) {}

    const Matrix4 &matrix() const { return m_m; }
    const Matrix4 &inverse_matrix() const { return m_inv; }
    Transform inverse() const { return Transform(m_inv, m_m); }
    Transform operator*(const Transform &o) const { return {m_m * o.m_m, o.m_inv * m_inv}; }
    bool is_identity() const { return m_m == Matrix4::identity(); }
    /// True if the transform flips orientation (negative determinant).
    bool flips_handedness() const { return m_m.det3x3() < 0; }

    /// Applies to a point (with the projective divide).
    Vec3 point(const Vec3 &p) const {
        const auto &a = m_m.m;
        const Float x = a[0][0] * p.x + a[0][1] * p.y + a[0][2] * p.z + a[0][3];
        const Float y = a[1][0] * p.x + a[1][1] * p.y + a[1][2] * p.z + a[1][3];
        const Float z = a[2][0] * p.x + a[2][1] * p.y + a[2][2] * p.z + a[2][3];
        const Float w = a[3][0] * p.x + a[3][1] * p.y + a[3][2] * p.z + a[3][3];
        return w == 1 ? Vec3(x, y, z) : Vec3(x, y, z) / w;
    }
    /// Applies the linear part to a direction.
    Vec3 vector(const Vec3 &v) const {
        const auto &a = m_m.m;
        return {a[0][0] * v.x + a[0][1] * v.y + a[0][2] * v.z,
                a[1][0] * v.x + a[1][1] * v.y + a[1][2] * v.z,
                a[2][0] * v.x + a[2][1] * v.y + a[2][2] * v.z};
    }
    /// Applies the inverse transpose to a normal (not renormalised).
    Vec3 normal(const Vec3 &n) const {
        const auto &a = m_inv.m;
        return {a[0][0] * n.x + a[1][0] * n.y + a[2][0] * n.z,
                a[0][1] * n.x + a[1][1] * n.y + a[2][1] * n.z,
                a[0][2] * n.x + a[1][2] * n.y + a[2][2] * n.z};
    }

    static Transform translate(const Vec3 &d);
    static Transform scale(const Vec3 &s);
    /// Rotation by `angle_deg` degrees around `axis` (right-handed).
    static Transform rotate(const Vec3 &axis, Float angle_deg);
    /// Camera-to-world: the camera at `origin` looks along +Z towards `target`, +Y is `up`
    /// (projected), +X completes the frame as Mitsuba's `Transform::lookAt` (left = up x dir).
    static Transform look_at(const Vec3 &origin, const Vec3 &target, const Vec3 &up);
    /// Perspective projection with horizontal field of view `fov_deg`, as Mitsuba's
    /// `Transform::perspective`: maps z in [near, far] to [0, 1].
    static Transform perspective(Float fov_deg, Float near_clip, Float far_clip);

    std::string to_string() const;

private:
    Matrix4 m_m, m_inv;
};

} // namespace speculum
