// libFuzzer target: the serialized mesh reader.
#include "fuzz_common.h"
#include "speculum/geometry/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    const auto p = speculum::fuzz::input_file(data, size, ".serialized");
    speculum::fuzz::expect_clean([&] { speculum::read_serialized(p, 0); });
    return 0;
}
