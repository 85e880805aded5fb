#pragma once
// Equal-time comparison of integrator configurations on one scene against a reference image:
// the engine behind `speculum compare`. Every configuration renders the same scene on the same
// thread count with the same wall-clock budget T; the error-versus-time curve comes from
// separate, independent renders with budgets t_k = T * k / K (k = 1..K, K = `snapshots`), so
// each point is an honest "what would I get with t_k seconds" measurement (the total cost is
// T (K + 1) / 2 per repetition and configuration). Repetitions use different seeds; the report
// gives per-run numbers and their mean.

#include "speculum/image/image.h"
#include "speculum/scene/loader.h"

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace speculum {

class Integrator;

/// Named integrator statistics (RenderResult::stats), in the order the integrator gave them.
using StatList = std::vector<std::pair<std::string, double>>;

/// Mean of each statistic over the lists that report it (a statistic missing from some runs is
/// averaged over the runs that have it); names in order of first appearance.
StatList mean_stats(const std::vector<StatList> &lists);

/// One integrator configuration: a Mitsuba plugin name and name=value parameters.
struct IntegratorConfig {
    std::string name;
    std::vector<std::pair<std::string, std::string>> params;
    /// "name p1=v1 p2=v2": the label in the report.
    std::string label() const;
    /// Label reduced to [a-z0-9_-] (file names in the report folder); unique within a list
    /// after make_unique_slugs.
    std::string slug;
};

/// Parses "path;bdpt maxDepth=5;mlt" (configurations separated by ';' or ',', words by spaces;
/// the first word is the plugin name, the others name=value). Throws SceneError on an empty
/// configuration or a parameter without '='. Slugs are filled in and unique.
std::vector<IntegratorConfig> parse_integrator_configs(const std::string &spec);

/// One scene of a comparison: a scene file, its reference image, and integrator parameters
/// added to every configuration for this scene (e.g. the maxDepth its reference was rendered
/// with); a configuration's own parameter of the same name wins.
struct SceneSpec {
    std::string scene;
    std::string reference;
    std::vector<std::pair<std::string, std::string>> params;
};

/// Reads a scene list (`speculum compare --scenes FILE`): one scene per line,
/// "scene.xml reference.exr [name=value ...]"; '#' starts a comment, blank lines are skipped;
/// relative paths are relative to the list's folder. Throws SceneError (file:line) on a line
/// without a reference, a parameter without '=', an unreadable or empty list.
std::vector<SceneSpec> read_scene_list(const std::string &file);

/// Names of the integrator plugins this build implements (the loader's plugin table).
std::vector<std::string> implemented_integrators();

struct CompareOptions {
    /// The scenes, one report section each, run in this order. If empty, the one scene
    /// `scene` with the reference `reference` (and no parameters).
    std::vector<SceneSpec> scenes;
    std::string scene;
    /// Defines, search folders, film size (integrator_type/params are set per configuration).
    /// Without a film size the film is resized to the reference's resolution (same field of
    /// view); a film crop that still differs from the reference is a SceneError.
    LoadOptions load;
    std::string reference;
    /// If set, each scene's reference is rendered first with this configuration (plus the
    /// scene's parameters; for `reference_time` seconds, or `reference_spp` samples per pixel
    /// if that is > 0; seed `seed` + 7919) and written to its reference path (overwriting it),
    /// instead of being read.
    std::optional<IntegratorConfig> make_reference;
    double reference_time = 60;
    uint64_t reference_spp = 0;
    std::vector<IntegratorConfig> configs;
    /// Configurations whose integrator this build does not implement: false = SceneError
    /// before anything renders; true = left out with a warning and listed in the report
    /// (CompareReport::skipped). Without any implemented configuration it is a SceneError.
    bool skip_unknown = false;
    /// Wall-clock budget T per final render, in seconds (0: none; then `spp` must be set).
    double time = 10;
    /// Samples per pixel S per final render (0: as many as the time allows). With both, a
    /// render stops at whichever comes first; snapshot k uses S * k / K (at least 1).
    uint64_t spp = 0;
    /// Independent repetitions (different seeds) of every measurement (>= 1).
    int repeat = 1;
    /// Number K of points on the error-versus-time curve (>= 1; 1: only the final render).
    int snapshots = 4;
    int threads = 0;
    uint64_t seed = 0;
    std::string output_dir;
    bool quiet = false;
    /// Set asynchronously (Ctrl-C) to stop: the render under way stops (RenderOptions::cancel)
    /// and is discarded, nothing further runs, and the report is written with the runs that
    /// completed (CompareReport::interrupted).
    const std::atomic<bool> *cancel = nullptr;
    /// Test hook: if set, every loaded integrator is replaced by wrap_integrator(integrator)
    /// before it renders (e.g. a wrapper that adds statistics or cancels).
    std::function<std::shared_ptr<Integrator>(std::shared_ptr<Integrator>)> wrap_integrator;
};

/// Error of one render against the reference, or (repetition -1) the mean of `averaged`
/// completed renders with the same budget.
struct RunMetrics {
    double budget = 0;       ///< requested time budget (s; 0 = none)
    uint64_t budget_spp = 0; ///< requested samples per pixel (0 = none)
    double seconds = 0;      ///< wall time the render reported (s)
    int repetition = 0;
    int averaged = 1; ///< renders in this mean (1 for a single render)
    uint64_t seed = 0;
    uint64_t samples = 0;
    double spp = 0;
    uint64_t invalid_samples = 0;
    size_t nonfinite = 0; ///< NaN/Inf channel values in the image
    double rel_mse = 0, mse = 0, mae = 0, mean_ratio = 0;
    /// relMSE without the largest 0.1% of the per-value terms (robust to a few fireflies).
    double rel_mse_trimmed = 0;
    /// The integrator's statistics (RenderResult::stats); in a mean over repetitions, the
    /// mean of each (mean_stats).
    StatList stats;
};

struct ConfigResult {
    /// The configuration as rendered: its own parameters plus the scene's (SceneSpec::params);
    /// `slug` is that of the configuration as given (file names are the same in every scene).
    IntegratorConfig config;
    std::string integrator; ///< the loaded integrator's to_string()
    /// Every completed run: repetition-major, snapshots in increasing budget (a run stopped by
    /// CompareOptions::cancel is not kept).
    std::vector<RunMetrics> runs;
    /// Mean over the completed repetitions per snapshot (budget order; snapshots without a
    /// completed run are left out).
    std::vector<RunMetrics> mean_per_snapshot;
    /// Index in `runs` of the render whose image is written: repetition 0 at the largest
    /// completed budget (the full budget in a complete report); -1 if none completed.
    int image_run = -1;
    /// The error that stopped this configuration in this scene ("" if none); only with
    /// several scenes, where the comparison goes on (with one scene it is the comparison's).
    std::string error;
    /// Files written in the report folder (paths relative to it; empty without image_run).
    std::string image_exr, image_png, error_png, crop_png;
};

/// One scene's section of the report.
struct SceneResult {
    std::string scene, reference;
    std::vector<std::pair<std::string, std::string>> params;
    /// Name in the report: the scene file's folder for ".../NAME/scene.xml", else its stem;
    /// unique within the report.
    std::string label;
    /// Label reduced to [a-z0-9_-]: the section's anchor ("scene-<slug>").
    std::string slug;
    /// Prefix of this scene's files in the report folder: "" with one scene, "<slug>/" with
    /// several.
    std::string folder;
    int width = 0, height = 0;
    /// The crop shown side by side: [x, x + w) x [y, y + h).
    int crop_x = 0, crop_y = 0, crop_w = 0, crop_h = 0;
    std::string reference_png, reference_crop_png;
    /// How the reference was made when compare rendered it ("" if it was read as given).
    std::string reference_made_by;
    /// Plugins of the scene that loaded as fallbacks ("kind:name"), not as what the file asks
    /// for: the comparison is then not of the scene as written (a warning in the report).
    std::vector<std::string> fallbacks;
    std::vector<ConfigResult> results;
    /// Whether the scene was started, and whether every run of every configuration completed.
    bool started = false, complete = false;
    /// The error that stopped this scene (with several scenes the comparison goes on with the
    /// next one); "" if none.
    std::string error;
};

struct CompareReport {
    double time = 0;
    uint64_t spp = 0;
    int repeat = 1, snapshots = 1, threads = 0;
    /// log10 range of the error maps.
    double error_log10_min = -4, error_log10_max = 1;
    /// Configurations left out (CompareOptions::skip_unknown): "label: reason".
    std::vector<std::string> skipped;
    /// Stopped by CompareOptions::cancel: the report holds the runs completed before.
    bool interrupted = false;
    std::vector<SceneResult> scenes;
    /// The configurations run in every scene (as given, without the scenes' parameters; after
    /// skip_unknown); ConfigResult i of every scene is of configs[i].
    std::vector<IntegratorConfig> configs;
    /// Runs completed in all scenes, and runs planned.
    size_t runs_done() const;
    size_t runs_planned() const;
};

/// Runs the comparison and writes the report folder: index.html, results.json, results.csv,
/// and per scene (in <folder>, see SceneResult) reference.png, crop_reference.png and per
/// configuration <slug>.exr (the render of ConfigResult::image_run), <slug>.png (tonemapped
/// like reference.png: the scene film's exposure/gamma, sRGB), <slug>_error.png (false-colour
/// log10 relative squared error, colormap.h) and crop_<slug>.png. Throws SceneError on bad
/// options; with one scene also on a bad scene, reference or configuration (with several,
/// the scene's section or the configuration's row reports the error and the others run). On cancellation it returns normally with
/// `interrupted` set, after writing the report.
CompareReport run_compare(const CompareOptions &opts);

/// Names of all statistics reported by any run of `results`, in order of first appearance.
std::vector<std::string> stat_names(const std::vector<ConfigResult> &results);

/// Writes results.json and results.csv for `report` into `dir`.
void write_report_data(const CompareReport &report, const std::string &dir);

/// Writes results.json, results.csv and index.html for `report` into `dir`.
void write_report(const CompareReport &report, const std::string &dir);

} // namespace speculum
