// The OpenVDB reader of a build without OpenVDB (SPECULUM_OPENVDB off): every .vdb grid is an
// error saying so; with OpenVDB, medium/volume_vdb.cpp replaces this file.

#include "speculum/core/error.h"
#include "speculum/medium/volume.h"

namespace speculum {

bool openvdb_available() {
    return false;
}

VdbGrid read_vdb(const std::filesystem::path &path, const std::string &) {
    throw_scene_error(SourceLocation{path.string()},
                      "cannot read this OpenVDB file: this build lacks OpenVDB (install "
                      "libopenvdb-dev, libboost-dev and libboost-iostreams-dev, see "
                      "scripts/install-deps.sh, and configure with -DSPECULUM_OPENVDB=ON)");
}

} // namespace speculum
