// Renders of the shared third-party scenes against the Mitsuba 0.6 references in ../shared/refs
// (refs/README.md). The bar at 64 spp: mean luminance within 3 % and relative MSE at most twice
// Mitsuba's own 64-spp figure. The default run uses fewer samples with the threshold scaled by
// 64 / spp (variance-dominated error); the Long* tests run the full 64 spp. Scenes whose
// plugins are not all implemented yet are skipped, naming the missing plugins.

#include "support/reference_check.h"

#include <gtest/gtest.h>

using namespace speculum;
using test::ReferenceCase;

namespace {

// Mitsuba 0.6's own 64-spp path-tracer relMSE figures.
const ReferenceCase cornell{"cornell-box", 65, {256, 256}, 0.001322};
const ReferenceCase veach_mis{"veach-mis", 5, {320, 180}, 0.003375};
const ReferenceCase teapot{"teapot", 65, {320, 180}, 0.007167};
const ReferenceCase dining{"dining-room", 65, {320, 180}, 0.02522};

void check_reference(const ReferenceCase &ref, uint64_t spp) { test::check_reference("path", ref, spp); }

} // namespace

TEST(Reference, VeachMis16spp) { check_reference(veach_mis, 16); }
TEST(Reference, Teapot16spp) { check_reference(teapot, 16); }

TEST(LongReference, CornellBox64spp) { check_reference(cornell, 64); }
TEST(LongReference, VeachMis64spp) { check_reference(veach_mis, 64); }
TEST(LongReference, Teapot64spp) { check_reference(teapot, 64); }
TEST(LongReference, DiningRoom64spp) { check_reference(dining, 64); }
