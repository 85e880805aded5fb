#include "speculum/integrator/integrator.h"
#include "speculum/core/log.h"
#include "speculum/core/progress.h"
#include "speculum/scene/scene.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <chrono>

namespace speculum {

RenderResult SamplingIntegrator::render(const Scene &scene, const RenderOptions &opts) {
    const Sensor &sensor = scene.sensor();
    Film &film = sensor.film();
    film.clear();
    const Vec2i off = film.crop_offset(), size = film.crop_size();
    // A time budget without a sample count renders until the budget is spent.
    const uint64_t spp = opts.spp                ? opts.spp
                         : opts.time_limit > 0 ? uint64_t(UINT32_MAX)
                                               : sensor.sampler().sample_count();

    // --- Blocks and passes ----------------------------------------------------------------
    constexpr int BlockSize = 32;
    std::vector<ImageBlock> blocks;
    for (int y = 0; y < size.y; y += BlockSize)
        for (int x = 0; x < size.x; x += BlockSize)
            blocks.emplace_back(Vec2i(off.x + x, off.y + y),
                                Vec2i(std::min(BlockSize, size.x - x), std::min(BlockSize, size.y - y)),
                                &film.filter());
    const uint64_t per_pass = std::max<uint64_t>(1, std::min<uint64_t>(spp, 4));
    const uint64_t passes = (spp + per_pass - 1) / per_pass;
    const uint64_t total = spp * uint64_t(size.x) * size.y;

    ProgressReporter progress("Rendering", total, "samples", opts.time_limit, opts.progress);
    const auto start = std::chrono::steady_clock::now();
    auto elapsed = [&] {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    };
    std::atomic<bool> out_of_time{false};
    auto should_stop = [&] {
        if (opts.cancel && opts.cancel->load()) return true;
        if (opts.time_limit > 0 && elapsed() >= opts.time_limit) out_of_time = true;
        return out_of_time.load();
    };

    RenderResult result;
    std::atomic<uint64_t> samples{0}, invalid{0};
    const int threads = opts.threads > 0 ? opts.threads : tbb::this_task_arena::max_concurrency();
    tbb::task_arena arena(threads);
    std::vector<char> done(blocks.size());
    for (uint64_t pass = 0; pass < passes && !should_stop(); ++pass) {
        const uint64_t first = pass * per_pass, count = std::min(per_pass, spp - first);
        std::fill(done.begin(), done.end(), 0);
        arena.execute([&] {
            tbb::parallel_for(size_t(0), blocks.size(), [&](size_t b) {
                if (should_stop()) return;
                ImageBlock &block = blocks[b];
                block.clear();
                auto sampler = sensor.sampler().clone();
                uint64_t bad = 0;
                for (int y = 0; y < block.size().y; ++y)
                    for (int x = 0; x < block.size().x; ++x) {
                        const Vec2i pixel(block.offset().x + x, block.offset().y + y);
                        for (uint64_t s = first; s < first + count; ++s) {
                            sampler->start(opts.seed, pixel, uint32_t(s));
                            const Vec2 pos = Vec2(pixel.x, pixel.y) + sampler->next_2d();
                            const Vec2 u_lens = sampler->next_2d();
                            auto cs = sensor.sample_ray(pos, u_lens);
                            Spectrum L;
                            if (cs) L = cs->weight * Li(scene, *sampler, cs->ray);
                            if (!L.is_finite() || L.has_negative()) {
                                ++bad;
                                L = Spectrum();
                            }
                            block.put(pos, L);
                        }
                    }
                done[b] = 1;
                invalid += bad;
                const uint64_t n = count * uint64_t(block.size().x) * block.size().y;
                samples += n;
                progress.add(n);
            });
        });
        // Merge in block order: the sum is independent of thread scheduling.
        for (size_t b = 0; b < blocks.size(); ++b)
            if (done[b]) film.put_block(blocks[b]);
    }
    progress.finish();

    result.image = film.develop();
    result.samples = samples;
    result.invalid_samples = invalid;
    result.seconds = elapsed();
    result.cancelled = opts.cancel && opts.cancel->load();
    result.time_limited = out_of_time.load();
    return result;
}

} // namespace speculum
