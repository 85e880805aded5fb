// libFuzzer target: the Mitsuba XML scene loader (parser, $substitution, includes of the input
// file itself, plugin instantiation).
#include "fuzz_common.h"
#include "speculum/scene/loader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    const std::string xml(reinterpret_cast<const char *>(data), size);
    speculum::fuzz::expect_clean([&] {
        speculum::LoadOptions o;
        o.defines["spp"] = "1";
        o.film_size = speculum::Vec2i(4, 4);
        speculum::load_scene_string(xml, "fuzz.xml", o);
    });
    return 0;
}
