// Equal-time comparison runs and the machine-readable report (see compare.h).

#include "speculum/eval/compare.h"

#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/eval/report_html.h"
#include "speculum/image/colormap.h"
#include "speculum/image/metrics.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/plugins.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace speculum {

std::string IntegratorConfig::label() const {
    std::string s = name;
    for (auto &[k, v] : params) s += " " + k + "=" + v;
    return s;
}

namespace {

std::string make_slug(const std::string &label) {
    std::string s;
    for (char c : label) {
        const unsigned char u = static_cast<unsigned char>(c);
        if (std::isalnum(u) || c == '-')
            s += char(std::tolower(u));
        else if (!s.empty() && s.back() != '_')
            s += '_';
    }
    while (!s.empty() && s.back() == '_') s.pop_back();
    return s.empty() ? "config" : s;
}

std::vector<std::string> split_any(const std::string &s, const std::string &seps) {
    std::vector<std::string> out;
    std::string cur;
    for (char c : s) {
        if (seps.find(c) != std::string::npos) {
            out.push_back(cur);
            cur.clear();
        } else {
            cur += c;
        }
    }
    out.push_back(cur);
    return out;
}

std::string trim(const std::string &s) {
    const auto b = s.find_first_not_of(" \t\n");
    if (b == std::string::npos) return {};
    return s.substr(b, s.find_last_not_of(" \t\n") - b + 1);
}

/// JSON number: shortest round-trip form; NaN and Inf (not JSON) become null.
std::string json_number(double v) {
    if (!std::isfinite(v)) return "null";
    return fmt::format("{}", v);
}

std::string json_string(const std::string &s) {
    std::string out = "\"";
    for (char c : s) {
        switch (c) {
        case '"':
            out += "\\\"";
            break;
        case '\\':
            out += "\\\\";
            break;
        case '\n':
            out += "\\n";
            break;
        case '\t':
            out += "\\t";
            break;
        default:
            if (static_cast<unsigned char>(c) < 0x20)
                out += fmt::format("\\u{:04x}", int(c));
            else
                out += c;
        }
    }
    return out + "\"";
}

std::string csv_field(const std::string &s) {
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string out = "\"";
    for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
    return out + "\"";
}

std::string stats_json(const StatList &stats) {
    std::string s = "{";
    for (size_t i = 0; i < stats.size(); ++i)
        s += (i ? ", " : "") + json_string(stats[i].first) + ": " + json_number(stats[i].second);
    return s + "}";
}

std::string run_json(const RunMetrics &m) {
    return fmt::format("{{\"repetition\": {}, \"budget_s\": {}, \"budget_spp\": {}, \"seconds\": "
                       "{}, \"seed\": {}, "
                       "\"samples\": {}, \"spp\": {}, \"invalid_samples\": {}, \"nonfinite\": {}, "
                       "\"rel_mse\": {}, "
                       "\"rel_mse_trimmed\": {}, \"mse\": {}, "
                       "\"mae\": {}, \"mean_ratio\": {}, \"stats\": {}}}",
                       m.repetition, json_number(m.budget), m.budget_spp, json_number(m.seconds),
                       m.seed, m.samples, json_number(m.spp), m.invalid_samples, m.nonfinite,
                       json_number(m.rel_mse), json_number(m.rel_mse_trimmed), json_number(m.mse),
                       json_number(m.mae), json_number(m.mean_ratio), stats_json(m.stats));
}

/// The window of size w x h (a grid of half-window steps) with the largest summed finite
/// per-pixel error over all maps.
std::pair<int, int> worst_window(const std::vector<Image> &errors, int width, int height, int w,
                                 int h) {
    int best_x = 0, best_y = 0;
    double best = -1;
    const int sx = std::max(1, w / 2), sy = std::max(1, h / 2);
    for (int y0 = 0; y0 + h <= height; y0 += sy)
        for (int x0 = 0; x0 + w <= width; x0 += sx) {
            double s = 0;
            for (const Image &e : errors)
                for (int y = y0; y < y0 + h; ++y)
                    for (int x = x0; x < x0 + w; ++x) {
                        const double v = e.at(x, y, 0);
                        if (std::isfinite(v)) s += v;
                    }
            if (s > best) {
                best = s;
                best_x = x0;
                best_y = y0;
            }
        }
    return {best_x, best_y};
}

/// The scene with the integrator of `cfg`. A fallback integrator would silently compare
/// something else than what was asked: that is a SceneError.
std::unique_ptr<Scene> load_with(const std::string &file, LoadOptions lo,
                                 const IntegratorConfig &cfg) {
    lo.integrator_type = cfg.name;
    lo.integrator_params = cfg.params;
    auto scene = load_scene(file, lo);
    for (const auto &[plugin, n] : scene->stats().fallbacks)
        if (plugin.rfind("integrator:", 0) == 0)
            throw_scene_error({},
                              "compare: integrator '{}' is not implemented (the loader would "
                              "fall back to another one)",
                              cfg.name);
    return scene;
}

} // namespace

StatList mean_stats(const std::vector<StatList> &lists) {
    StatList sum;
    std::vector<int> count;
    for (const StatList &l : lists)
        for (const auto &[name, v] : l) {
            size_t i = 0;
            while (i < sum.size() && sum[i].first != name) ++i;
            if (i == sum.size()) {
                sum.emplace_back(name, 0.0);
                count.push_back(0);
            }
            sum[i].second += v;
            ++count[i];
        }
    for (size_t i = 0; i < sum.size(); ++i) sum[i].second /= count[i];
    return sum;
}

std::vector<std::string> stat_names(const std::vector<ConfigResult> &results) {
    std::vector<std::string> names;
    for (const ConfigResult &c : results)
        for (const RunMetrics &m : c.runs)
            for (const auto &st : m.stats)
                if (std::find(names.begin(), names.end(), st.first) == names.end())
                    names.push_back(st.first);
    return names;
}

std::vector<IntegratorConfig> parse_integrator_configs(const std::string &spec) {
    std::vector<IntegratorConfig> out;
    for (const std::string &part : split_any(spec, ";,")) {
        const std::string p = trim(part);
        if (p.empty())
            throw_scene_error({},
                              "--integrators '{}': empty configuration (separate "
                              "configurations with ';' or ',')",
                              spec);
        std::istringstream words(p);
        IntegratorConfig c;
        words >> c.name;
        std::string w;
        while (words >> w) {
            const auto eq = w.find('=');
            if (eq == std::string::npos || eq == 0 || eq + 1 == w.size())
                throw_scene_error({},
                                  "--integrators: parameter '{}' of '{}' must have the form "
                                  "name=value",
                                  w, c.name);
            c.params.emplace_back(w.substr(0, eq), w.substr(eq + 1));
        }
        out.push_back(std::move(c));
    }
    std::set<std::string> used;
    for (auto &c : out) {
        const std::string base = make_slug(c.label());
        std::string s = base;
        for (int i = 2; used.count(s); ++i) s = fmt::format("{}_{}", base, i);
        used.insert(s);
        c.slug = s;
    }
    return out;
}

std::vector<std::string> implemented_integrators() {
    std::vector<std::string> names;
    for (const PluginEntry &e : plugin_table(ObjectKind::Integrator)) names.emplace_back(e.name);
    return names;
}

std::vector<SceneSpec> read_scene_list(const std::string &file) {
    std::ifstream in(file);
    if (!in) throw_scene_error({}, "--scenes {}: cannot read the scene list", file);
    const fs::path base = fs::path(file).parent_path();
    auto resolve = [&](const std::string &p) {
        const fs::path q(p);
        return (q.is_absolute() || base.empty() ? q : base / q).string();
    };
    std::vector<SceneSpec> out;
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) {
        const auto hash = line.find('#');
        if (hash != std::string::npos) line.erase(hash);
        std::istringstream words(line);
        std::string scene, ref, w;
        if (!(words >> scene)) continue;
        if (!(words >> ref) || ref.find('=') != std::string::npos)
            throw_scene_error({},
                              "{}:{}: '{}' needs a reference image: 'scene.xml ref.exr "
                              "[name=value ...]'",
                              file, n, scene);
        SceneSpec s{resolve(scene), resolve(ref), {}};
        while (words >> w) {
            const auto eq = w.find('=');
            if (eq == std::string::npos || eq == 0 || eq + 1 == w.size())
                throw_scene_error({}, "{}:{}: parameter '{}' must have the form name=value", file,
                                  n, w);
            s.params.emplace_back(w.substr(0, eq), w.substr(eq + 1));
        }
        out.push_back(std::move(s));
    }
    if (out.empty()) throw_scene_error({}, "--scenes {}: no scenes in the list", file);
    return out;
}

size_t CompareReport::runs_done() const {
    size_t n = 0;
    for (const SceneResult &s : scenes)
        for (const ConfigResult &c : s.results) n += c.runs.size();
    return n;
}

size_t CompareReport::runs_planned() const {
    return scenes.size() * configs.size() * size_t(repeat) * size_t(snapshots);
}

namespace {

bool is_cancelled(const CompareOptions &o) {
    return o.cancel && o.cancel->load();
}

/// `cfg` with the scene's parameters that it does not set itself.
IntegratorConfig with_scene_params(IntegratorConfig cfg, const SceneSpec &spec) {
    for (const auto &[k, v] : spec.params) {
        const bool set = std::any_of(cfg.params.begin(), cfg.params.end(),
                                     [&](const auto &p) { return p.first == k; });
        if (!set) cfg.params.emplace_back(k, v);
    }
    return cfg;
}

/// Name of a scene in the report: ".../NAME/scene.xml" -> NAME, else the file's stem.
std::string scene_label(const std::string &file) {
    const fs::path p(file);
    if (p.filename() == "scene.xml" && p.has_parent_path() && !p.parent_path().filename().empty())
        return p.parent_path().filename().string();
    return p.stem().string();
}

/// The render's error against the reference.
RunMetrics measure(const RenderResult &rr, const Image &reference, const RenderOptions &ro,
                   int repetition) {
    const ImageDifference d = compare_images(rr.image, reference);
    RunMetrics m;
    m.budget = ro.time_limit;
    m.budget_spp = ro.spp;
    m.seconds = rr.seconds;
    m.repetition = repetition;
    m.seed = ro.seed;
    m.samples = rr.samples;
    m.spp = double(rr.samples) / (double(rr.image.width()) * rr.image.height());
    m.invalid_samples = rr.invalid_samples;
    m.nonfinite = d.nonfinite_x;
    m.rel_mse = d.rel_mse;
    m.rel_mse_trimmed = relative_mse_trimmed(rr.image, reference);
    m.mse = d.mse;
    m.mae = d.mae;
    m.mean_ratio = d.mean_luminance_ratio;
    m.stats = rr.stats;
    return m;
}

/// Means over the completed repetitions, per snapshot budget (in budget order).
std::vector<RunMetrics> means_per_snapshot(const std::vector<RunMetrics> &runs, int snapshots) {
    std::vector<RunMetrics> out;
    for (int k = 0; k < snapshots; ++k) {
        std::vector<const RunMetrics *> group;
        // Runs are repetition-major with `snapshots` entries per complete repetition; the last
        // repetition may be cut short by cancellation.
        for (size_t i = size_t(k); i < runs.size(); i += size_t(snapshots))
            group.push_back(&runs[i]);
        if (group.empty()) continue;
        const double n = double(group.size());
        RunMetrics mean;
        mean.budget = group[0]->budget;
        mean.budget_spp = group[0]->budget_spp;
        mean.repetition = -1;
        mean.averaged = int(group.size());
        std::vector<StatList> stats;
        uint64_t samples = 0;
        for (const RunMetrics *m : group) {
            mean.seconds += m->seconds / n;
            samples += m->samples;
            mean.spp += m->spp / n;
            mean.invalid_samples += m->invalid_samples;
            mean.nonfinite += m->nonfinite;
            mean.rel_mse += m->rel_mse / n;
            mean.rel_mse_trimmed += m->rel_mse_trimmed / n;
            mean.mse += m->mse / n;
            mean.mae += m->mae / n;
            mean.mean_ratio += m->mean_ratio / n;
            stats.push_back(m->stats);
        }
        mean.samples = samples / group.size(); // mean; the totals over repetitions are in runs
        mean.stats = mean_stats(stats);
        out.push_back(std::move(mean));
    }
    return out;
}

/// Runs every configuration on one scene and writes its images; fills `sr`. Returns normally
/// when cancelled (the runs completed so far are kept).
void run_scene(const CompareOptions &opts, const SceneSpec &spec,
               const std::vector<IntegratorConfig> &configs, const ErrorMapRange &range,
               const fs::path &dir, bool keep_going, SceneResult &sr) {
    sr.started = true;
    if (opts.make_reference) {
        const IntegratorConfig cfg = with_scene_params(*opts.make_reference, spec);
        auto scene = load_with(spec.scene, opts.load, cfg);
        RenderOptions ro;
        ro.seed = opts.seed + 7919;
        ro.threads = opts.threads;
        ro.progress = !opts.quiet;
        ro.cancel = opts.cancel;
        if (opts.reference_spp > 0)
            ro.spp = opts.reference_spp;
        else
            ro.time_limit = opts.reference_time;
        const RenderResult rr = scene->integrator()->render(*scene, ro);
        if (rr.cancelled || is_cancelled(opts)) {
            sr.error = "interrupted while rendering the reference (not written)";
            return;
        }
        write_image(rr.image, spec.reference);
        sr.reference_made_by = fmt::format(
            "{}: {:.1f} spp in {:.1f} s", scene->integrator()->to_string(),
            double(rr.samples) / (double(rr.image.width()) * rr.image.height()), rr.seconds);
        if (!opts.quiet)
            log_info("compare: reference {} rendered with {}", spec.reference,
                     sr.reference_made_by);
    }
    const Image reference = read_image(spec.reference);
    sr.width = reference.width();
    sr.height = reference.height();
    fs::create_directories(dir / sr.folder);

    WriteOptions tonemap;
    std::vector<Image> finals, error_maps;
    std::vector<size_t> with_image; // indices of results that have an image
    bool stopped = false;
    for (const IntegratorConfig &base : configs) {
        if (stopped || is_cancelled(opts)) {
            stopped = true;
            break;
        }
        const IntegratorConfig cfg = with_scene_params(base, spec);
        ConfigResult res;
        res.config = cfg;
        Image image;
        // Loads the scene with this configuration and renders every run into `res`.
        auto run_config = [&] {
            LoadOptions lo = opts.load;
            if (!lo.film_size) lo.film_size = Vec2i(reference.width(), reference.height());
            auto scene = load_with(spec.scene, lo, cfg);
            if (opts.wrap_integrator)
                scene->set_integrator(opts.wrap_integrator(scene->integrator()));
            if (sr.results.empty())
                for (const auto &[plugin, n] : scene->stats().fallbacks)
                    sr.fallbacks.push_back(plugin);
            const Vec2i crop = scene->sensor().film().crop_size();
            if (crop.x != reference.width() || crop.y != reference.height())
                throw_scene_error({}, "compare: {} renders {}x{} but the reference {} is {}x{}",
                                  spec.scene, crop.x, crop.y, spec.reference, reference.width(),
                                  reference.height());
            tonemap.exposure = scene->sensor().film().exposure;
            tonemap.gamma = scene->sensor().film().gamma > 0 ? scene->sensor().film().gamma : 0;

            res.integrator = scene->integrator()->to_string();
            for (int r = 0; r < opts.repeat && !stopped; ++r)
                for (int k = 1; k <= opts.snapshots; ++k) {
                    if (is_cancelled(opts)) {
                        stopped = true;
                        break;
                    }
                    RenderOptions ro;
                    ro.seed = opts.seed + uint64_t(r) * 1000003u + uint64_t(k);
                    ro.time_limit = opts.time * double(k) / double(opts.snapshots);
                    if (opts.spp > 0)
                        ro.spp = std::max<uint64_t>(1, opts.spp * uint64_t(k) /
                                                           uint64_t(opts.snapshots));
                    ro.threads = opts.threads;
                    ro.progress = false;
                    ro.cancel = opts.cancel;
                    RenderResult rr = scene->integrator()->render(*scene, ro);
                    if (rr.cancelled || is_cancelled(opts)) {
                        // Stopped before its budget: not a measurement at that budget.
                        stopped = true;
                        break;
                    }
                    if (rr.image.width() != reference.width() ||
                        rr.image.height() != reference.height())
                        throw_scene_error({},
                                          "compare: {} rendered {}x{} but the reference {} is "
                                          "{}x{}",
                                          spec.scene, rr.image.width(), rr.image.height(),
                                          spec.reference, reference.width(), reference.height());
                    const RunMetrics m = measure(rr, reference, ro, r);
                    res.runs.push_back(m);
                    if (!opts.quiet)
                        log_info("compare: {}: {} rep {} budget {:.3g} s: {:.3g} s, {:.1f} spp, "
                                 "relMSE {:.4g}",
                                 sr.label, cfg.label(), r, m.budget, m.seconds, m.spp, m.rel_mse);
                    if (r == 0) {
                        image = std::move(rr.image);
                        res.image_run = int(res.runs.size()) - 1;
                    }
                }
        };
        try {
            run_config();
        } catch (const std::exception &e) {
            // With several scenes, a configuration that fails (e.g. a parameter its integrator
            // rejects) is reported in its row and the others go on.
            if (!keep_going) throw;
            res.error = e.what();
            res.runs.clear();
            res.image_run = -1;
            log_warn("compare: {}: {}: {}", sr.label, cfg.label(), e.what());
        }
        res.mean_per_snapshot = means_per_snapshot(res.runs, opts.snapshots);
        if (res.image_run >= 0) {
            res.image_exr = sr.folder + cfg.slug + ".exr";
            res.image_png = sr.folder + cfg.slug + ".png";
            res.error_png = sr.folder + cfg.slug + "_error.png";
            res.crop_png = sr.folder + "crop_" + cfg.slug + ".png";
            write_image(image, (dir / res.image_exr).string());
            write_image(image, (dir / res.image_png).string(), tonemap);
            Image err = relative_error_image(image, reference);
            write_error_map_png(err, (dir / res.error_png).string(), range);
            error_maps.push_back(std::move(err));
            finals.push_back(std::move(image));
            with_image.push_back(sr.results.size());
        }
        sr.results.push_back(std::move(res));
    }
    sr.complete = !stopped && sr.results.size() == configs.size();
    for (const ConfigResult &c : sr.results)
        if (c.runs.size() != size_t(opts.repeat) * size_t(opts.snapshots) || !c.error.empty())
            sr.complete = false;

    sr.reference_png = sr.folder + "reference.png";
    write_image(reference, (dir / sr.reference_png).string(), tonemap);
    if (finals.empty()) return;
    sr.reference_crop_png = sr.folder + "crop_reference.png";
    sr.crop_w = std::clamp(std::min(sr.width, sr.height) / 4, std::min(8, sr.width), 128);
    sr.crop_h = std::min(sr.crop_w, sr.height);
    sr.crop_w = std::min(sr.crop_w, sr.width);
    std::tie(sr.crop_x, sr.crop_y) =
        worst_window(error_maps, sr.width, sr.height, sr.crop_w, sr.crop_h);
    write_image(crop_image(reference, sr.crop_x, sr.crop_y, sr.crop_w, sr.crop_h),
                (dir / sr.reference_crop_png).string(), tonemap);
    for (size_t i = 0; i < finals.size(); ++i)
        write_image(crop_image(finals[i], sr.crop_x, sr.crop_y, sr.crop_w, sr.crop_h),
                    (dir / sr.results[with_image[i]].crop_png).string(), tonemap);
}

} // namespace

CompareReport run_compare(const CompareOptions &opts) {
    if (!(opts.time >= 0) || !std::isfinite(opts.time))
        throw_scene_error({}, "compare: --time {} must be positive", opts.time);
    if (opts.time == 0 && opts.spp == 0)
        throw_scene_error({}, "compare: give a time budget (--time) or samples per pixel (--spp)");
    if (opts.repeat < 1) throw_scene_error({}, "compare: --repeat {} must be >= 1", opts.repeat);
    if (opts.snapshots < 1)
        throw_scene_error({}, "compare: --snapshots {} must be >= 1", opts.snapshots);
    if (opts.configs.empty()) throw_scene_error({}, "compare: no integrator configurations");
    if (opts.output_dir.empty()) throw_scene_error({}, "compare: no output folder (-o)");
    if (opts.make_reference && !(opts.reference_time > 0) && opts.reference_spp == 0)
        throw_scene_error({}, "compare: the reference needs a time or a sample count");

    std::vector<SceneSpec> specs = opts.scenes;
    if (specs.empty()) specs.push_back({opts.scene, opts.reference, {}});

    CompareReport rep;
    rep.time = opts.time;
    rep.spp = opts.spp;
    rep.repeat = opts.repeat;
    rep.snapshots = opts.snapshots;
    rep.threads = opts.threads;

    // --- Configurations this build can run ---------------------------------------------------
    const std::vector<std::string> known = implemented_integrators();
    std::string known_list;
    for (const std::string &k : known) known_list += (known_list.empty() ? "" : ", ") + k;
    auto is_known = [&](const std::string &name) {
        return std::find(known.begin(), known.end(), name) != known.end();
    };
    std::vector<IntegratorConfig> configs;
    for (const IntegratorConfig &c : opts.configs) {
        if (is_known(c.name)) {
            configs.push_back(c);
            continue;
        }
        if (!opts.skip_unknown)
            throw_scene_error({},
                              "compare: integrator '{}' is not implemented in this build "
                              "(implemented: {}; --skip-unknown leaves such configurations out)",
                              c.name, known_list);
        rep.skipped.push_back(
            fmt::format("{}: integrator '{}' is not implemented in this build", c.label(), c.name));
        log_warn("compare: skipping '{}': integrator '{}' is not implemented in this build "
                 "(implemented: {})",
                 c.label(), c.name, known_list);
    }
    if (configs.empty())
        throw_scene_error({},
                          "compare: none of the configurations has an implemented "
                          "integrator (implemented: {})",
                          known_list);
    if (opts.make_reference && !is_known(opts.make_reference->name))
        throw_scene_error({},
                          "compare: --make-ref integrator '{}' is not implemented in this "
                          "build (implemented: {})",
                          opts.make_reference->name, known_list);
    rep.configs = configs;

    // --- Scene sections ----------------------------------------------------------------------
    std::set<std::string> used;
    for (const SceneSpec &spec : specs) {
        SceneResult sr;
        sr.scene = spec.scene;
        sr.reference = spec.reference;
        sr.params = spec.params;
        sr.label = scene_label(spec.scene);
        std::string base = make_slug(sr.label), slug = base;
        for (int i = 2; used.count(slug); ++i) slug = fmt::format("{}_{}", base, i);
        used.insert(slug);
        if (slug != base) sr.label += fmt::format(" ({})", slug.substr(base.size() + 1));
        sr.slug = slug;
        sr.folder = specs.size() > 1 ? slug + "/" : "";
        rep.scenes.push_back(std::move(sr));
    }
    const fs::path dir(opts.output_dir);
    fs::create_directories(dir);
    const ErrorMapRange range{rep.error_log10_min, rep.error_log10_max};
    for (size_t i = 0; i < specs.size(); ++i) {
        if (is_cancelled(opts)) break;
        try {
            run_scene(opts, specs[i], configs, range, dir, specs.size() > 1, rep.scenes[i]);
        } catch (const std::exception &e) {
            if (specs.size() == 1) throw;
            rep.scenes[i].error = e.what();
            log_warn("compare: {}: {}; going on with the next scene", rep.scenes[i].label,
                     e.what());
        }
    }
    rep.interrupted = is_cancelled(opts);
    write_report(rep, opts.output_dir);
    return rep;
}

void write_report(const CompareReport &rep, const std::string &dir_name) {
    write_report_data(rep, dir_name);
    const fs::path dir(dir_name);
    std::ofstream html(dir / "index.html");
    html << report_html(rep);
    if (!html.flush())
        throw_scene_error({}, "compare: cannot write {}", (dir / "index.html").string());
}

void write_report_data(const CompareReport &rep, const std::string &dir_name) {
    const fs::path dir(dir_name);
    std::ostringstream js;
    js << "{\n  \"time_s\": " << json_number(rep.time) << ", \"spp\": " << rep.spp
       << ", \"repeat\": " << rep.repeat << ", \"snapshots\": " << rep.snapshots
       << ", \"threads\": " << rep.threads << ",\n  \"rel_mse_eps\": " << json_number(k_rel_mse_eps)
       << ",\n  \"snapshot_budgets\": \"t_k = time_s * k / snapshots, separate renders\""
       << ",\n  \"interrupted\": " << (rep.interrupted ? "true" : "false")
       << ", \"runs_done\": " << rep.runs_done() << ", \"runs_planned\": " << rep.runs_planned()
       << ",\n  \"skipped\": [";
    for (size_t i = 0; i < rep.skipped.size(); ++i)
        js << (i ? ", " : "") << json_string(rep.skipped[i]);
    js << "],\n  \"scenes\": [";
    for (size_t si = 0; si < rep.scenes.size(); ++si) {
        const SceneResult &s = rep.scenes[si];
        js << (si ? "," : "") << "\n  {\"scene\": " << json_string(s.scene)
           << ", \"label\": " << json_string(s.label) << ", \"slug\": " << json_string(s.slug)
           << ",\n   \"reference\": " << json_string(s.reference) << ", \"params\": {";
        for (size_t i = 0; i < s.params.size(); ++i)
            js << (i ? ", " : "") << json_string(s.params[i].first) << ": "
               << json_string(s.params[i].second);
        js << "}, \"width\": " << s.width << ", \"height\": " << s.height
           << ",\n   \"started\": " << (s.started ? "true" : "false")
           << ", \"complete\": " << (s.complete ? "true" : "false")
           << ", \"error\": " << json_string(s.error)
           << ",\n   \"reference_made_by\": " << json_string(s.reference_made_by)
           << ",\n   \"fallbacks\": [";
        for (size_t i = 0; i < s.fallbacks.size(); ++i)
            js << (i ? ", " : "") << json_string(s.fallbacks[i]);
        js << "],\n   \"crop\": [" << s.crop_x << ", " << s.crop_y << ", " << s.crop_w << ", "
           << s.crop_h << "],\n   \"configs\": [";
        for (size_t i = 0; i < s.results.size(); ++i) {
            const ConfigResult &c = s.results[i];
            js << (i ? "," : "") << "\n    {\"label\": " << json_string(c.config.label())
               << ", \"slug\": " << json_string(c.config.slug)
               << ", \"integrator\": " << json_string(c.integrator)
               << ", \"error\": " << json_string(c.error)
               << ",\n     \"image_exr\": " << json_string(c.image_exr)
               << ", \"image_png\": " << json_string(c.image_png)
               << ", \"error_png\": " << json_string(c.error_png)
               << ", \"crop_png\": " << json_string(c.crop_png) << ",\n     \"final\": "
               << (c.image_run >= 0 ? run_json(c.runs[size_t(c.image_run)]) : "null")
               << ",\n     \"mean\": [";
            for (size_t k = 0; k < c.mean_per_snapshot.size(); ++k)
                js << (k ? ",\n       " : "\n       ") << run_json(c.mean_per_snapshot[k]);
            js << "],\n     \"runs\": [";
            for (size_t k = 0; k < c.runs.size(); ++k)
                js << (k ? ",\n       " : "\n       ") << run_json(c.runs[k]);
            js << "]}";
        }
        js << "]}";
    }
    js << "\n  ]\n}\n";
    std::ofstream json_file(dir / "results.json");
    json_file << js.str();
    if (!json_file.flush())
        throw_scene_error({}, "compare: cannot write {}", (dir / "results.json").string());

    std::ostringstream csv;
    csv << "scene,config,integrator,repetition,budget_s,budget_spp,seconds,seed,samples,spp,"
           "invalid_samples,nonfinite,rel_mse,rel_mse_trimmed,mse,mae,mean_ratio";
    // One column per statistic any run reported ("stat:<name>"), empty where a run has none.
    std::vector<std::string> names;
    for (const SceneResult &s : rep.scenes)
        for (const std::string &n : stat_names(s.results))
            if (std::find(names.begin(), names.end(), n) == names.end()) names.push_back(n);
    for (const std::string &n : names) csv << "," << csv_field("stat:" + n);
    csv << "\n";
    for (const SceneResult &s : rep.scenes)
        for (const ConfigResult &c : s.results)
            for (const RunMetrics &m : c.runs) {
                csv << csv_field(s.label) << "," << csv_field(c.config.label()) << ","
                    << csv_field(c.integrator) << "," << m.repetition << ","
                    << fmt::format("{}", m.budget) << "," << m.budget_spp << ","
                    << fmt::format("{}", m.seconds) << "," << m.seed << "," << m.samples << ","
                    << fmt::format("{}", m.spp) << "," << m.invalid_samples << "," << m.nonfinite
                    << "," << fmt::format("{}", m.rel_mse) << ","
                    << fmt::format("{}", m.rel_mse_trimmed) << "," << fmt::format("{}", m.mse)
                    << "," << fmt::format("{}", m.mae) << "," << fmt::format("{}", m.mean_ratio);
                for (const std::string &n : names) {
                    csv << ",";
                    for (const auto &[k, v] : m.stats)
                        if (k == n) {
                            csv << fmt::format("{}", v);
                            break;
                        }
                }
                csv << "\n";
            }
    std::ofstream csv_file(dir / "results.csv");
    csv_file << csv.str();
    if (!csv_file.flush())
        throw_scene_error({}, "compare: cannot write {}", (dir / "results.csv").string());
}

} // namespace speculum
