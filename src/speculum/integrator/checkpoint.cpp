#include "speculum/integrator/checkpoint.h"
#include "speculum/core/error.h"
#include "speculum/core/file_io.h"

#include <fmt/format.h>

#include <cstdio>
#include <cstring>
#include <unistd.h>

namespace fs = std::filesystem;

namespace speculum {

namespace {

// Layout (host byte order, little-endian on every supported machine): magic, version, then the
// fields in declaration order, the fingerprint as u64 length + bytes, the film as u64 count +
// doubles, (version 2) the splats as u64 count + doubles, and an FNV-1a 64 checksum of all
// preceding bytes. Version 1 files (no splats) are still read.
constexpr char k_magic[8] = {'S', 'P', 'E', 'C', 'K', 'P', 'T', '\n'};
constexpr uint32_t k_version = 2;
constexpr uint32_t k_oldest_version = 1;

uint64_t fnv1a(const std::string &bytes, size_t n) {
    uint64_t h = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < n; ++i) h = (h ^ uint8_t(bytes[i])) * 0x100000001b3ull;
    return h;
}

template <typename T> void put(std::string &out, const T &v) {
    out.append(reinterpret_cast<const char *>(&v), sizeof(T));
}

/// Sequential reader over the file's bytes; running past the end is a truncated file.
struct Reader {
    const std::string &bytes;
    const fs::path &path;
    size_t pos = 0;

    void take(void *dst, size_t n) {
        if (n == 0) return; // dst may be the null data() of an empty buffer (no splats)
        if (n > bytes.size() - pos)
            throw_scene_error({}, "{}: truncated checkpoint file", path.string());
        std::memcpy(dst, bytes.data() + pos, n);
        pos += n;
    }
    template <typename T> T get() {
        T v;
        take(&v, sizeof(T));
        return v;
    }
};

} // namespace

void write_checkpoint(const RenderCheckpoint &s, const fs::path &path) {
    // --- Serialise ------------------------------------------------------------------------
    std::string out(k_magic, sizeof(k_magic));
    put(out, k_version);
    put(out, s.seed);
    put(out, s.samples_per_pass);
    put(out, s.passes_done);
    put(out, s.samples);
    put(out, s.invalid_samples);
    put(out, s.seconds);
    put(out, int32_t(s.crop_offset.x));
    put(out, int32_t(s.crop_offset.y));
    put(out, int32_t(s.crop_size.x));
    put(out, int32_t(s.crop_size.y));
    put(out, uint64_t(s.fingerprint.size()));
    out += s.fingerprint;
    put(out, uint64_t(s.film.size()));
    out.append(reinterpret_cast<const char *>(s.film.data()), s.film.size() * sizeof(double));
    put(out, uint64_t(s.splats.size()));
    out.append(reinterpret_cast<const char *>(s.splats.data()), s.splats.size() * sizeof(double));
    put(out, fnv1a(out, out.size()));

    // --- Write a temporary, flush it to disk, rename over the old state ---------------------
    if (path.has_parent_path()) {
        std::error_code ec;
        fs::create_directories(path.parent_path(), ec);
    }
    const fs::path tmp = path.string() + ".tmp-" + std::to_string(getpid());
    FILE *f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw_scene_error({}, "{}: cannot write checkpoint: {}", tmp.string(), std::strerror(errno));
    const bool ok = std::fwrite(out.data(), 1, out.size(), f) == out.size() &&
                    std::fflush(f) == 0 && fsync(fileno(f)) == 0;
    const int err = errno;
    std::fclose(f);
    if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
        const int e = ok ? errno : err;
        std::remove(tmp.c_str());
        throw_scene_error({}, "{}: cannot write checkpoint: {}", path.string(), std::strerror(e));
    }
}

RenderCheckpoint read_checkpoint(const fs::path &path) {
    const std::string bytes = read_whole_file(path, "checkpoint file");
    Reader r{bytes, path};
    char magic[sizeof(k_magic)];
    r.take(magic, sizeof(magic));
    if (std::memcmp(magic, k_magic, sizeof(k_magic)) != 0)
        throw_scene_error({}, "{}: not a Speculum checkpoint file", path.string());
    const auto version = r.get<uint32_t>();
    if (version < k_oldest_version || version > k_version)
        throw_scene_error({}, "{}: checkpoint format version {} is not supported (this build "
                              "reads versions {} to {})",
                          path.string(), version, k_oldest_version, k_version);
    if (bytes.size() < sizeof(uint64_t) ||
        fnv1a(bytes, bytes.size() - sizeof(uint64_t)) !=
            [&] {
                uint64_t h;
                std::memcpy(&h, bytes.data() + bytes.size() - sizeof(h), sizeof(h));
                return h;
            }())
        throw_scene_error({}, "{}: corrupt checkpoint file (checksum mismatch)", path.string());

    RenderCheckpoint s;
    s.seed = r.get<uint64_t>();
    s.samples_per_pass = r.get<uint64_t>();
    s.passes_done = r.get<uint64_t>();
    s.samples = r.get<uint64_t>();
    s.invalid_samples = r.get<uint64_t>();
    s.seconds = r.get<double>();
    s.crop_offset.x = r.get<int32_t>();
    s.crop_offset.y = r.get<int32_t>();
    s.crop_size.x = r.get<int32_t>();
    s.crop_size.y = r.get<int32_t>();
    const auto fp_len = r.get<uint64_t>();
    if (fp_len > bytes.size()) throw_scene_error({}, "{}: truncated checkpoint file", path.string());
    s.fingerprint.resize(fp_len);
    r.take(s.fingerprint.data(), fp_len);
    const auto n = r.get<uint64_t>();
    if (s.crop_size.x <= 0 || s.crop_size.y <= 0 || s.crop_size.x > (1 << 15) ||
        s.crop_size.y > (1 << 15) || n != 4 * uint64_t(s.crop_size.x) * uint64_t(s.crop_size.y))
        throw_scene_error({}, "{}: corrupt checkpoint file ({} film values for a {}x{} window)",
                          path.string(), n, s.crop_size.x, s.crop_size.y);
    s.film.resize(n);
    r.take(s.film.data(), n * sizeof(double));
    if (version >= 2) {
        const auto m = r.get<uint64_t>();
        if (m != 0 && m != 3 * uint64_t(s.crop_size.x) * uint64_t(s.crop_size.y))
            throw_scene_error({}, "{}: corrupt checkpoint file ({} splat values for a {}x{} window)",
                              path.string(), m, s.crop_size.x, s.crop_size.y);
        s.splats.resize(m);
        r.take(s.splats.data(), m * sizeof(double));
    }
    return s;
}

} // namespace speculum
