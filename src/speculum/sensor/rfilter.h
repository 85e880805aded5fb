#pragma once
// Image reconstruction filters (Mitsuba 0.6 names and defaults). A filter is separable: the
// weight of a sample at offset (dx, dy) from a pixel centre is eval(dx) * eval(dy).

#include "speculum/core/object.h"
#include "speculum/core/vector.h"

#include <memory>
#include <string>

namespace speculum {

class ReconstructionFilter : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::RFilter; }
    /// Support half-width in pixels.
    Float radius() const { return m_radius; }
    /// 1D filter weight at offset x (zero outside the radius).
    virtual Float eval(Float x) const = 0;

protected:
    Float m_radius = 0.5;
};

using RFilterPtr = std::shared_ptr<ReconstructionFilter>;

/// `box`: radius 0.5.
RFilterPtr make_box_filter(Float radius = 0.5);
/// `tent`: radius 1, weight 1 - |x| / radius.
RFilterPtr make_tent_filter(Float radius = 1);
/// `gaussian`: stddev 0.5, truncated at 4 stddev and shifted to zero at the edge.
RFilterPtr make_gaussian_filter(Float stddev = 0.5);
/// `mitchell` / `catmullrom`: Mitchell-Netravali cubics with (B, C), radius 2.
RFilterPtr make_mitchell_filter(Float B, Float C, const std::string &name);
/// `lanczos`: windowed sinc with `lobes` lobes.
RFilterPtr make_lanczos_filter(int lobes = 3);

} // namespace speculum
