#pragma once
// Mutations of full paths for path-space Metropolis light transport [Veach97, Sec. 11.4;
// Veach & Guibas 1997; the roles of Mitsuba 0.6's bidir/mutator.h].
//
// A mutator proposes y from x and reports Q(x -> y | rec) = T(x -> y | rec) / luminance(f(y)),
// T the proposal density of y's new vertices (area measure, Dirac factors of delta lobes
// dropped) and f(y) = Path::contribution_in(k) in the measure of the strategy k whose sampling
// directions the proposal follows (path.h), so the ratio does not depend on the measure. The chain
// accepts with a = min(1, P(y) Q(y -> x | rev) / (P(x) Q(x -> y | rec))), P the normalised
// suitabilities: this is Metropolis-Hastings on the space of (path, record) pairs with the
// involution rec <-> reverse(rec), so T need not sum over different records that reach the
// same y.

#include "speculum/pathspace/path.h"

#include <memory>
#include <string>

namespace speculum {

class Sampler;
class Scene;

struct MutationRecord {
    /// Set by the driver (index of the mutator).
    int kind = -1;
    /// In the proposal, vertices strictly between l and m (indices of the SOURCE path) changed;
    /// x_l and x_m kept. l = -1 / m = n: the endpoint was replaced too.
    int l = 0, m = 0;
    /// Bidirectional mutation: new light-side / camera-side vertices of the sampled split
    /// (informative; Q sums over every split).
    int added_light = 0, added_camera = 0;
    /// Distance perturbation: the neighbour (index) whose direction to the moved medium vertex
    /// is kept.
    int pivot = -1;
    /// Spectral factor of the unchanged part (unused: Q reads the proposal's contribution
    /// directly).
    Spectrum weight{1};
};

struct MutatorSettings {
    /// Most edges of a path (-1: unbounded; Mitsuba's maxDepth).
    int max_depth = -1;
    /// Never propose paths of depth <= 2 (directSamples renders them).
    bool exclude_direct = false;
    /// Never propose specular chains either (specular_chain_path: the direct pass renders them;
    /// ignored in scenes with media, where it does not).
    bool exclude_chains = false;
    /// The scene has participating media: index-matched crossings count in a path's depth
    /// (Path::depth(), as Mitsuba), so a path of 2 edges may be deeper than 2 and belong to the
    /// chains. Set by make_mutator from the scene.
    bool media = false;
    /// Manifold perturbation jump size (Mitsuba's `lambda` / `probFactor`; larger = smaller
    /// steps).
    Float lambda = 50;
    /// Manifold perturbation: mean half-vector change theta_diff of P_ns in degrees (Mitsuba's
    /// `avgAngleChangeSurface`; 0 = Mitsuba's initial guess, 1 degree; the integrators replace 0
    /// by a value learned in a pilot, pilot_mutator_settings in integrator/path_mcmc.h).
    Float avg_angle_change_surface = 0;
    /// The same for medium vertices (Mitsuba's `avgAngleChangeMedium`: the mean change of the
    /// scattering angle; 0 = 1 degree, replaced by the pilot's value in the integrators).
    Float avg_angle_change_medium = 0;
    /// Whether the manifold perturbation may treat anisotropic medium vertices as specular
    /// (Mitsuba's `enableSpecularMedia`).
    bool specular_media = true;
};

class Mutator {
public:
    virtual ~Mutator() = default;
    /// "bidirectional", "lens", "caustic", "multichain", "distance", "manifold".
    virtual const char *name() const = 0;
    /// Mitsuba's suitability: 0 if this mutator cannot mutate x (wrong path form), else 1.
    virtual Float suitability(const Path &x) const = 0;
    /// Proposes y from x using `rng`; false = no valid proposal (the driver counts it as
    /// rejected-invalid, the chain stays at x). Fills rec. y is valid (caches, visibility)
    /// when true is returned.
    virtual bool sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                        MutationRecord &rec) = 0;
    /// Q = T(source -> proposal | rec) / luminance(f(proposal)), up to a positive factor that is
    /// the same for Q(x -> y, rec) and Q(y -> x, reverse(rec)). 0 for impossible moves.
    virtual Float Q(const Scene &scene, const Path &source, const Path &proposal,
                    const MutationRecord &rec) const = 0;
    /// The record of the reverse move (proposal -> source). By default the same record: the
    /// perturbations move the same vertices in both directions; the bidirectional mutation,
    /// whose reverse deletes what it added, overrides it.
    virtual MutationRecord reverse(const Path & /*source*/, const Path & /*proposal*/,
                                   const MutationRecord &rec) const {
        return rec;
    }
};

/// Factory: the Veach set by name ("bidirectional", "lens", "caustic", "multichain"), the
/// medium-vertex "distance" perturbation and "manifold",
/// configured from the scene (the perturbations' jump sizes come from the film size and the
/// field of view). Throws std::invalid_argument for an unknown name, listing the valid ones.
/// Each chain / thread owns its mutator instances (they keep scratch subpaths).
std::unique_ptr<Mutator> make_mutator(const std::string &name, const Scene &scene,
                                      const MutatorSettings &s);

// --- Shared pieces ------------------------------------------------------------------------------

/// Veach's perturbation radius distribution: density proportional to 1/r on [r1, r2]
/// [Veach97, Sec. 11.4.2.1].
struct LogRadius {
    Float r1 = 0.1, r2 = 1;
    /// r = r1 (r2 / r1)^u.
    Float sample(Float u) const;
    /// Density of r (1-D, per unit r).
    Float pdf(Float r) const;
    /// Density in the plane of an offset of length r with a uniform angle: pdf(r) / (2 pi r).
    Float pdf_plane(Float r) const;
    /// Density in solid angle of a direction at angle theta from the axis with a uniform
    /// azimuth: pdf(theta) / (2 pi sin theta).
    Float pdf_sphere(Float theta) const;
};

/// The perturbations' jump sizes [Veach97, Sec. 11.4.2.2]: film offsets in pixels; the caustic
/// perturbation's angles in radians (the film range times the angle of one pixel, before the
/// per-path distance factor); the multi-chain perturbation's angles (Veach's 0.0001 to 0.1
/// degrees, as Mitsuba 0.6); the film area in pixels^2 (the film density of a uniform film
/// position is 1 / film_area). The perturbations keep the lens point (a thin lens' too).
struct PerturbationSizes {
    LogRadius film, angle, chain_angle;
    Float film_area = 1;
    /// The distance perturbation's log-scale change |ln(t' / t)| of a medium vertex's distance
    /// from its pivot (density proportional to 1/r on [r1, r2]; mutation/distance.h).
    LogRadius distance{1e-3, 1};
    /// The chains' depth limits (MutatorSettings::max_depth / exclude_direct): in media scenes a
    /// perturbation may change the index-matched crossings that Path::depth() counts.
    int max_depth = -1;
    bool exclude_direct = false;
    bool exclude_chains = false;
};

/// Unit vector at angle `theta` from unit `axis`, azimuth `phi` about it.
Vec3 perturb_direction(const Vec3 &axis, Float theta, Float phi);
/// Angle between two unit vectors (accurate near 0).
Float angle_between(const Vec3 &a, const Vec3 &b);

} // namespace speculum
