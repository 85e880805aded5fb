#include "speculum/integrator/markov_driver.h"
#include "speculum/bsdf/bsdf.h"
#include "speculum/core/distributed.h"
#include "speculum/core/log.h"
#include "speculum/core/parallel.h"
#include "speculum/core/progress.h"
#include "speculum/integrator/path/path.h"
#include "speculum/integrator/bdpt/bdpt.h"
#include "speculum/pathspace/sms.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"
#include "speculum/sensor/sensor.h"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>

namespace speculum {

// --- ChainSplatter ---------------------------------------------------------------------------

ChainSplatter::ChainSplatter(const Film &film)
    : m_filter(&film.filter()), m_off(film.crop_offset()), m_size(film.crop_size()),
      m_data(size_t(m_size.x) * m_size.y * 3, 0.0) {
    const double sum = filter_integral(*m_filter); // the 2D integral is its square
    m_norm = sum > 0 ? 1 / (sum * sum) : 0;
}

void ChainSplatter::splat(const Vec2 &pos, const Spectrum &v) {
    if (!v.is_finite() || v.has_negative()) {
        ++m_invalid;
        return;
    }
    if (v.is_black()) return;
    const Float r = m_filter->radius();
    const Float px = pos.x - 0.5 - m_off.x, py = pos.y - 0.5 - m_off.y;
    const int x0 = std::max(0, int(std::ceil(px - r))),
              x1 = std::min(m_size.x - 1, int(std::floor(px + r)));
    const int y0 = std::max(0, int(std::ceil(py - r))),
              y1 = std::min(m_size.y - 1, int(std::floor(py + r)));
    for (int y = y0; y <= y1; ++y) {
        const double wy = m_filter->eval(y - py) * m_norm;
        if (wy == 0) continue;
        for (int x = x0; x <= x1; ++x) {
            const double w = wy * m_filter->eval(x - px);
            if (w == 0) continue;
            double *d = &m_data[(size_t(y) * m_size.x + x) * 3];
            for (int c = 0; c < 3; ++c) d[c] += w * v[c];
        }
    }
}

void ChainSplatter::clear() {
    std::fill(m_data.begin(), m_data.end(), 0.0);
    m_invalid = 0;
}

// --- MarkovResult ----------------------------------------------------------------------------

Image MarkovResult::image(double scale) const {
    Image img(size.x, size.y);
    for (int y = 0; y < size.y; ++y)
        for (int x = 0; x < size.x; ++x) {
            const double *d = &sums[(size_t(y) * size.x + x) * 3];
            const double g = (gain_x.empty() ? 1.0 : gain_x[size_t(x)]) *
                             (gain_y.empty() ? 1.0 : gain_y[size_t(y)]);
            img.set_rgb(x, y, Spectrum(d[0], d[1], d[2]) * (scale * g));
        }
    return img;
}

double MarkovResult::mean_luminance() const {
    const size_t n = size_t(size.x) * size.y;
    if (n == 0) return 0;
    double sum = 0;
    for (size_t i = 0; i < n; ++i)
        sum += Spectrum(sums[3 * i], sums[3 * i + 1], sums[3 * i + 2]).luminance();
    return sum / double(n);
}

// --- The driver ------------------------------------------------------------------------------

MarkovResult run_markov_chains(const Scene &scene, const RenderOptions &opts,
                               const MarkovWork &work, MarkovChains &chains) {
    const Film &film = scene.sensor().film();
    MarkovResult res;
    res.size = film.crop_size();
    // The chains' target is restricted to the crop window (mutation/chain.cpp), which is
    // therefore the splats' domain.
    res.gain_x = splat_edge_gain(film.filter(), 0, res.size.x, res.size.x);
    res.gain_y = splat_edge_gain(film.filter(), 0, res.size.y, res.size.y);
    const size_t pixels = size_t(res.size.x) * res.size.y;
    res.sums.assign(pixels * 3, 0.0);
    if (work.chains == 0) return res;

    // Work units: a fixed count from the chain count and the film size (at most ~256 MB of
    // unit buffers, at most 64 units), never from the thread count.
    const uint64_t budget_units = std::max<uint64_t>(1, (uint64_t(256) << 20) / (pixels * 24 + 1));
    const uint64_t units = std::min<uint64_t>({work.chains, 64, budget_units});
    const uint64_t per_unit = (work.chains + units - 1) / units;
    // Distributed renders: unit u runs on rank u mod N (all units with one rank).
    std::vector<uint64_t> my_units;
    for (uint64_t u = uint64_t(dist::rank()); u < units; u += uint64_t(dist::size()))
        my_units.push_back(u);
    std::vector<ChainSplatter> splatters(units, ChainSplatter(film));

    const bool timed = opts.time_limit > 0;
    const uint64_t limit = work.steps_per_chain > 0 ? work.steps_per_chain : UINT64_MAX;
    if (!timed && work.steps_per_chain == 0) return res;
    // Without a time limit one round does everything (unless round_steps says otherwise).
    // With one, rounds adapt to the measured speed: the first is short, the next ones take
    // about a twentieth of the budget (at least 0.1 s, at most what remains).
    const bool adaptive = timed && work.round_steps == 0;
    uint64_t round = work.round_steps > 0 ? work.round_steps : timed ? 64 : limit;
    // Partial images (distributed renders): rounds of at most the exchange interval with a time
    // limit; without one, 64 rounds of equal steps (a split by step counts only, so a fixed
    // seed still gives the same chains).
    const bool partials = opts.on_partial && opts.partial_interval > 0 && work.develop;
    if (partials && !timed && work.round_steps == 0) round = std::max<uint64_t>(16, limit / 64);
    double last_partial = 0;

    const uint64_t total =
        (work.steps_per_chain > 0 ? work.chains * work.steps_per_chain : 0) /
        uint64_t(dist::size());
    ProgressReporter progress("Rendering", total, "mutations", opts.time_limit, opts.progress);
    const auto start = std::chrono::steady_clock::now();
    auto elapsed = [&] {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    };
    auto cancelled = [&] { return opts.cancel && opts.cancel->load(); };

    ThreadArena arena(opts.threads);
    std::atomic<uint64_t> steps{0};
    uint64_t done = 0; // steps per chain so far
    bool stop = false;
    while (done < limit && !stop) {
        const uint64_t n = std::min(round, limit - done);
        arena.parallel_for(0, my_units.size(), [&](uint64_t i) {
            const uint64_t u = my_units[i];
            const uint64_t c0 = u * per_unit, c1 = std::min(work.chains, c0 + per_unit);
            for (uint64_t c = c0; c < c1; ++c) {
                if (cancelled()) return;
                chains.advance(c, n, splatters[u]);
                steps += n;
                progress.add(n);
            }
        });
        done += n;
        if (adaptive) {
            const double now = elapsed(), per_step = now / double(done);
            const double left = opts.time_limit - now;
            double target = std::min(left, std::max(0.1, opts.time_limit / 20));
            if (partials) target = std::min(target, opts.partial_interval);
            round = std::max<uint64_t>(16, uint64_t(target / std::max(per_step, 1e-12)));
        }
        if (partials && !cancelled() && elapsed() - last_partial >= opts.partial_interval) {
            MarkovResult part;
            part.size = res.size;
            part.gain_x = res.gain_x;
            part.gain_y = res.gain_y;
            part.sums.assign(pixels * 3, 0.0);
            for (uint64_t u : my_units)
                for (size_t i = 0; i < part.sums.size(); ++i)
                    part.sums[i] += splatters[u].data()[i];
            part.steps = steps.load();
            part.steps_per_chain = done;
            if (part.steps > 0) opts.on_partial(work.develop(part), double(part.steps));
            last_partial = elapsed();
        }
        if (cancelled()) {
            res.cancelled = true;
            stop = true;
        } else if (timed && elapsed() >= opts.time_limit && done < limit) {
            res.time_limited = true;
            stop = true;
        }
    }

    // Finish every chain (its pending splat), then sum the units in order.
    {
        arena.parallel_for(0, my_units.size(), [&](uint64_t i) {
            const uint64_t u = my_units[i];
            const uint64_t c0 = u * per_unit, c1 = std::min(work.chains, c0 + per_unit);
            for (uint64_t c = c0; c < c1; ++c) chains.finish(c, splatters[u]);
        });
    }
    for (uint64_t u : my_units) {
        const ChainSplatter &s = splatters[u];
        for (size_t i = 0; i < res.sums.size(); ++i) res.sums[i] += s.data()[i];
        res.invalid += s.invalid();
    }
    progress.finish();
    res.steps = steps.load();
    // Distributed renders: every rank's sums and counts (summed at rank 0 in rank order).
    if (dist::distributed()) {
        res.sums.push_back(double(res.steps));
        res.sums.push_back(double(res.invalid));
        dist::allreduce_sum(res.sums);
        res.invalid = uint64_t(res.sums.back());
        res.sums.pop_back();
        res.steps = uint64_t(res.sums.back());
        res.sums.pop_back();
    }
    res.steps_per_chain = done;
    res.seconds = elapsed();
    return res;
}

// --- The bootstrap over the ranks ------------------------------------------------------------

namespace {
/// Bits of a candidate's index below its rank (bootstrap_over_ranks).
constexpr int RankShift = 48;
constexpr uint64_t IndexMask = (uint64_t(1) << RankShift) - 1;
} // namespace

Bootstrap bootstrap_over_ranks(uint64_t count, uint64_t seed,
                               const std::function<Bootstrap(uint64_t, uint64_t)> &local) {
    if (!dist::distributed()) return local(count, seed);
    const int r = dist::rank();
    const auto [lo, hi] = dist::share(count, r);
    Bootstrap mine = local(hi - lo, dist::rank_seed(seed, r));
    double sums[3] = {mine.mean_luminance * double(mine.samples), double(mine.invalid),
                      mine.excluded_luminance * double(mine.samples)};
    dist::allreduce_sum(sums, 3);
    std::vector<uint8_t> bytes(mine.candidates.size() * sizeof(PathSeed));
    for (PathSeed &c : mine.candidates) c.index |= uint64_t(r) << RankShift;
    if (!bytes.empty()) std::memcpy(bytes.data(), mine.candidates.data(), bytes.size());
    Bootstrap b;
    b.samples = count;
    b.mean_luminance = count > 0 ? sums[0] / double(count) : 0;
    b.invalid = uint64_t(sums[1]);
    b.excluded_luminance = count > 0 ? sums[2] / double(count) : 0;
    for (const std::vector<uint8_t> &part : dist::allgather(bytes)) {
        const size_t n = part.size() / sizeof(PathSeed);
        const size_t at = b.candidates.size();
        b.candidates.resize(at + n);
        if (n) std::memcpy(b.candidates.data() + at, part.data(), n * sizeof(PathSeed));
    }
    return b;
}

Bootstrap bootstrap_over_ranks(const BidirPathSampler &ps, uint64_t count, uint64_t seed,
                               bool per_strategy, int threads, const RecordFilter &keep) {
    return bootstrap_over_ranks(count, seed, [&](uint64_t n, uint64_t s) {
        return bootstrap(ps, n, s, per_strategy, threads, keep);
    });
}

void replay_seed_start(Sampler &sampler, uint64_t seed, uint64_t index) {
    seed_sampler_start(sampler, dist::rank_seed(seed, int(index >> RankShift)), index & IndexMask);
}

// --- Direct illumination ---------------------------------------------------------------------

namespace {
Image direct_result(RenderResult r, const Scene &scene, double *spp_out,
                    const char *what = "direct pass") {
    const Vec2i size = scene.sensor().film().crop_size();
    const double spp = double(r.samples) / (double(size.x) * size.y);
    log_info("{}: {:.1f} spp in {:.2f} s", what, spp, r.seconds);
    if (spp_out) *spp_out = spp;
    return std::move(r.image);
}

/// The radiance along camera ray `ray` that specular chains carry (DirectChains): the ray
/// followed through specular vertices only. The emission it reaches after two of them or more
/// (3 edges or more; the shorter paths are the depth-2 pass's) is the s = 0 estimate, the one
/// strategy that samples these paths, MIS weight 1. A smooth lobe ends it: that path belongs
/// to the chains.
Spectrum specular_chain_radiance(const Scene &scene, Sampler &sampler, Ray ray,
                                 const DirectChains &cfg) {
    const BSDFContext ctx{TransportMode::Radiance};
    const Emitter *env = scene.environment();
    Spectrum L, throughput(1);
    Float eta = 1;
    SurfaceInteraction si;
    for (int edges = 1;; ++edges) {
        const bool hit = scene.intersect(ray, si);
        if (edges >= 3) {
            if (!hit && env) L += throughput * env->eval_environment(ray.d);
            if (hit && si.emitter()) L += throughput * si.emitter()->eval(si, si.wi);
        }
        if (!hit || (cfg.max_depth > 0 && edges >= cfg.max_depth)) break;
        const BSDF *bsdf = si.bsdf();
        if (!bsdf) break;
        const Float u_lobe = sampler.next_1d();
        const Vec2 u = sampler.next_2d();
        const auto bs = bsdf->sample(ctx, si, si.to_local(si.wi), u_lobe, u);
        // The seed walk's classification of a specular vertex (pathspace/walk.cpp).
        if (!bs || bs->measure != Measure::Discrete) break;
        throughput *= bs->weight;
        eta *= bs->eta;
        if (edges >= cfg.rr_depth) { // Russian roulette as the path tracer's
            const Float q = std::min(throughput.max_component() * eta * eta, Float(0.95));
            if (!(sampler.next_1d() < q)) break;
            throughput = throughput / q;
        }
        ray = si.spawn_ray(si.to_world(bs->wo));
    }
    return L;
}

/// The specular chains' estimate at film position `pos` (full-film pixel coordinates).
Spectrum specular_chain_sample(const Scene &scene, Sampler &sampler, const Vec2 &pos,
                               const DirectChains &cfg) {
    const Vec2 u_lens = sampler.next_2d();
    const auto cs = scene.sensor().sample_ray(pos, u_lens);
    if (!cs) return Spectrum(0);
    return cs->weight * specular_chain_radiance(scene, sampler, cs->ray, cfg);
}

/// The chain pass as driver chains: chain c is crop pixel pi(c) (a fixed pseudo-random
/// permutation, so that the pixels given more samples spread over the driver's work units);
/// each step takes m_j samples uniform in pixel j, each splatted (filter of unit integral) with
/// weight 1 / m_j. Film positions then have density m_j per unit area and step in pixel j and
/// the splat estimator, scaled by 1 / steps per chain, is unbiased for any m_j >= 1.
class SpecularChainPass final : public MarkovChains {
public:
    SpecularChainPass(const Scene &scene, const DirectChains &cfg, uint64_t seed,
                      std::vector<uint32_t> per_step)
        : m_scene(scene), m_cfg(cfg), m_seed(seed), m_per_step(std::move(per_step)),
          m_done(m_per_step.size(), 0) {
        const Film &film = scene.sensor().film();
        m_off = film.crop_offset();
        m_size = film.crop_size();
    }
    uint32_t pixel(uint64_t chain) const {
        return permute_index(uint32_t(chain), uint32_t(m_per_step.size()), m_seed ^ 0x9e77);
    }
    void advance(uint64_t chain, uint64_t steps, ChainSplatter &out) override {
        const uint32_t j = pixel(chain);
        const uint32_t m = m_per_step[j];
        const Vec2i px(int(j % uint32_t(m_size.x)), int(j / uint32_t(m_size.x)));
        const Float w = Float(1) / Float(m);
        IndependentSampler sampler(1);
        for (uint64_t k = 0; k < steps * m; ++k) {
            const uint64_t index = m_done[chain]++;
            sampler.start(mix_bits(m_seed ^ (index >> 32)), px, uint32_t(index));
            const Vec2 u = sampler.next_2d();
            const Vec2 pos(Float(m_off.x + px.x) + u.x, Float(m_off.y + px.y) + u.y);
            const Spectrum v = specular_chain_sample(m_scene, sampler, pos, m_cfg);
            if (!v.is_black()) out.splat(pos, v * w);
        }
    }

private:
    const Scene &m_scene;
    DirectChains m_cfg;
    uint64_t m_seed;
    std::vector<uint32_t> m_per_step;
    std::vector<uint64_t> m_done;
    Vec2i m_off, m_size;
};

/// Samples per step of each crop pixel (SpecularChainPass) from a pilot of `pilot_spp` samples
/// per pixel (its own streams; the pass does not reuse them, so the allocation, a function of
/// the pilot alone, leaves the pass unbiased): pixels within one pixel of one where the pilot
/// found a chain get m samples per step, the others 1, with m such that they take about
/// three quarters of the samples. `selected_out`: how many pixels got m.
std::vector<uint32_t> chain_pass_allocation(const Scene &scene, const DirectChains &cfg,
                                            uint64_t seed, int threads, int pilot_spp,
                                            uint64_t *selected_out) {
    const Film &film = scene.sensor().film();
    const Vec2i off = film.crop_offset(), size = film.crop_size();
    const size_t P = size_t(size.x) * size_t(size.y);
    std::vector<char> found(P, 0);
    parallel_for(threads, 0, uint64_t(size.y), [&](uint64_t y) {
        IndependentSampler sampler(1);
        for (int x = 0; x < size.x; ++x)
            for (int k = 0; k < pilot_spp && !found[y * size.x + x]; ++k) {
                sampler.start(seed, Vec2i(x, int(y)), uint32_t(k));
                const Vec2 u = sampler.next_2d();
                const Vec2 pos(Float(off.x + x) + u.x, Float(off.y + int(y)) + u.y);
                if (!specular_chain_sample(scene, sampler, pos, cfg).is_black())
                    found[y * size.x + x] = 1;
            }
    });
    std::vector<char> near(P, 0);
    uint64_t selected = 0;
    for (int y = 0; y < size.y; ++y)
        for (int x = 0; x < size.x; ++x) {
            bool any = false;
            for (int dy = -1; dy <= 1 && !any; ++dy)
                for (int dx = -1; dx <= 1 && !any; ++dx) {
                    const int xx = x + dx, yy = y + dy;
                    any = xx >= 0 && yy >= 0 && xx < size.x && yy < size.y &&
                          found[size_t(yy) * size.x + xx];
                }
            near[size_t(y) * size.x + x] = any;
            selected += any;
        }
    if (selected_out) *selected_out = selected;
    const uint32_t m =
        selected == 0 ? 1
                      : uint32_t(std::clamp<uint64_t>(3 * (P - selected) / selected, 1, 4096));
    std::vector<uint32_t> per_step(P, 1);
    for (size_t j = 0; j < P; ++j)
        if (near[j]) per_step[j] = m;
    return per_step;
}

/// The paths of at most 2 edges (render_direct).
/// With `specular_out` and SMS, the L S E paths' part of it goes there too
/// (BDPTSettings::specular_direct_layer); otherwise it is left empty.
Image render_direct_short(const Scene &scene, const RenderOptions &o, double *spp_out,
                          const DirectSms &sms, const PathTracerSettings &s,
                          Image *specular_out) {
    // With media the paths of depth <= 2 include single scattering and light attenuated on the
    // way, with index-matched crossings counted in the depth: BDPT at maxDepth 2, whose light
    // tracing also finds small lights seen directly (behind a null boundary a path tracer only
    // finds them by hitting them).
    // SMS only where it has something to solve (an SMS-specular shape and an area emitter);
    // elsewhere the path tracer's direct pass is 3x cheaper per sample.
    bool use_sms = false;
    if (sms.enabled && !scene.has_media()) {
        SmsSettings probe;
        probe.enabled = true;
        use_sms = SpecularManifoldSampler(scene, probe).active();
    }
    if (scene.has_media() || use_sms) {
        BDPTSettings b;
        b.max_depth = 2;
        b.sms = use_sms;
        b.sms_max_trials = sms.max_trials;
        b.sms_probability = sms.probability;
        b.sms_hit_ratio = sms.hit_ratio;
        b.specular_direct_layer = specular_out && use_sms;
        RenderResult r = BDPTIntegrator(b).render(scene, o);
        if (b.specular_direct_layer && !r.aux_images.empty())
            *specular_out = std::move(r.aux_images.front().second);
        return direct_result(std::move(r), scene, spp_out);
    }
    return direct_result(PathTracer(s).render(scene, o), scene, spp_out);
}
} // namespace

Image render_direct(const Scene &scene, int spp, const RenderOptions &opts,
                    double time_fraction, double *spp_out, const DirectSms &sms,
                    const DirectChains &chains, double *chains_spp_out, Image *short_out,
                    Image *specular_out) {
    const auto t0 = std::chrono::steady_clock::now();
    // The result: the chains' image, and the short paths' in `short_out` if given, else added.
    auto result = [&](Image short_image, Image chain_image) {
        if (!short_out) {
            if (chain_image.width() > 0) add_image(short_image, chain_image);
            return short_image;
        }
        const Vec2i size = scene.sensor().film().crop_size();
        *short_out = std::move(short_image);
        return chain_image.width() > 0 ? chain_image : Image(size.x, size.y);
    };
    auto seconds_since = [](std::chrono::steady_clock::time_point t) {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    };
    PathTracerSettings s;
    s.max_depth = 2;
    RenderOptions o;
    o.seed = mix_bits(opts.seed ^ 0xd1ec7ULL);
    o.spp = uint64_t(std::max(spp, 1));
    const bool timed = opts.time_limit > 0 && time_fraction > 0;
    if (timed) {
        o.spp = 0; // as many as the time allows
        o.time_limit = time_fraction * opts.time_limit;
    }
    o.threads = opts.threads;
    o.cancel = opts.cancel;
    o.progress = false;
    if (chains_spp_out) *chains_spp_out = 0;
    Image *const specular_here = short_out ? specular_out : nullptr;
    if (!chains.enabled || scene.has_media())
        return result(render_direct_short(scene, o, spp_out, sms, s, specular_here), Image());

    // --- The specular chains: a pilot for the allocation, the depth-2 pass, the chain pass ---
    // When the pilot finds no chain the pass is not rendered (the seeds keep the chains, a
    // choice made from the pilot alone, so either way the render is unbiased) and the depth-2
    // pass gets all the time.
    const uint64_t seed = mix_bits(opts.seed ^ 0x5bec7c4a1ULL);
    uint64_t selected = 0;
    const std::vector<uint32_t> per_step = chain_pass_allocation(
        scene, chains, mix_bits(seed ^ 0x9170), opts.threads, chains.pilot_spp, &selected);
    MarkovWork work;
    work.chains = per_step.size();
    RenderOptions oc = o;
    oc.time_limit = 0;
    work.steps_per_chain = o.spp;
    if (timed) {
        o.time_limit = std::max(1e-3, o.time_limit - seconds_since(t0));
        if (selected > 0) {
            oc.time_limit = chains.time_share * o.time_limit;
            o.time_limit -= oc.time_limit;
            work.steps_per_chain = 0;
            // Short rounds: the driver's adaptive first round (64 steps) can outlast a share
            // of a second or two.
            work.round_steps = 4;
        }
    }
    Image image = render_direct_short(scene, o, spp_out, sms, s, specular_here);
    if (selected == 0) {
        log_info("direct pass, specular chains: none found by the pilot ({} spp), left to the "
                 "chains", chains.pilot_spp);
        return result(std::move(image), Image());
    }
    const auto t1 = std::chrono::steady_clock::now();
    SpecularChainPass pass(scene, chains, seed, per_step);
    const MarkovResult mr = run_markov_chains(scene, oc, work, pass);
    uint64_t samples = 0;
    const uint64_t steps_per_chain = work.chains ? mr.steps / work.chains : 0;
    for (uint32_t m : per_step) samples += uint64_t(m) * steps_per_chain;
    const double chain_spp = double(samples) / double(per_step.size());
    log_info("direct pass, specular chains: {:.1f} spp in {:.2f} s ({} of {} pixels near a "
             "chain, {} samples per step there)",
             chain_spp, seconds_since(t1), selected, per_step.size(),
             *std::max_element(per_step.begin(), per_step.end()));
    if (chains_spp_out) *chains_spp_out = chain_spp;
    return result(std::move(image), mr.steps > 0
                                        ? mr.image(double(work.chains) / double(mr.steps))
                                        : Image());
}

void add_image(Image &a, const Image &b, Float scale) {
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x) a.set_rgb(x, y, a.rgb(x, y) + b.rgb(x, y) * scale);
}

// --- MarkovStats -----------------------------------------------------------------------------

MarkovStats::MarkovStats(const std::vector<std::string> &names) {
    for (const std::string &n : names) kinds.emplace_back(n, MutationCounters{});
}

MutationCounters &MarkovStats::kind(const std::string &name) {
    for (auto &[n, c] : kinds)
        if (n == name) return c;
    kinds.emplace_back(name, MutationCounters{});
    return kinds.back().second;
}

void MarkovStats::merge(const MarkovStats &o) {
    chains += o.chains;
    for (const auto &[n, c] : o.kinds) {
        MutationCounters &d = kind(n);
        d.proposed += c.proposed;
        d.accepted += c.accepted;
        d.invalid += c.invalid;
    }
}

void MarkovStats::log(const std::string &integrator) {
    if (dist::distributed()) {
        std::vector<double> v{double(chains)};
        for (const auto &[n, c] : kinds) {
            v.push_back(double(c.proposed));
            v.push_back(double(c.accepted));
            v.push_back(double(c.invalid));
        }
        dist::allreduce_sum(v);
        chains = uint64_t(v[0]);
        for (size_t i = 0; i < kinds.size(); ++i) {
            kinds[i].second.proposed = uint64_t(v[1 + 3 * i]);
            kinds[i].second.accepted = uint64_t(v[2 + 3 * i]);
            kinds[i].second.invalid = uint64_t(v[3 + 3 * i]);
        }
    }
    uint64_t proposed = 0, accepted = 0;
    for (const auto &[n, c] : kinds) {
        proposed += c.proposed;
        accepted += c.accepted;
    }
    log_info("{}: {} chains, {} proposals, acceptance {:.1f}%", integrator, chains, proposed,
             proposed ? 100.0 * double(accepted) / double(proposed) : 0.0);
    for (const auto &[n, c] : kinds)
        log_info("{}:   {:<14} {:>12} proposed, {:>12} accepted ({:.1f}%), {:>10} invalid",
                 integrator, n, c.proposed, c.accepted, 100 * c.acceptance(), c.invalid);
}

void MarkovStats::append_to(RenderResult &r, const std::string &prefix) const {
    r.stats.emplace_back(prefix + ".chains", double(chains));
    for (const auto &[n, c] : kinds) {
        r.stats.emplace_back(prefix + "." + n + ".proposed", double(c.proposed));
        r.stats.emplace_back(prefix + "." + n + ".accepted", double(c.accepted));
        r.stats.emplace_back(prefix + "." + n + ".acceptance", c.acceptance());
        r.stats.emplace_back(prefix + "." + n + ".invalid", double(c.invalid));
    }
}

} // namespace speculum
