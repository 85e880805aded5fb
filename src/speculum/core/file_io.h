#pragma once
// Reading whole files, with failures reported as SceneErrors naming the file.

#include <filesystem>
#include <string>

namespace speculum {

/// The whole file as bytes. `what` names the kind of file in messages ("mesh file").
/// Throws SceneError if it is missing, not a regular file, or cannot be read completely.
std::string read_whole_file(const std::filesystem::path &path, const char *what = "file");

} // namespace speculum
