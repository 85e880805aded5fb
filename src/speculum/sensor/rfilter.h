#pragma once
// Image reconstruction filters (Mitsuba 0.6 names and defaults). A filter is separable: the
// weight of a sample at offset (dx, dy) from a pixel centre is eval(dx) * eval(dy).

#include "speculum/core/object.h"
#include "speculum/core/vector.h"

#include <memory>
#include <string>
#include <vector>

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

/// The integral of the 1D filter over [-radius, radius] (midpoint rule, 4096 steps): the
/// normalisation of a splat's unit-integral footprint (the 2D integral is its square).
double filter_integral(const ReconstructionFilter &f);

/// Splat edge gains of the pixels first .. first + count - 1 of a row whose samples cover
/// [0, extent]: for pixel i, 1 / m_i with m_i the part of the filter's unit-integral 1D weight,
/// centred on i + 0.5, that falls inside [0, extent]. A splat image (light tracing's, the
/// Markov chains') puts each sample's unit-integral footprint around its film position, so a
/// pixel within the filter radius of the sampled domain's edge receives m_i (x m_j) of what an
/// interior pixel does; the film's weighted average of camera samples, sum(w L) / sum(w),
/// normalises by the weights present instead. Multiplying splat pixel (i, j) by
/// gain_i * gain_j gives both the same expectation, int_D w(x - p) L(x) dx / int_D w(x - p) dx.
/// The domain D is the film for light tracing (its paths land anywhere on the film and reach a
/// crop window's edge pixels from outside) and the crop window for the Markov chains (their
/// target is restricted to it). For Mitsuba's default gaussian (stddev 0.5) an edge pixel keeps
/// m = 0.84 without the gain; a box filter of radius 0.5 has gain 1 everywhere.
std::vector<double> splat_edge_gain(const ReconstructionFilter &f, int first, int count,
                                    int extent);

} // namespace speculum
