// Equal-time comparison runs and the machine-readable report (see compare.h).

#include "speculum/eval/compare.h"

#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/eval/report_html.h"
#include "speculum/image/colormap.h"
#include "speculum/image/metrics.h"
#include "speculum/integrator/integrator.h"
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

std::vector<std::string> stat_names(const CompareReport &rep) {
    std::vector<std::string> names;
    for (const ConfigResult &c : rep.results)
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

    CompareReport rep;
    if (opts.make_reference) {
        if (!(opts.reference_time > 0) && opts.reference_spp == 0)
            throw_scene_error({}, "compare: the reference needs a time or a sample count");
        auto scene = load_with(opts.scene, opts.load, *opts.make_reference);
        RenderOptions ro;
        ro.seed = opts.seed + 7919;
        ro.threads = opts.threads;
        ro.progress = !opts.quiet;
        if (opts.reference_spp > 0)
            ro.spp = opts.reference_spp;
        else
            ro.time_limit = opts.reference_time;
        const RenderResult rr = scene->integrator()->render(*scene, ro);
        write_image(rr.image, opts.reference);
        rep.reference_made_by = fmt::format(
            "{}: {:.1f} spp in {:.1f} s", scene->integrator()->to_string(),
            double(rr.samples) / (double(rr.image.width()) * rr.image.height()), rr.seconds);
        if (!opts.quiet)
            log_info("compare: reference {} rendered with {}", opts.reference,
                     rep.reference_made_by);
    }
    const Image reference = read_image(opts.reference);
    const fs::path dir(opts.output_dir);
    fs::create_directories(dir);

    rep.scene = opts.scene;
    rep.reference = opts.reference;
    rep.width = reference.width();
    rep.height = reference.height();
    rep.time = opts.time;
    rep.spp = opts.spp;
    rep.repeat = opts.repeat;
    rep.snapshots = opts.snapshots;
    rep.threads = opts.threads;
    const ErrorMapRange range{rep.error_log10_min, rep.error_log10_max};

    WriteOptions tonemap;
    std::vector<Image> finals, error_maps;
    for (const IntegratorConfig &cfg : opts.configs) {
        LoadOptions lo = opts.load;
        if (!lo.film_size) lo.film_size = Vec2i(reference.width(), reference.height());
        auto scene = load_with(opts.scene, lo, cfg);
        if (opts.wrap_integrator) scene->set_integrator(opts.wrap_integrator(scene->integrator()));
        if (rep.results.empty())
            for (const auto &[plugin, n] : scene->stats().fallbacks)
                rep.fallbacks.push_back(plugin);
        const Vec2i crop = scene->sensor().film().crop_size();
        if (crop.x != reference.width() || crop.y != reference.height())
            throw_scene_error({}, "compare: {} renders {}x{} but the reference {} is {}x{}",
                              opts.scene, crop.x, crop.y, opts.reference, reference.width(),
                              reference.height());
        tonemap.exposure = scene->sensor().film().exposure;
        tonemap.gamma = scene->sensor().film().gamma > 0 ? scene->sensor().film().gamma : 0;

        ConfigResult res;
        res.config = cfg;
        res.integrator = scene->integrator()->to_string();
        Image final_image;
        for (int r = 0; r < opts.repeat; ++r)
            for (int k = 1; k <= opts.snapshots; ++k) {
                RenderOptions ro;
                ro.seed = opts.seed + uint64_t(r) * 1000003u + uint64_t(k);
                ro.time_limit = opts.time * double(k) / double(opts.snapshots);
                if (opts.spp > 0)
                    ro.spp =
                        std::max<uint64_t>(1, opts.spp * uint64_t(k) / uint64_t(opts.snapshots));
                ro.threads = opts.threads;
                ro.progress = false;
                RenderResult rr = scene->integrator()->render(*scene, ro);
                if (rr.image.width() != reference.width() ||
                    rr.image.height() != reference.height())
                    throw_scene_error({},
                                      "compare: {} rendered {}x{} but the reference {} is "
                                      "{}x{}",
                                      opts.scene, rr.image.width(), rr.image.height(),
                                      opts.reference, reference.width(), reference.height());
                const ImageDifference d = compare_images(rr.image, reference);
                RunMetrics m;
                m.budget = ro.time_limit;
                m.budget_spp = ro.spp;
                m.seconds = rr.seconds;
                m.repetition = r;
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
                res.runs.push_back(m);
                if (!opts.quiet)
                    log_info("compare: {} rep {} budget {:.3g} s: {:.3g} s, {:.1f} spp, relMSE "
                             "{:.4g}",
                             cfg.label(), r, m.budget, m.seconds, m.spp, m.rel_mse);
                if (r == 0 && k == opts.snapshots) final_image = std::move(rr.image);
            }
        for (int k = 0; k < opts.snapshots; ++k) {
            RunMetrics mean;
            mean.budget = res.runs[size_t(k)].budget;
            mean.budget_spp = res.runs[size_t(k)].budget_spp;
            mean.repetition = -1;
            std::vector<StatList> stats;
            for (int r = 0; r < opts.repeat; ++r) {
                const RunMetrics &m = res.runs[size_t(r) * opts.snapshots + k];
                stats.push_back(m.stats);
                mean.seconds += m.seconds / opts.repeat;
                mean.samples += m.samples;
                mean.spp += m.spp / opts.repeat;
                mean.invalid_samples += m.invalid_samples;
                mean.nonfinite += m.nonfinite;
                mean.rel_mse += m.rel_mse / opts.repeat;
                mean.rel_mse_trimmed += m.rel_mse_trimmed / opts.repeat;
                mean.mse += m.mse / opts.repeat;
                mean.mae += m.mae / opts.repeat;
                mean.mean_ratio += m.mean_ratio / opts.repeat;
            }
            mean.samples /= uint64_t(opts.repeat); // mean; the totals over repetitions are in runs
            mean.stats = mean_stats(stats);
            res.mean_per_snapshot.push_back(mean);
        }
        res.image_exr = cfg.slug + ".exr";
        res.image_png = cfg.slug + ".png";
        res.error_png = cfg.slug + "_error.png";
        res.crop_png = "crop_" + cfg.slug + ".png";
        write_image(final_image, (dir / res.image_exr).string());
        write_image(final_image, (dir / res.image_png).string(), tonemap);
        Image err = relative_error_image(final_image, reference);
        write_error_map_png(err, (dir / res.error_png).string(), range);
        error_maps.push_back(std::move(err));
        finals.push_back(std::move(final_image));
        rep.results.push_back(std::move(res));
    }

    rep.reference_png = "reference.png";
    rep.reference_crop_png = "crop_reference.png";
    write_image(reference, (dir / rep.reference_png).string(), tonemap);
    rep.crop_w = std::clamp(std::min(rep.width, rep.height) / 4, std::min(8, rep.width), 128);
    rep.crop_h = std::min(rep.crop_w, rep.height);
    rep.crop_w = std::min(rep.crop_w, rep.width);
    std::tie(rep.crop_x, rep.crop_y) =
        worst_window(error_maps, rep.width, rep.height, rep.crop_w, rep.crop_h);
    write_image(crop_image(reference, rep.crop_x, rep.crop_y, rep.crop_w, rep.crop_h),
                (dir / rep.reference_crop_png).string(), tonemap);
    for (size_t i = 0; i < finals.size(); ++i)
        write_image(crop_image(finals[i], rep.crop_x, rep.crop_y, rep.crop_w, rep.crop_h),
                    (dir / rep.results[i].crop_png).string(), tonemap);

    write_report_data(rep, opts.output_dir);
    std::ofstream html(dir / "index.html");
    html << report_html(rep);
    if (!html.flush())
        throw_scene_error({}, "compare: cannot write {}", (dir / "index.html").string());
    return rep;
}

void write_report_data(const CompareReport &rep, const std::string &dir_name) {
    const fs::path dir(dir_name);
    std::ostringstream js;
    js << "{\n  \"scene\": " << json_string(rep.scene)
       << ",\n  \"reference\": " << json_string(rep.reference) << ",\n  \"width\": " << rep.width
       << ", \"height\": " << rep.height << ",\n  \"time_s\": " << json_number(rep.time)
       << ", \"spp\": " << rep.spp << ", \"repeat\": " << rep.repeat
       << ", \"snapshots\": " << rep.snapshots << ", \"threads\": " << rep.threads
       << ",\n  \"rel_mse_eps\": " << json_number(k_rel_mse_eps)
       << ",\n  \"reference_made_by\": " << json_string(rep.reference_made_by)
       << ",\n  \"fallbacks\": [";
    for (size_t i = 0; i < rep.fallbacks.size(); ++i)
        js << (i ? ", " : "") << json_string(rep.fallbacks[i]);
    js << "]"
       << ",\n  \"snapshot_budgets\": \"t_k = time_s * k / snapshots, separate renders\""
       << ",\n  \"crop\": [" << rep.crop_x << ", " << rep.crop_y << ", " << rep.crop_w << ", "
       << rep.crop_h << "],\n  \"configs\": [";
    for (size_t i = 0; i < rep.results.size(); ++i) {
        const ConfigResult &c = rep.results[i];
        js << (i ? "," : "") << "\n    {\"label\": " << json_string(c.config.label())
           << ", \"slug\": " << json_string(c.config.slug)
           << ", \"integrator\": " << json_string(c.integrator)
           << ",\n     \"image_exr\": " << json_string(c.image_exr)
           << ", \"image_png\": " << json_string(c.image_png)
           << ", \"error_png\": " << json_string(c.error_png)
           << ", \"crop_png\": " << json_string(c.crop_png)
           << ",\n     \"final\": " << run_json(c.runs[size_t(rep.snapshots - 1)])
           << ",\n     \"mean\": [";
        for (size_t k = 0; k < c.mean_per_snapshot.size(); ++k)
            js << (k ? ",\n       " : "\n       ") << run_json(c.mean_per_snapshot[k]);
        js << "],\n     \"runs\": [";
        for (size_t k = 0; k < c.runs.size(); ++k)
            js << (k ? ",\n       " : "\n       ") << run_json(c.runs[k]);
        js << "]}";
    }
    js << "\n  ]\n}\n";
    std::ofstream json_file(dir / "results.json");
    json_file << js.str();
    if (!json_file.flush())
        throw_scene_error({}, "compare: cannot write {}", (dir / "results.json").string());

    std::ostringstream csv;
    csv << "config,integrator,repetition,budget_s,budget_spp,seconds,seed,samples,spp,"
           "invalid_samples,nonfinite,rel_mse,rel_mse_trimmed,mse,mae,mean_ratio";
    // One column per statistic any run reported ("stat:<name>"), empty where a run has none.
    const std::vector<std::string> names = stat_names(rep);
    for (const std::string &n : names) csv << "," << csv_field("stat:" + n);
    csv << "\n";
    for (const ConfigResult &c : rep.results)
        for (const RunMetrics &m : c.runs) {
            csv << csv_field(c.config.label()) << "," << csv_field(c.integrator) << ","
                << m.repetition << "," << fmt::format("{}", m.budget) << "," << m.budget_spp << ","
                << fmt::format("{}", m.seconds) << "," << m.seed << "," << m.samples << ","
                << fmt::format("{}", m.spp) << "," << m.invalid_samples << "," << m.nonfinite << ","
                << fmt::format("{}", m.rel_mse) << "," << fmt::format("{}", m.rel_mse_trimmed)
                << "," << fmt::format("{}", m.mse) << "," << fmt::format("{}", m.mae) << ","
                << fmt::format("{}", m.mean_ratio);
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
