// Specular manifold sampling as a bidirectional strategy (see sms.h) [Zeltner20].

#include "speculum/pathspace/sms.h"

#include "speculum/core/frame.h"
#include "speculum/core/warp.h"
#include "speculum/emitter/emitter.h"
#include "speculum/manifold/geometric.h"
#include "speculum/pathspace/path.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"
#include "speculum/sensor/sensor.h"

#include <algorithm>
#include <cmath>

namespace speculum {

namespace {

using manifold::ManifoldChain;
using manifold::ManifoldWalk;
using manifold::SmsStart;
using manifold::SmsTarget;

/// Distance (relative to the walk's scene scale) below which two specular vertices are the
/// same solution: 10x the walk's convergence threshold.
constexpr Float SameSolution = 1e-4;
/// The solves give up once the walk's step size falls below this (WalkOptions::min_beta): a
/// stalled walk rarely converges, and any deterministic solver keeps the estimator unbiased.
/// On water-caustic it cuts the strategy's time by 40% at the same converged fraction.
constexpr Float WalkMinBeta = 0.1;

/// An area emitter SMS can end on: a surface, neither at infinity nor a delta position.
bool area_emitter(const Emitter *e) {
    return e && (e->flags() & EmitterFlags::Surface) &&
           !(e->flags() & (EmitterFlags::Infinite | EmitterFlags::DeltaPosition));
}

/// The component of `bsdf` with the Dirac lobe of the vertex type (-1: none).
int dirac_component(const BSDF *bsdf, bool refraction) {
    const uint32_t want = refraction ? BSDFFlags::DeltaTransmission : BSDFFlags::DeltaReflection;
    for (size_t i = 0; i < bsdf->lobes().size(); ++i)
        if (bsdf->lobes()[i].flags & want) return int(i);
    return -1;
}

/// The emitter point y of a solve, with light tracing's position density (emitter selection
/// included); false unless the chosen emitter is an area emitter.
bool sample_emitter_point(const Scene &scene, Float u_sel, const Vec2 &u_pos, const Emitter *&e,
                          PathVertex &y) {
    Float pmf = 0;
    e = scene.sample_emitter(u_sel, pmf);
    if (!area_emitter(e) || !(pmf > 0)) return false;
    const auto rs = e->sample_ray(u_pos, Vec2(0.5, 0.5));
    if (!rs || !(rs->pdf_a > 0)) return false;
    y = emitter_endpoint(e, *rs, pmf);
    return true;
}

/// The Bernoulli trials' generator, seeded by one sample so that the strategy replays exactly.
PCG32 trial_rng(Float u_seed) {
    return PCG32(mix_bits(uint64_t(u_seed * 9007199254740992.0) ^ 0x534d53ULL), 0x736d73ULL);
}

manifold::WalkOptions solve_options() {
    manifold::WalkOptions wo;
    wo.min_beta = WalkMinBeta;
    return wo;
}

/// The real path of a solution with k = sol.size() - 2 specular vertices: S_1 .. S_k re-traced
/// from `from` towards the solution's vertices (each on the same shape, within the
/// same-solution distance of the solution's vertex, with its Dirac lobe of the solution's type)
/// into s[0 .. k), and S_k -> y unoccluded. False if any of that fails.
bool retrace_chain(const Scene &scene, const PathVertex &from, const ManifoldChain &sol,
                   const PathVertex &y, Float scale, PathVertex *s) {
    const int k = int(sol.size()) - 2;
    const PathVertex *prev = &from;
    for (int i = 1; i <= k; ++i) {
        PathVertex &v = s[i - 1];
        if (!trace_vertex(scene, *prev, normalize(sol[size_t(i)].p - prev->p), v) ||
            v.si.shape != sol[size_t(i)].shape ||
            norm(v.p - sol[size_t(i)].p) > SameSolution * scale)
            return false;
        const bool refraction = sol[size_t(i)].type == manifold::VertexType::Refraction;
        v.component = dirac_component(v.si.bsdf(), refraction);
        if (v.component < 0) return false;
        v.delta = true;
        v.measure = PathMeasure::Discrete;
        v.sampled_flags = v.si.bsdf()->lobes()[size_t(v.component)].flags;
        prev = &v;
    }
    return vertices_visible(scene, *prev, y);
}

/// The product of the Dirac weights T(S_1) .. T(S_k) of a re-traced chain from `from` to y
/// (radiance transport: Fresnel and the eta^2 of refraction).
Spectrum chain_weight(const Scene &scene, const PathVertex &from, const PathVertex *s, int k,
                      const PathVertex &y) {
    Spectrum w(1);
    for (int i = 0; i < k; ++i)
        w *= vertex_factor(scene, s[i], i == 0 ? &from : &s[i - 1], i + 1 < k ? s[i + 1] : y,
                           TransportMode::Radiance, Measure::Discrete);
    return w;
}

/// The chain from a fixed start `start` through the specular vertices x_k .. x_1 to the
/// emitter point x_0, each vertex's type from its neighbours' sides (as sms_initial_chain's
/// last one). False for a vertex without a manifold frame.
bool chain_of_path(const manifold::ManifoldVertex &start, const PathVertex *const *x, int k,
                   ManifoldChain &chain) {
    chain.clear();
    chain.push_back(start);
    for (int i = k; i >= 1; --i) {
        manifold::ManifoldVertex v;
        if (!manifold::surface_vertex(x[i]->si, v)) return false;
        const bool refract = dot(v.n_g, chain.back().p - v.p) * dot(v.n_g, x[i - 1]->p - v.p) < 0;
        v.type = refract ? manifold::VertexType::Refraction : manifold::VertexType::Reflection;
        chain.push_back(v);
    }
    chain.push_back(manifold::movable(x[0]->p, x[0]->n));
    return true;
}

/// sms_hit_density_ratio at the sensor end, L S E with x_2 the lens point z (sms.h).
Float sensor_end_density_ratio(const Scene &scene, const PathVertex *const *x) {
    const PathVertex &y = *x[0], &z = *x[2];
    const Float pa = light_origin_pdf(scene, y);
    if (!(pa > 0)) return 0;
    // G = d omega(z) / dA(y) through S, without the lens cosine (the start has no normal), as
    // connect_sensor's
    ManifoldChain chain;
    if (!chain_of_path(manifold::pinned_position(z.p, Vec3(0, 0, 0), 0), x, 1, chain)) return 0;
    const Float G = manifold::generalized_G(chain, y.n);
    // The camera ray's direction density given its pixel: the film's is uniform over the
    // whole image, so a pixel holds 1 / (film pixels) of it
    const Sensor &sensor = scene.sensor();
    const Vec2i film = sensor.film().size();
    const Float pdf_w = sensor.pdf_direction(z.p, normalize(x[1]->p - z.p)) *
                        (Float(film.x) * Float(film.y));
    const Float rho = pdf_w * G / pa;
    return std::isfinite(rho) ? rho : 0;
}

} // namespace

bool sms_area_emitter(const Emitter *e) { return area_emitter(e); }

Float sms_hit_density_ratio(const Scene &scene, const PathVertex *const *x, int k) {
    if (k < 1 || k > SmsMaxSpecular) return 0;
    if (x[k + 1]->kind == VertexKind::Sensor) return k == 1 ? sensor_end_density_ratio(scene, x) : 0;
    const PathVertex &y = *x[0], &z = *x[k + 1], &zprev = *x[k + 2];
    const BSDF *bsdf = z.si.bsdf();
    const Float pa = light_origin_pdf(scene, y);
    if (!bsdf || !(pa > 0)) return 0;
    // The chain z -> S_1 = x_k .. S_k = x_1 -> y
    ManifoldChain chain;
    if (!chain_of_path(manifold::pinned_position(z.p, z.n, z.si.offset_eps), x, k, chain))
        return 0;
    const Vec3 d1 = normalize(x[k]->p - z.p);
    const Float cos_x = std::abs(dot(z.n, d1));
    if (!(cos_x > 0)) return 0;
    const Float G = manifold::generalized_G(chain, y.n) / cos_x;
    const BSDFContext ctx{TransportMode::Radiance};
    const Float pdf_w =
        bsdf->pdf(ctx, z.si, z.si.to_local(edge_direction(z, zprev)), z.si.to_local(d1));
    const Float rho = pdf_w * G / pa;
    return std::isfinite(rho) ? rho : 0;
}

SpecularManifoldSampler::SpecularManifoldSampler(const Scene &scene, const SmsSettings &settings)
    : m_scene(scene), m_settings(settings) {
    if (!settings.enabled || scene.has_media()) return;
    Float total = 0;
    for (const auto &shape : scene.shapes())
        if (manifold::sms_specular(shape->bsdf()) && shape->surface_area() > 0) {
            m_shapes.push_back(shape.get());
            m_cdf.push_back(total += shape->surface_area());
        }
    const bool lights = std::any_of(scene.emitters().begin(), scene.emitters().end(),
                                    [](const auto &e) { return area_emitter(e.get()); });
    m_active = !m_shapes.empty() && lights;
}

bool SpecularManifoldSampler::sample_solution(PCG32 &rng, ManifoldWalk &walk, const SmsStart &x,
                                              const SmsTarget &y, ManifoldChain &chain,
                                              const Vec2 *pixel, int k) const {
    const Float u0 = Float(rng.next_double());
    const Vec2 u(Float(rng.next_double()), Float(rng.next_double()));
    Vec3 d;
    if (pixel) {
        // From the lens: the direction of the camera ray (through the lens centre) of a film
        // position uniform in the pixel.
        const auto cs = m_scene.sensor().sample_ray(*pixel + u, Vec2(0.5, 0.5));
        if (!cs) return false;
        d = cs->ray.d;
    } else if (u0 < m_settings.cone_fraction) {
        // A direction in the cone around x -> y (the MNEE seed, jittered)
        const Vec3 axis = y.p - x.p;
        const Float len = norm(axis);
        if (!(len > 0)) return false;
        d = Frame(axis / len)
                .to_world(warp::square_to_uniform_cone(u, std::cos(m_settings.cone_angle)));
    } else {
        // A point uniform in area on the SMS-specular shapes
        const Float a = Float(rng.next_double()) * m_cdf.back();
        const size_t i =
            std::min(size_t(std::upper_bound(m_cdf.begin(), m_cdf.end(), a) - m_cdf.begin()),
                     m_shapes.size() - 1);
        const Vec3 q = m_shapes[i]->sample_position(u).p;
        d = q - x.p;
        const Float len = norm(d);
        if (!(len > 0)) return false;
        d = d / len;
    }
    return manifold::sms_solve(walk, m_scene, x, d, y, chain, k, &rng) ==
           manifold::WalkStatus::Success;
}

int SpecularManifoldSampler::reciprocal_probability(PCG32 &rng, ManifoldWalk &walk,
                                                    const SmsStart &x, const SmsTarget &y,
                                                    const ManifoldChain &solution,
                                                    const Vec2 *pixel) const {
    // N = trials until the solution comes out again: geometric, E[N] = 1/p [SMS, Eq. 12]
    const Float tol = SameSolution * walk.scale();
    const int cap = std::max(1, m_settings.max_trials);
    ManifoldChain trial;
    int N = 0;
    do {
        ++N;
        if (sample_solution(rng, walk, x, y, trial, pixel, int(solution.size()) - 2) &&
            manifold::same_solution(trial, solution, tol))
            break;
    } while (N < cap);
    return N;
}

Connection SpecularManifoldSampler::connect(Sampler &sampler, const Subpath &camera, int t,
                                            int k, PathVertex *full_path) const {
    Connection c;
    if (!m_active || t < 1 || k < 1 || k > light_end_specular())
        return c;
    // --- Samples: roulette, emitter choice and point, the trials' seed (always 5) ------------
    const Float u_rr = sampler.next_1d();
    Float u_sel = sampler.next_1d();
    const Vec2 u_pos = sampler.next_2d();
    const Float u_seed = sampler.next_1d();
    if (t == 1)
        return k == 1 ? connect_sensor(u_rr, u_sel, u_pos, u_seed, camera[0], full_path) : c;
    const PathVertex &z = camera[t - 1], &zprev = camera[t - 2];
    if (z.kind != VertexKind::Surface || z.infinite || !z.connectible()) return c;
    const int n = t + k + 1;
    if (!sms_depth_ok(n, m_settings.max_depth)) return c;
    // Only paths no (s, t) connection samples: z_{t-2} .. z_0 join no two connectible vertices
    // (sms_hit_only; y and S_1 .. S_k are not looked at).
    auto vertex = [&](int i) -> const PathVertex * {
        return i <= k ? nullptr : &camera[n - 1 - i];
    };
    auto dirac = [&](int i) { return i != k + 1 && camera[n - 1 - i].delta; };
    if (!sms_hit_only(n, vertex, dirac)) return c;
    const Float q = m_settings.probability;
    if (!(u_rr < q)) return c;

    // --- The emitter point y, then a solution x -> S_1 .. S_k -> y -----------------------------
    const Emitter *e = nullptr;
    PathVertex y;
    if (!sample_emitter_point(m_scene, u_sel, u_pos, e, y)) return c;
    PCG32 rng = trial_rng(u_seed);
    ManifoldWalk walk(m_scene, solve_options());
    const SmsStart x{z.p, z.n, z.si.offset_eps};
    const SmsTarget yt{y.p, y.n};
    ManifoldChain sol;
    if (!sample_solution(rng, walk, x, yt, sol, nullptr, k)) return c;

    // --- The real path: S_1 .. S_k re-traced from x, S_k -> y unoccluded -----------------------
    const Vec3 d1 = normalize(sol[1].p - z.p);
    const Float cos_x = std::abs(dot(z.n, d1));
    if (!(cos_x > 0)) return c;
    PathVertex s[SmsMaxSpecular];
    if (!retrace_chain(m_scene, z, sol, y, walk.scale(), s)) return c;

    // --- Contribution: f_s(x) T(S_1) .. T(S_k) Le G / |cos_g x| / p_A(y), then N ~ 1/p ---------
    const Spectrum fx = vertex_factor(m_scene, z, &zprev, s[0], TransportMode::Radiance);
    const Spectrum fs = chain_weight(m_scene, z, s, k, y);
    const Spectrum le = e->eval_ray(y.position_sample(), normalize(s[k - 1].p - y.p));
    const Float G = manifold::generalized_G(sol, y.n) / cos_x;
    const Spectrum value = z.beta * fx * fs * le * (G / (y.pdf_fwd * q));
    if (value.is_black() || !(G > 0) || !value.is_finite()) return c;
    // Paths the hit samples better are left to it (sms_light_end_takes)
    if (m_settings.hit_ratio > 0) {
        const PathVertex *xs[SmsMaxSpecular + 3];
        xs[0] = &y;
        for (int i = 0; i < k; ++i) xs[k - i] = &s[i];
        xs[k + 1] = &z;
        xs[k + 2] = &zprev;
        if (sms_hit_density_ratio(m_scene, xs, k) > m_settings.hit_ratio) return c;
    }
    const int N = reciprocal_probability(rng, walk, x, yt, sol);
    c.value = value * Float(N);
    c.weight = 1;
    c.depth = z.depth + k + 1;
    c.valid = true;

    if (full_path) {
        full_path[0] = y;
        for (int i = 0; i < k; ++i) full_path[k - i] = s[i];
        for (int j = 0; j < t; ++j) full_path[n - 1 - j] = camera[j];
        full_path[k + 1].delta = false;
    }
    return c;
}

Connection SpecularManifoldSampler::connect_sensor(Float u_rr, Float u_sel, const Vec2 &u_pos,
                                                   Float u_seed, const PathVertex &z,
                                                   PathVertex *full_path) const {
    Connection c;
    const Sensor &sensor = m_scene.sensor();
    if (z.kind != VertexKind::Sensor || z.delta || sensor.delta_direction()) return c;
    if (!sms_depth_ok(3, m_settings.max_depth)) return c;
    const Float q = m_settings.probability;
    if (!(u_rr < q)) return c;

    // --- The emitter point y, then a solution z -> S -> y from the lens point z (pinned; no
    // normal, so that G is d omega(z) / dA(y) without the lens cosine, which the importance
    // term carries) ---------------------------------------------------------------------------
    const Emitter *e = nullptr;
    PathVertex y;
    if (!sample_emitter_point(m_scene, u_sel, u_pos, e, y)) return c;
    PCG32 rng = trial_rng(u_seed);
    ManifoldWalk walk(m_scene, solve_options());
    const SmsStart x{z.p, Vec3(0, 0, 0), 0};
    const SmsTarget yt{y.p, y.n};
    ManifoldChain sol;
    const Vec2 pixel(std::floor(z.film_pos.x), std::floor(z.film_pos.y));
    if (!sample_solution(rng, walk, x, yt, sol, &pixel)) return c;

    // --- The real path: landing in the pixel, in the clip range, S re-traced, S -> y
    // unoccluded ----------------------------------------------------------------------------
    const Vec3 d1 = normalize(sol[1].p - z.p);
    const Float we = sensor.eval_importance(z.p, d1, &c.film_pos);
    if (!(we > 0) || !sensor.in_clip_range(sol[1].p) || std::floor(c.film_pos.x) != pixel.x ||
        std::floor(c.film_pos.y) != pixel.y)
        return c;
    PathVertex s;
    if (!retrace_chain(m_scene, z, sol, y, walk.scale(), &s)) return c;

    // --- Contribution: W_e |cos_lens| T(S) Le G / p_A(y), then N ~ 1/p. As the t = 1
    // connection to a stored lens point, W_pos / p(z) = 1 (connect.cpp) -----------------------
    const Spectrum fs =
        vertex_factor(m_scene, s, &z, y, TransportMode::Radiance, Measure::Discrete);
    const Spectrum le = e->eval_ray(y.position_sample(), normalize(s.p - y.p));
    const Float G = manifold::generalized_G(sol, y.n);
    const Spectrum value =
        z.beta * fs * le * (we * std::abs(dot(z.n, d1)) * G / (y.pdf_fwd * q));
    if (value.is_black() || !(G > 0)) return c;
    // Light images the camera rays cover well are left to them (sms_light_end_takes)
    if (m_settings.hit_ratio > 0) {
        const PathVertex *xs[3] = {&y, &s, &z};
        if (sms_hit_density_ratio(m_scene, xs, 1) > m_settings.hit_ratio) return c;
    }
    const int N = reciprocal_probability(rng, walk, x, yt, sol, &pixel);
    // In units of a t = 1 connection's value. That one estimates the whole film from each
    // sample with W_e normalised over the whole image: the film scales splats by film pixels /
    // samples, the path sampler by film / window pixels. This estimate covers one pixel, from
    // the spp = samples / window pixels samples of that pixel: times the window's pixel count.
    const Vec2i window = sensor.film().crop_size();
    const Float units = Float(window.x) * Float(window.y);
    c.value = value * (Float(N) * units);
    c.weight = 1;
    c.depth = 2;
    c.valid = true;

    if (full_path) {
        full_path[0] = y;
        full_path[1] = s;
        full_path[2] = z;
        full_path[2].film_pos = c.film_pos;
    }
    return c;
}

Connection SpecularManifoldSampler::connect_interior(Sampler &sampler, const Subpath &light,
                                                     int s, const Subpath &camera, int t,
                                                     PathVertex *full_path) const {
    Connection c;
    if (!m_active || !m_settings.interior || s < 3 || t < 3) return c;
    const int n = s + t + 1;
    // --- Does the path y_0 .. y_{s-1}, S, z_{t-1} .. z_0 belong to this strategy? ------------
    auto vertex = [&](int i) -> const PathVertex * {
        if (i < s) return &light[i];
        if (i == s) return nullptr;
        return &camera[n - 1 - i];
    };
    auto dirac = [&](int i) { return i != s - 1 && i != s + 1 && i != s && vertex(i)->delta; };
    if (sms_interior_index(n, vertex, dirac, m_settings.max_depth, light_end_specular()) != s)
        return c;
    const Float u_rr = sampler.next_1d();
    const Float u_seed = sampler.next_1d();
    const Float q = m_settings.probability;
    if (!(u_rr < q)) return c;

    // --- A solution z -> S -> y ---------------------------------------------------------------
    const PathVertex &y = light[s - 1], &yprev = light[s - 2];
    const PathVertex &z = camera[t - 1], &zprev = camera[t - 2];
    PCG32 rng = trial_rng(u_seed);
    ManifoldWalk walk(m_scene, solve_options());
    const SmsStart x{z.p, z.n, z.si.offset_eps};
    const SmsTarget yt{y.p, y.n};
    ManifoldChain sol;
    if (!sample_solution(rng, walk, x, yt, sol)) return c;
    const Vec3 d1 = normalize(sol[1].p - z.p);
    const Float cos_x = std::abs(dot(z.n, d1));
    if (!(cos_x > 0)) return c;
    PathVertex sv;
    if (!retrace_chain(m_scene, z, sol, y, walk.scale(), &sv)) return c;
    const Float cos_y = std::abs(dot(y.n, normalize(sv.p - y.p)));
    if (!(cos_y > 0)) return c;

    // --- beta_L f(y) T(S) f(z) beta_E G / (|cos z| |cos y|), then N ~ 1/p ----------------------
    // The vertex factors carry the cosines towards S; the generalized G carries them too.
    const Spectrum fz = vertex_factor(m_scene, z, &zprev, sv, TransportMode::Radiance);
    const Spectrum fs =
        vertex_factor(m_scene, sv, &z, y, TransportMode::Radiance, Measure::Discrete);
    const Spectrum fy = vertex_factor(m_scene, y, &yprev, sv, TransportMode::Importance);
    const Float G = manifold::generalized_G(sol, y.n) / (cos_x * cos_y);
    const Spectrum value = y.beta * fy * fs * fz * z.beta * (G / q);
    if (value.is_black() || !(G > 0) || !value.is_finite()) return c;
    const int N = reciprocal_probability(rng, walk, x, yt, sol);
    c.value = value * Float(N);
    c.weight = 1;
    c.depth = y.depth + z.depth + 2;
    c.valid = true;

    if (full_path) {
        for (int i = 0; i < s; ++i) full_path[i] = light[i];
        full_path[s] = sv;
        for (int j = 0; j < t; ++j) full_path[n - 1 - j] = camera[j];
        full_path[s - 1].delta = false;
        full_path[s + 1].delta = false;
    }
    return c;
}

} // namespace speculum
