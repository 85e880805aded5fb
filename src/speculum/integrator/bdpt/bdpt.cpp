#include "speculum/integrator/bdpt/bdpt.h"
#include "speculum/core/log.h"
#include "speculum/core/properties.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/pathspace/sms.h"
#include "speculum/scene/scene.h"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

namespace speculum {

namespace {
/// Vertex cap per subpath for unbounded depth (Russian roulette ends paths long before).
constexpr int UnboundedVertices = 256;

struct BDPTState final : TracerState {
    Subpath light, camera;
    /// The SMS strategy (null when off or inactive in this scene).
    std::unique_ptr<SpecularManifoldSampler> sms;
};
} // namespace

static_assert(BDPTSettings{}.sms_hit_ratio == DefaultSmsHitRatio);

BDPTSettings BDPTSettings::from_properties(const Properties &props) {
    BDPTSettings s;
    s.max_depth = int(props.get_int("maxDepth", -1));
    s.rr_depth = int(props.get_int("rrDepth", 5));
    s.light_image = props.get_bool("lightImage", true);
    s.sample_direct = props.get_bool("sampleDirect", true);
    // Mitsuba 0.6 scenes carry strictNormals over from their path-tracer blocks; Mitsuba's
    // bdpt ignores it, and so does ours (with a warning only when it asks for something).
    if (props.get_bool("strictNormals", false))
        log_warn("{}: bdpt ignores strictNormals=true (as Mitsuba 0.6 does)",
                 props.location_of("strictNormals").str());
    s.visualize_strategies = props.get_bool("visualizeStrategies", false);
    s.sms = props.get_bool("sms", false);
    s.sms_max_trials = int(props.get_int("smsMaxTrials", 1000));
    if (s.sms_max_trials < 1) props.raise("smsMaxTrials", "must be positive");
    s.sms_probability = props.get_float("smsProbability", 1);
    if (!(s.sms_probability > 0 && s.sms_probability <= 1))
        props.raise("smsProbability", "must be in (0, 1]");
    s.sms_max_depth = int(props.get_int("smsMaxDepth", -1));
    if (s.sms_max_depth < -1) props.raise("smsMaxDepth", "must be -1 or >= 0");
    s.sms_interior = props.get_bool("smsInterior", true);
    s.sms_max_specular = int(props.get_int("smsMaxSpecular", 2));
    if (s.sms_max_specular < 1 || s.sms_max_specular > SmsMaxSpecular)
        props.raise("smsMaxSpecular", fmt::format("must be in [1, {}]", SmsMaxSpecular));
    s.sms_hit_ratio = props.get_float("smsHitRatio", DefaultSmsHitRatio);
    if (!(s.sms_hit_ratio >= 0) || !std::isfinite(s.sms_hit_ratio))
        props.raise("smsHitRatio", "must be >= 0 (0: SMS keeps every light-end path)");
    if (s.max_depth < -1 || s.max_depth == 0) props.raise("maxDepth", "must be -1 or positive");
    if (s.visualize_strategies && (s.max_depth < 0 || s.max_depth > StrategyImageMaxDepth))
        log_warn("{}: visualizeStrategies makes images of paths up to {} edges only; the "
                 "strategy images do not sum to the main image when maxDepth ({}) is larger",
                 props.location_of("visualizeStrategies").str(), StrategyImageMaxDepth,
                 s.max_depth);
    if (s.rr_depth <= 0) props.raise("rrDepth", "must be positive");
    return s;
}

int BDPTSettings::strategy_image_depth() const {
    if (!visualize_strategies) return 0;
    return max_depth > 0 ? std::min(max_depth, StrategyImageMaxDepth) : StrategyImageMaxDepth;
}

int BDPTSettings::strategy_image_index(int s, int t) const {
    // Depth d = s + t - 1 has the d + 1 strategies s = 0..d; depths 1..d-1 come first.
    const int d = s + t - 1;
    if (t < 1 || s < 0 || d < 1 || d > strategy_image_depth()) return -1;
    return (d - 1) * (d + 2) / 2 + s;
}

int BDPTIntegrator::layer_count() const {
    if (specular_direct_layer_on()) return 1;
    const int D = m_settings.strategy_image_depth();
    return D * (D + 3) / 2;
}

std::string BDPTIntegrator::layer_name(int layer) const {
    if (specular_direct_layer_on()) return layer == 0 ? "specular_direct" : std::string();
    for (int d = 1; d <= m_settings.strategy_image_depth(); ++d)
        for (int s = 0; s <= d; ++s)
            if (m_settings.strategy_image_index(s, d + 1 - s) == layer)
                return fmt::format("s{}_t{}", s, d + 1 - s);
    return {};
}

std::string BDPTIntegrator::to_string() const {
    return fmt::format(
        "bdpt (maxDepth {}, rrDepth {}, lightImage {}, sampleDirect {}{}{})", m_settings.max_depth,
        m_settings.rr_depth, m_settings.light_image, m_settings.sample_direct,
        m_settings.visualize_strategies ? ", visualizeStrategies" : "",
        m_settings.sms
            ? fmt::format(", sms (smsMaxTrials {}, smsProbability {}, smsInterior {}, "
                          "smsMaxSpecular {}, smsHitRatio {})",
                          m_settings.sms_max_trials, m_settings.sms_probability,
                          m_settings.sms_interior, m_settings.sms_max_specular,
                          m_settings.sms_hit_ratio)
                       : std::string());
}

std::unique_ptr<TracerState> BDPTIntegrator::make_state(const Scene &scene) const {
    auto st = std::make_unique<BDPTState>();
    if (m_settings.sms) {
        if (scene.has_media())
            log_warn("bdpt: sms is not available in scenes with media; rendering without it");
        SmsSettings sms;
        sms.enabled = true;
        sms.max_trials = m_settings.sms_max_trials;
        sms.probability = m_settings.sms_probability;
        sms.max_depth = m_settings.sms_max_depth;
        sms.interior = m_settings.sms_interior;
        sms.max_specular = m_settings.sms_max_specular;
        sms.hit_ratio = m_settings.sms_hit_ratio;
        st->sms = std::make_unique<SpecularManifoldSampler>(scene, sms);
        if (!st->sms->active()) st->sms.reset();
    }
    const int d = m_settings.max_depth;
    st->camera.reserve(d > 0 ? d + 1 : UnboundedVertices);
    st->light.reserve(d > 0 ? d : UnboundedVertices);
    return st;
}

void BDPTIntegrator::sample(const Scene &scene, Sampler &sampler, const Vec2 &film_pos,
                            TracerState &state, SampleSink &sink) const {
    auto &st = static_cast<BDPTState &>(state);
    const int d = m_settings.max_depth;

    // --- Subpaths: camera (<= maxDepth + 1 vertices) and light (<= maxDepth) ---------------
    WalkSettings cam_cfg, light_cfg;
    cam_cfg.max_vertices = d > 0 ? d + 1 : UnboundedVertices;
    light_cfg.max_vertices = d > 0 ? d : UnboundedVertices;
    cam_cfg.rr_depth = light_cfg.rr_depth = m_settings.rr_depth;
    const int nc = camera_subpath(scene, sampler, film_pos, cam_cfg, st.camera);
    const int nl = light_subpath(scene, sampler, light_cfg, st.light);
#ifdef SPECULUM_VERIFY_PATHS
    // Debug builds (-DSPECULUM_VERIFY_PATHS): every cached density is recomputed and compared.
    for (const auto &[path, mode] : {std::pair{&st.camera, TransportMode::Radiance},
                                     std::pair{&st.light, TransportMode::Importance}})
        if (const std::string e = verify(scene, *path, mode, 1e-3); !e.empty())
            throw std::logic_error("bdpt: path verification failed: " + e);
#endif

    // --- Every strategy with at most maxDepth edges --------------------------------------
    StrategyOptions opts;
    opts.light_image = m_settings.light_image;
    opts.sample_direct = m_settings.sample_direct;
    opts.sms_partition = st.sms != nullptr;
    opts.sms_max_depth = m_settings.sms_max_depth;
    opts.sms_interior = st.sms && st.sms->settings().interior;
    opts.sms_max_specular = st.sms ? st.sms->light_end_specular() : 1;
    opts.sms_hit_ratio = st.sms ? st.sms->settings().hit_ratio : 0;
    const bool spec_layer = specular_direct_layer_on();
    Spectrum L;
    for (int t = 1; t <= nc; ++t) {
        for (int s = 0; s <= nl; ++s) {
            const int edges = s + t - 1;
            if (edges < 1 || (d > 0 && edges > d)) continue;
            if (t == 1 && !m_settings.light_image) continue;
            const Connection c =
                connect(scene, sampler, st.light, s, st.camera, t, m_settings.sample_direct, opts);
            // maxDepth counts index-matched crossings in media (Connection::depth, as Mitsuba).
            if (!c.valid || c.weight == 0 || (d > 0 && c.depth > d)) continue;
            // The L S E class (specular_direct_layer): s = 0 through a Dirac z_1 (the other
            // strategies of these paths are zero: they connect through the Dirac vertex).
            const int layer = spec_layer ? (s == 0 && t == 3 && st.camera[1].delta ? 0 : -1)
                                         : m_settings.strategy_image_index(s, t);
            if (t == 1) {
                sink.splat(c.film_pos, c.value * c.weight, layer);
            } else {
                L += c.value * c.weight;
                sink.add_to_layer(layer, c.value * c.weight);
            }
        }
        // Specular manifold sampling through z_{t-1} with k specular vertices (t + k edges;
        // weight 1, sms.h); for t = 1 from the lens (L S E, k = 1), a splat.
        const int kmax = st.sms && (t >= 2 || m_settings.light_image)
                             ? (t == 1 ? 1 : st.sms->light_end_specular())
                             : 0;
        for (int k = 1; k <= kmax && (d <= 0 || t + k <= d); ++k) {
            const Connection c = st.sms->connect(sampler, st.camera, t, k);
            if (c.valid && t == 1) {
                sink.splat(c.film_pos, c.value,
                           spec_layer ? 0 : m_settings.strategy_image_index(2, 1));
            } else if (c.valid) {
                L += c.value;
                if (!spec_layer)
                    sink.add_to_layer(m_settings.strategy_image_index(k + 1, t), c.value);
            }
        }
        // The interior strategy: y_{s-1} -> S -> z_{t-1} (s + t edges; weight 1, sms.h).
        for (int s = 3; opts.sms_interior && s <= nl && (d <= 0 || s + t <= d); ++s) {
            const Connection c = st.sms->connect_interior(sampler, st.light, s, st.camera, t);
            if (!c.valid) continue;
            L += c.value;
            if (!spec_layer) sink.add_to_layer(m_settings.strategy_image_index(s + 1, t), c.value);
        }
    }
    sink.put(film_pos, L);
}

} // namespace speculum
