#include "speculum/core/properties.h"

#include <algorithm>

namespace speculum {

const char *object_kind_name(ObjectKind kind) {
    switch (kind) {
    case ObjectKind::Scene: return "scene";
    case ObjectKind::Shape: return "shape";
    case ObjectKind::BSDF: return "bsdf";
    case ObjectKind::Texture: return "texture";
    case ObjectKind::Emitter: return "emitter";
    case ObjectKind::Sensor: return "sensor";
    case ObjectKind::Film: return "film";
    case ObjectKind::RFilter: return "rfilter";
    case ObjectKind::Sampler: return "sampler";
    case ObjectKind::Integrator: return "integrator";
    case ObjectKind::Medium: return "medium";
    case ObjectKind::Phase: return "phase";
    case ObjectKind::Subsurface: return "subsurface";
    case ObjectKind::Volume: return "volume";
    }
    return "object";
}

const char *Properties::type_name(Type t) {
    switch (t) {
    case Type::Bool: return "boolean";
    case Type::Integer: return "integer";
    case Type::Float: return "float";
    case Type::String: return "string";
    case Type::Vector: return "point/vector";
    case Type::Spectrum: return "spectrum";
    case Type::Transform: return "transform";
    }
    return "?";
}

Properties::Properties(std::string plugin_type, SourceLocation location)
    : m_plugin_type(std::move(plugin_type)), m_location(std::move(location)) {}

void Properties::set(const std::string &name, Value v, const SourceLocation &loc) {
    auto it = m_entries.find(name);
    if (it != m_entries.end())
        throw_scene_error(loc, "parameter '{}' of '{}' is specified twice (first at {})", name,
                          m_plugin_type, it->second.location.str());
    m_entries.emplace(name, Entry{std::move(v), loc, m_entries.size() + m_objects.size()});
}

void Properties::set_bool(const std::string &n, bool v, const SourceLocation &l) { set(n, v, l); }
void Properties::set_int(const std::string &n, int64_t v, const SourceLocation &l) { set(n, v, l); }
void Properties::set_float(const std::string &n, Float v, const SourceLocation &l) { set(n, v, l); }
void Properties::set_string(const std::string &n, std::string v, const SourceLocation &l) {
    set(n, std::move(v), l);
}
void Properties::set_vector(const std::string &n, const Vec3 &v, const SourceLocation &l) {
    set(n, v, l);
}
void Properties::set_spectrum(const std::string &n, const Spectrum &v, const SourceLocation &l) {
    set(n, v, l);
}
void Properties::set_transform(const std::string &n, const Transform &v, const SourceLocation &l) {
    set(n, v, l);
}

void Properties::add_object(const std::string &name, ObjectPtr obj, const SourceLocation &loc) {
    if (!name.empty()) {
        if (m_entries.count(name))
            throw_scene_error(loc, "parameter '{}' of '{}' is specified twice", name,
                              m_plugin_type);
        for (auto &o : m_objects)
            if (o.name == name)
                throw_scene_error(loc, "parameter '{}' of '{}' is specified twice (first at {})",
                                  name, m_plugin_type, o.location.str());
    }
    m_objects.push_back({name, std::move(obj), loc});
}

const Properties::Entry *Properties::find(const std::string &name) const {
    auto it = m_entries.find(name);
    if (it == m_entries.end()) return nullptr;
    it->second.used = true;
    return &it->second;
}

const Properties::Entry &Properties::require(const std::string &name) const {
    const Entry *e = find(name);
    if (!e)
        throw_scene_error(m_location, "{}: required parameter '{}' is missing", m_plugin_type,
                          name);
    return *e;
}

void Properties::type_error(const std::string &name, const Entry &e, Type expected) const {
    const Type actual = Type(e.value.index());
    throw_scene_error(e.location, "{}: parameter '{}' must be of type {}, but a {} was given",
                      m_plugin_type, name, type_name(expected), type_name(actual));
}

void Properties::raise(const std::string &name, const std::string &what) const {
    throw_scene_error(location_of(name), "{}: parameter '{}' {}", m_plugin_type, name, what);
}

bool Properties::has(const std::string &name) const {
    if (m_entries.count(name)) return true;
    return std::any_of(m_objects.begin(), m_objects.end(),
                       [&](const NamedObject &o) { return o.name == name; });
}

std::optional<Properties::Type> Properties::type_of(const std::string &name) const {
    auto it = m_entries.find(name);
    if (it == m_entries.end()) return std::nullopt;
    return Type(it->second.value.index());
}

SourceLocation Properties::location_of(const std::string &name) const {
    auto it = m_entries.find(name);
    if (it != m_entries.end()) return it->second.location;
    for (auto &o : m_objects)
        if (o.name == name) return o.location;
    return m_location;
}

void Properties::mark_used(const std::string &name) const {
    auto it = m_entries.find(name);
    if (it != m_entries.end()) it->second.used = true;
    for (auto &o : m_objects)
        if (o.name == name) o.used = true;
}

// --- Typed getters ------------------------------------------------------------------------

bool Properties::get_bool(const std::string &name) const {
    const Entry &e = require(name);
    if (auto *v = std::get_if<bool>(&e.value)) return *v;
    type_error(name, e, Type::Bool);
}
bool Properties::get_bool(const std::string &name, bool def) const {
    return find(name) ? get_bool(name) : def;
}

int64_t Properties::get_int(const std::string &name) const {
    const Entry &e = require(name);
    if (auto *v = std::get_if<int64_t>(&e.value)) return *v;
    type_error(name, e, Type::Integer);
}
int64_t Properties::get_int(const std::string &name, int64_t def) const {
    return find(name) ? get_int(name) : def;
}

Float Properties::get_float(const std::string &name) const {
    const Entry &e = require(name);
    if (auto *v = std::get_if<Float>(&e.value)) return *v;
    if (auto *v = std::get_if<int64_t>(&e.value)) return Float(*v);
    type_error(name, e, Type::Float);
}
Float Properties::get_float(const std::string &name, Float def) const {
    return find(name) ? get_float(name) : def;
}

std::string Properties::get_string(const std::string &name) const {
    const Entry &e = require(name);
    if (auto *v = std::get_if<std::string>(&e.value)) return *v;
    type_error(name, e, Type::String);
}
std::string Properties::get_string(const std::string &name, const std::string &def) const {
    return find(name) ? get_string(name) : def;
}

Vec3 Properties::get_vector(const std::string &name) const {
    const Entry &e = require(name);
    if (auto *v = std::get_if<Vec3>(&e.value)) return *v;
    type_error(name, e, Type::Vector);
}
Vec3 Properties::get_vector(const std::string &name, const Vec3 &def) const {
    return find(name) ? get_vector(name) : def;
}

Spectrum Properties::get_spectrum(const std::string &name) const {
    const Entry &e = require(name);
    if (auto *v = std::get_if<Spectrum>(&e.value)) return *v;
    if (auto *v = std::get_if<Float>(&e.value)) return Spectrum(*v);
    if (auto *v = std::get_if<int64_t>(&e.value)) return Spectrum(double(*v));
    type_error(name, e, Type::Spectrum);
}
Spectrum Properties::get_spectrum(const std::string &name, const Spectrum &def) const {
    return find(name) ? get_spectrum(name) : def;
}

Transform Properties::get_transform(const std::string &name) const {
    const Entry &e = require(name);
    if (auto *v = std::get_if<Transform>(&e.value)) return *v;
    type_error(name, e, Type::Transform);
}
Transform Properties::get_transform(const std::string &name, const Transform &def) const {
    return find(name) ? get_transform(name) : def;
}

// --- Nested objects -----------------------------------------------------------------------

ObjectPtr Properties::get_object(const std::string &name) const {
    for (auto &o : m_objects)
        if (o.name == name) {
            o.used = true;
            return o.object;
        }
    return nullptr;
}

std::vector<ObjectPtr> Properties::take_objects(ObjectKind kind) const {
    std::vector<ObjectPtr> out;
    for (auto &o : m_objects)
        if (o.name.empty() && o.object && o.object->kind() == kind) {
            o.used = true;
            out.push_back(o.object);
        }
    return out;
}

void Properties::mark_objects_used(ObjectKind kind) const {
    for (auto &o : m_objects)
        if (o.object && o.object->kind() == kind) o.used = true;
}

std::vector<std::pair<std::string, SourceLocation>> Properties::unqueried() const {
    std::vector<std::pair<size_t, std::pair<std::string, SourceLocation>>> tmp;
    for (auto &[name, e] : m_entries)
        if (!e.used) tmp.push_back({e.order, {name, e.location}});
    size_t i = 0;
    for (auto &o : m_objects) {
        if (!o.used)
            tmp.push_back({m_entries.size() + i,
                           {o.name.empty() ? std::string("<") + object_kind_name(o.object->kind()) + ">"
                                           : o.name,
                            o.location}});
        ++i;
    }
    std::sort(tmp.begin(), tmp.end(), [](auto &a, auto &b) { return a.first < b.first; });
    std::vector<std::pair<std::string, SourceLocation>> out;
    for (auto &t : tmp) out.push_back(std::move(t.second));
    return out;
}

std::vector<std::string> Properties::property_names() const {
    std::vector<std::pair<size_t, std::string>> tmp;
    for (auto &[name, e] : m_entries) tmp.push_back({e.order, name});
    std::sort(tmp.begin(), tmp.end());
    std::vector<std::string> out;
    for (auto &t : tmp) out.push_back(t.second);
    return out;
}

} // namespace speculum
