#!/usr/bin/env python3
"""Writes the valid .serialized seeds of fuzz/corpus/serialized/ (run from the repo root).

Layout (Mitsuba 0.6 serialized format, little-endian): per shape a 2-byte format id 0x041C and
a 2-byte version, then a zlib stream holding the flags word, (version 4) a NUL-terminated name,
the vertex and triangle counts (uint64) and the vertex and index arrays; the file ends with the
shape offsets (uint64 in version 4, uint32 in version 3) and the shape count (uint32).
"""
import struct
import zlib

HAS_NORMALS, HAS_TEXCOORDS, SINGLE, DOUBLE = 0x1, 0x2, 0x1000, 0x2000


def shape(version, flags, name=b"tri"):
    real = "d" if flags & DOUBLE else "f"
    body = struct.pack("<I", flags)
    if version == 4:
        body += name + b"\0"
    body += struct.pack("<QQ", 3, 1)
    body += struct.pack("<9" + real, 0, 0, 0, 1, 0, 0, 0, 1, 0)
    if flags & HAS_NORMALS:
        body += struct.pack("<9" + real, 0, 0, 1, 0, 0, 1, 0, 0, 1)
    if flags & HAS_TEXCOORDS:
        body += struct.pack("<6" + real, 0, 0, 1, 0, 0, 1)
    body += struct.pack("<3I", 0, 1, 2)
    return struct.pack("<HH", 0x041C, version) + zlib.compress(body, 9)


def write(path, version, shapes):
    data, offsets = b"", []
    for s in shapes:
        offsets.append(len(data))
        data += s
    fmt = "<Q" if version == 4 else "<I"
    data += b"".join(struct.pack(fmt, o) for o in offsets) + struct.pack("<I", len(shapes))
    with open(path, "wb") as f:
        f.write(data)


if __name__ == "__main__":
    d = "fuzz/corpus/serialized/"
    write(d + "valid_v4.serialized", 4,
          [shape(4, SINGLE | HAS_NORMALS | HAS_TEXCOORDS), shape(4, SINGLE, b"second")])
    write(d + "valid_v3_double.serialized", 3, [shape(3, DOUBLE | HAS_NORMALS)])
