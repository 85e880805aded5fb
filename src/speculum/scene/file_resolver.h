#pragma once
// Search path for the files a scene refers to (included XML files, meshes, textures, spectra).
// A relative name is looked up next to the file that mentions it first, then in each search
// folder in the order they were appended (the `-a DIR` options and the scene file's folder),
// then relative to the working directory.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace speculum {

class FileResolver {
public:
    /// Adds a search folder at the end of the list (made absolute; duplicates are ignored).
    void append(const std::filesystem::path &dir);
    /// Adds a search folder at the front of the list (made absolute; an existing entry moves).
    void prepend(const std::filesystem::path &dir);

    /// The existing file `name` (absolute and normalised), trying `relative_to` first, then the
    /// search folders, then the working directory; nullopt if there is none. An absolute `name`
    /// is only checked for existence.
    std::optional<std::filesystem::path> find(const std::string &name,
                                              const std::filesystem::path &relative_to = {}) const;
    /// As `find`, but returns `name` unchanged when the file is not found (so that the error
    /// that follows names the file as the user wrote it).
    std::filesystem::path resolve(const std::string &name,
                                  const std::filesystem::path &relative_to = {}) const;

    /// The search folders, in lookup order.
    const std::vector<std::filesystem::path> &paths() const { return m_paths; }

private:
    std::vector<std::filesystem::path> m_paths;
};

} // namespace speculum
