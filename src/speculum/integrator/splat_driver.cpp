#include "speculum/integrator/splat_driver.h"
#include "speculum/core/distributed.h"
#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/core/parallel.h"
#include "speculum/core/progress.h"
#include "speculum/scene/scene.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>

namespace speculum {

namespace {

/// Splats filtered by the film's reconstruction filter (normalised to unit integral).
class SplatImage {
public:
    SplatImage(const Film &film)
        : m_filter(film.filter()), m_off(film.crop_offset()), m_size(film.crop_size()),
          m_data(size_t(m_size.x) * m_size.y * 3, 0.0),
          // Light paths land anywhere on the film: its edges are the domain's.
          m_gain_x(splat_edge_gain(m_filter, m_off.x, m_size.x, film.size().x)),
          m_gain_y(splat_edge_gain(m_filter, m_off.y, m_size.y, film.size().y)) {
        const double sum = filter_integral(m_filter); // the 2D integral is its square
        m_norm = sum > 0 ? 1 / (sum * sum) : 0;
    }
    void add(const Vec2 &pos, const Spectrum &v) {
        const Float r = m_filter.radius();
        const Float px = pos.x - 0.5 - m_off.x, py = pos.y - 0.5 - m_off.y;
        const int x0 = std::max(0, int(std::ceil(px - r))),
                  x1 = std::min(m_size.x - 1, int(std::floor(px + r)));
        const int y0 = std::max(0, int(std::ceil(py - r))),
                  y1 = std::min(m_size.y - 1, int(std::floor(py + r)));
        for (int y = y0; y <= y1; ++y) {
            const double wy = m_filter.eval(y - py) * m_norm;
            if (wy == 0) continue;
            for (int x = x0; x <= x1; ++x) {
                const double w = wy * m_filter.eval(x - px);
                if (w == 0) continue;
                double *d = &m_data[(size_t(y) * m_size.x + x) * 3];
                for (int c = 0; c < 3; ++c) d[c] += w * v[c];
            }
        }
    }
    /// The filtered sums (r, g, b per crop pixel, row-major): the checkpoint state.
    const std::vector<double> &data() const { return m_data; }
    void set_data(std::vector<double> data) { m_data = std::move(data); }
    void add_to(Image &img, double scale) const {
        for (int y = 0; y < m_size.y; ++y)
            for (int x = 0; x < m_size.x; ++x) {
                const double *d = &m_data[(size_t(y) * m_size.x + x) * 3];
                // At the window's edges, as the film's weighted average (rfilter.h).
                const double g = scale * m_gain_x[size_t(x)] * m_gain_y[size_t(y)];
                img.set_rgb(x, y, img.rgb(x, y) + Spectrum(d[0], d[1], d[2]) * g);
            }
    }

private:
    const ReconstructionFilter &m_filter;
    Vec2i m_off, m_size;
    std::vector<double> m_data;
    std::vector<double> m_gain_x, m_gain_y;
    double m_norm = 1;
};

} // namespace

RenderResult SplattingIntegrator::render(const Scene &scene, const RenderOptions &opts) {
    const Sensor &sensor = scene.sensor();
    Film &film = sensor.film();
    film.clear();
    SplatImage splat_image(film);
    const Vec2i off = film.crop_offset(), size = film.crop_size();
    const uint64_t seed = opts.resume ? opts.resume->seed : opts.seed;
    const uint64_t spp = opts.spp              ? opts.spp
                         : opts.time_limit > 0 ? uint64_t(UINT32_MAX)
                                               : sensor.sampler().sample_count();

    // --- Blocks and passes ----------------------------------------------------------------
    constexpr int BlockSize = 32;
    struct Work {
        ImageBlock block;
        std::vector<std::pair<Vec2, Spectrum>> splats;
        bool done = false;
        std::vector<ImageBlock> layer_blocks;
        std::vector<LayerSplat> layer_splats;
    };
    std::vector<Work> work;
    for (int y = 0; y < size.y; y += BlockSize)
        for (int x = 0; x < size.x; x += BlockSize)
            work.push_back(
                {ImageBlock(Vec2i(off.x + x, off.y + y),
                            Vec2i(std::min(BlockSize, size.x - x), std::min(BlockSize, size.y - y)),
                            &film.filter()),
                 {},
                 false,
                 {},
                 {}});
    // --- Layers: per block an ImageBlock each; merged like Film::put_block ----------------
    const int layers = layer_count();
    struct LayerFilm {
        std::vector<ImageBlock::Pixel> pixels;
        SplatImage splats;
    };
    std::vector<LayerFilm> layer_films;
    for (int i = 0; i < layers; ++i)
        layer_films.push_back({std::vector<ImageBlock::Pixel>(size_t(size.x) * size.y),
                               SplatImage(film)});
    for (Work &w : work)
        w.layer_blocks.assign(layers, ImageBlock(w.block.offset(), w.block.size(), &film.filter()));
    auto merge_layer = [&](LayerFilm &lf, const ImageBlock &block) {
        const int b = block.border(), stride = block.stride();
        const auto &src = block.pixels();
        for (int y = 0; y < block.size().y + 2 * b; ++y) {
            const int fy = block.offset().y - b + y - off.y;
            if (fy < 0 || fy >= size.y) continue;
            for (int x = 0; x < stride; ++x) {
                const int fx = block.offset().x - b + x - off.x;
                if (fx < 0 || fx >= size.x) continue;
                auto &d = lf.pixels[size_t(fy) * size.x + fx];
                d.sum += src[size_t(y) * stride + x].sum;
                d.weight += src[size_t(y) * stride + x].weight;
            }
        }
    };

    // Distributed renders: pass p runs on rank p mod N, as in SamplingIntegrator.
    const uint64_t ranks = uint64_t(dist::size());
    const uint64_t per_pass =
        std::max<uint64_t>(1, std::min<uint64_t>(ranks > 1 ? spp / ranks : spp, 4));
    const uint64_t passes = (spp + per_pass - 1) / per_pass;

    // --- Resume: preload the film and the splat sums, skip the passes done ------------------
    // The state holds no layer images, so renders with layers neither resume nor checkpoint.
    uint64_t first_pass = 0, samples_before = 0, invalid_before = 0;
    double seconds_before = 0;
    if (const RenderCheckpoint *r = opts.resume) {
        if (layers > 0)
            throw SceneError("resume: renders with per-strategy images (visualizeStrategies) "
                             "cannot be resumed");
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
        if (r->splats.size() != splat_image.data().size())
            throw SceneError("resume: the checkpoint holds no light image (it was not written by "
                             "a splatting integrator)");
        std::vector<ImageBlock::Pixel> px(r->film.size() / 4);
        for (size_t i = 0; i < px.size(); ++i) {
            px[i].sum = Spectrum(r->film[4 * i], r->film[4 * i + 1], r->film[4 * i + 2]);
            px[i].weight = r->film[4 * i + 3];
        }
        film.set_pixel_sums(std::move(px));
        splat_image.set_data(r->splats);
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

    std::atomic<uint64_t> samples{0}, invalid{0};

    // --- Checkpoints: the state after the last complete pass ------------------------------
    const bool checkpoints = opts.on_checkpoint && layers == 0;
    uint64_t passes_done = first_pass, boundary_samples = 0, boundary_invalid = 0;
    double last_checkpoint = 0;
    // The image a state develops to: the film plus the splats scaled by (pixels of the whole
    // film) / (samples). The sensor's importance is normalised over the whole image plane, so a
    // crop window's n = crop pixels x spp light paths estimate each pixel with that scale, not
    // 1 / spp (with the crop's pixel count, t = 1 splats were film/crop times too dark).
    const double film_pixels = double(film.size().x) * film.size().y;
    auto develop = [&](const Film &f, const SplatImage &sp, uint64_t n) {
        Image img = f.develop();
        if (n > 0) sp.add_to(img, film_pixels / double(n));
        return img;
    };
    auto make_checkpoint = [&](const std::vector<ImageBlock::Pixel> &px,
                               const std::vector<double> &splats) {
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
        c.splats = splats;
        return c;
    };
    // Film and splat sums before an incomplete last pass.
    std::vector<ImageBlock::Pixel> boundary;
    std::vector<double> boundary_splats;
    bool have_boundary = false;

    ThreadArena arena(opts.threads);
    for (uint64_t pass = my_first;
         pass < passes && (pass == my_first ? !cancelled() : !should_stop()); pass += ranks) {
        const uint64_t first = pass * per_pass, count = std::min(per_pass, spp - first);
        arena.parallel_for(0, work.size(), [&](uint64_t b) {
            Work &w = work[b];
            w.done = false;
            w.splats.clear();
            w.layer_splats.clear();
            if (pass > my_first ? should_stop() : cancelled()) return;
            w.block.clear();
            for (ImageBlock &lb : w.layer_blocks) lb.clear();
            auto sampler = sensor.sampler().clone();
            auto state = make_state(scene);
            SampleSink sink(w.block, w.splats, layers ? &w.layer_blocks : nullptr,
                            layers ? &w.layer_splats : nullptr);
            for (int y = 0; y < w.block.size().y; ++y)
                for (int x = 0; x < w.block.size().x; ++x) {
                    const Vec2i pixel(w.block.offset().x + x, w.block.offset().y + y);
                    for (uint64_t s = first; s < first + count; ++s) {
                        sampler->start(seed, pixel, uint32_t(s));
                        const Vec2 pos = Vec2(pixel.x, pixel.y) + sampler->next_2d();
                        sample(scene, *sampler, pos, *state, sink);
                    }
                }
            w.done = true;
            invalid += sink.invalid();
            const uint64_t n = count * uint64_t(w.block.size().x) * w.block.size().y;
            samples += n;
            progress.add(n);
        });
        // Merge in block order: the sums do not depend on thread scheduling.
        const bool complete =
            std::all_of(work.begin(), work.end(), [](const Work &w) { return w.done; });
        if (!complete && checkpoints) {
            boundary = film.pixel_sums();
            boundary_splats = splat_image.data();
            have_boundary = true;
        }
        for (Work &w : work)
            if (w.done) {
                if (uses_camera_samples()) film.put_block(w.block);
                for (const auto &[pos, v] : w.splats) splat_image.add(pos, v);
                for (int i = 0; i < layers; ++i)
                    if (uses_camera_samples()) merge_layer(layer_films[i], w.layer_blocks[i]);
                for (const LayerSplat &ls : w.layer_splats)
                    layer_films[ls.layer].splats.add(ls.pos, ls.value);
            }
        if (!complete) break;
        ++passes_done;
        boundary_samples = samples;
        boundary_invalid = invalid;
        if (checkpoints && opts.checkpoint_interval > 0 && pass + ranks < passes &&
            elapsed() - last_checkpoint >= opts.checkpoint_interval) {
            RenderCheckpoint c = make_checkpoint(film.pixel_sums(), splat_image.data());
            c.image = develop(film, splat_image, c.samples);
            opts.on_checkpoint(c);
            last_checkpoint = elapsed();
        }
    }
    progress.finish();

    // Distributed renders: the film, splat and layer sums and the counts of all ranks (the
    // counts of this run: this process's, then all ranks').
    uint64_t run_samples = samples.load(), run_invalid = invalid.load();
    if (ranks > 1) {
        std::vector<double> extra(splat_image.data());
        for (const LayerFilm &lf : layer_films) {
            for (const ImageBlock::Pixel &p : lf.pixels) {
                for (int k = 0; k < 3; ++k) extra.push_back(p.sum[k]);
                extra.push_back(p.weight);
            }
            extra.insert(extra.end(), lf.splats.data().begin(), lf.splats.data().end());
        }
        extra.push_back(double(run_samples));
        extra.push_back(double(run_invalid));
        reduce_over_ranks(film, extra);
        size_t k = 0;
        auto take = [&](size_t n) {
            std::vector<double> v(extra.begin() + ptrdiff_t(k), extra.begin() + ptrdiff_t(k + n));
            k += n;
            return v;
        };
        splat_image.set_data(take(splat_image.data().size()));
        for (LayerFilm &lf : layer_films) {
            const std::vector<double> px = take(4 * lf.pixels.size());
            for (size_t i = 0; i < lf.pixels.size(); ++i) {
                lf.pixels[i].sum = Spectrum(px[4 * i], px[4 * i + 1], px[4 * i + 2]);
                lf.pixels[i].weight = px[4 * i + 3];
            }
            lf.splats.set_data(take(lf.splats.data().size()));
        }
        run_samples = uint64_t(extra[k]);
        run_invalid = uint64_t(extra[k + 1]);
    }

    RenderResult result;
    const uint64_t all_samples = samples_before + run_samples;
    result.image = develop(film, splat_image, all_samples);
    const double pixels = film_pixels;
    for (int i = 0; i < layers; ++i) {
        Image img(size.x, size.y, 3);
        for (int y = 0; y < size.y; ++y)
            for (int x = 0; x < size.x; ++x) {
                const auto &p = layer_films[i].pixels[size_t(y) * size.x + x];
                img.set_rgb(x, y, p.weight != 0 ? p.sum / p.weight : Spectrum());
            }
        if (run_samples > 0) layer_films[i].splats.add_to(img, pixels / double(run_samples));
        result.aux_images.emplace_back(layer_name(i), std::move(img));
    }
    result.samples = all_samples;
    result.invalid_samples = invalid_before + run_invalid;
    result.seconds = seconds_before + elapsed();
    // A render that stopped early leaves its state at the last complete pass.
    // (Not in distributed renders: the state is this rank's, the sums now all ranks'.)
    if (checkpoints && passes_done < passes && ranks == 1) {
        RenderCheckpoint c = have_boundary
                                 ? make_checkpoint(boundary, boundary_splats)
                                 : make_checkpoint(film.pixel_sums(), splat_image.data());
        c.image = result.image;
        opts.on_checkpoint(c);
    }
    result.cancelled = opts.cancel && opts.cancel->load();
    result.time_limited = out_of_time.load();
    return result;
}

} // namespace speculum
