#include "speculum/scene/file_resolver.h"

#include <algorithm>
#include <system_error>

namespace fs = std::filesystem;

namespace speculum {

namespace {

fs::path normalised_absolute(const fs::path &p) {
    std::error_code ec;
    fs::path abs = fs::absolute(p, ec);
    if (ec) abs = p;
    return abs.lexically_normal();
}

bool is_regular(const fs::path &p) {
    std::error_code ec;
    return fs::is_regular_file(p, ec);
}

} // namespace

void FileResolver::append(const fs::path &dir) {
    if (dir.empty()) return;
    const fs::path p = normalised_absolute(dir);
    if (std::find(m_paths.begin(), m_paths.end(), p) == m_paths.end()) m_paths.push_back(p);
}

void FileResolver::prepend(const fs::path &dir) {
    if (dir.empty()) return;
    const fs::path p = normalised_absolute(dir);
    m_paths.erase(std::remove(m_paths.begin(), m_paths.end(), p), m_paths.end());
    m_paths.insert(m_paths.begin(), p);
}

std::optional<fs::path> FileResolver::find(const std::string &name,
                                           const fs::path &relative_to) const {
    if (name.empty()) return std::nullopt;
    const fs::path p(name);
    if (p.is_absolute()) {
        if (is_regular(p)) return p.lexically_normal();
        return std::nullopt;
    }
    if (!relative_to.empty()) {
        const fs::path c = relative_to / p;
        if (is_regular(c)) return normalised_absolute(c);
    }
    for (const fs::path &dir : m_paths) {
        const fs::path c = dir / p;
        if (is_regular(c)) return normalised_absolute(c);
    }
    if (is_regular(p)) return normalised_absolute(p);
    return std::nullopt;
}

fs::path FileResolver::resolve(const std::string &name, const fs::path &relative_to) const {
    if (auto found = find(name, relative_to)) return *found;
    return fs::path(name);
}

} // namespace speculum
