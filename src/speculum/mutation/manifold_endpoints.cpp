// Chain ends of the manifold perturbation (mutation/manifold.h): emitters at infinity as
// pinned-direction ends [MANIFOLD.md Sec. 1.2 EPinnedDirection, Sec. 1.4] and the start of the
// offset-Jacobian chain of supernode moves [MANIFOLD.md Sec. 1.7].

#include "speculum/mutation/manifold.h"

#include "speculum/core/frame.h"
#include "speculum/scene/scene.h"

#include <cmath>

namespace speculum {

Vec3 ManifoldPerturbation::endpoint_position(const Path &y, int c, int next, Float far) {
    const PathVertex &v = y.x[c];
    // A direction at infinity: n is the direction the light travels (pathspace/vertex.h)
    return v.infinite ? y.x[next].p - v.n * far : v.p;
}

manifold::ManifoldVertex ManifoldPerturbation::direction_endpoint(const Path &y, int c, int next,
                                                                  Float far) {
    return manifold::pinned_direction(endpoint_position(y, c, next, far), y.x[c].n);
}

Float ManifoldPerturbation::far_distance(const Scene &scene) {
    const Bounds3 &b = scene.bounds();
    return b.valid() ? 2 * norm(b.max - b.min) + 1 : Float(1e3);
}

manifold::ManifoldVertex ManifoldPerturbation::fixed_end_vertex(const Path &y, int c, int prev) {
    const PathVertex &v = y.x[c];
    if (v.infinite)
        return manifold::movable(endpoint_position(y, c, prev, 1e6 * (1 + norm(y.x[prev].p))),
                                 v.n);
    Vec3 nc = v.n;
    if (!(squared_norm(nc) > 0)) nc = normalize(y.x[prev].p - v.p);
    return manifold::movable(v.p, nc);
}

Float ManifoldPerturbation::infinite_camera_factor(const Path &y, int u, int w) {
    if (!y.x[u].infinite || w - u < 2) return 0;
    const PathVertex &vw = y.x[w], &vs = y.x[w - 1];
    const Vec3 d = vs.p - vw.p;
    const Float d2 = squared_norm(d);
    if (!(d2 > 0)) return 0;
    const Vec3 e = d / std::sqrt(d2);
    // 1 / G(x_w <-> x_{w-1}) times the cross-section cosine of the beam at x_{u+1}
    const Float g = std::abs(dot(vw.n, e)) * std::abs(dot(vs.n, e)) / d2;
    const Float r = std::abs(dot(y.x[u].n, y.x[u + 1].n)) / g;
    return std::isfinite(r) && r > 0 ? r : 0;
}

bool ManifoldPerturbation::supernode_chain_start(const Path &y, int b, manifold::ManifoldChain &chain) {
    using namespace manifold;
    const PathVertex &vb = y.x[b];
    if (!(squared_norm(vb.n) > 0)) return false;
    const Vec3 nb = normalize(vb.n);
    // A dummy fixed vertex off the plane: classify needs distinct neighbours of x_b; x_b's row
    // is replaced by the identity, so nothing else reads it
    chain.push_back(pinned_position(vb.p + nb));
    ManifoldVertex v;
    v.type = VertexType::Reflection;
    v.p = vb.p;
    v.n = v.n_g = nb;
    coordinate_system(nb, v.dpdu, v.dpdv);
    v.degenerate = false;
    v.offset_eps = vb.eps();
    chain.push_back(v);
    return true;
}

bool ManifoldPerturbation::supernode_with_offsets(const Path &x, int a, int b, int c) {
    if (a >= 0 && a < x.n) return false;
    const int step = c > b ? 1 : -1;
    for (int i = b + step; i != c; i += step)
        if (!x.is_specular(i)) return true;
    return false;
}

} // namespace speculum
