#pragma once
// Reader for Mitsuba 0.5/0.6 XML scene files. It produces a resolved tree of scene nodes: every
// object tag becomes a `SceneNode` holding its plain properties (already parsed and typed) and
// its nested objects; `<ref>`s point to the very node they name, `<include>`d files are spliced
// in, `$parameters` are substituted. Plugins are not instantiated here (see the scene loader).
// Every problem is a `SceneError` carrying the file, line and column of the offending tag or
// attribute.

#include "speculum/core/error.h"
#include "speculum/core/object.h"
#include "speculum/core/properties.h"
#include "speculum/scene/file_resolver.h"

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace speculum {

struct SceneNode;

/// One nested object of a node: a child tag, or a `<ref>` to a node defined elsewhere.
struct SceneChild {
    /// The `name` attribute (e.g. "interior", "reflectance"), or empty.
    std::string name;
    /// The node; for a `<ref>` the same shared node as the referenced definition.
    std::shared_ptr<SceneNode> node;
    /// Where the child tag (or the `<ref>`) was written.
    SourceLocation location;
    /// True for `<ref>` children.
    bool is_ref = false;
};

/// One object of the scene file (or the `<scene>` root).
struct SceneNode {
    ObjectKind kind = ObjectKind::Scene;
    /// Plugin name, e.g. "diffuse"; empty for the `<scene>` root.
    std::string type;
    /// The `id` attribute, or empty.
    std::string id;
    /// Location of the opening tag.
    SourceLocation location;
    /// Folder of the file this node was written in (relative filenames are relative to it).
    std::filesystem::path directory;
    /// The plain properties (plugin_type, location and id are set).
    Properties props;
    /// Nested objects and `<ref>`s in document order.
    std::vector<SceneChild> children;

    /// The children of `kind` (nested or referenced), in document order.
    std::vector<const SceneChild *> children_of(ObjectKind kind) const;
    /// The child with the given `name` attribute, or null.
    const SceneChild *child(const std::string &name) const;
    /// "<bsdf type="diffuse" id="x">" style description for messages.
    std::string describe() const;
};

struct ParseOptions {
    /// `-D name=value` parameters; they override the scene's `<default>`s.
    std::map<std::string, std::string> defines;
    /// Search path for `<include>`d files and spectrum data files.
    FileResolver resolver;
};

/// Parses a scene file. Throws SceneError on any problem.
std::shared_ptr<SceneNode> parse_scene_file(const std::filesystem::path &file,
                                            const ParseOptions &opts = {});

/// Parses a scene given as a string; `virtual_filename` is used in locations, and its folder
/// (the working directory for a bare name) is where relative includes are looked up first.
std::shared_ptr<SceneNode> parse_scene_string(const std::string &xml,
                                              const std::string &virtual_filename,
                                              const ParseOptions &opts = {});

/// The object kind of an XML object tag ("shape", "bsdf", ...; not "scene"), if it is one.
std::optional<ObjectKind> object_kind_from_tag(std::string_view tag);

/// Linear sRGB of a black body at `temperature_kelvin` (spectral radiance in W/(m^2 sr nm)
/// integrated against an analytic CIE 1931 fit, normalised by the integral of y-bar).
Spectrum blackbody_to_rgb(double temperature_kelvin);

} // namespace speculum
