#pragma once
// The ray-tracing acceleration structure. This is the only interface to Embree; accel.cpp is the
// only file that includes Embree's headers (STYLE.md).

#include "speculum/geometry/interaction.h"
#include "speculum/geometry/shape.h"

#include <memory>
#include <vector>

namespace speculum {

class Accel {
public:
    /// Builds the BVH over the shapes (their `index()` must be their position in the list).
    explicit Accel(const std::vector<ShapePtr> &shapes);
    ~Accel();
    Accel(const Accel &) = delete;
    Accel &operator=(const Accel &) = delete;

    /// Nearest hit in (ray.tmin, ray.tmax); false if none.
    bool intersect(const Ray &ray, PreliminaryHit &hit) const;
    /// True if anything is hit in (ray.tmin, ray.tmax).
    bool occluded(const Ray &ray) const;

private:
    struct Impl;
    std::unique_ptr<Impl> m_impl;
};

} // namespace speculum
