#pragma once
// A piecewise-constant density on the unit square [0, 1]^2 built from a grid of non-negative
// weights (nu columns in u, nv rows in v): a marginal distribution over rows and one conditional
// distribution over columns per row, sampled by inversion [PBRT3, Sec. 13.6.7]. Used by the
// environment map for importance sampling in (u, v).

#include "speculum/core/vector.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace speculum {

class Distribution2D {
public:
    /// A point of the unit square and its density with respect to area in (u, v).
    struct Sample {
        Vec2 p;
        Float pdf = 0;
    };

    Distribution2D() = default;
    /// `weights[v * nu + u]` is the (unnormalised) density of cell (u, v); negative and
    /// non-finite weights count as zero.
    Distribution2D(const std::vector<Float> &weights, int nu, int nv) : m_nu(nu), m_nv(nv) {
        m_func.resize(size_t(nu) * nv);
        for (size_t i = 0; i < m_func.size(); ++i) {
            const Float w = i < weights.size() ? weights[i] : 0;
            m_func[i] = std::isfinite(w) && w > 0 ? w : 0;
        }
        // --- Conditional CDFs per row, and the marginal CDF over the row sums ---------------
        m_cdf_cond.resize(size_t(nu + 1) * nv);
        m_cdf_marg.resize(size_t(nv) + 1);
        m_cdf_marg[0] = 0;
        for (int v = 0; v < nv; ++v) {
            Float *cdf = &m_cdf_cond[size_t(v) * (nu + 1)];
            cdf[0] = 0;
            for (int u = 0; u < nu; ++u) cdf[u + 1] = cdf[u] + m_func[size_t(v) * nu + u];
            const Float row_sum = cdf[nu];
            for (int u = 1; u <= nu; ++u) cdf[u] = row_sum > 0 ? cdf[u] / row_sum : Float(u) / nu;
            m_cdf_marg[v + 1] = m_cdf_marg[v] + row_sum;
        }
        m_sum = m_cdf_marg[nv];
        for (int v = 1; v <= nv; ++v)
            m_cdf_marg[v] = m_sum > 0 ? m_cdf_marg[v] / m_sum : Float(v) / nv;
    }

    int nu() const { return m_nu; }
    int nv() const { return m_nv; }
    /// Integral of the piecewise-constant weight function over the unit square (mean weight).
    Float integral() const { return m_nu > 0 && m_nv > 0 ? m_sum / (Float(m_nu) * m_nv) : 0; }
    /// False if every weight is zero (nothing can be sampled).
    bool valid() const { return m_sum > 0; }

    /// Maps a uniform point `u` of [0, 1)^2 to a point distributed as the weights, with its
    /// density in (u, v) area measure; pdf 0 if the distribution is empty.
    Sample sample(const Vec2 &u) const {
        Sample s;
        if (!valid()) return s;
        Float off_v = 0, off_u = 0;
        const int iv = sample_cdf(&m_cdf_marg[0], m_nv, u.y, off_v);
        const int iu = sample_cdf(&m_cdf_cond[size_t(iv) * (m_nu + 1)], m_nu, u.x, off_u);
        s.p = Vec2((iu + off_u) / m_nu, (iv + off_v) / m_nv);
        s.pdf = m_func[size_t(iv) * m_nu + iu] / integral();
        return s;
    }

    /// Density of `sample` at p in (u, v) area measure (0 outside the unit square).
    Float pdf(const Vec2 &p) const {
        if (!valid() || !(p.x >= 0 && p.x <= 1 && p.y >= 0 && p.y <= 1)) return 0;
        const int iu = std::min(int(p.x * m_nu), m_nu - 1);
        const int iv = std::min(int(p.y * m_nv), m_nv - 1);
        return m_func[size_t(iv) * m_nu + iu] / integral();
    }

private:
    /// Inverts a normalised CDF of n cells: the cell index and the offset within it in [0, 1).
    /// Cells of zero mass are never returned.
    static int sample_cdf(const Float *cdf, int n, Float u, Float &offset) {
        const Float *it = std::upper_bound(cdf + 1, cdf + n + 1, u);
        int i = std::clamp(int(it - cdf) - 1, 0, n - 1);
        while (i > 0 && cdf[i + 1] - cdf[i] <= 0) --i;
        while (i < n - 1 && cdf[i + 1] - cdf[i] <= 0) ++i;
        const Float mass = cdf[i + 1] - cdf[i];
        offset = mass > 0 ? std::clamp((u - cdf[i]) / mass, Float(0), Float(1) - 1e-12) : 0.5;
        return i;
    }

    int m_nu = 0, m_nv = 0;
    std::vector<Float> m_func;
    std::vector<Float> m_cdf_cond, m_cdf_marg;
    Float m_sum = 0;
};

} // namespace speculum
