// The `speculum` command line: render, info, diff, convert and compare. Errors in the input are
// reported once, here, with the file, line and value they concern, and a non-zero exit status.

#include "speculum/core/distributed.h"
#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/eval/compare.h"
#include "speculum/image/colormap.h"
#include "speculum/image/image.h"
#include "speculum/image/metrics.h"
#include "speculum/integrator/checkpoint.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <thread>

namespace fs = std::filesystem;
using namespace speculum;

namespace {

std::atomic<bool> g_cancel{false};

extern "C" void on_signal(int) {
    if (g_cancel.exchange(true)) std::_Exit(130); // a second Ctrl-C ends at once
}

struct CommonArgs {
    std::string scene;
    std::vector<std::string> defines;
    std::vector<std::string> search_dirs;
    bool strict = false;
    std::optional<std::string> integrator;
    std::vector<std::string> set;
    std::string size;
};

/// The options that say how a scene loads (without the scene and the integrator).
void add_load_flags(CLI::App *cmd, CommonArgs &a) {
    cmd->add_option("-D,--define", a.defines, "Scene parameter name=value (overrides <default>)");
    cmd->add_option("-a,--search-dir", a.search_dirs, "Extra folder searched for scene files");
    cmd->add_flag("--strict", a.strict, "Plugins not implemented yet are errors, not fallbacks");
    cmd->add_option("--size", a.size, "Film resolution WxH (keeps the field of view)");
}

void add_common(CLI::App *cmd, CommonArgs &a) {
    cmd->add_option("scene", a.scene, "Mitsuba 0.5/0.6 XML scene file")->required();
    add_load_flags(cmd, a);
    cmd->add_option("--integrator", a.integrator, "Replace the scene's integrator (Mitsuba name)");
    cmd->add_option("--set", a.set, "Integrator parameter name=value (Mitsuba names)");
}

std::pair<std::string, std::string> split_kv(const std::string &s, const char *what) {
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0)
        throw SceneError(fmt::format("{} '{}' must have the form name=value", what, s));
    return {s.substr(0, eq), s.substr(eq + 1)};
}

LoadOptions load_options(const CommonArgs &a) {
    LoadOptions o;
    for (auto &d : a.defines) {
        auto [k, v] = split_kv(d, "-D");
        o.defines[k] = v;
    }
    for (auto &d : a.search_dirs) o.search_dirs.push_back(d);
    o.strict = a.strict;
    o.integrator_type = a.integrator;
    for (auto &s : a.set) o.integrator_params.push_back(split_kv(s, "--set"));
    if (!a.size.empty()) {
        int w = 0, h = 0;
        char x = 0, extra = 0;
        if (std::sscanf(a.size.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X') ||
            w <= 0 || h <= 0 || w > (1 << 15) || h > (1 << 15))
            throw SceneError(fmt::format("--size '{}' must be WxH with sides in 1..32768", a.size));
        o.film_size = Vec2i(w, h);
    }
    return o;
}

/// What a checkpoint must match to be resumed: the scene file and what it loads as.
std::string render_fingerprint(const CommonArgs &a, const Scene &scene) {
    std::error_code ec;
    const fs::path abs = fs::absolute(a.scene, ec);
    return fmt::format("scene {}; integrator {}; film {}; sampler {}", abs.string(),
                       scene.integrator()->to_string(), scene.sensor().film().to_string(),
                       scene.sensor().sampler().to_string());
}

/// Distributed renders (core/distributed.h): the partial images of all ranks, exchanged every
/// `interval` seconds; rank 0 keeps the output file an image of everyone's work so far.
struct PartialExchange {
    std::string out;
    WriteOptions wo;
    bool quiet = false;
    std::vector<dist::Partial> latest;
    Image own;
    double own_weight = 0, own_seconds = 0;
    int written = 0;

    /// Called on every rank with its image so far (between passes or rounds).
    void exchange(const Image &img, double weight, double seconds) {
        if (!dist::is_root()) {
            dist::post_partial(img, weight, seconds);
            return;
        }
        own = img;
        own_weight = weight;
        own_seconds = seconds;
        dist::poll_partials(latest);
        write();
    }
    /// Rank 0: writes the combined image (atomically: temporary file, then rename).
    void write() {
        if (own.width() == 0) return;
        try {
            write_image(dist::combine_partials(own, own_weight, latest), out, wo);
            ++written;
        } catch (const std::exception &e) {
            log_warn("partial image: {}", e.what());
        }
    }
    std::string summary() const {
        std::string s = fmt::format("rank 0: {:.0f} at {:.1f} s", own_weight, own_seconds);
        for (size_t r = 1; r < latest.size(); ++r)
            s += latest[r].weight > 0
                     ? fmt::format(", rank {}: {:.0f} at {:.1f} s", r, latest[r].weight,
                                   latest[r].seconds)
                     : fmt::format(", rank {}: none", r);
        return s;
    }
};

int cmd_render(const CommonArgs &a, std::string out, bool png, uint64_t spp, double time_limit,
               int threads, uint64_t seed, bool quiet, double checkpoint_minutes, bool resume,
               double reduce_interval) {
    const auto t0 = std::chrono::steady_clock::now();
    const bool root = dist::is_root();
    if (dist::distributed()) {
        // Rank 0 reports; the others print errors only.
        if (!root) {
            quiet = true;
            set_log_level(LogLevel::Error);
        }
        if (resume || checkpoint_minutes > 0)
            throw SceneError("--checkpoint and --resume are single-process options (an MPI "
                             "render keeps its output file current every --reduce-interval s)");
    }
    auto scene = load_scene(a.scene, load_options(a));
    const double load_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    // --- Output names (checked before rendering, so a bad name costs no render) ------------
    if (out.empty())
        out = fs::path(a.scene).stem().string() +
              (scene->sensor().film().type() == Film::Type::LDR ? ".png" : ".exr");
    const ImageFormat fmt_out = image_format_from_path(out);
    if (fmt_out != ImageFormat::EXR && fmt_out != ImageFormat::PNG && fmt_out != ImageFormat::PFM)
        throw SceneError(fmt::format("output '{}': unsupported format (use .exr, .png or .pfm)", out));
    if (!quiet)
        log_info("Loaded {} in {:.2f} s: {} shapes, {} emitters, {}; integrator {}", a.scene, load_s,
                 scene->shapes().size(), scene->emitters().size(),
                 scene->sensor().film().to_string(), scene->integrator()->to_string());

    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    dist::set_cancel_flag(&g_cancel);
    RenderOptions ro;
    ro.seed = seed;
    ro.spp = spp;
    ro.time_limit = time_limit;
    ro.threads = threads;
    ro.cancel = &g_cancel;
    ro.progress = !quiet;
    WriteOptions wo;
    wo.exposure = scene->sensor().film().exposure;
    wo.gamma = scene->sensor().film().gamma > 0 ? scene->sensor().film().gamma : 0;

    // --- Checkpoints and resume: the state lives beside the output, in "<output>.state" -----
    const std::string state_path = out + ".state";
    const std::string fingerprint = render_fingerprint(a, *scene);
    const bool resumable = scene->integrator()->supports_resume();
    std::optional<RenderCheckpoint> resume_state;
    if (resume) {
        if (!resumable)
            throw SceneError(fmt::format("--resume: integrator {} cannot resume a render",
                                         scene->integrator()->to_string()));
        resume_state = read_checkpoint(state_path);
        if (resume_state->fingerprint != fingerprint)
            throw SceneError(fmt::format("{}: the checkpoint belongs to another render\n  "
                                         "checkpoint: {}\n  this render: {}",
                                         state_path, resume_state->fingerprint, fingerprint));
        ro.resume = &*resume_state;
        if (!quiet)
            log_info("Resuming from {}: {} passes of {} spp done", state_path,
                     resume_state->passes_done, resume_state->samples_per_pass);
    }
    if (checkpoint_minutes > 0 && !resumable) {
        // The Markov chain integrators cannot resume (their chains' state is not saved), but
        // they report the image so far between rounds: it replaces the output file atomically,
        // so a killed render still leaves its latest image.
        log_warn("--checkpoint: integrator {} cannot resume; the image so far is written to {} "
                 "every {} min, without a state for --resume",
                 scene->integrator()->to_string(), out, checkpoint_minutes);
        ro.partial_interval = checkpoint_minutes * 60;
        ro.on_partial = [&](const Image &img, double) {
            try {
                write_image(img, out, wo);
                if (!quiet) log_info("Checkpoint: the image so far in {}", out);
            } catch (const std::exception &e) {
                log_warn("checkpoint failed: {}", e.what());
            }
        };
    }
    if (checkpoint_minutes > 0 && resumable) {
        ro.checkpoint_interval = checkpoint_minutes * 60;
        ro.on_checkpoint = [&](const RenderCheckpoint &c) {
            // A failed checkpoint must not end the render: warn and go on.
            try {
                write_image(c.image, out, wo);
                RenderCheckpoint state = c;
                state.fingerprint = fingerprint;
                write_checkpoint(state, state_path);
                if (!quiet)
                    log_info("Checkpoint: {} passes ({} samples) in {} and {}", c.passes_done,
                             c.samples, out, state_path);
            } catch (const std::exception &e) {
                log_warn("checkpoint failed: {}", e.what());
            }
        };
    }
    // --- Distributed renders: partial images, and a common start for the time budget -------
    PartialExchange exch;
    if (dist::distributed()) {
        exch.out = out;
        exch.wo = wo;
        exch.quiet = quiet;
        const auto start = std::chrono::steady_clock::now();
        auto since = [start] {
            return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        };
        ro.checkpoint_interval = ro.partial_interval = reduce_interval;
        ro.on_checkpoint = [&exch, since](const RenderCheckpoint &c) {
            exch.exchange(c.image, double(c.samples), since());
        };
        ro.on_partial = [&exch, since](const Image &img, double w) { exch.exchange(img, w, since()); };
        if (root && !quiet)
            log_info("MPI: {} ranks; rank 0 writes {} every {} s and at the end", dist::size(),
                     out, reduce_interval);
    }
    RenderResult r;
    try {
        dist::expect_partials(scene->sensor().film().crop_size().x,
                              scene->sensor().film().crop_size().y);
        dist::barrier();
        r = scene->integrator()->render(*scene, ro);
        std::vector<dist::Partial> ignored;
        dist::end_partials(root ? exch.latest : ignored);
        dist::barrier();
    } catch (const dist::RankFailure &e) {
        // A rank died (mpirun sends SIGTERM to the others and SIGKILL a second later): rank 0
        // writes what it has and everyone leaves at once, without MPI_Finalize.
        // The message first: SIGKILL may follow within the second.
        if (root) {
            log_message(LogLevel::Error,
                        fmt::format("MPI render failed: {}. {} holds the image of the work "
                                    "exchanged so far ({})",
                                    e.what(), out,
                                    exch.written > 0 ? exch.summary() : "nothing: no exchange yet"));
            try {
                dist::poll_partials(exch.latest);
            } catch (const dist::RankFailure &) {
            }
            exch.write();
        }
        // The other ranks wait for mpirun's SIGKILL: a rank that exits now makes mpirun kill
        // the job at once, before rank 0 has written its message.
        if (!root) std::this_thread::sleep_for(std::chrono::seconds(5));
        dist::abort_job(1);
    }
    if (!root) return r.cancelled ? 130 : 0;

    // --- Write what was rendered ---------------------------------------------------------
    write_image(r.image, out, wo);
    // A finished render needs no state; an unfinished one keeps it for --resume.
    if ((resume || checkpoint_minutes > 0) && !r.cancelled && !r.time_limited) {
        std::error_code ec;
        fs::remove(state_path, ec);
    }
    std::string written = out;
    // Further images (bdpt's visualizeStrategies): "<output stem>_<name>.exr" beside the output.
    for (const auto &[name, img] : r.aux_images) {
        const fs::path p = fs::path(out).parent_path() /
                           (fs::path(out).stem().string() + "_" + name + ".exr");
        write_image(img, p.string());
    }
    if (!r.aux_images.empty())
        written += fmt::format(" and {} images {}_*.exr", r.aux_images.size(),
                               (fs::path(out).parent_path() / fs::path(out).stem()).string());
    if (png && fmt_out != ImageFormat::PNG) {
        const std::string png_path = fs::path(out).replace_extension(".png").string();
        write_image(r.image, png_path, wo);
        written += ", " + png_path;
    }
    const double px = double(r.image.width()) * r.image.height();
    log_info("Rendered {:.0f} samples ({:.1f} spp) in {:.2f} s{}; {} invalid samples dropped; wrote {}",
             double(r.samples), px > 0 ? double(r.samples) / px : 0.0, r.seconds,
             r.time_limited ? " (time budget reached)" : "", r.invalid_samples, written);
    // The integrator's health counters (RenderResult::stats), one per line.
    if (!r.stats.empty()) {
        size_t w = 0;
        for (const auto &st : r.stats) w = std::max(w, st.first.size());
        log_info("Integrator statistics:");
        for (const auto &[name, value] : r.stats) log_info("  {:<{}}  {:.6g}", name, w, value);
    }
    if (r.cancelled) {
        log_message(LogLevel::Error, "interrupted: the image holds the samples rendered so far");
        return 130;
    }
    return 0;
}

int cmd_info(const CommonArgs &a) {
    auto scene = load_scene(a.scene, load_options(a));
    const SceneStats &s = scene->stats();
    fmt::print("scene      {}\n", a.scene);
    fmt::print("shapes     {} ({} meshes, {} triangles)\n", s.shapes, s.meshes, s.triangles);
    fmt::print("emitters   {}\n", s.emitters);
    fmt::print("sensor     {}\n", scene->sensor().to_string());
    fmt::print("film       {}\n", scene->sensor().film().to_string());
    fmt::print("sampler    {} ({} spp)\n", scene->sensor().sampler().to_string(),
               scene->sensor().sampler().sample_count());
    fmt::print("integrator {}\n", scene->integrator()->to_string());
    const Bounds3 &b = scene->bounds();
    fmt::print("bounds     [{:.4g}, {:.4g}, {:.4g}] - [{:.4g}, {:.4g}, {:.4g}]\n", b.min.x, b.min.y,
               b.min.z, b.max.x, b.max.y, b.max.z);
    fmt::print("plugins\n");
    for (auto &[k, n] : s.plugin_counts) fmt::print("  {:28} {}\n", k, n);
    if (!s.fallbacks.empty()) {
        fmt::print("not implemented yet (fallbacks)\n");
        for (auto &[k, n] : s.fallbacks) fmt::print("  {:28} {}\n", k, n);
    }
    return 0;
}

/// "X,Y,W,H" -> PixelRect (SceneError naming the value otherwise).
PixelRect parse_rect(const std::string &v) {
    PixelRect r;
    char tail = 0;
    if (std::sscanf(v.c_str(), "%d,%d,%d,%d%c", &r.x, &r.y, &r.w, &r.h, &tail) != 4)
        throw SceneError(fmt::format("diff: --exclude '{}' is not X,Y,W,H (four integers)", v));
    return r;
}

int cmd_diff(const std::string &a, const std::string &b, const std::string &error_out,
             const std::vector<std::string> &exclude) {
    const Image x = read_image(a), ref = read_image(b);
    const ImageDifference d = compare_images(x, ref);
    fmt::print("image      {} ({}x{}), mean [{:.5f}, {:.5f}, {:.5f}], {} non-finite\n", a, x.width(),
               x.height(), d.mean_x.r, d.mean_x.g, d.mean_x.b, d.nonfinite_x);
    fmt::print("reference  {} ({}x{}), mean [{:.5f}, {:.5f}, {:.5f}], {} non-finite\n", b,
               ref.width(), ref.height(), d.mean_ref.r, d.mean_ref.g, d.mean_ref.b, d.nonfinite_ref);
    fmt::print("relMSE     {:.6g}\nMSE        {:.6g}\nMAE        {:.6g}\nmean ratio {:.5f}\n",
               d.rel_mse, d.mse, d.mae, d.mean_luminance_ratio);
    // Labelled without "relMSE" so that scripts matching /relMSE/ read the plain figure only.
    fmt::print("trimmed    {:.6g} (relative MSE without the largest 0.1 % of the terms)\n",
               relative_mse_trimmed(x, ref));
    if (!exclude.empty()) {
        std::vector<PixelRect> rects;
        for (const std::string &e : exclude) rects.push_back(parse_rect(e));
        size_t kept = 0;
        const double r = relative_mse_excluding(x, ref, rects, &kept);
        fmt::print("excluding  {:.6g} (relative MSE over the {} pixels outside --exclude)\n", r,
                   kept);
    }
    if (!error_out.empty()) {
        const ErrorMapRange range;
        write_error_map_png(relative_error_image(x, ref), error_out, range);
        fmt::print("error map  {} (log10 relative squared error, {} .. {}, viridis; magenta = "
                   "NaN/Inf)\n",
                   error_out, range.log10_min, range.log10_max);
    }
    return 0;
}

int cmd_convert(const std::string &in, const std::string &out, double exposure, double gamma) {
    WriteOptions wo;
    wo.exposure = exposure;
    wo.gamma = gamma;
    write_image(read_image(in), out, wo);
    return 0;
}

struct CompareArgs {
    std::vector<std::string> scenes, refs;
    std::string scene_list, integrators, make_ref;
};

int cmd_compare(const CommonArgs &a, const CompareArgs &c, CompareOptions o) {
    o.load = load_options(a);
    if (!c.scene_list.empty()) {
        if (!c.scenes.empty() || !c.refs.empty())
            throw SceneError("compare: give the scenes either as arguments with --ref or as "
                             "--scenes FILE, not both");
        o.scenes = read_scene_list(c.scene_list);
    } else {
        if (c.scenes.empty())
            throw SceneError("compare: no scene (give scene files with --ref, or --scenes FILE)");
        if (c.refs.size() != c.scenes.size())
            throw SceneError(fmt::format("compare: {} scene(s) but {} reference(s) in --ref (one "
                                         "per scene, in the same order, separated by ',')",
                                         c.scenes.size(), c.refs.size()));
        for (size_t i = 0; i < c.scenes.size(); ++i) o.scenes.push_back({c.scenes[i], c.refs[i], {}});
    }
    o.configs = parse_integrator_configs(c.integrators);
    if (!c.make_ref.empty()) {
        const auto r = parse_integrator_configs(c.make_ref);
        if (r.size() != 1)
            throw SceneError(fmt::format("--make-ref '{}' must be one configuration", c.make_ref));
        o.make_reference = r[0];
    }
    // Ctrl-C or SIGTERM: the run under way stops, the report keeps what completed.
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    o.cancel = &g_cancel;
    const CompareReport r = run_compare(o);
    bool failed = false;
    const bool multi = r.scenes.size() > 1;
    const std::string indent = multi ? "  " : "";
    for (const SceneResult &s : r.scenes) {
        if (multi) fmt::print("{}\n", s.label);
        if (!s.error.empty()) {
            fmt::print("  failed: {}\n", s.error);
            failed = true;
        }
        for (const ConfigResult &cr : s.results) {
            if (cr.mean_per_snapshot.empty()) {
                fmt::print("{}{:32} no completed run\n", indent, cr.config.label());
                continue;
            }
            const RunMetrics &m = cr.mean_per_snapshot.back();
            fmt::print("{}{:32} {:8.3f} s {:10.1f} spp  relMSE {:<10.4g} MAE {:<10.4g} mean ratio "
                       "{:.4f}  invalid {}  NaN/Inf {}\n",
                       indent, cr.config.label(), m.seconds, m.spp, m.rel_mse, m.mae, m.mean_ratio,
                       m.invalid_samples, m.nonfinite);
            for (const auto &[name, value] : m.stats)
                fmt::print("{}    {:40} {:.6g}\n", indent, name, value);
        }
    }
    fmt::print("report     {}/index.html\n", o.output_dir);
    if (r.interrupted) {
        log_message(LogLevel::Error,
                    fmt::format("interrupted: the report holds the {} of {} runs that completed",
                                r.runs_done(), r.runs_planned()));
        return 130;
    }
    return failed ? 1 : 0;
}

} // namespace

namespace {

/// Leaves the MPI job (if any) however main() returns.
struct DistributedSession {
    DistributedSession(int &argc, char **&argv) { dist::init(argc, argv); }
    ~DistributedSession() { dist::finalize(); }
};

} // namespace

int main(int argc, char **argv) {
    DistributedSession mpi(argc, argv);
    CLI::App app{"Speculum: a physically based renderer built around manifold exploration"};
    app.require_subcommand(1);

    CommonArgs render_args, info_args;
    std::string out;
    bool png = false, quiet = false;
    uint64_t spp = 0, seed = 0;
    double time_limit = 0;
    int threads = 0;
    double checkpoint_minutes = 0;
    bool resume = false;
    double reduce_interval = 5;
    auto *render = app.add_subcommand("render", "Render a scene to EXR/PNG");
    add_common(render, render_args);
    render->add_option("-o,--output", out, "Output image (.exr, .png or .pfm)");
    render->add_flag("--png", png, "Also write a PNG beside the EXR");
    render->add_option("--spp", spp, "Samples per pixel (overrides the scene's sampler)");
    render->add_option("--time", time_limit, "Time budget in seconds")->check(CLI::PositiveNumber);
    render->add_option("--threads", threads, "Worker threads (default: all cores)")
        ->check(CLI::NonNegativeNumber);
    render->add_option("--seed", seed, "Random seed");
    render->add_flag("-q,--quiet", quiet, "No progress output");
    render->add_option("--checkpoint", checkpoint_minutes,
                       "Every MINUTES, write the image so far and <output>.state (resumable)")
        ->check(CLI::PositiveNumber);
    render->add_flag("--resume", resume, "Continue the render saved in <output>.state");
    render->add_option("--reduce-interval", reduce_interval,
                       "MPI renders (mpirun -n N speculum render): seconds between the partial "
                       "images rank 0 combines into the output file")
        ->check(CLI::PositiveNumber);

    auto *info = app.add_subcommand("info", "Print what a scene file loads");
    add_common(info, info_args);

    std::string diff_a, diff_b;
    auto *diff = app.add_subcommand("diff", "Compare an image with a reference (relMSE, MAE, means)");
    diff->add_option("image", diff_a, "Image")->required();
    diff->add_option("reference", diff_b, "Reference image")->required();
    std::string diff_out;
    diff->add_option("-o,--output", diff_out,
                     "Write a false-colour PNG of log10 per-pixel relative squared error");
    std::vector<std::string> diff_exclude;
    diff->add_option("--exclude", diff_exclude,
                     "Also report the relMSE without the pixel rectangle X,Y,W,H (repeatable)");

    std::string conv_in, conv_out;
    double conv_exposure = 0, conv_gamma = 0;
    auto *convert = app.add_subcommand("convert", "Convert an image (EXR/PFM/HDR -> PNG, ...)");
    convert->add_option("input", conv_in, "Input image")->required();
    convert->add_option("output", conv_out, "Output image (.png, .exr or .pfm)")->required();
    convert->add_option("--exposure", conv_exposure, "Scale by 2^E before 8-bit output");
    convert->add_option("--gamma", conv_gamma, "Gamma curve instead of sRGB (8-bit output)")
        ->check(CLI::PositiveNumber);

    CommonArgs compare_args;
    CompareArgs cmp_args;
    CompareOptions cmp;
    auto *compare = app.add_subcommand(
        "compare",
        "Equal-time comparison of integrators against references, on one or more scenes; one "
        "HTML/JSON/CSV report with a section per scene. Ctrl-C stops and writes the report of "
        "the runs that completed (exit status 130)");
    compare->add_option("scenes", cmp_args.scenes,
                        "Scene files (Mitsuba XML), each with its reference in --ref");
    add_load_flags(compare, compare_args);
    compare->add_option("--ref", cmp_args.refs,
                        "Reference images (EXR), one per scene in the same order: --ref a.exr,b.exr")
        ->delimiter(',')
        ->expected(1)
        ->allow_extra_args(false) // "--ref a.exr b.xml": b.xml is a scene, not a reference
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
    compare->add_option("--scenes", cmp_args.scene_list,
                        "Scene list instead of arguments: lines 'scene.xml ref.exr [name=value "
                        "...]' (parameters added to every configuration for that scene; paths "
                        "relative to the list)");
    cmp.time = 0;
    compare->add_option("--time", cmp.time, "Time budget per render (s)")
        ->check(CLI::PositiveNumber);
    compare->add_option("--spp", cmp.spp, "Samples per pixel per render (with or without --time)");
    compare->add_option("--integrators", cmp_args.integrators,
                        "Configurations 'path;bdpt maxDepth=5' (';' or ',' between them)")
        ->required();
    compare->add_flag("--skip-unknown", cmp.skip_unknown,
                      "Leave out configurations whose integrator this build does not implement "
                      "(with a warning) instead of failing");
    compare->add_option("--make-ref", cmp_args.make_ref,
                        "Render each reference first with this configuration and write it to "
                        "its --ref path (e.g. 'bdpt maxDepth=7')");
    compare->add_option("--ref-time", cmp.reference_time, "Time budget of --make-ref (s)")
        ->check(CLI::PositiveNumber);
    compare->add_option("--ref-spp", cmp.reference_spp, "Samples per pixel of --make-ref");
    compare->add_option("--repeat", cmp.repeat, "Repetitions with different seeds")
        ->check(CLI::PositiveNumber);
    compare->add_option("--snapshots", cmp.snapshots,
                        "Points K on the error curve: separate renders of T*k/K s")
        ->check(CLI::PositiveNumber);
    compare->add_option("--threads", cmp.threads, "Worker threads (default: all cores)")
        ->check(CLI::NonNegativeNumber);
    compare->add_option("--seed", cmp.seed, "Base random seed");
    compare->add_option("-o,--output", cmp.output_dir, "Report folder")->required();
    compare->add_flag("-q,--quiet", cmp.quiet, "No per-run log lines");

    CLI11_PARSE(app, argc, argv);
    if (dist::distributed() && !render->parsed()) {
        if (dist::is_root())
            log_message(LogLevel::Error, "under mpirun only `speculum render` is distributed; run "
                                         "the other commands as a single process");
        return 1;
    }
    try {
        if (render->parsed())
            return cmd_render(render_args, out, png, spp, time_limit, threads, seed, quiet,
                              checkpoint_minutes, resume, reduce_interval);
        if (diff->parsed()) return cmd_diff(diff_a, diff_b, diff_out, diff_exclude);
        if (convert->parsed()) return cmd_convert(conv_in, conv_out, conv_exposure, conv_gamma);
        if (compare->parsed()) return cmd_compare(compare_args, cmp_args, cmp);
        return cmd_info(info_args);
    } catch (const SceneError &e) {
        log_message(LogLevel::Error, e.what());
        return 1;
    } catch (const std::exception &e) {
        log_message(LogLevel::Error, e.what());
        return 2;
    }
}
