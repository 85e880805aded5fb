#include "support/paths.h"

#include <cstdlib>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;

namespace speculum::test {

fs::path source_dir() { return SPECULUM_SOURCE_DIR; }
fs::path binary_dir() { return SPECULUM_BINARY_DIR; }

fs::path temp_dir(const std::string &name) {
    fs::path p = fs::temp_directory_path() /
                 ("speculum-test-" + std::to_string(getpid())) / name;
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

static std::optional<fs::path> shared_sub(const char *sub) {
    std::vector<fs::path> candidates;
    if (const char *env = std::getenv("SPECULUM_SHARED")) candidates.push_back(fs::path(env) / sub);
    candidates.push_back(source_dir().parent_path() / "shared" / sub);
    for (auto &c : candidates)
        if (fs::is_directory(c)) return c;
    return std::nullopt;
}

std::optional<fs::path> shared_scenes_dir() { return shared_sub("scenes"); }
std::optional<fs::path> shared_refs_dir() { return shared_sub("refs"); }

} // namespace speculum::test
