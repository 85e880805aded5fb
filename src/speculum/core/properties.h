#pragma once
// A typed property bag: the parameters of one scene-file plugin. Every value remembers where it
// came from, and every lookup marks it used, so the loader can report parameters that no plugin
// read (pbrt-v4's ParameterDictionary::ReportUnused) and mistyped ones, with file and line.

#include "speculum/core/error.h"
#include "speculum/core/object.h"
#include "speculum/core/spectrum.h"
#include "speculum/core/transform.h"
#include "speculum/core/vector.h"

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace speculum {

class Properties {
public:
    enum class Type { Bool, Integer, Float, String, Vector, Spectrum, Transform };

    /// `plugin_type` is the plugin's name (e.g. "diffuse"); `location` is where its tag started.
    explicit Properties(std::string plugin_type = {}, SourceLocation location = {});

    const std::string &plugin_type() const { return m_plugin_type; }
    const SourceLocation &location() const { return m_location; }
    /// The object's `id` attribute, or empty.
    const std::string &id() const { return m_id; }
    void set_id(std::string id) { m_id = std::move(id); }

    // --- Setting (the loader) -------------------------------------------------------------
    // Setting a name twice is an error naming both locations.
    void set_bool(const std::string &name, bool v, const SourceLocation &loc = {});
    void set_int(const std::string &name, int64_t v, const SourceLocation &loc = {});
    void set_float(const std::string &name, Float v, const SourceLocation &loc = {});
    void set_string(const std::string &name, std::string v, const SourceLocation &loc = {});
    void set_vector(const std::string &name, const Vec3 &v, const SourceLocation &loc = {});
    void set_spectrum(const std::string &name, const Spectrum &v, const SourceLocation &loc = {});
    void set_transform(const std::string &name, const Transform &v, const SourceLocation &loc = {});
    /// Removes a property (used by command-line overrides); no effect if absent.
    void erase(const std::string &name) { m_entries.erase(name); }
    /// Adds a nested object. `name` is its `name` attribute or empty for unnamed children.
    void add_object(const std::string &name, ObjectPtr obj, const SourceLocation &loc = {});

    // --- Querying (the plugins) -----------------------------------------------------------
    // A getter without default throws if the property is missing. A value of the wrong type
    // throws a SceneError naming the value's location. Integers convert to floats, floats and
    // integers to spectra (grey).
    bool has(const std::string &name) const;
    bool get_bool(const std::string &name) const;
    bool get_bool(const std::string &name, bool def) const;
    int64_t get_int(const std::string &name) const;
    int64_t get_int(const std::string &name, int64_t def) const;
    Float get_float(const std::string &name) const;
    Float get_float(const std::string &name, Float def) const;
    std::string get_string(const std::string &name) const;
    std::string get_string(const std::string &name, const std::string &def) const;
    Vec3 get_vector(const std::string &name) const;
    Vec3 get_vector(const std::string &name, const Vec3 &def) const;
    Spectrum get_spectrum(const std::string &name) const;
    Spectrum get_spectrum(const std::string &name, const Spectrum &def) const;
    Transform get_transform(const std::string &name) const;
    Transform get_transform(const std::string &name, const Transform &def) const;
    /// Type of a property, if present (does not mark it used).
    std::optional<Type> type_of(const std::string &name) const;
    /// Location of a property's value (or of the plugin itself if absent).
    SourceLocation location_of(const std::string &name) const;

    struct NamedObject {
        std::string name;
        ObjectPtr object;
        SourceLocation location;
        mutable bool used = false;
    };
    /// The named nested object, marked used; null if there is none.
    ObjectPtr get_object(const std::string &name) const;
    /// All nested objects in document order (named and unnamed). Does not mark them used.
    const std::vector<NamedObject> &objects() const { return m_objects; }
    /// Unnamed nested objects of `kind`, marked used.
    std::vector<ObjectPtr> take_objects(ObjectKind kind) const;
    /// Marks every nested object of `kind` used.
    void mark_objects_used(ObjectKind kind) const;
    void mark_used(const std::string &name) const;

    /// Names of properties and nested objects never queried, with their locations.
    std::vector<std::pair<std::string, SourceLocation>> unqueried() const;
    /// All property names in insertion order.
    std::vector<std::string> property_names() const;

    /// Throws a SceneError at the property's location: "<plugin>: parameter '<name>' <what>".
    [[noreturn]] void raise(const std::string &name, const std::string &what) const;

    static const char *type_name(Type t);

private:
    using Value = std::variant<bool, int64_t, Float, std::string, Vec3, Spectrum, Transform>;
    struct Entry {
        Value value;
        SourceLocation location;
        size_t order = 0;
        mutable bool used = false;
    };
    const Entry *find(const std::string &name) const;
    const Entry &require(const std::string &name) const;
    [[noreturn]] void type_error(const std::string &name, const Entry &e, Type expected) const;
    void set(const std::string &name, Value v, const SourceLocation &loc);

    std::string m_plugin_type;
    std::string m_id;
    SourceLocation m_location;
    std::map<std::string, Entry> m_entries;
    std::vector<NamedObject> m_objects;
};

} // namespace speculum
