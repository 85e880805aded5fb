#pragma once
// Mesh file readers: Wavefront OBJ, Stanford PLY and Mitsuba's compressed `.serialized` format.
// Each produces a `MeshData` in object space with per-vertex arrays of equal length (normals and
// texture coordinates are empty when the file does not provide them for every vertex). Bad input
// raises a `SceneError` located at the file (and the line, for text formats) that names the
// offending value. Degenerate (zero-area) triangles are kept; the shape layer decides about them.

#include "speculum/geometry/mesh_data.h"

#include <filesystem>

namespace speculum {

struct ObjOptions {
    /// Replace each texture coordinate v by 1 - v (Mitsuba's default for OBJ files).
    bool flip_tex_coords = true;
};

/// Reads a Wavefront OBJ file. Polygons are triangulated as fans and all groups and objects are
/// merged into one mesh. Every distinct (position, texture coordinate, normal) combination used
/// by a face becomes one output vertex. If only some face corners carry a normal (or a texture
/// coordinate), that attribute is dropped for the whole mesh with one warning. Materials, lines
/// and points are ignored.
MeshData read_obj(const std::filesystem::path &path, const ObjOptions &opts = {});

/// Reads a PLY file (ascii, binary_little_endian or binary_big_endian). Uses the `vertex`
/// element's x, y, z, optional nx, ny, nz and optional u, v (or s, t, or texture_u, texture_v)
/// properties, and the `face` element's `vertex_indices` (or `vertex_index`) list, triangulating
/// polygons as fans. All other properties and elements are skipped.
MeshData read_ply(const std::filesystem::path &path);

/// Reads shape number `shape_index` (0-based) of a Mitsuba `.serialized` file (format versions 3
/// and 4), locating it through the dictionary at the end of the file. Vertex colours are
/// skipped. The mesh name is the shape name stored in the file (version 4), else the file stem.
MeshData read_serialized(const std::filesystem::path &path, int shape_index = 0);

/// Number of shapes in a Mitsuba `.serialized` file, as its end-of-file dictionary records it.
int serialized_shape_count(const std::filesystem::path &path);

} // namespace speculum
