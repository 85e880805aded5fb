// OpenEXR reading and writing through OpenEXR's generic FrameBuffer interface (full float32
// precision), with the RGBA interface only for luminance/chroma files.

#include "speculum/image/image.h"

#include "speculum/core/error.h"
#include "speculum/core/log.h"

#include <Imath/ImathBox.h>
#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfCompression.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfRgbaFile.h>

#include <exception>
#include <string>
#include <vector>

namespace speculum {

namespace {

/// The names of all channels in the file, for error messages.
std::string channel_names(const Imf::ChannelList &channels) {
    std::string names;
    for (auto it = channels.begin(); it != channels.end(); ++it) {
        if (!names.empty()) names += ", ";
        names += it.name();
    }
    return names.empty() ? "none" : names;
}

/// Luminance/chroma files: OpenEXR's RGBA interface reconstructs RGB from Y, RY, BY.
Image read_exr_luminance_chroma(const std::string &path, const Imath::Box2i &dw, bool alpha) {
    Imf::RgbaInputFile file(path.c_str());
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    std::vector<Imf::Rgba> pixels(size_t(w) * size_t(h));
    file.setFrameBuffer(pixels.data() - dw.min.x - ptrdiff_t(dw.min.y) * w, 1, size_t(w));
    file.readPixels(dw.min.y, dw.max.y);

    Image image(w, h, alpha ? 4 : 3);
    float *out = image.data();
    for (const Imf::Rgba &p : pixels) {
        *out++ = float(p.r);
        *out++ = float(p.g);
        *out++ = float(p.b);
        if (alpha) *out++ = float(p.a);
    }
    return image;
}

} // namespace

Image read_exr(const std::string &path) {
    try {
        Imf::InputFile file(path.c_str());
        const Imf::Header &header = file.header();
        const Imath::Box2i dw = header.dataWindow();
        const long long w = (long long)dw.max.x - dw.min.x + 1;
        const long long h = (long long)dw.max.y - dw.min.y + 1;
        check_image_dimensions(path, w, h);
        if (!file.isComplete())
            throw_scene_error({}, "{}: OpenEXR file is truncated (not all pixels are present)",
                              path);
        if (header.displayWindow() != dw)
            log_debug("{}: data window differs from the display window; reading the data window",
                      path);

        // Choose the channel layout.
        const Imf::ChannelList &channels = header.channels();
        auto has = [&](const char *name) { return channels.findChannel(name) != nullptr; };
        const bool alpha = has("A");
        std::vector<std::pair<const char *, int>> slices; // (file channel, image channel)
        int nc = 0;
        if (has("R") && has("G") && has("B")) {
            nc = alpha ? 4 : 3;
            slices = {{"R", 0}, {"G", 1}, {"B", 2}};
            if (alpha) slices.push_back({"A", 3});
        } else if (has("Y") && (has("RY") || has("BY"))) {
            return read_exr_luminance_chroma(path, dw, alpha);
        } else if (has("Y")) {
            // Grey; with alpha, grey is replicated into RGB below.
            nc = alpha ? 4 : 1;
            slices = {{"Y", 0}};
            if (alpha) slices.push_back({"A", 3});
        } else {
            throw_scene_error({},
                              "{}: unsupported OpenEXR channel layout (channels: {}; need R,G,B "
                              "or Y, with optional A)",
                              path, channel_names(channels));
        }
        for (const auto &[name, _] : slices) {
            const Imf::Channel *c = channels.findChannel(name);
            if (c->xSampling != 1 || c->ySampling != 1)
                throw_scene_error({},
                                  "{}: unsupported OpenEXR channel layout (channel {} is "
                                  "subsampled {}x{})",
                                  path, name, c->xSampling, c->ySampling);
        }

        // Read every channel straight into the interleaved float image; OpenEXR converts half
        // and uint to float.
        Image image(int(w), int(h), nc);
        const size_t x_stride = sizeof(float) * size_t(nc), y_stride = x_stride * size_t(w);
        Imf::FrameBuffer fb;
        for (const auto &[name, channel] : slices)
            fb.insert(name,
                      Imf::Slice::Make(Imf::FLOAT, image.data() + channel, dw, x_stride, y_stride));
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);

        if (nc == 4 && slices[0].first == std::string("Y")) {
            for (size_t i = 0; i < size_t(w) * size_t(h); ++i)
                image.data()[4 * i + 1] = image.data()[4 * i + 2] = image.data()[4 * i];
        }
        return image;
    } catch (const SceneError &) {
        throw;
    } catch (const std::exception &e) {
        throw_scene_error({}, "{}: cannot read OpenEXR file: {}", path, e.what());
    }
}

void write_exr(const Image &image, const std::string &path) {
    write_exr(image, path, ExrWriteOptions{});
}

void write_exr(const Image &image, const std::string &path, const ExrWriteOptions &exr) {
    if (image.empty())
        throw_scene_error({}, "{}: cannot write an empty ({}x{}) image", path, image.width(),
                          image.height());
    const int nc = image.channels();
    std::vector<std::pair<const char *, int>> slices;
    if (nc == 1)
        slices = {{"Y", 0}};
    else
        slices = {{"R", 0}, {"G", 1}, {"B", 2}};
    if (nc == 4) slices.push_back({"A", 3});

    try {
        // Header: display window, data window (the image), compression, channels.
        const int display_w = exr.display_width > 0 ? exr.display_width : image.width();
        const int display_h = exr.display_height > 0 ? exr.display_height : image.height();
        const Imath::Box2i display(Imath::V2i(0, 0), Imath::V2i(display_w - 1, display_h - 1));
        const Imath::Box2i data(
            Imath::V2i(exr.data_x, exr.data_y),
            Imath::V2i(exr.data_x + image.width() - 1, exr.data_y + image.height() - 1));
        Imf::Header header(display, data);
        header.compression() = Imf::ZIP_COMPRESSION;
        const Imf::PixelType type = exr.half ? Imf::HALF : Imf::FLOAT;
        for (const auto &[name, _] : slices) header.channels().insert(name, Imf::Channel(type));

        // Frame buffer over the image's floats (or a half copy of them).
        std::vector<Imath::half> halves;
        const char *base = reinterpret_cast<const char *>(image.data());
        size_t value_size = sizeof(float);
        if (exr.half) {
            halves.assign(image.data(), image.data() + image.size());
            base = reinterpret_cast<const char *>(halves.data());
            value_size = sizeof(Imath::half);
        }
        const size_t x_stride = value_size * size_t(nc);
        const size_t y_stride = x_stride * size_t(image.width());
        Imf::FrameBuffer fb;
        for (const auto &[name, channel] : slices)
            fb.insert(name, Imf::Slice::Make(type, base + value_size * size_t(channel), data,
                                             x_stride, y_stride));

        Imf::OutputFile file(path.c_str(), header);
        file.setFrameBuffer(fb);
        file.writePixels(image.height());
    } catch (const std::exception &e) {
        throw_scene_error({}, "{}: cannot write OpenEXR file: {}", path, e.what());
    }
}

} // namespace speculum
