#pragma once
// Path vertices and edges: the records BDPT, MLT, ERPT and manifold exploration share
// (DESIGN.md, "Path vertices"; after the layout of Mitsuba 0.6's bidir/vertex.h).
//
// A subpath is stored in sampling order: a camera subpath z_0 (sensor), z_1, ... and a light
// subpath y_0 (emitter), y_1, .... Every density is in AREA measure on the vertex it describes
// (solid angle times |cos theta at that vertex| / distance^2), except when the vertex was chosen
// by a delta lobe of its neighbour: then it is that lobe's discrete probability and `measure` is
// Discrete. The Dirac factors of such vertices cancel in every ratio the MIS weights form.

#include "speculum/core/spectrum.h"
#include "speculum/geometry/interaction.h"

#include <cstdint>
#include <vector>

namespace speculum {

class Emitter;
class Medium;

enum class VertexKind : uint8_t {
    Sensor,  ///< Camera endpoint z_0: p on the lens, n the camera axis.
    Emitter, ///< Light endpoint y_0: p on the emitter, n its normal (zero for point lights).
    Surface, ///< A scattering event on a surface (possibly an emitting one).
    /// A scattering event in a participating medium: p inside `PathVertex::medium`, n zero (no
    /// cosine in any area conversion), the factor sigma_s(p) times the phase function.
    Medium,
};

/// The measure a vertex was sampled in, as seen from its predecessor in sampling order.
enum class PathMeasure : uint8_t { Area, SolidAngle, Discrete };

struct PathVertex {
    VertexKind kind = VertexKind::Surface;
    /// Measure of `pdf_fwd`: Area for endpoints and vertices found by a smooth lobe or a
    /// sensor/emitter direction (converted), Discrete after a delta lobe.
    PathMeasure measure = PathMeasure::Area;
    /// The vertex scattered through a delta lobe (or a null interface) towards its successor:
    /// no strategy can connect to that successor here. It may still end a connection through
    /// its BSDF's smooth part (connectible()).
    bool delta = false;
    /// A delta endpoint: delta position (point or spot light, pinhole camera) or delta direction
    /// (directional light).
    bool degenerate = false;
    /// An Emitter endpoint at infinity (constant, envmap, directional): it is a direction, not a
    /// point. `n` is the direction the light travels (into the scene), `p` only a proxy point.
    /// Its density is in solid angle (discrete for directional lights), and the density of the
    /// next light vertex is the area density of the bounding-sphere disk perpendicular to `n`
    /// times |cos| there. Light subpaths start on one; camera subpaths that escape the scene end
    /// on one (the scene's environment) [pbrt-v4 BDPT infinite lights; Veach97, Sec. 8.3.2].
    bool infinite = false;
    /// Component of the BSDF that was sampled at this vertex (-1: none / endpoint).
    int component = -1;
    uint32_t sampled_flags = 0;

    /// Position; geometric normal for surfaces and area emitters, the camera axis for sensors,
    /// zero for point emitters.
    Vec3 p, n;
    /// Offset distance for rays leaving an endpoint (surfaces use si.offset_eps).
    Float offset_eps = 0;
    /// Full surface interaction (Surface vertices).
    SurfaceInteraction si;
    /// The medium a Medium vertex lies in; for a Surface vertex the medium the walk arrived in
    /// (a shape that declares no media does not change the current medium, as in Mitsuba 0.6).
    /// Endpoints take Sensor::medium() / Emitter::medium(); see vertex_medium().
    const Medium *medium = nullptr;
    /// Emitter of an Emitter endpoint or of an emitting surface.
    const Emitter *emitter = nullptr;
    /// Surface parameters of an Emitter endpoint (textured area lights).
    Vec2 uv;
    /// Film position of a Sensor endpoint.
    Vec2 film_pos;

    /// Throughput of the subpath up to and including this vertex's incoming edge, divided by
    /// the subpath's sampling density (pbrt's beta; Mitsuba's weight in sampling order).
    /// Endpoints: 1 / (positional density) for emitters, 1 for sensors.
    Spectrum beta;
    /// Density of this vertex given its predecessor in sampling order (area, or discrete; a
    /// Medium vertex's in volume measure: solid angle / distance^2, no cosine), times the
    /// incoming edge's PathEdge::pdf_fwd (the distance sampling in media).
    Float pdf_fwd = 0;
    /// Density of this vertex if it were sampled from its successor, i.e. by a walk in the
    /// opposite direction (area or discrete, like pdf_fwd), times the outgoing edge's
    /// PathEdge::pdf_rev.
    Float pdf_rev = 0;
    PathMeasure measure_rev = PathMeasure::Area;
    /// Russian-roulette continuation probability applied after this vertex (1 = none).
    Float rr = 1;
    /// Edges from the subpath's endpoint to this vertex, each index-matched boundary crossed on
    /// the way counted as one more (Mitsuba 0.6 keeps null interactions as path vertices, so its
    /// maxDepth counts them); the vertex index without media.
    int depth = 0;

    bool is_endpoint() const { return kind == VertexKind::Sensor || kind == VertexKind::Emitter; }
    /// Whether a deterministic connection may end here.
    bool connectible() const;
    /// The emitter this vertex lies on (endpoints and emitting surfaces), or null.
    const Emitter *light() const;
    /// Emitter-point description for the Emitter light-tracing queries.
    PositionSample position_sample() const;
    /// Offset epsilon for a shadow ray ending or starting here.
    Float eps() const { return kind == VertexKind::Surface ? si.offset_eps : offset_eps; }
};

/// The segment between vertex i and i+1 of a subpath [after Mitsuba 0.6's PathEdge]. In scenes
/// with media a segment may cross index-matched (Null-lobe) boundaries: they are no vertices,
/// the segment continues in the medium on the far side (see random walks in bidir.h).
struct PathEdge {
    /// Unit direction from vertex i to vertex i+1, as the walk traced it.
    Vec3 d;
    /// Length travelled (scene units; the sum of the pieces between boundaries).
    Float length = 0;
    /// Medium of the segment's first piece, next to vertex i (null: vacuum).
    const Medium *medium = nullptr;
    /// Transmittance along the whole edge (the Null lobes' weights of crossed boundaries
    /// included); 1 in vacuum.
    Spectrum transmittance{1};
    /// Edge sampling densities, dimensionless or 1/length: pdf_fwd is the density of the walk
    /// from vertex i stopping at vertex i+1 (pdf_success of the last piece if i+1 is a Medium
    /// vertex, otherwise pdf_failure; pdf_failure for every earlier piece; the discrete
    /// probability of choosing the Null lobe at each crossed boundary); pdf_rev the same for a
    /// walk from i+1 stopping at i. Both 1 in vacuum. They are included in the vertices'
    /// pdf_fwd / pdf_rev (area densities times edge densities).
    Float pdf_fwd = 1, pdf_rev = 1;
    /// Index-matched boundaries the edge crosses.
    int crossings = 0;
};

/// A subpath in preallocated storage: a thread keeps one per direction and reuses it for every
/// sample, so the inner loop allocates nothing.
struct Subpath {
    std::vector<PathVertex> v;
    std::vector<PathEdge> e;
    int n = 0;
    int capacity() const { return int(v.size()); }
    void reserve(int cap) {
        if (int(v.size()) < cap) {
            v.resize(cap);
            e.resize(cap);
        }
        n = 0;
    }
    PathVertex &operator[](int i) { return v[i]; }
    const PathVertex &operator[](int i) const { return v[i]; }
};

} // namespace speculum
