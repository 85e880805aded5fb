// libFuzzer target: the image readers (EXR, PFM, PNG, JPEG, BMP, HDR chosen by magic bytes).
#include "fuzz_common.h"
#include "speculum/image/image.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    const auto p = speculum::fuzz::input_file(data, size, ".img");
    speculum::fuzz::expect_clean([&] { speculum::read_image(p.string()); });
    return 0;
}
