#include "speculum/scene/loader.h"
#include "speculum/bsdf/null.h"
#include "speculum/bsdf/bsdf.h"
#include "speculum/core/log.h"
#include "speculum/emitter/emitter.h"
#include "speculum/geometry/mesh.h"
#include "speculum/integrator/integrator.h"
#include "speculum/integrator/path/path.h"
#include "speculum/medium/medium.h"
#include "speculum/texture/texture.h"
#include "speculum/scene/plugins.h"
#include "speculum/scene/xml_parser.h"

#include <fmt/format.h>

#include <charconv>
#include <set>
#include <unordered_map>

namespace speculum {

std::vector<std::string> plugin_names(ObjectKind kind) {
    std::vector<std::string> out;
    for (auto &e : plugin_table(kind)) out.push_back(e.name);
    return out;
}

namespace {

/// The media nested in an object's properties. Shapes name theirs `interior` and `exterior`;
/// sensors and emitters take one unnamed medium [Mitsuba 0.6 Shape::addChild,
/// Sensor/AbstractEmitter::addChild]. Anything else is an error naming the reference.
struct NestedMedia {
    std::shared_ptr<Medium> interior, exterior, unnamed;
};

NestedMedia take_media(const Properties &props, const SceneNode &node, bool shape) {
    NestedMedia out;
    for (const Properties::NamedObject &o : props.objects()) {
        if (!o.object) continue;
        if (o.object->kind() != ObjectKind::Medium) {
            if (shape && (o.name == "interior" || o.name == "exterior"))
                throw_scene_error(o.location.known() ? o.location : node.location,
                                  "{}: '{}' must refer to a medium, but a {} was given",
                                  node.describe(), o.name, object_kind_name(o.object->kind()));
            continue;
        }
        // A medium plugin this build lacks (non-strict loading) has already been warned about;
        // it acts as vacuum.
        auto m = std::dynamic_pointer_cast<Medium>(o.object);
        std::shared_ptr<Medium> *slot = nullptr;
        if (shape && o.name == "interior") slot = &out.interior;
        else if (shape && o.name == "exterior") slot = &out.exterior;
        else if (!shape && o.name.empty()) slot = &out.unnamed;
        else if (shape)
            throw_scene_error(o.location.known() ? o.location : node.location,
                              "{}: a medium nested in a shape must be named 'interior' or "
                              "'exterior' (got '{}')", node.describe(), o.name);
        else
            throw_scene_error(o.location.known() ? o.location : node.location,
                              "{}: a nested medium takes no name (got '{}')", node.describe(),
                              o.name);
        if (*slot)
            throw_scene_error(o.location.known() ? o.location : node.location,
                              "{}: more than one {} medium", node.describe(),
                              o.name.empty() ? std::string("nested") : o.name);
        *slot = std::move(m);
    }
    props.mark_objects_used(ObjectKind::Medium);
    return out;
}

/// Warns about shapes that render correctly but probably not as meant: degenerate (zero-area)
/// mesh triangles, which are never hit nor sampled, and area emitters that emit nothing. Returns
/// false for an area emitter on a shape of zero surface area, which has no density to sample
/// (1 / area) and is left out of the scene's emitters.
bool usable_area_emitter(const Shape &shape, const SourceLocation &loc) {
    if (auto *mesh = dynamic_cast<const TriangleMesh *>(&shape); mesh && mesh->degenerate_count())
        log_warn("{}: {} of the {} triangles of this mesh are degenerate (zero area) and are "
                 "ignored",
                 loc.str(), mesh->degenerate_count(), mesh->primitive_count());
    const Emitter *e = shape.emitter_ptr().get();
    if (!e) return true;
    if (!(shape.surface_area() > 0)) {
        log_warn("{}: the area emitter's shape has zero surface area; it emits nothing and is "
                 "ignored",
                 loc.str());
        return false;
    }
    if (auto *area = dynamic_cast<const AreaEmitter *>(e);
        area && !(area->radiance()->mean().max_component() > 0))
        log_warn("{}: the area emitter's radiance is zero; it emits nothing", loc.str());
    return true;
}

std::string join(const std::vector<std::string> &v) {
    std::string s;
    for (auto &x : v) s += (s.empty() ? "" : ", ") + x;
    return s;
}

/// Kinds whose unknown plugin types fall back (with one warning per type) unless strict:
/// later issues implement them, and scenes must still load meanwhile.
bool may_fall_back(ObjectKind k) {
    return k == ObjectKind::BSDF || k == ObjectKind::Texture || k == ObjectKind::Emitter ||
           k == ObjectKind::Integrator || k == ObjectKind::Medium || k == ObjectKind::Phase ||
           k == ObjectKind::Subsurface;
}

/// Parses a `--set` value: boolean, integer, float, else string.
void set_override(Properties &props, const std::string &name, const std::string &value) {
    props.erase(name);
    const SourceLocation loc{"command line"};
    if (value == "true" || value == "false") return props.set_bool(name, value == "true", loc);
    int64_t i = 0;
    auto [p, ec] = std::from_chars(value.data(), value.data() + value.size(), i);
    if (ec == std::errc() && p == value.data() + value.size()) return props.set_int(name, i, loc);
    char *end = nullptr;
    const double f = std::strtod(value.c_str(), &end);
    if (!value.empty() && end && *end == 0 && std::isfinite(f)) return props.set_float(name, f, loc);
    props.set_string(name, value, loc);
}

class Instantiator {
public:
    Instantiator(const LoadOptions &opts, const FileResolver &resolver)
        : m_opts(opts), m_resolver(resolver) {}

    std::unique_ptr<Scene> build(SceneNode &root);

private:
    ObjectPtr instantiate(const SceneNode &node);
    ObjectPtr create(const SceneNode &node, Properties &props);
    void attach_shape_children(Shape &shape, Properties &props, const SceneNode &node);
    void report_unused(const Properties &props, bool complete);

    const LoadOptions &m_opts;
    const FileResolver &m_resolver;
    std::unordered_map<const SceneNode *, ObjectPtr> m_cache;
    std::set<const SceneNode *> m_in_progress;
    SceneStats m_stats;
    std::set<std::string> m_warned;
};

ObjectPtr Instantiator::instantiate(const SceneNode &node) {
    if (auto it = m_cache.find(&node); it != m_cache.end()) return it->second;
    if (m_in_progress.count(&node))
        throw_scene_error(node.location, "{} refers to itself", node.describe());
    m_in_progress.insert(&node);

    // --- Children first, handed to the parent through its property bag --------------------
    Properties props = node.props;
    for (const SceneChild &c : node.children) {
        ObjectPtr child = instantiate(*c.node);
        props.add_object(c.name, child, c.location);
    }
    ObjectPtr obj = create(node, props);
    m_in_progress.erase(&node);
    m_cache[&node] = obj;
    return obj;
}

void Instantiator::report_unused(const Properties &props, bool complete) {
    for (auto &[name, loc] : props.unqueried()) {
        if (complete)
            throw_scene_error(loc, "{}: parameter '{}' is not used by this plugin",
                              props.plugin_type(), name);
        log_warn("{}: parameter '{}' of '{}' is not supported yet and was ignored", loc.str(), name,
                 props.plugin_type());
    }
}

ObjectPtr Instantiator::create(const SceneNode &node, Properties &props) {
    const std::string key = fmt::format("{}:{}", object_kind_name(node.kind), node.type);
    const auto &table = plugin_table(node.kind);
    const PluginEntry *entry = nullptr;
    for (auto &e : table)
        if (node.type == e.name) entry = &e;

    if (!entry) {
        // --- Unknown plugin: a fallback while its issue is open, else an error -------------
        if (!may_fall_back(node.kind) || m_opts.strict)
            throw_scene_error(node.location, "unknown {} plugin '{}' (this build has: {})",
                              object_kind_name(node.kind), node.type,
                              table.empty() ? std::string("none") : join(plugin_names(node.kind)));
        ++m_stats.fallbacks[key];
        if (m_warned.insert(key).second) {
            const char *what = node.kind == ObjectKind::BSDF      ? "rendered as grey diffuse"
                               : node.kind == ObjectKind::Texture ? "replaced by constant grey"
                               : node.kind == ObjectKind::Integrator ? "replaced by 'path'"
                                                                     : "ignored";
            log_warn("{}: {} plugin '{}' is not implemented yet and is {} (use --strict to make "
                     "this an error)",
                     node.location.str(), object_kind_name(node.kind), node.type, what);
        }
        if (node.kind == ObjectKind::BSDF) return make_default_bsdf();
        if (node.kind == ObjectKind::Texture)
            return std::make_shared<ConstantTexture>(Spectrum(0.5));
        if (node.kind == ObjectKind::Integrator) {
            PathTracerSettings s;
            s.max_depth = int(props.get_int("maxDepth", -1));
            if (s.max_depth == 0 || s.max_depth < -1) s.max_depth = -1;
            return std::make_shared<PathTracer>(s);
        }
        return std::make_shared<UnsupportedObject>(node.kind, node.type);
    }

    ++m_stats.plugin_counts[key];
    PluginContext ctx{&m_resolver, node.directory, m_opts.strict};
    ObjectPtr obj;
    try {
        obj = entry->create(props, ctx);
    } catch (const std::invalid_argument &e) {
        throw SceneError(node.location, fmt::format("{}: {}", node.describe(), e.what()));
    }

    if (auto *shape = dynamic_cast<Shape *>(obj.get())) {
        attach_shape_children(*shape, props, node);
        shape->set_id(node.id);
    }
    if (auto *emitter = dynamic_cast<Emitter *>(obj.get()))
        emitter->set_medium(take_media(props, node, false).unnamed);
    if (auto *sensor = dynamic_cast<Sensor *>(obj.get())) {
        auto films = props.take_objects(ObjectKind::Film);
        auto samplers = props.take_objects(ObjectKind::Sampler);
        if (films.size() > 1 || samplers.size() > 1)
            throw_scene_error(node.location, "sensor: more than one film or sampler");
        sensor->set_film(std::dynamic_pointer_cast<Film>(films.empty() ? make_default_film() : films[0]));
        sensor->set_sampler(std::dynamic_pointer_cast<Sampler>(
            samplers.empty() ? make_default_sampler() : samplers[0]));
        if (!sensor->film_ptr() || !sensor->sampler_ptr())
            throw_scene_error(node.location, "sensor: unsupported film or sampler");
        sensor->set_medium(take_media(props, node, false).unnamed);
        if (m_opts.film_size) sensor->film().set_size(*m_opts.film_size);
        sensor->update();
    }
    report_unused(props, entry->complete);
    return obj;
}

void Instantiator::attach_shape_children(Shape &shape, Properties &props, const SceneNode &node) {
    auto bsdfs = props.take_objects(ObjectKind::BSDF);
    if (bsdfs.size() > 1) throw_scene_error(node.location, "shape: more than one BSDF");
    // A shape without a BSDF is diffuse, unless it separates media: then it is an index-matched
    // boundary (Mitsuba 0.6 Shape::configure gives such shapes a `null` BSDF).
    NestedMedia media = take_media(props, node, true);
    shape.set_media(media.interior, media.exterior);
    bool medium_boundary = false;
    for (const Properties::NamedObject &o : props.objects())
        medium_boundary |= o.object && o.object->kind() == ObjectKind::Medium;
    ObjectPtr fallback = medium_boundary ? ObjectPtr(std::make_shared<NullBSDF>()) : make_default_bsdf();
    auto bsdf = std::dynamic_pointer_cast<BSDF>(bsdfs.empty() ? fallback : bsdfs[0]);
    shape.set_bsdf(bsdf ? bsdf : std::dynamic_pointer_cast<BSDF>(make_default_bsdf()));
    auto emitters = props.take_objects(ObjectKind::Emitter);
    if (emitters.size() > 1) throw_scene_error(node.location, "shape: more than one emitter");
    if (!emitters.empty())
        if (auto e = std::dynamic_pointer_cast<Emitter>(emitters[0])) {
            if (!(e->flags() & EmitterFlags::Surface))
                throw_scene_error(node.location, "shape: a {} cannot be attached to a shape",
                                  e->to_string());
            e->set_shape(&shape);
            // An area light emits into its shape's exterior medium [Mitsuba 0.6 Shape::configure].
            if (!e->medium()) e->set_medium(media.exterior);
            shape.set_emitter(e);
        }
    // Subsurface models are accepted (their issue adds them) but not used yet.
    props.mark_objects_used(ObjectKind::Subsurface);
}

std::unique_ptr<Scene> Instantiator::build(SceneNode &root) {
    // --- Command-line integrator overrides ------------------------------------------------
    if (m_opts.integrator_type || !m_opts.integrator_params.empty()) {
        auto it = std::find_if(root.children.begin(), root.children.end(), [](const SceneChild &c) {
            return c.node->kind == ObjectKind::Integrator;
        });
        std::shared_ptr<SceneNode> node;
        if (it != root.children.end() && !m_opts.integrator_type) {
            node = std::make_shared<SceneNode>(*it->node); // copy: do not edit a shared node
            it->node = node;
        } else {
            node = std::make_shared<SceneNode>();
            node->kind = ObjectKind::Integrator;
            node->type = m_opts.integrator_type.value_or("path");
            node->location = SourceLocation{"command line"};
            node->props = Properties(node->type, node->location);
            if (it != root.children.end()) it->node = node;
            else root.children.push_back({"", node, node->location, false});
        }
        for (auto &[k, v] : m_opts.integrator_params) set_override(node->props, k, v);
    }

    std::vector<ShapePtr> shapes;
    std::vector<EmitterPtr> emitters;
    SensorPtr sensor;
    IntegratorPtr integrator;
    for (const SceneChild &c : root.children) {
        ObjectPtr obj = instantiate(*c.node);
        switch (c.node->kind) {
        case ObjectKind::Shape: {
            auto shape = std::dynamic_pointer_cast<Shape>(obj);
            shapes.push_back(shape);
            if (usable_area_emitter(*shape, c.location) && shape->emitter_ptr())
                emitters.push_back(shape->emitter_ptr());
            ++m_stats.shapes;
            m_stats.triangles += shape->mesh_buffers() ? shape->primitive_count() : 0;
            m_stats.meshes += shape->mesh_buffers() ? 1 : 0;
            break;
        }
        case ObjectKind::Emitter:
            if (auto e = std::dynamic_pointer_cast<Emitter>(obj)) {
                if (e->flags() & EmitterFlags::Surface)
                    throw_scene_error(c.location, "an area emitter must be nested in a shape");
                emitters.push_back(e);
            }
            break;
        case ObjectKind::Sensor:
            if (!sensor) sensor = std::dynamic_pointer_cast<Sensor>(obj);
            else log_warn("{}: only the first sensor is used", c.location.str());
            break;
        case ObjectKind::Integrator:
            if (!integrator) integrator = std::dynamic_pointer_cast<Integrator>(obj);
            break;
        default: break; // bsdfs, textures, media declared at top level for later references
        }
    }
    report_unused(root.props, true);
    if (!sensor) throw_scene_error(root.location, "the scene has no sensor");
    if (!integrator) integrator = std::dynamic_pointer_cast<Integrator>(make_default_integrator());
    if (emitters.empty()) log_warn("{}: the scene has no emitters", root.location.str());
    m_stats.emitters = emitters.size();
    return std::make_unique<Scene>(std::move(shapes), std::move(emitters), std::move(sensor),
                                   std::move(integrator), m_stats);
}

FileResolver make_resolver(const LoadOptions &opts, const std::filesystem::path &scene_dir) {
    FileResolver r;
    if (!scene_dir.empty()) r.append(scene_dir);
    for (auto &d : opts.search_dirs) r.append(d);
    return r;
}

} // namespace

std::unique_ptr<Scene> load_scene(const std::filesystem::path &file, const LoadOptions &opts) {
    ParseOptions po;
    po.defines = opts.defines;
    po.resolver = make_resolver(opts, std::filesystem::absolute(file).parent_path());
    auto root = parse_scene_file(file, po);
    Instantiator inst(opts, po.resolver);
    return inst.build(*root);
}

std::unique_ptr<Scene> load_scene_string(const std::string &xml, const std::string &virtual_name,
                                         const LoadOptions &opts) {
    ParseOptions po;
    po.defines = opts.defines;
    po.resolver = make_resolver(opts, std::filesystem::absolute(virtual_name).parent_path());
    auto root = parse_scene_string(xml, virtual_name, po);
    Instantiator inst(opts, po.resolver);
    return inst.build(*root);
}

} // namespace speculum
