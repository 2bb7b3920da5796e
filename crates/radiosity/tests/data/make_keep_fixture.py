#!/usr/bin/env python3
"""Writes keep.gltf, keep.bin and checker.png: the glTF fixture of tests/gltf_keep.rs, made with
Python's standard library only (json, struct, zlib), independently of the renderer's code.

A root node `Group` (translation (0, 0.1, 0)) with two children:
  - `Floor`: a unit quad in the xz plane facing +y (4 vertices, 2 triangles), scale (2, 1, 2),
    material `Painted` with a base-colour texture (checker.png, an external image) on TEXCOORD_0;
  - `Block`: a unit cube (24 vertices, 12 triangles, faces outward), translation (0.3, 0.35, -0.2),
    rotation 30 degrees about +y, scale 0.5, material `Red`; node extras {"tag": "keep-me"}.
One external buffer (keep.bin) holds positions (float VEC3) and indices (u16) of both meshes.
"""
import json
import math
import struct
import zlib


def png(width, height, rows):
    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    raw = b"".join(b"\x00" + bytes(row) for row in rows)
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


def main():
    # A 4x4 checker of two greys (sRGB 200 and 100).
    rows = [[c for x in range(4) for c in ([200] * 3 if (x + y) % 2 == 0 else [100] * 3)] for y in range(4)]
    open("checker.png", "wb").write(png(4, 4, rows))

    floor_pos = [(-0.5, 0.0, -0.5), (-0.5, 0.0, 0.5), (0.5, 0.0, 0.5), (0.5, 0.0, -0.5)]
    floor_idx = [0, 1, 2, 0, 2, 3]  # anticlockwise seen from +y
    cube_pos, cube_idx = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = [0.0, 0.0, 0.0]
            n[axis] = sign
            u = [0.0, 0.0, 0.0]
            u[(axis + 1) % 3] = 1.0
            v = [0.0, 0.0, 0.0]
            v[(axis + 2) % 3] = 1.0
            # u x v = +n for the cyclic axes: flip v for the negative face so the quad faces out.
            if sign < 0:
                v = [-c for c in v]
            base = len(cube_pos)
            for a, b in ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)):
                cube_pos.append(tuple(0.5 * n[k] + a * u[k] + b * v[k] for k in range(3)))
            cube_idx += [base, base + 1, base + 2, base, base + 2, base + 3]

    blob = bytearray()
    views, accessors = [], []

    def add(data, target):
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data), "target": target})
        blob.extend(data)
        return len(views) - 1

    def positions(points):
        view = add(b"".join(struct.pack("<3f", *p) for p in points), 34962)
        lo = [min(p[k] for p in points) for k in range(3)]
        hi = [max(p[k] for p in points) for k in range(3)]
        accessors.append({"bufferView": view, "componentType": 5126, "count": len(points), "type": "VEC3",
                          "min": lo, "max": hi})
        return len(accessors) - 1

    def indices(idx):
        view = add(struct.pack("<%dH" % len(idx), *idx), 34963)
        accessors.append({"bufferView": view, "componentType": 5123, "count": len(idx), "type": "SCALAR"})
        return len(accessors) - 1

    def texcoords(uvs):
        view = add(b"".join(struct.pack("<2f", *uv) for uv in uvs), 34962)
        accessors.append({"bufferView": view, "componentType": 5126, "count": len(uvs), "type": "VEC2"})
        return len(accessors) - 1

    floor = (positions(floor_pos), indices(floor_idx), texcoords([(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)]))
    cube = (positions(cube_pos), indices(cube_idx))
    while len(blob) % 4:
        blob.append(0)
    open("keep.bin", "wb").write(bytes(blob))

    half = math.radians(30.0) / 2
    doc = {
        "asset": {"version": "2.0", "generator": "make_keep_fixture.py (Python stdlib)", "extras": {"author": "fixture"}},
        "scene": 0,
        "scenes": [{"name": "Main", "nodes": [0]}],
        "nodes": [
            {"name": "Group", "translation": [0.0, 0.1, 0.0], "children": [1, 2]},
            {"name": "Floor", "mesh": 0, "scale": [2.0, 1.0, 2.0]},
            {"name": "Block", "mesh": 1, "translation": [0.3, 0.35, -0.2],
             "rotation": [0.0, math.sin(half), 0.0, math.cos(half)], "scale": [0.5, 0.5, 0.5],
             "extras": {"tag": "keep-me"}},
        ],
        "meshes": [
            {"name": "floor", "primitives": [{"attributes": {"POSITION": floor[0], "TEXCOORD_0": floor[2]}, "indices": floor[1], "material": 0}]},
            {"name": "block", "primitives": [{"attributes": {"POSITION": cube[0]}, "indices": cube[1], "material": 1}]},
        ],
        "materials": [
            {"name": "Painted", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0}},
            {"name": "Red", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.1, 0.1, 1.0], "metallicFactor": 0.0}},
        ],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9728, "minFilter": 9728}],
        "images": [{"name": "checker", "uri": "checker.png"}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"uri": "keep.bin", "byteLength": len(blob)}],
    }
    open("keep.gltf", "w").write(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
