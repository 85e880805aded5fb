#include "speculum/integrator/integrator.h"
#include "speculum/core/distributed.h"
#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/core/parallel.h"
#include "speculum/core/progress.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>

namespace speculum {

void reduce_over_ranks(Film &film, std::vector<double> &extra) {
    if (!dist::distributed()) return;
    std::vector<ImageBlock::Pixel> px = film.pixel_sums();
    std::vector<double> buf(px.size() * 4 + extra.size());
    for (size_t i = 0; i < px.size(); ++i) {
        for (int k = 0; k < 3; ++k) buf[4 * i + k] = px[i].sum[k];
        buf[4 * i + 3] = px[i].weight;
    }
    std::copy(extra.begin(), extra.end(), buf.begin() + ptrdiff_t(4 * px.size()));
    dist::allreduce_sum(buf);
    for (size_t i = 0; i < px.size(); ++i) {
        px[i].sum = Spectrum(buf[4 * i], buf[4 * i + 1], buf[4 * i + 2]);
        px[i].weight = buf[4 * i + 3];
    }
    std::copy(buf.begin() + ptrdiff_t(4 * px.size()), buf.end(), extra.begin());
    film.set_pixel_sums(std::move(px));
}

uint64_t first_pass_of_rank(uint64_t first_pass) {
    const uint64_t n = uint64_t(dist::size()), r = uint64_t(dist::rank());
    return first_pass + (r + n - first_pass % n) % n;
}

RenderResult SamplingIntegrator::render(const Scene &scene, const RenderOptions &opts) {
    const Sensor &sensor = scene.sensor();
    Film &film = sensor.film();
    film.clear();
    const Vec2i off = film.crop_offset(), size = film.crop_size();
    const uint64_t seed = opts.resume ? opts.resume->seed : opts.seed;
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
    // Distributed renders: pass p runs on rank p mod N (a sample depends on its index only, so
    // the ranks together draw the samples of one process); smaller passes give every rank work.
    const uint64_t ranks = uint64_t(dist::size());
    const uint64_t per_pass =
        std::max<uint64_t>(1, std::min<uint64_t>(ranks > 1 ? spp / ranks : spp, 4));
    const uint64_t passes = (spp + per_pass - 1) / per_pass;

    // --- Resume: preload the film with the saved sums, skip the passes done -----------------
    uint64_t first_pass = 0, samples_before = 0, invalid_before = 0;
    double seconds_before = 0;
    if (const RenderCheckpoint *r = opts.resume) {
        if (r->crop_offset != off || r->crop_size != size)
            throw SceneError(fmt::format(
                "resume: the checkpoint covers a {}x{} window at ({}, {}), the film a {}x{} "
                "window at ({}, {})",
                r->crop_size.x, r->crop_size.y, r->crop_offset.x, r->crop_offset.y, size.x, size.y,
                off.x, off.y));
        if (r->samples_per_pass != per_pass)
            throw SceneError(fmt::format("resume: the checkpoint was rendered with {} samples per "
                                         "pass, this render uses {} (give a sample count >= 4)",
                                         r->samples_per_pass, per_pass));
        std::vector<ImageBlock::Pixel> px(r->film.size() / 4);
        for (size_t i = 0; i < px.size(); ++i) {
            px[i].sum = Spectrum(r->film[4 * i], r->film[4 * i + 1], r->film[4 * i + 2]);
            px[i].weight = r->film[4 * i + 3];
        }
        film.set_pixel_sums(std::move(px));
        first_pass = std::min(r->passes_done, passes);
        samples_before = r->samples;
        invalid_before = r->invalid_samples;
        seconds_before = r->seconds;
    }
    const uint64_t my_first = first_pass_of_rank(first_pass);
    const uint64_t total =
        ((spp - std::min(spp, first_pass * per_pass)) * uint64_t(size.x) * size.y) / ranks;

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
    // The time budget never interrupts the first pass: an image where blocks the render has
    // not reached yet are black would not be an image of what was done (it would be biased).
    // Cancellation (Ctrl-C) still stops at once.
    auto cancelled = [&] { return opts.cancel && opts.cancel->load(); };

    RenderResult result;
    std::atomic<uint64_t> samples{0}, invalid{0};

    // --- Checkpoints: the state after the last complete pass ------------------------------
    uint64_t passes_done = first_pass, boundary_samples = 0, boundary_invalid = 0;
    double last_checkpoint = 0;
    auto make_checkpoint = [&](const std::vector<ImageBlock::Pixel> &px) {
        RenderCheckpoint c;
        c.seed = seed;
        c.samples_per_pass = per_pass;
        c.passes_done = passes_done;
        c.samples = samples_before + boundary_samples;
        c.invalid_samples = invalid_before + boundary_invalid;
        c.seconds = seconds_before + elapsed();
        c.crop_offset = off;
        c.crop_size = size;
        c.film.resize(4 * px.size());
        for (size_t i = 0; i < px.size(); ++i) {
            for (int k = 0; k < 3; ++k) c.film[4 * i + k] = px[i].sum[k];
            c.film[4 * i + 3] = px[i].weight;
        }
        return c;
    };
    std::vector<ImageBlock::Pixel> boundary; // film sums before an incomplete last pass
    ThreadArena arena(opts.threads);
    std::vector<char> done(blocks.size());
    for (uint64_t pass = my_first;
         pass < passes && (pass == my_first ? !cancelled() : !should_stop()); pass += ranks) {
        const uint64_t first = pass * per_pass, count = std::min(per_pass, spp - first);
        std::fill(done.begin(), done.end(), 0);
        arena.parallel_for(0, blocks.size(), [&](uint64_t b) {
            if (pass > my_first ? should_stop() : cancelled()) return;
            ImageBlock &block = blocks[b];
            block.clear();
            auto sampler = sensor.sampler().clone();
            uint64_t bad = 0;
            for (int y = 0; y < block.size().y; ++y)
                for (int x = 0; x < block.size().x; ++x) {
                    const Vec2i pixel(block.offset().x + x, block.offset().y + y);
                    for (uint64_t s = first; s < first + count; ++s) {
                        sampler->start(seed, pixel, uint32_t(s));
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
        // Merge in block order: the sum is independent of thread scheduling.
        const bool complete = std::all_of(done.begin(), done.end(), [](char d) { return d; });
        if (!complete && opts.on_checkpoint) boundary = film.pixel_sums();
        for (size_t b = 0; b < blocks.size(); ++b)
            if (done[b]) film.put_block(blocks[b]);
        if (!complete) break;
        ++passes_done;
        boundary_samples = samples;
        boundary_invalid = invalid;
        if (opts.on_checkpoint && opts.checkpoint_interval > 0 && pass + ranks < passes &&
            elapsed() - last_checkpoint >= opts.checkpoint_interval) {
            RenderCheckpoint c = make_checkpoint(film.pixel_sums());
            c.image = film.develop();
            opts.on_checkpoint(c);
            last_checkpoint = elapsed();
        }
    }
    progress.finish();

    // Distributed renders: the sums and counts of all ranks.
    std::vector<double> counts{double(samples.load()), double(invalid.load())};
    reduce_over_ranks(film, counts);
    result.image = film.develop();
    result.samples = samples_before + uint64_t(counts[0]);
    result.invalid_samples = invalid_before + uint64_t(counts[1]);
    result.seconds = seconds_before + elapsed();
    // A render that stopped early leaves its state at the last complete pass.
    // (Not in distributed renders: the state is this rank's, the film now all ranks'.)
    if (opts.on_checkpoint && passes_done < passes && ranks == 1) {
        RenderCheckpoint c = make_checkpoint(boundary.empty() ? film.pixel_sums() : boundary);
        c.image = result.image;
        opts.on_checkpoint(c);
    }
    result.cancelled = opts.cancel && opts.cancel->load();
    result.time_limited = out_of_time.load();
    return result;
}

} // namespace speculum
