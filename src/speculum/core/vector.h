#pragma once
// Small fixed-size vectors. Renderer arithmetic is in double precision (`Float`); mesh arrays shared
// with Embree are single precision (`Vec3f`). Points, vectors and normals share one type: the
// transform says which rule applies (`Transform::point`, `vector`, `normal`).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace speculum {

using Float = double;

inline constexpr Float Pi = 3.14159265358979323846;
inline constexpr Float InvPi = 1.0 / Pi;
inline constexpr Float Inv2Pi = 0.5 / Pi;
inline constexpr Float Inv4Pi = 0.25 / Pi;
inline constexpr Float Infinity = std::numeric_limits<Float>::infinity();

inline constexpr Float deg_to_rad(Float d) { return d * (Pi / 180.0); }
inline constexpr Float rad_to_deg(Float r) { return r * (180.0 / Pi); }
template <typename T> constexpr T sqr(T x) { return x * x; }
inline Float safe_sqrt(Float x) { return std::sqrt(std::max(Float(0), x)); }
inline Float lerp(Float t, Float a, Float b) { return a + t * (b - a); }

template <typename T> struct Vector2 {
    T x = 0, y = 0;
    constexpr Vector2() = default;
    constexpr Vector2(T x_, T y_) : x(x_), y(y_) {}
    template <typename U> constexpr explicit Vector2(const Vector2<U> &o) : x(T(o.x)), y(T(o.y)) {}
    constexpr T operator[](int i) const { return i == 0 ? x : y; }
    constexpr T &operator[](int i) { return i == 0 ? x : y; }
    constexpr Vector2 operator+(const Vector2 &o) const { return {x + o.x, y + o.y}; }
    constexpr Vector2 operator-(const Vector2 &o) const { return {x - o.x, y - o.y}; }
    constexpr Vector2 operator-() const { return {-x, -y}; }
    constexpr Vector2 operator*(T s) const { return {x * s, y * s}; }
    constexpr Vector2 operator/(T s) const { return {x / s, y / s}; }
    constexpr Vector2 &operator+=(const Vector2 &o) { x += o.x; y += o.y; return *this; }
    constexpr Vector2 &operator-=(const Vector2 &o) { x -= o.x; y -= o.y; return *this; }
    constexpr bool operator==(const Vector2 &o) const = default;
};

template <typename T> struct Vector3 {
    T x = 0, y = 0, z = 0;
    constexpr Vector3() = default;
    constexpr Vector3(T x_, T y_, T z_) : x(x_), y(y_), z(z_) {}
    template <typename U>
    constexpr explicit Vector3(const Vector3<U> &o) : x(T(o.x)), y(T(o.y)), z(T(o.z)) {}
    constexpr T operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr T &operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr Vector3 operator+(const Vector3 &o) const { return {x + o.x, y + o.y, z + o.z}; }
    constexpr Vector3 operator-(const Vector3 &o) const { return {x - o.x, y - o.y, z - o.z}; }
    constexpr Vector3 operator-() const { return {-x, -y, -z}; }
    constexpr Vector3 operator*(T s) const { return {x * s, y * s, z * s}; }
    constexpr Vector3 operator/(T s) const { T inv = T(1) / s; return {x * inv, y * inv, z * inv}; }
    constexpr Vector3 &operator+=(const Vector3 &o) { x += o.x; y += o.y; z += o.z; return *this; }
    constexpr Vector3 &operator-=(const Vector3 &o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
    constexpr Vector3 &operator*=(T s) { x *= s; y *= s; z *= s; return *this; }
    constexpr bool operator==(const Vector3 &o) const = default;
};

template <typename T> constexpr Vector2<T> operator*(T s, const Vector2<T> &v) { return v * s; }
template <typename T> constexpr Vector3<T> operator*(T s, const Vector3<T> &v) { return v * s; }

template <typename T> constexpr T dot(const Vector3<T> &a, const Vector3<T> &b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <typename T> constexpr T abs_dot(const Vector3<T> &a, const Vector3<T> &b) {
    return std::abs(dot(a, b));
}
template <typename T> constexpr Vector3<T> cross(const Vector3<T> &a, const Vector3<T> &b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <typename T> constexpr T squared_norm(const Vector3<T> &v) { return dot(v, v); }
template <typename T> inline T norm(const Vector3<T> &v) { return std::sqrt(dot(v, v)); }
template <typename T> inline Vector3<T> normalize(const Vector3<T> &v) { return v / norm(v); }
template <typename T> constexpr Vector3<T> mul(const Vector3<T> &a, const Vector3<T> &b) {
    return {a.x * b.x, a.y * b.y, a.z * b.z};
}
template <typename T> constexpr Vector3<T> vmin(const Vector3<T> &a, const Vector3<T> &b) {
    return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
template <typename T> constexpr Vector3<T> vmax(const Vector3<T> &a, const Vector3<T> &b) {
    return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}
template <typename T> constexpr T max_component(const Vector3<T> &v) {
    return std::max(v.x, std::max(v.y, v.z));
}
template <typename T> inline Vector3<T> vabs(const Vector3<T> &v) {
    return {std::abs(v.x), std::abs(v.y), std::abs(v.z)};
}
template <typename T> inline bool is_finite(const Vector3<T> &v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}
template <typename T> constexpr T dot(const Vector2<T> &a, const Vector2<T> &b) {
    return a.x * b.x + a.y * b.y;
}

using Vec2 = Vector2<Float>;
using Vec3 = Vector3<Float>;
using Vec2f = Vector2<float>;
using Vec3f = Vector3<float>;
using Vec2i = Vector2<int>;
using Vec3i = Vector3<int>;

/// Axis-aligned bounding box.
struct Bounds3 {
    Vec3 min{Infinity, Infinity, Infinity};
    Vec3 max{-Infinity, -Infinity, -Infinity};
    void expand(const Vec3 &p) { min = vmin(min, p); max = vmax(max, p); }
    void expand(const Bounds3 &b) { min = vmin(min, b.min); max = vmax(max, b.max); }
    bool valid() const { return min.x <= max.x && min.y <= max.y && min.z <= max.z; }
    Vec3 center() const { return (min + max) * 0.5; }
    Vec3 extent() const { return max - min; }
};

} // namespace speculum
