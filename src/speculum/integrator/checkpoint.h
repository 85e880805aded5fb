#pragma once
// Render checkpoints: the state a block-parallel render needs to continue where it stopped (the
// seed, the number of complete passes, the film's accumulated sums and, for the splatting
// integrators, the light image's sums), and its binary file,
// written atomically (temporary file, then rename) so that a crash never leaves half a state.

#include "speculum/core/vector.h"
#include "speculum/image/image.h"

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace speculum {

struct RenderCheckpoint {
    /// Identifies the render the state belongs to (scene, integrator and film descriptions, set
    /// by the caller); a resume with a different fingerprint is refused.
    std::string fingerprint;
    uint64_t seed = 0;
    /// Samples per pixel of each pass, and the passes whose samples are all in `film`.
    uint64_t samples_per_pass = 0;
    uint64_t passes_done = 0;
    /// Totals over the passes done.
    uint64_t samples = 0;
    uint64_t invalid_samples = 0;
    /// Render time spent up to the checkpoint (seconds, summed over resumed sessions).
    double seconds = 0;
    /// The crop window the sums cover.
    Vec2i crop_offset, crop_size;
    /// Per crop pixel, row-major: sum of w L (r, g, b) and sum of w, as the film holds them.
    std::vector<double> film;
    /// Splatting integrators (ptracer, bdpt): per crop pixel, row-major, the filtered sums of
    /// the light-image splats (r, g, b), before the final 1 / (samples per pixel) scale; empty
    /// for the other integrators.
    std::vector<double> splats;
    /// The image developed from `film` (for writing beside the state; not stored in the file).
    Image image;
};

/// Writes the state (everything but `image`) to `path` through "<path>.tmp-<pid>" and a rename,
/// flushed to disk first. Throws SceneError naming the file.
void write_checkpoint(const RenderCheckpoint &state, const std::filesystem::path &path);

/// Reads a state written by write_checkpoint. Throws SceneError naming the file if it is
/// missing, truncated, corrupt (checksum) or from another format version.
RenderCheckpoint read_checkpoint(const std::filesystem::path &path);

} // namespace speculum
