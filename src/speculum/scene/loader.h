#pragma once
// Builds a Scene from a Mitsuba 0.5/0.6 XML file: parse (scene/xml_parser.h), apply command-line
// overrides, instantiate every plugin from one explicit table per kind (scene/plugins.cpp),
// and report properties that no plugin read as errors naming their file and line.

#include "speculum/scene/scene.h"

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace speculum {

struct LoadOptions {
    /// `-D name=value`.
    std::map<std::string, std::string> defines;
    /// `-a DIR`: extra folders searched for referenced files.
    std::vector<std::filesystem::path> search_dirs;
    /// Plugins this build does not implement yet are errors instead of fallbacks.
    bool strict = false;
    /// `--size WxH`: film resolution override (the field of view is kept).
    std::optional<Vec2i> film_size;
    /// `--integrator TYPE`: replaces the scene's integrator.
    std::optional<std::string> integrator_type;
    /// `--set name=value`: integrator parameters (Mitsuba names), applied after the above.
    std::vector<std::pair<std::string, std::string>> integrator_params;
};

/// Loads a scene file. Throws SceneError with file, line and value on bad input.
std::unique_ptr<Scene> load_scene(const std::filesystem::path &file, const LoadOptions &opts = {});
/// Loads a scene from XML text (tests); relative paths resolve against `directory`.
std::unique_ptr<Scene> load_scene_string(const std::string &xml, const std::string &virtual_name,
                                         const LoadOptions &opts = {});

/// Names of the implemented plugins of a kind (for messages and `speculum info`).
std::vector<std::string> plugin_names(ObjectKind kind);

} // namespace speculum
