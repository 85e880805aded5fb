#include "speculum/scene/plugins.h"
#include "speculum/bsdf/dielectric.h"
#include "speculum/bsdf/diffuse.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/core/log.h"
#include "speculum/emitter/emitter.h"
#include "speculum/geometry/analytic.h"
#include "speculum/geometry/mesh.h"
#include "speculum/geometry/mesh_io.h"
#include "speculum/integrator/bdpt/bdpt.h"
#include "speculum/integrator/path/path.h"
#include "speculum/integrator/volpath/volpath.h"
#include "speculum/integrator/ptracer/ptracer.h"
#include "speculum/sampler/sampler.h"
#include "speculum/sensor/film.h"
#include "speculum/sensor/orthographic.h"
#include "speculum/sensor/sensor.h"
#include "speculum/texture/texture.h"

#include <fmt/format.h>

namespace speculum {

std::filesystem::path PluginContext::resolve_file(const Properties &props,
                                                  const std::string &name) const {
    const std::string file = props.get_string(name);
    if (resolver)
        if (auto p = resolver->find(file, directory)) return *p;
    std::filesystem::path p = std::filesystem::path(file).is_absolute() ? std::filesystem::path(file)
                                                                        : directory / file;
    if (std::filesystem::is_regular_file(p)) return p;
    std::string searched = directory.string();
    if (resolver)
        for (auto &d : resolver->paths()) searched += ", " + d.string();
    throw_scene_error(props.location_of(name), "{}: file '{}' not found (searched: {})",
                      props.plugin_type(), file, searched);
}

namespace {

// --- Shapes ---------------------------------------------------------------------------------

MeshOptions mesh_options(const Properties &p) {
    MeshOptions o;
    o.to_world = p.get_transform("toWorld", Transform());
    o.face_normals = p.get_bool("faceNormals", false);
    o.flip_normals = p.get_bool("flipNormals", false);
    if (p.has("maxSmoothAngle")) {
        p.get_float("maxSmoothAngle");
        log_warn("{}: maxSmoothAngle is not supported yet; vertex normals are used as given",
                 p.location().str());
    }
    return o;
}

ObjectPtr make_obj(const Properties &p, const PluginContext &ctx) {
    ObjOptions oo;
    oo.flip_tex_coords = p.get_bool("flipTexCoords", true);
    p.get_bool("collapse", false);
    MeshData data = read_obj(ctx.resolve_file(p, "filename"), oo);
    return std::make_shared<TriangleMesh>(std::move(data), mesh_options(p));
}

ObjectPtr make_ply(const Properties &p, const PluginContext &ctx) {
    p.get_bool("srgb", true);
    MeshData data = read_ply(ctx.resolve_file(p, "filename"));
    return std::make_shared<TriangleMesh>(std::move(data), mesh_options(p));
}

ObjectPtr make_serialized(const Properties &p, const PluginContext &ctx) {
    const int64_t index = p.get_int("shapeIndex", 0);
    const auto file = ctx.resolve_file(p, "filename");
    if (index < 0) p.raise("shapeIndex", fmt::format("must be non-negative, got {}", index));
    MeshData data = read_serialized(file, int(index));
    return std::make_shared<TriangleMesh>(std::move(data), mesh_options(p));
}

ObjectPtr make_rectangle(const Properties &p, const PluginContext &) {
    MeshOptions o;
    o.to_world = p.get_transform("toWorld", Transform());
    o.flip_normals = p.get_bool("flipNormals", false);
    return std::make_shared<TriangleMesh>(make_rectangle_mesh(), o);
}

ObjectPtr make_cube(const Properties &p, const PluginContext &) {
    MeshOptions o;
    o.to_world = p.get_transform("toWorld", Transform());
    o.flip_normals = p.get_bool("flipNormals", false);
    return std::make_shared<TriangleMesh>(make_cube_mesh(), o);
}

ObjectPtr make_sphere(const Properties &p, const PluginContext &) {
    const Float r = p.get_float("radius", 1);
    if (!(r > 0)) p.raise("radius", fmt::format("must be positive, got {}", r));
    return std::make_shared<Sphere>(p.get_vector("center", Vec3(0, 0, 0)), r,
                                    p.get_transform("toWorld", Transform()),
                                    p.get_bool("flipNormals", false));
}

ObjectPtr make_cylinder(const Properties &p, const PluginContext &) {
    const Float r = p.get_float("radius", 1);
    if (!(r > 0)) p.raise("radius", fmt::format("must be positive, got {}", r));
    return std::make_shared<Cylinder>(p.get_vector("p0", Vec3(0, 0, 0)),
                                      p.get_vector("p1", Vec3(0, 0, 1)), r,
                                      p.get_transform("toWorld", Transform()),
                                      p.get_bool("flipNormals", false));
}

ObjectPtr make_disk(const Properties &p, const PluginContext &) {
    return std::make_shared<Disk>(p.get_transform("toWorld", Transform()),
                                  p.get_bool("flipNormals", false));
}

// --- BSDFs ----------------------------------------------------------------------------------

ObjectPtr make_diffuse(const Properties &p, const PluginContext &) {
    return std::make_shared<Diffuse>(texture_or_constant(p, "reflectance", Spectrum(0.5)));
}

ObjectPtr make_twosided(const Properties &p, const PluginContext &) {
    auto nested = p.take_objects(ObjectKind::BSDF);
    if (nested.empty() || nested.size() > 2)
        throw_scene_error(p.location(), "twosided: expects one or two nested BSDFs, got {}",
                          nested.size());
    auto front = std::dynamic_pointer_cast<BSDF>(nested[0]);
    auto back = nested.size() == 2 ? std::dynamic_pointer_cast<BSDF>(nested[1]) : front;
    if (!front || !back)
        throw_scene_error(p.location(), "twosided: the nested BSDF is not supported by this build");
    return std::make_shared<TwoSided>(front, back);
}

/// An index of refraction given as a number or a Mitsuba material name ("bk7", "water").
Float read_ior(const Properties &p, const std::string &name, Float def) {
    if (!p.has(name)) return def;
    if (p.type_of(name) == Properties::Type::String) {
        const std::string v = p.get_string(name);
        if (auto ior = lookup_ior(v)) return *ior;
        p.raise(name, fmt::format("names an unknown material '{}'", v));
    }
    const Float v = p.get_float(name);
    if (!(v > 0) || !std::isfinite(v)) p.raise(name, fmt::format("must be positive, got {}", v));
    return v;
}

ObjectPtr make_dielectric(const Properties &p, const PluginContext &) {
    const Float int_ior = read_ior(p, "intIOR", 1.5046), ext_ior = read_ior(p, "extIOR", 1.000277);
    if (p.has("specularReflectance") && p.get_object("specularReflectance"))
        p.raise("specularReflectance", "textures are not supported here yet");
    return std::make_shared<SmoothDielectric>(int_ior / ext_ior,
                                              p.get_spectrum("specularReflectance", Spectrum(1)),
                                              p.get_spectrum("specularTransmittance", Spectrum(1)));
}

// --- Emitters -------------------------------------------------------------------------------

ObjectPtr make_area(const Properties &p, const PluginContext &) {
    // `radiance` is a spectrum or a texture (evaluated at the surface uv).
    if (!p.has("radiance")) p.get_spectrum("radiance"); // required: throws naming it
    TexturePtr L = texture_or_constant(p, "radiance", Spectrum(1));
    if (L->is_constant() && (!L->mean().is_finite() || L->mean().has_negative()))
        p.raise("radiance", "must be finite and non-negative");
    auto e = std::make_shared<AreaEmitter>(L);
    e->set_sampling_weight(p.get_float("samplingWeight", 1));
    return e;
}

ObjectPtr make_point(const Properties &p, const PluginContext &) {
    Vec3 pos = p.get_vector("position", Vec3(0, 0, 0));
    if (p.has("toWorld")) pos = p.get_transform("toWorld").point(pos);
    const Spectrum I = p.get_spectrum("intensity", Spectrum(1));
    if (!I.is_finite() || I.has_negative()) p.raise("intensity", "must be finite and non-negative");
    auto e = std::make_shared<PointEmitter>(pos, I);
    e->set_sampling_weight(p.get_float("samplingWeight", 1));
    return e;
}

// --- Sensors, films, filters, samplers --------------------------------------------------------

FovAxis parse_fov_axis(const Properties &p) {
    const std::string a = p.get_string("fovAxis", "x");
    if (a == "x") return FovAxis::X;
    if (a == "y") return FovAxis::Y;
    if (a == "diagonal") return FovAxis::Diagonal;
    if (a == "smaller") return FovAxis::Smaller;
    if (a == "larger") return FovAxis::Larger;
    p.raise("fovAxis", fmt::format("has unknown value '{}' (expected x, y, diagonal, smaller or "
                                   "larger)", a));
}

PerspectiveParams perspective_params(const Properties &p) {
    PerspectiveParams pp;
    pp.to_world = p.get_transform("toWorld", Transform());
    if (p.has("fov")) {
        pp.fov = p.get_float("fov");
        pp.fov_axis = parse_fov_axis(p);
    } else {
        // A 35 mm equivalent focal length along the film's width (36 mm).
        std::string fl = p.get_string("focalLength", "50mm");
        if (fl.size() > 2 && fl.substr(fl.size() - 2) == "mm") fl.resize(fl.size() - 2);
        char *end = nullptr;
        const double f = std::strtod(fl.c_str(), &end);
        if (!end || *end || !(f > 0))
            p.raise("focalLength", fmt::format("'{}' is not a length like \"50mm\"", fl));
        pp.fov = rad_to_deg(2 * std::atan(36.0 / (2 * f)));
        pp.fov_axis = FovAxis::X;
        if (p.has("fovAxis")) parse_fov_axis(p);
    }
    if (!(pp.fov > 0 && pp.fov < 180))
        p.raise("fov", fmt::format("must lie in (0, 180) degrees, got {}", pp.fov));
    pp.near_clip = p.get_float("nearClip", 1e-2);
    pp.far_clip = p.get_float("farClip", 1e4);
    if (!(pp.near_clip > 0 && pp.far_clip > pp.near_clip))
        p.raise("nearClip", "must be positive and smaller than farClip");
    p.get_float("shutterOpen", 0);
    p.get_float("shutterOpenTime", 0);
    return pp;
}

ObjectPtr make_perspective(const Properties &p, const PluginContext &) {
    return std::make_shared<PerspectiveCamera>(perspective_params(p));
}

ObjectPtr make_thinlens(const Properties &p, const PluginContext &) {
    PerspectiveParams pp = perspective_params(p);
    pp.aperture_radius = p.get_float("apertureRadius", 1);
    pp.focus_distance = p.get_float("focusDistance");
    if (!(pp.aperture_radius >= 0)) p.raise("apertureRadius", "must be non-negative");
    if (!(pp.focus_distance > 0)) p.raise("focusDistance", "must be positive");
    return std::make_shared<PerspectiveCamera>(pp);
}

ObjectPtr make_orthographic(const Properties &p, const PluginContext &) {
    // Mitsuba 0.6 src/sensors/orthographic.cpp: toWorld (its scale sets the viewed extent),
    // nearClip / farClip, shutterOpen / shutterOpenTime (read, unused: no motion).
    OrthographicParams op;
    op.to_world = p.get_transform("toWorld", Transform());
    const Matrix4 &m = op.to_world.matrix();
    if (m.m[3][0] != 0 || m.m[3][1] != 0 || m.m[3][2] != 0 || m.m[3][3] != 1)
        p.raise("toWorld", "must be affine (an orthographic camera has no perspective divide)");
    const Vec3 ex = op.to_world.vector(Vec3(1, 0, 0)), ey = op.to_world.vector(Vec3(0, 1, 0));
    const Vec3 ez = op.to_world.vector(Vec3(0, 0, 1));
    const Float lx = norm(ex), ly = norm(ey), lz = norm(ez);
    if (!(lx > 0 && ly > 0 && lz > 0) || !std::isfinite(lx * ly * lz) ||
        !(norm(cross(ex, ey)) > 0))
        p.raise("toWorld", fmt::format("maps the film to a degenerate rectangle (axis lengths "
                                       "{}, {}, {})",
                                       lx, ly, lz));
    const Float cx = dot(ex, ez) / (lx * lz), cy = dot(ey, ez) / (ly * lz);
    if (std::abs(cx) > 1e-6 || std::abs(cy) > 1e-6)
        p.raise("toWorld", fmt::format("must keep the viewing axis perpendicular to the film "
                                       "(cosines {:.3g}, {:.3g} between them)",
                                       cx, cy));
    op.near_clip = p.get_float("nearClip", 1e-2);
    op.far_clip = p.get_float("farClip", 1e4);
    if (!(op.near_clip >= 0 && std::isfinite(op.near_clip)))
        p.raise("nearClip", fmt::format("must be finite and non-negative, got {}", op.near_clip));
    if (!(op.far_clip > op.near_clip))
        p.raise("farClip", fmt::format("must be larger than nearClip ({}), got {}", op.near_clip,
                                       op.far_clip));
    p.get_float("shutterOpen", 0);
    p.get_float("shutterOpenTime", 0);
    return std::make_shared<OrthographicCamera>(op);
}

ObjectPtr make_film(const Properties &p, Film::Type type) {
    const int64_t w = p.get_int("width", 768), h = p.get_int("height", 576);
    if (w <= 0 || h <= 0 || w > (1 << 15) || h > (1 << 15))
        p.raise(w <= 0 || w > (1 << 15) ? "width" : "height",
                fmt::format("gives an unsupported resolution {}x{} (each side must be 1..32768)",
                            w, h));
    RFilterPtr filter;
    auto filters = p.take_objects(ObjectKind::RFilter);
    if (filters.size() > 1) throw_scene_error(p.location(), "film: more than one rfilter");
    filter = filters.empty() ? std::dynamic_pointer_cast<ReconstructionFilter>(make_default_rfilter())
                             : std::dynamic_pointer_cast<ReconstructionFilter>(filters[0]);
    auto film = std::make_shared<Film>(type, int(w), int(h), filter);
    if (p.has("cropOffsetX") || p.has("cropOffsetY") || p.has("cropWidth") || p.has("cropHeight")) {
        const Vec2i off(int(p.get_int("cropOffsetX", 0)), int(p.get_int("cropOffsetY", 0)));
        const Vec2i size(int(p.get_int("cropWidth", w - off.x)), int(p.get_int("cropHeight", h - off.y)));
        try {
            film->set_crop(off, size);
        } catch (const SceneError &e) {
            throw SceneError(p.location(), e.bare_message());
        }
    }
    // Output-format parameters: read (so they are not reported unused); EXR/PNG is chosen
    // from the output file name.
    p.get_bool("banner", true);
    p.get_bool("highQualityEdges", false);
    p.get_string("pixelFormat", "rgb");
    if (type == Film::Type::HDR) {
        p.get_string("fileFormat", "openexr");
        p.get_string("componentFormat", "float16");
        p.get_bool("attachLog", true);
    } else {
        p.get_string("fileFormat", "png");
        const std::string tm = p.get_string("tonemapMethod", "gamma");
        if (tm != "gamma")
            log_warn("{}: ldrfilm tonemapMethod '{}' is not supported; using gamma",
                     p.location().str(), tm);
        film->gamma = p.get_float("gamma", -1);
        film->exposure = p.get_float("exposure", 0);
        p.get_float("key", 0.18);
        p.get_float("burn", 0);
    }
    return film;
}

ObjectPtr make_sampler(const Properties &p, const std::string &name) {
    const int64_t n = p.get_int("sampleCount", 4);
    if (n <= 0 || n > (int64_t(1) << 31))
        p.raise("sampleCount", fmt::format("must be positive, got {}", n));
    if (name == "independent") return std::make_shared<IndependentSampler>(uint32_t(n));
    p.get_int("scramble", -1);
    p.get_int("dimension", 4);
    return std::make_shared<SobolSampler>(uint32_t(n), name);
}

std::vector<PluginEntry> joined(std::initializer_list<std::vector<PluginEntry>> lists) {
    std::vector<PluginEntry> out;
    for (auto &l : lists) out.insert(out.end(), l.begin(), l.end());
    return out;
}

template <typename F> PluginEntry entry(const char *name, F f, bool complete = true) {
    return {name, PluginFactory(f), complete};
}

} // namespace

ObjectPtr make_default_bsdf() { return std::make_shared<Diffuse>(std::make_shared<ConstantTexture>(Spectrum(0.5))); }
ObjectPtr make_default_rfilter() { return make_gaussian_filter(0.5); }
ObjectPtr make_default_film() { return make_film(Properties("hdrfilm"), Film::Type::HDR); }
ObjectPtr make_default_sampler() { return std::make_shared<IndependentSampler>(4); }
ObjectPtr make_default_integrator() {
    return std::make_shared<PathTracer>(PathTracerSettings{});
}

const std::vector<PluginEntry> &plugin_table(ObjectKind kind) {
    static const std::vector<PluginEntry> shapes = {
        entry("obj", make_obj),       entry("ply", make_ply),
        entry("serialized", make_serialized), entry("rectangle", make_rectangle),
        entry("cube", make_cube),     entry("sphere", make_sphere),
        entry("cylinder", make_cylinder), entry("disk", make_disk),
    };
    static const std::vector<PluginEntry> bsdfs = joined({
        {entry("diffuse", make_diffuse), entry("twosided", make_twosided),
         entry("dielectric", make_dielectric)},
        microfacet_bsdf_plugins(), layered_bsdf_plugins(), misc_bsdf_plugins()});
    static const std::vector<PluginEntry> emitters = joined({
        {entry("area", make_area), entry("point", make_point)}, emitter_plugins(), sunsky_plugins()});
    static const std::vector<PluginEntry> textures = texture_plugins();
    static const std::vector<PluginEntry> sensors = {
        entry("perspective", make_perspective),
        entry("thinlens", make_thinlens),
        entry("orthographic", make_orthographic),
    };
    static const std::vector<PluginEntry> films = {
        entry("hdrfilm", [](const Properties &p, const PluginContext &) { return make_film(p, Film::Type::HDR); }),
        entry("ldrfilm", [](const Properties &p, const PluginContext &) { return make_film(p, Film::Type::LDR); }),
    };
    static const std::vector<PluginEntry> rfilters = {
        entry("box", [](const Properties &p, const PluginContext &) -> ObjectPtr { return make_box_filter(p.get_float("radius", 0.5)); }),
        entry("tent", [](const Properties &p, const PluginContext &) -> ObjectPtr { return make_tent_filter(p.get_float("radius", 1)); }),
        entry("gaussian", [](const Properties &p, const PluginContext &) -> ObjectPtr {
            const Float s = p.get_float("stddev", 0.5);
            if (!(s > 0)) p.raise("stddev", "must be positive");
            return make_gaussian_filter(s); }),
        entry("mitchell", [](const Properties &p, const PluginContext &) -> ObjectPtr {
            return make_mitchell_filter(p.get_float("B", 1.0 / 3), p.get_float("C", 1.0 / 3), "mitchell"); }),
        entry("catmullrom", [](const Properties &, const PluginContext &) -> ObjectPtr { return make_mitchell_filter(0, 0.5, "catmullrom"); }),
        entry("lanczos", [](const Properties &p, const PluginContext &) -> ObjectPtr {
            const int64_t lobes = p.get_int("lobes", 3);
            if (lobes < 1 || lobes > 10) p.raise("lobes", "must be in 1..10");
            return make_lanczos_filter(int(lobes)); }),
    };
    static const std::vector<PluginEntry> samplers = {
        entry("independent", [](const Properties &p, const PluginContext &) { return make_sampler(p, "independent"); }),
        entry("sobol", [](const Properties &p, const PluginContext &) { return make_sampler(p, "sobol"); }),
        entry("ldsampler", [](const Properties &p, const PluginContext &) { return make_sampler(p, "ldsampler"); }),
        entry("halton", [](const Properties &p, const PluginContext &) { return make_sampler(p, "halton"); }),
        entry("hammersley", [](const Properties &p, const PluginContext &) { return make_sampler(p, "hammersley"); }),
        entry("stratified", [](const Properties &p, const PluginContext &) { return make_sampler(p, "stratified"); }),
    };
    static const std::vector<PluginEntry> integrators = joined({{
        entry("path", [](const Properties &p, const PluginContext &) -> ObjectPtr {
            return std::make_shared<PathTracer>(PathTracerSettings::from_properties(p)); }),
        entry("volpath", [](const Properties &p, const PluginContext &) -> ObjectPtr {
            return std::make_shared<VolumetricPathTracer>(PathTracerSettings::from_properties(p), true); }),
        entry("volpath_simple", [](const Properties &p, const PluginContext &) -> ObjectPtr {
            return std::make_shared<VolumetricPathTracer>(PathTracerSettings::from_properties(p), false); }),
        entry("ptracer", [](const Properties &p, const PluginContext &) -> ObjectPtr {
            return std::make_shared<ParticleTracer>(ParticleTracerSettings::from_properties(p)); }),
        entry("bdpt", [](const Properties &p, const PluginContext &) -> ObjectPtr {
            return std::make_shared<BDPTIntegrator>(BDPTSettings::from_properties(p)); }),
    }, pssmlt_plugins(), path_mcmc_plugins()});
    static const std::vector<PluginEntry> media = medium_plugins();
    static const std::vector<PluginEntry> phases = phase_plugins();
    static const std::vector<PluginEntry> volumes = volume_plugins();
    static const std::vector<PluginEntry> none;
    switch (kind) {
    case ObjectKind::Shape: return shapes;
    case ObjectKind::BSDF: return bsdfs;
    case ObjectKind::Texture: return textures;
    case ObjectKind::Emitter: return emitters;
    case ObjectKind::Sensor: return sensors;
    case ObjectKind::Film: return films;
    case ObjectKind::RFilter: return rfilters;
    case ObjectKind::Sampler: return samplers;
    case ObjectKind::Integrator: return integrators;
    case ObjectKind::Medium: return media;
    case ObjectKind::Phase: return phases;
    case ObjectKind::Volume: return volumes;
    default: return none;
    }
}

} // namespace speculum
