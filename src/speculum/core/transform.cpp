#include "speculum/core/transform.h"

#include <fmt/format.h>

#include <stdexcept>

namespace speculum {

bool Matrix4::invert(Matrix4 &out) const {
    Float a[4][8];
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            a[i][j] = m[i][j];
            a[i][j + 4] = i == j ? 1 : 0;
        }
    for (int c = 0; c < 4; ++c) {
        int piv = c;
        for (int r = c + 1; r < 4; ++r)
            if (std::abs(a[r][c]) > std::abs(a[piv][c])) piv = r;
        if (!(std::abs(a[piv][c]) > 1e-300)) return false;
        if (piv != c)
            for (int j = 0; j < 8; ++j) std::swap(a[c][j], a[piv][j]);
        const Float inv = 1 / a[c][c];
        for (int j = 0; j < 8; ++j) a[c][j] *= inv;
        for (int r = 0; r < 4; ++r) {
            if (r == c || a[r][c] == 0) continue;
            const Float f = a[r][c];
            for (int j = 0; j < 8; ++j) a[r][j] -= f * a[c][j];
        }
    }
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) out.m[i][j] = a[i][j + 4];
    return true;
}

Float Matrix4::det3x3() const {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

Transform::Transform(const Matrix4 &m) : m_m(m) {
    if (!m.invert(m_inv)) throw std::invalid_argument("singular transformation matrix");
}

Transform Transform::translate(const Vec3 &d) {
    Matrix4 m = Matrix4::identity(), inv = Matrix4::identity();
    for (int i = 0; i < 3; ++i) {
        m.m[i][3] = d[i];
        inv.m[i][3] = -d[i];
    }
    return {m, inv};
}

Transform Transform::scale(const Vec3 &s) {
    if (s.x == 0 || s.y == 0 || s.z == 0) throw std::invalid_argument("zero scale factor");
    Matrix4 m = Matrix4::identity(), inv = Matrix4::identity();
    for (int i = 0; i < 3; ++i) {
        m.m[i][i] = s[i];
        inv.m[i][i] = 1 / s[i];
    }
    return {m, inv};
}

Transform Transform::rotate(const Vec3 &axis_, Float angle_deg) {
    const Float len = norm(axis_);
    if (!(len > 0)) throw std::invalid_argument("rotation axis of zero length");
    const Vec3 a = axis_ / len;
    const Float s = std::sin(deg_to_rad(angle_deg)), c = std::cos(deg_to_rad(angle_deg));
    const Float t = 1 - c;
    Matrix4 m = Matrix4::identity();
    m.m[0][0] = a.x * a.x * t + c;
    m.m[0][1] = a.x * a.y * t - a.z * s;
    m.m[0][2] = a.x * a.z * t + a.y * s;
    m.m[1][0] = a.y * a.x * t + a.z * s;
    m.m[1][1] = a.y * a.y * t + c;
    m.m[1][2] = a.y * a.z * t - a.x * s;
    m.m[2][0] = a.z * a.x * t - a.y * s;
    m.m[2][1] = a.z * a.y * t + a.x * s;
    m.m[2][2] = a.z * a.z * t + c;
    return {m, m.transposed()};
}

Transform Transform::look_at(const Vec3 &origin, const Vec3 &target, const Vec3 &up) {
    const Vec3 d = target - origin;
    if (!(norm(d) > 0)) throw std::invalid_argument("lookat origin and target coincide");
    const Vec3 dir = normalize(d);
    Vec3 left = cross(up, dir);
    if (!(norm(left) > 1e-12)) throw std::invalid_argument("lookat up vector is parallel to the view direction");
    left = normalize(left);
    const Vec3 new_up = cross(dir, left);
    Matrix4 m = Matrix4::identity();
    for (int i = 0; i < 3; ++i) {
        m.m[i][0] = left[i];
        m.m[i][1] = new_up[i];
        m.m[i][2] = dir[i];
        m.m[i][3] = origin[i];
    }
    return Transform(m);
}

Transform Transform::perspective(Float fov_deg, Float n, Float f) {
    const Float recip = 1 / (f - n);
    const Float cot = 1 / std::tan(deg_to_rad(fov_deg / 2));
    Matrix4 m = Matrix4::identity();
    m.m[0][0] = cot;
    m.m[1][1] = cot;
    m.m[2][2] = f * recip;
    m.m[2][3] = -n * f * recip;
    m.m[3][2] = 1;
    m.m[3][3] = 0;
    return Transform(m);
}

std::string Transform::to_string() const {
    std::string s = "[";
    for (int i = 0; i < 4; ++i)
        s += fmt::format("{}[{}, {}, {}, {}]", i ? ", " : "", m_m.m[i][0], m_m.m[i][1],
                         m_m.m[i][2], m_m.m[i][3]);
    return s + "]";
}

} // namespace speculum
