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
    Medium,  ///< A scattering event in a medium (media arrive in a later issue).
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
    /// Density of this vertex given its predecessor in sampling order (area, or discrete).
    Float pdf_fwd = 0;
    /// Density of this vertex if it were sampled from its successor, i.e. by a walk in the
    /// opposite direction (area or discrete, like pdf_fwd).
    Float pdf_rev = 0;
    PathMeasure measure_rev = PathMeasure::Area;
    /// Russian-roulette continuation probability applied after this vertex (1 = none).
    Float rr = 1;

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

/// The segment between vertex i and i+1 of a subpath.
struct PathEdge {
    /// Unit direction from vertex i to vertex i+1, as the walk traced it.
    Vec3 d;
    Float length = 0;
    /// Medium the segment runs through (null: vacuum; media arrive in a later issue).
    const Medium *medium = nullptr;
    /// Transmittance along the edge and the densities of the walk stopping (or passing) at its
    /// end in each direction; 1 in vacuum.
    Spectrum transmittance{1};
    Float pdf_fwd = 1, pdf_rev = 1;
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
