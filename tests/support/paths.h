#pragma once
// Locations of test inputs: the repository, the build tree, and ../shared (third-party scenes
// and reference images, which may be absent: tests that need them skip).

#include <filesystem>
#include <optional>
#include <string>

namespace speculum::test {

std::filesystem::path source_dir();
std::filesystem::path binary_dir();
/// A fresh empty temporary directory for one test (removed at process exit).
std::filesystem::path temp_dir(const std::string &name);
/// ../shared/scenes next to the repository (or $SPECULUM_SHARED/scenes), if it exists.
std::optional<std::filesystem::path> shared_scenes_dir();
/// ../shared/refs, if it exists.
std::optional<std::filesystem::path> shared_refs_dir();

} // namespace speculum::test
