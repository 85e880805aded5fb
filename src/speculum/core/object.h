#pragma once
// Base class of every scene-file plugin instance (shapes, BSDFs, textures, emitters, ...), so the
// loader can hand nested objects to their parents through `Properties`.

#include <memory>
#include <string>

namespace speculum {

/// The plugin kinds of the Mitsuba scene format, named by their XML tag.
enum class ObjectKind {
    Scene, Shape, BSDF, Texture, Emitter, Sensor, Film, RFilter, Sampler, Integrator, Medium,
    Phase, Subsurface, Volume
};

const char *object_kind_name(ObjectKind kind);

class Object {
public:
    virtual ~Object() = default;
    virtual ObjectKind kind() const = 0;
    /// Short human-readable description, for `speculum info` and error messages.
    virtual std::string to_string() const { return object_kind_name(kind()); }
};

using ObjectPtr = std::shared_ptr<Object>;

} // namespace speculum
