// libFuzzer target: the Mitsuba .vol grid reader (medium/volume.h), then a few trilinear
// lookups and the maximum on whatever grid it accepted.
#include "fuzz_common.h"
#include "speculum/medium/volume.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    const auto p = speculum::fuzz::input_file(data, size, ".vol");
    speculum::fuzz::expect_clean([&] {
        speculum::GridVolume vol(speculum::read_vol(p), speculum::Transform());
        const speculum::Bounds3 b = vol.bounds();
        for (int i = 0; i <= 4; ++i) {
            const double t = i / 4.0;
            const speculum::Vec3 q = b.min + (b.max - b.min) * t;
            (void)vol.lookup_float(q);
            (void)vol.lookup_spectrum(q);
        }
        (void)vol.max_float();
    });
    return 0;
}
