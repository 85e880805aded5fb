#include "speculum/core/file_io.h"
#include "speculum/core/error.h"

#include <fstream>

namespace speculum {

std::string read_whole_file(const std::filesystem::path &path, const char *what) {
    const SourceLocation loc{path.string()};
    std::error_code ec;
    if (!std::filesystem::exists(path, ec))
        throw_scene_error(loc, "cannot read {}: file not found", what);
    if (!std::filesystem::is_regular_file(path, ec))
        throw_scene_error(loc, "cannot read {}: not a regular file", what);
    std::ifstream in(path, std::ios::binary);
    if (!in) throw_scene_error(loc, "cannot open {} for reading", what);
    in.seekg(0, std::ios::end);
    const std::streamoff size = in.tellg();
    in.seekg(0, std::ios::beg);
    if (size < 0) throw_scene_error(loc, "cannot determine the size of the {}", what);
    std::string data(static_cast<size_t>(size), '\0');
    if (size > 0 && !in.read(data.data(), size))
        throw_scene_error(loc, "read error after {} of {} bytes", in.gcount(), size);
    return data;
}

} // namespace speculum
