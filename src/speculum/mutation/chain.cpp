#include "speculum/mutation/chain.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"
#include "speculum/sensor/sensor.h"

#include <cmath>

namespace speculum {

namespace {

/// Whether a path lands in the film's crop window (always, without a crop). With a crop the
/// chains' target is f restricted to the window: the seeds come from the window only, so a
/// chain that could leave it would carry energy out that no chain brings in (erpt), and mlt's
/// normalisation b is the window's mean (its image was 20 % too dark on a quarter window).
bool in_crop_window(const Scene &scene, const Path &y) {
    const Film &film = scene.sensor().film();
    const Vec2i off = film.crop_offset(), size = film.crop_size();
    if (off.x == 0 && off.y == 0 && size == film.size()) return true;
    const Vec2 p = y.film_pos();
    return p.x >= off.x && p.y >= off.y && p.x < off.x + size.x && p.y < off.y + size.y;
}

} // namespace

std::vector<std::string> MutatorSet::names() const {
    std::vector<std::string> r;
    for (const auto &m : mutators) r.emplace_back(m->name());
    return r;
}

bool MutationChain::start(const Scene &scene, const PathVertex *v, int n) {
    m_cur = 0;
    m_pending = 0;
    m_started = m_paths[0].assign(scene, v, n) && m_paths[0].luminance() > 0;
    return m_started;
}

void MutationChain::release() {
    for (Path &p : m_paths) {
        p.x.clear();
        p.x.shrink_to_fit();
        p.n = 0;
    }
    m_started = false;
}

MutationChain::Decision MutationChain::propose(const Scene &scene, Sampler &rng, MutatorSet &set) {
    Decision d;
    const size_t k = set.mutators.size();
    if (!m_started || k == 0) return d;
    if (m_counters.size() != k) m_counters.assign(k, {});
    const Path &x = current();
    Path &y = m_paths[1 - m_cur];

    // --- Choose a mutator by suitability in x ---------------------------------------------
    m_suit.resize(k);
    Float total = 0;
    for (size_t i = 0; i < k; ++i) total += m_suit[i] = set.mutators[i]->suitability(x);
    if (!(total > 0)) {
        ++m_stuck; // Mitsuba: "a path that could never be mutated"
        return d;
    }
    const Float u = rng.next_1d() * total;
    size_t idx = 0;
    for (Float acc = m_suit[0]; idx + 1 < k && u >= acc; acc += m_suit[++idx]) {
    }
    // Guard against round-off landing on an unsuitable mutator.
    while (m_suit[idx] <= 0) idx = (idx + 1) % k;
    Mutator &mut = *set.mutators[idx];
    ChainCounters &cnt = m_counters[idx];
    ++cnt.proposed;
    const Float p_x = m_suit[idx] / total;

    // --- Propose and evaluate both directions -----------------------------------------------
    MutationRecord rec;
    rec.kind = int(idx);
    if (!mut.sample(scene, rng, x, y, rec) || !(y.luminance() > 0) || !in_crop_window(scene, y)) {
        ++cnt.invalid;
        return d;
    }
    // A restricted target f * 1_R: zero outside R.
    if (m_region && !m_region->contains(y)) {
        ++cnt.invalid;
        ++m_outside;
        return d;
    }
    Float total_y = 0;
    for (size_t i = 0; i < k; ++i) total_y += set.mutators[i]->suitability(y);
    const Float p_y = total_y > 0 ? mut.suitability(y) / total_y : 0;
    const Float q_xy = mut.Q(scene, x, y, rec) * p_x;
    const MutationRecord rev = mut.reverse(x, y, rec);
    const Float q_yx = mut.Q(scene, y, x, rev) * p_y;
    // Mitsuba's guard: acceptance 0 when Q_xy is 0, negative or not finite.
    if (!(q_xy > 0) || !std::isfinite(q_xy) || !(q_yx >= 0) || !std::isfinite(q_yx)) {
        ++cnt.invalid;
        return d;
    }
    d.valid = true;
    d.a = std::min<Float>(1, q_yx / q_xy);
    d.accept = d.a >= 1 || rng.next_1d() < d.a;
    if (d.accept) ++cnt.accepted;
    return d;
}

} // namespace speculum
