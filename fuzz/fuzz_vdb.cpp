// libFuzzer target: the OpenVDB grid reader (medium/volume_vdb.cpp, a build with
// SPECULUM_OPENVDB), then a few trilinear lookups and the maximum on whatever grid it accepted.
// The parsing itself is OpenVDB's; what is tested is that every malformed file ends as a
// SceneError naming it.
#include "fuzz_common.h"
#include "speculum/medium/volume.h"

#include <cstdlib>
#include <new>

// OpenVDB 10.0.1 allocates a compressed block's size as read from the file before it reads the
// block (io::bloscFromStream), so a mutated size field asks for up to 2^63 bytes. A release
// build gets std::bad_alloc, which the reader turns into a SceneError; AddressSanitizer would
// abort instead. So this target replaces the allocation functions: requests over 1 GiB throw
// std::bad_alloc as the real allocator does for impossible sizes, everything else goes to
// malloc/free, which ASan still checks.
namespace {
constexpr size_t MaxAllocation = size_t(1) << 30;
void *allocate(size_t n) {
    if (n > MaxAllocation) throw std::bad_alloc();
    if (void *p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void *allocate_aligned(size_t n, std::align_val_t a) {
    if (n > MaxAllocation) throw std::bad_alloc();
    const size_t al = static_cast<size_t>(a);
    if (void *p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
    throw std::bad_alloc();
}
} // namespace
void *operator new(size_t n) {
    return allocate(n);
}
void *operator new[](size_t n) {
    return allocate(n);
}
void *operator new(size_t n, const std::nothrow_t &) noexcept {
    return n > MaxAllocation ? nullptr : std::malloc(n ? n : 1);
}
void *operator new[](size_t n, const std::nothrow_t &) noexcept {
    return n > MaxAllocation ? nullptr : std::malloc(n ? n : 1);
}
void *operator new(size_t n, std::align_val_t a) {
    return allocate_aligned(n, a);
}
void *operator new[](size_t n, std::align_val_t a) {
    return allocate_aligned(n, a);
}
void operator delete(void *p) noexcept {
    std::free(p);
}
void operator delete[](void *p) noexcept {
    std::free(p);
}
void operator delete(void *p, size_t) noexcept {
    std::free(p);
}
void operator delete[](void *p, size_t) noexcept {
    std::free(p);
}
void operator delete(void *p, std::align_val_t) noexcept {
    std::free(p);
}
void operator delete[](void *p, std::align_val_t) noexcept {
    std::free(p);
}
void operator delete(void *p, size_t, std::align_val_t) noexcept {
    std::free(p);
}
void operator delete[](void *p, size_t, std::align_val_t) noexcept {
    std::free(p);
}
void operator delete(void *p, const std::nothrow_t &) noexcept {
    std::free(p);
}
void operator delete[](void *p, const std::nothrow_t &) noexcept {
    std::free(p);
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    const auto p = speculum::fuzz::input_file(data, size, ".vdb");
    speculum::fuzz::expect_clean([&] {
        speculum::VdbGrid vdb;
        try {
            vdb = speculum::read_vdb(p, "");
        } catch (const std::bad_alloc &) {
            return; // the dense copy of a huge grid over this harness's allocation limit
        }
        speculum::GridVolume vol(std::move(vdb.grid), vdb.index_to_world);
        const speculum::Bounds3 b = vol.bounds();
        for (int i = 0; i <= 4; ++i) {
            const double t = i / 4.0;
            const speculum::Vec3 q = b.min + (b.max - b.min) * t;
            if (vol.supports_float()) (void)vol.lookup_float(q);
            (void)vol.lookup_spectrum(q);
        }
        if (vol.supports_float()) (void)vol.max_float();
    });
    return 0;
}
