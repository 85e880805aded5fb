// Writes the .vdb seeds of the fuzz corpus (fuzz/corpus/vdb/) with OpenVDB's own writer:
//   g++ -std=c++17 fuzz/seeds/make_vdb_seeds.cpp -o /tmp/make_vdb_seeds -lopenvdb -ltbb -lImath-3_1
//   \
//       && /tmp/make_vdb_seeds fuzz/corpus/vdb
// tiny.vdb: a 2x2x2 float density grid and an active 8^3 tile; color.vdb: a Vec3s and a double
// grid; half.vdb: a float grid saved as half.
#include <openvdb/openvdb.h>

#include <string>

int main(int argc, char **argv) {
    if (argc != 2) return 2;
    const std::string dir = argv[1];
    openvdb::initialize();
    auto density = openvdb::FloatGrid::create(0.0f);
    density->setName("density");
    density->setGridClass(openvdb::GRID_FOG_VOLUME);
    for (int i = 0; i < 8; ++i)
        density->tree().setValueOn(openvdb::Coord(i & 1, (i >> 1) & 1, i >> 2), 0.25f + 0.1f * i);
    density->fill(openvdb::CoordBBox(openvdb::Coord(8, 0, 0), openvdb::Coord(15, 7, 7)), 0.5f);
    density->setTransform(openvdb::math::Transform::createLinearTransform(0.1));
    openvdb::io::File(dir + "/tiny.vdb").write({density});

    auto color = openvdb::Vec3SGrid::create();
    color->setName("albedo");
    color->tree().setValueOn(openvdb::Coord(0, 0, 0), openvdb::Vec3s(0.9f, 0.5f, 0.1f));
    color->tree().setValueOn(openvdb::Coord(1, 0, 0), openvdb::Vec3s(0.2f, 0.4f, 0.8f));
    auto dbl = openvdb::DoubleGrid::create(0.0);
    dbl->setName("density");
    dbl->tree().setValueOn(openvdb::Coord(0, 0, 0), 1.0);
    dbl->tree().setValueOn(openvdb::Coord(0, 1, 0), 2.0);
    openvdb::io::File(dir + "/color.vdb").write({color, dbl});

    auto half = openvdb::FloatGrid::create(0.0f);
    half->setName("smoke");
    for (int i = 0; i < 8; ++i)
        half->tree().setValueOn(openvdb::Coord(i & 1, (i >> 1) & 1, i >> 2), 0.125f * i);
    half->setSaveFloatAsHalf(true);
    openvdb::io::File file(dir + "/half.vdb");
    file.write({half});
    return 0;
}
