#include "speculum/pathspace/path_sampler.h"
#include "speculum/core/parallel.h"
#include "speculum/core/rng.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/pathspace/sms.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"
#include "speculum/sensor/sensor.h"

#include <algorithm>
#include <cmath>

namespace speculum {

namespace {
/// Vertex cap per subpath for unbounded depth (as bdpt: Russian roulette ends paths first).
constexpr int UnboundedVertices = 256;
/// Bootstrap samples per parallel work item (fixed: the merge order never depends on threads).
constexpr uint64_t BootstrapChunk = 1024;
/// Power-heuristic weight of strategy s in {0, 1} against the other one of a path tracer with
/// next-event estimation (s = 1 needs t >= 2) [Veach97, Eq. 9.13 with beta = 2].
Float unidirectional_weight(const MisVertex *x, int n, int s, const StrategyOptions &opts) {
    auto valid = [&](int k) { return (k == 0 || n - k >= 2) && strategy_valid(x, n, k, opts); };
    if (!valid(s)) return 0;
    if (!valid(1 - s)) return 1;
    // p_1 / p_0 = pdf_light(x_0) / pdf_camera(x_0), with next-event estimation's density of x_0
    // (as strategy_density; ratios avoid the products' under- and overflow).
    double p1 = x[0].pdf_light, p0 = x[0].pdf_camera;
    if (n >= 3 && opts.sample_direct && x[0].pdf_direct > 0 && p1 > 0) p1 = x[0].pdf_direct;
    if (!(p0 > 0)) return s == 1 ? 1 : 0;
    if (!(p1 > 0)) return s == 0 ? 1 : 0;
    const double r2 = (p1 / p0) * (p1 / p0);
    if (!std::isfinite(r2)) return s == 1 ? 1 : 0;
    return Float(s == 0 ? 1 / (1 + r2) : r2 / (1 + r2));
}

} // namespace

BidirPathSampler::BidirPathSampler(const Scene &scene, const PathSamplerSettings &s)
    : m_scene(scene), m_settings(s) {
    if (s.sms && !s.unidirectional) {
        SmsSettings sms;
        sms.enabled = true;
        sms.max_trials = s.sms_max_trials;
        sms.probability = s.sms_probability;
        sms.max_depth = s.sms_max_depth;
        sms.interior = s.sms_interior;
        sms.max_specular = s.sms_max_specular;
        sms.hit_ratio = s.sms_hit_ratio;
        auto p = std::make_shared<SpecularManifoldSampler>(scene, sms);
        if (p->active()) m_sms = std::move(p);
    }
}

BidirPathSampler::Workspace BidirPathSampler::make_workspace() const {
    Workspace ws;
    const int d = m_settings.max_depth;
    ws.camera.reserve(d > 0 ? d + 1 : UnboundedVertices);
    ws.light.reserve(d > 0 ? d : UnboundedVertices);
    ws.full.resize(ws.camera.capacity() + ws.light.capacity());
    ws.mis.resize(ws.full.size());
    return ws;
}

double BidirPathSampler::crop_area() const {
    const Vec2i size = m_scene.sensor().film().crop_size();
    return double(size.x) * size.y;
}

Float BidirPathSampler::run(Sampler &cam_sampler, Sampler &light_sampler, Sampler &conn_sampler,
                            Workspace &ws, std::vector<PathSampleRecord> *out, int stop_s,
                            int stop_t, int *n_out, Spectrum *value_out,
                            const Vec2 *given_pos) const {
    if (out) out->clear();
    if (n_out) *n_out = 0;
    const Film &film = m_scene.sensor().film();
    const Vec2i off = film.crop_offset(), size = film.crop_size();
    const int d = m_settings.max_depth;

    // Film position uniform over the crop window, then the two subpaths (as bdpt.cpp).
    Vec2 film_pos;
    if (given_pos) {
        film_pos = *given_pos;
    } else {
        const Vec2 u = cam_sampler.next_2d();
        film_pos = Vec2(off.x + u.x * size.x, off.y + u.y * size.y);
    }
    WalkSettings cam_cfg, light_cfg;
    cam_cfg.max_vertices = d > 0 ? d + 1 : UnboundedVertices;
    light_cfg.max_vertices = d > 0 ? d : UnboundedVertices;
    cam_cfg.rr_depth = light_cfg.rr_depth = m_settings.rr_depth;
    const bool uni = m_settings.unidirectional;
    if (uni) light_cfg.max_vertices = 1; // s <= 1: an emitter point at most
    const int nc = camera_subpath(m_scene, cam_sampler, film_pos, cam_cfg, ws.camera);
    const int nl = light_subpath(m_scene, light_sampler, light_cfg, ws.light);
    const int full_cap = nc + std::max(nl + 1, SmsMaxSpecular + 1);
    if (int(ws.full.size()) < full_cap) ws.full.resize(full_cap);
    if (ws.mis.size() < ws.full.size()) ws.mis.resize(ws.full.size());

    StrategyOptions opts;
    opts.light_image = m_settings.light_image;
    opts.sample_direct = m_settings.sample_direct;
    opts.sms_partition = m_sms != nullptr;
    opts.sms_max_depth = m_settings.sms_max_depth;
    opts.sms_interior = m_sms && m_sms->settings().interior;
    opts.sms_max_specular = m_sms ? m_sms->light_end_specular() : 1;
    opts.sms_hit_ratio = m_sms ? m_sms->settings().hit_ratio : 0;
    Float total = 0;
    // The specular chains left to the direct pass: s = 0 with z_1 .. z_{t-2} specular, i.e.
    // t - 2 <= chain_end, the count of the camera subpath's leading specular vertices.
    const bool exclude_spec_direct = m_settings.exclude_specular_direct && !m_scene.has_media();
    int chain_end = -1;
    if (m_settings.exclude_chains && !m_scene.has_media()) {
        chain_end = 0;
        while (chain_end + 1 < nc && ws.camera[chain_end + 1].delta) ++chain_end;
    }
    // Light-image strategies (t = 1) estimate a pixel with the whole film's pixel count over the
    // number of samples (the sensor's importance is normalised over the whole image plane), the
    // others with the crop window's: with a crop window a t = 1 value is scaled by film / window
    // pixels to be commensurable, and one outside the window is no sample of it.
    const Vec2i full = film.size();
    const Float light_image_scale = Float(double(full.x) * full.y / (double(size.x) * size.y));
    auto in_window = [&](const Vec2 &p) {
        return p.x >= off.x && p.y >= off.y && p.x < off.x + size.x && p.y < off.y + size.y;
    };
    // Appends a nonzero record of strategy (s, t) (finite and non-negative; else counted).
    auto record = [&](const Connection &c, int s, int t) {
        if (t == 1 && !in_window(c.film_pos)) return;
        const Spectrum v = c.value * c.weight * (t == 1 ? light_image_scale : Float(1));
        if (v.is_black()) return;
        if (!v.is_finite() || v.has_negative()) {
            ++ws.invalid;
            return;
        }
        total += v.luminance();
        if (out) out->push_back({t == 1 ? c.film_pos : film_pos, v, s, t});
    };
    for (int t = 1; t <= nc; ++t) {
        for (int s = 0; s <= nl; ++s) {
            const int edges = s + t - 1;
            if (edges < 1 || (d > 0 && edges > d)) continue;
            if (t == 1 && !m_settings.light_image) continue;
            // Without media the depth is the edge count; with media crossings may make a
            // short strategy deep enough (checked on the connection below).
            if (m_settings.exclude_direct && edges <= 2 && !m_scene.has_media()) continue;
            if (s == 0 && edges >= 3 && t - 2 <= chain_end) continue;
            if (uni && (s > 1 || t < 2)) continue;
            const bool stop = s == stop_s && t == stop_t;
            Connection c =
                connect(m_scene, conn_sampler, ws.light, s, ws.camera, t, m_settings.sample_direct,
                        opts, uni ? ws.mis.data() : nullptr, stop ? ws.full.data() : nullptr);
            if (uni && c.valid) c.weight = unidirectional_weight(ws.mis.data(), s + t, s, opts);
            // maxDepth (and the direct component's depth) count index-matched crossings in
            // media (Connection::depth, as Mitsuba).
            if (c.valid && ((d > 0 && c.depth > d) || (m_settings.exclude_direct && c.depth <= 2)))
                c.valid = false;
            if (stop) {
                const bool ok = c.valid && c.weight > 0 && !c.value.is_black() &&
                                c.value.is_finite() && !c.value.has_negative() &&
                                (t != 1 || in_window(c.film_pos));
                const Spectrum value = c.value * (t == 1 ? light_image_scale : Float(1));
                if (ok && n_out) *n_out = s + t;
                if (ok && value_out) *value_out = value;
                return ok ? (value * c.weight).luminance() : 0;
            }
            if (!c.valid || c.weight == 0) continue;
            if (s == 0 && t == 3 && exclude_spec_direct && ws.camera[1].delta) continue;
            record(c, s, t);
        }
        // The SMS strategy through z_{t-1} with k specular vertices: t + k + 1 vertices, t + k
        // edges; with t = 1 (k = 1) the chain from the lens, L S E, whose value splats as a
        // t = 1 connection's. That one is direct (2 edges): not solved when the direct paths are
        // left out (sample and rebuild skip it alike, so the replay holds).
        const bool sms_here = t >= 2 || (m_settings.light_image && !m_settings.exclude_direct &&
                                         !exclude_spec_direct);
        const int kmax = m_sms && sms_here ? (t == 1 ? 1 : m_sms->light_end_specular()) : 0;
        for (int k = 1; k <= kmax && (d <= 0 || t + k <= d); ++k) {
            const int label = sms_light_end_label(k);
            const bool stop = stop_s == label && stop_t == t;
            Connection c =
                m_sms->connect(conn_sampler, ws.camera, t, k, stop ? ws.full.data() : nullptr);
            if (stop) {
                const Spectrum value = c.value * (t == 1 ? light_image_scale : Float(1));
                const bool ok = c.valid && !value.is_black() && value.is_finite() &&
                                !value.has_negative() && (t != 1 || in_window(c.film_pos));
                if (ok && n_out) *n_out = t + k + 1;
                if (ok && value_out) *value_out = value;
                return ok ? value.luminance() : 0;
            }
            if (c.valid) record(c, label, t);
        }
        // The interior SMS strategy through y_{s-1} and z_{t-1}: s + t + 1 vertices (never
        // direct: at least 6 edges).
        for (int s = 3; opts.sms_interior && s <= nl && (d <= 0 || s + t <= d); ++s) {
            const int label = sms_interior_label(s);
            const bool stop = stop_s == label && stop_t == t;
            Connection c = m_sms->connect_interior(conn_sampler, ws.light, s, ws.camera, t,
                                                   stop ? ws.full.data() : nullptr);
            if (stop) {
                const bool ok = c.valid && !c.value.is_black() && c.value.is_finite() &&
                                !c.value.has_negative();
                if (ok && n_out) *n_out = s + t + 1;
                if (ok && value_out) *value_out = c.value;
                return ok ? c.value.luminance() : 0;
            }
            if (c.valid) record(c, label, t);
        }
    }
    return total;
}

Float BidirPathSampler::sample(Sampler &sampler, Workspace &ws,
                               std::vector<PathSampleRecord> &out) const {
    return run(sampler, sampler, sampler, ws, &out, -1, -1, nullptr, nullptr);
}

Float BidirPathSampler::sample(Sampler &camera, Sampler &light, Sampler &connection, Workspace &ws,
                               std::vector<PathSampleRecord> &out) const {
    return run(camera, light, connection, ws, &out, -1, -1, nullptr, nullptr);
}

Float BidirPathSampler::sample_at(Sampler &sampler, const Vec2 &film_pos, Workspace &ws,
                                  std::vector<PathSampleRecord> &out) const {
    return run(sampler, sampler, sampler, ws, &out, -1, -1, nullptr, nullptr, &film_pos);
}

int BidirPathSampler::rebuild_at(Sampler &sampler, const Vec2 &film_pos, Workspace &ws, int s,
                                 int t, Spectrum *value) const {
    if ((s < 0 && !is_sms_light_end_label(s) && !is_sms_interior_label(s)) || t < 1) return 0;
    int n = 0;
    run(sampler, sampler, sampler, ws, nullptr, s, t, &n, value, &film_pos);
    return n;
}

int BidirPathSampler::rebuild(Sampler &sampler, Workspace &ws, int s, int t,
                              Spectrum *value) const {
    return rebuild(sampler, sampler, sampler, ws, s, t, value);
}

int BidirPathSampler::rebuild(Sampler &camera, Sampler &light, Sampler &connection, Workspace &ws,
                              int s, int t, Spectrum *value) const {
    if ((s < 0 && !is_sms_light_end_label(s) && !is_sms_interior_label(s)) || t < 1) return 0;
    int n = 0;
    run(camera, light, connection, ws, nullptr, s, t, &n, value);
    return n;
}

void seed_sampler_start(Sampler &sampler, uint64_t seed, uint64_t index) {
    // A "pixel" per 2^31 samples and a salted seed: disjoint from the render's pixel streams.
    sampler.start(mix_bits(seed ^ 0xb0075a3bULL),
                  Vec2i(int(index & 0x7fffffff), int((index >> 31) & 0x7fffffff)), 0);
}

Vec2 stratified_film_position(uint64_t index, const Vec2i &offset, const Vec2i &size,
                              uint64_t key, const Vec2 &u) {
    const uint64_t w = uint64_t(size.x), P = w * uint64_t(size.y);
    const uint64_t pixel =
        permute_index(uint32_t(index % P), uint32_t(P), mix_bits(key ^ (index / P)));
    return Vec2(Float(offset.x + int(pixel % w)) + u.x, Float(offset.y + int(pixel / w)) + u.y);
}

Bootstrap bootstrap(const BidirPathSampler &ps, uint64_t count, uint64_t seed, bool per_strategy,
                    int threads, const RecordFilter &keep) {
    struct Chunk {
        double sum = 0, excluded = 0;
        uint64_t invalid = 0;
        std::vector<PathSeed> candidates;
    };
    const uint64_t chunks = (count + BootstrapChunk - 1) / BootstrapChunk;
    std::vector<Chunk> results(chunks);
    parallel_for(threads, 0, chunks, [&](uint64_t c) {
        IndependentSampler sampler(1);
        auto ws = ps.make_workspace();
        std::vector<PathSampleRecord> records;
        Chunk &r = results[c];
        const uint64_t end = std::min(count, (c + 1) * BootstrapChunk);
        for (uint64_t i = c * BootstrapChunk; i < end; ++i) {
            seed_sampler_start(sampler, seed, i);
            const Float lum = ps.sample(sampler, ws, records);
            if (keep && per_strategy) {
                for (const PathSampleRecord &rec : records) {
                    const Float l = rec.value.luminance();
                    if (!(l > 0)) continue;
                    if (!keep(ws, rec)) {
                        r.excluded += l;
                        continue;
                    }
                    r.sum += l;
                    r.candidates.push_back({i, l, rec.s, rec.t});
                }
                continue;
            }
            r.sum += lum;
            if (per_strategy) {
                for (const PathSampleRecord &rec : records)
                    if (const Float l = rec.value.luminance(); l > 0)
                        r.candidates.push_back({i, l, rec.s, rec.t});
            } else if (lum > 0) {
                r.candidates.push_back({i, lum, -1, -1});
            }
        }
        r.invalid = ws.invalid;
    });
    Bootstrap b;
    b.samples = count;
    double sum = 0, excluded = 0;
    for (Chunk &r : results) {
        sum += r.sum;
        excluded += r.excluded;
        b.invalid += r.invalid;
        b.candidates.insert(b.candidates.end(), r.candidates.begin(), r.candidates.end());
    }
    b.mean_luminance = count > 0 ? sum / double(count) : 0;
    b.excluded_luminance = count > 0 ? excluded / double(count) : 0;
    return b;
}

namespace {
/// An index drawn from the unnormalised cumulative sums `cdf` (non-empty).
size_t draw_from_cdf(const std::vector<double> &cdf, PCG32 &rng) {
    const double u = rng.next_double() * cdf.back();
    const size_t i = size_t(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin());
    return std::min(i, cdf.size() - 1);
}
} // namespace

std::vector<PathSeed> select_seeds(const Bootstrap &b, size_t k, uint64_t rng_seed) {
    std::vector<PathSeed> seeds;
    if (b.candidates.empty() || k == 0) return seeds;
    std::vector<double> cdf(b.candidates.size());
    double acc = 0;
    for (size_t i = 0; i < cdf.size(); ++i) cdf[i] = acc += b.candidates[i].luminance;
    PCG32 rng(mix_bits(rng_seed ^ 0x5e1ec7ULL), rng_seed);
    seeds.reserve(k);
    for (size_t j = 0; j < k; ++j) seeds.push_back(b.candidates[draw_from_cdf(cdf, rng)]);
    return seeds;
}

SeedReservoir::SeedReservoir(size_t k, uint64_t seed)
    : m_k(k), m_rng(mix_bits(seed ^ 0x7e5eULL), seed) {}

void SeedReservoir::add(const PathSeed &c) {
    if (!(c.luminance > 0) || m_k == 0) return;
    const bool first = m_slots.empty();
    m_total += c.luminance;
    if (!first && !(m_next.front().first <= m_total)) return; // the common case: no slot taken
    auto uniform_open = [&] { return 1 - m_rng.next_double(); }; // (0, 1]
    auto later = [](const std::pair<double, uint32_t> &a, const std::pair<double, uint32_t> &b) {
        return a.first > b.first;
    };
    if (first) {
        m_slots.assign(m_k, c);
        m_next.resize(m_k);
        for (size_t j = 0; j < m_k; ++j) m_next[j] = {m_total / uniform_open(), uint32_t(j)};
        std::make_heap(m_next.begin(), m_next.end(), later);
    } else {
        while (m_next.front().first <= m_total) {
            std::pop_heap(m_next.begin(), m_next.end(), later);
            auto &[threshold, j] = m_next.back();
            m_slots[j] = c;
            threshold = m_total / uniform_open();
            std::push_heap(m_next.begin(), m_next.end(), later);
        }
    }
}

std::vector<std::pair<uint32_t, PathSeed>> merge_seed_draws(const std::vector<SeedDraws> &parts,
                                                            size_t k, uint64_t rng_seed) {
    std::vector<std::pair<uint32_t, PathSeed>> out;
    std::vector<double> cdf;
    std::vector<uint32_t> which;
    double acc = 0;
    for (size_t p = 0; p < parts.size(); ++p) {
        if (!(parts[p].total > 0) || parts[p].draws.empty()) continue;
        cdf.push_back(acc += parts[p].total);
        which.push_back(uint32_t(p));
    }
    if (cdf.empty() || k == 0) return out;
    PCG32 rng(mix_bits(rng_seed ^ 0x3e76eULL), rng_seed);
    out.reserve(k);
    for (size_t j = 0; j < k; ++j) {
        const size_t i = draw_from_cdf(cdf, rng);
        const std::vector<PathSeed> &d = parts[which[i]].draws;
        out.emplace_back(which[i], d[j % d.size()]);
    }
    return out;
}

} // namespace speculum
