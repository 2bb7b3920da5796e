#!/usr/bin/env python3
"""Reads radiosity's .ply exports with independent readers (plyfile and trimesh) and checks them.

Usage: check_ply.py PLY[=GLB] ...

For each PLY: both readers must read it; they must agree on the vertex count (trimesh loaded
with process=False, so no vertex is merged) and on the colours; the 8-bit `red green blue` must
be the sRGB encoding of the float `radiosity_r/g/b` after the exposure in the header's
`comment exposure_scale K` (colour = clamp(K * B / pi, 0, 1)); and, where a GLB of the same bake is
given, the GLB (read here from its bytes) must have the same vertex count and positions, its
`_RADIOSITY` must equal the PLY's radiosity, and its COLOR_0 must encode to the PLY's colours.
Colours are compared within 1/255: both sides round a float to 8 bits, so one step either way
is rounding, anything more is a wrong value.
"""
import json
import math
import struct
import sys

import numpy as np
import plyfile
import trimesh


def srgb8(linear):
    """Linear [0, 1] to 8-bit sRGB (IEC 61966-2-1), clamped, rounded to nearest."""
    c = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    v = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    return np.floor(v * 255.0 + 0.5).astype(np.int64)


def read_glb(path):
    """The JSON and the BIN chunk of a GLB, and a function reading an accessor as float64."""
    data = open(path, "rb").read()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data), f"{path}: not a GLB 2.0"
    jlen, jtype = struct.unpack_from("<I4s", data, 12)
    assert jtype == b"JSON"
    doc = json.loads(data[20 : 20 + jlen])
    blen, btype = struct.unpack_from("<I4s", data, 20 + jlen)
    assert btype == b"BIN\0"
    blob = data[28 + jlen : 28 + jlen + blen]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}

    def accessor(index):
        acc = doc["accessors"][index]
        view = doc["bufferViews"][acc["bufferView"]]
        assert acc["componentType"] == 5126, "float accessor expected"
        assert "byteStride" not in view
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        k = width[acc["type"]]
        arr = np.frombuffer(blob, dtype="<f4", count=acc["count"] * k, offset=start)
        return arr.reshape(acc["count"], k).astype(np.float64)

    return doc, accessor


def check(ply_path, glb_path):
    ply = plyfile.PlyData.read(ply_path)
    for c in ply.comments:
        assert c.isascii() and "\n" not in c, f"comment not one ASCII line: {c!r}"
    vertex = ply["vertex"]
    types = {p.name: p.val_dtype for p in vertex.properties}
    for name in ("red", "green", "blue"):
        assert np.dtype(types[name]) == np.uint8, f"{name} is {types[name]}, not uchar"
    for name in ("radiosity_r", "radiosity_g", "radiosity_b"):
        assert np.dtype(types[name]) == np.float32, f"{name} is {types[name]}, not float"
    n = vertex.count
    rgb = np.stack([vertex[c].astype(np.int64) for c in ("red", "green", "blue")], axis=1)
    radiosity = np.stack([vertex[c].astype(np.float64) for c in ("radiosity_r", "radiosity_g", "radiosity_b")], axis=1)
    xyz = np.stack([vertex[c] for c in ("x", "y", "z")], axis=1)
    scale = [float(c.split()[1]) for c in ply.comments if c.startswith("exposure_scale ")]
    assert len(scale) == 1, "one `comment exposure_scale K` expected"
    scale = scale[0]

    mesh = trimesh.load(ply_path, process=False, force="mesh")
    assert len(mesh.vertices) == n, f"trimesh reads {len(mesh.vertices)} vertices, plyfile {n}"
    assert np.array_equal(np.asarray(mesh.vertices, dtype=np.float32), xyz), "trimesh positions differ"
    tri_colours = np.asarray(mesh.visual.vertex_colors)[:, :3].astype(np.int64)
    assert np.array_equal(tri_colours, rgb), "trimesh and plyfile read different colours"
    corners = [len(f) for f in ply["face"]["vertex_indices"]]
    assert len(mesh.faces) == sum(c - 2 for c in corners), "trimesh triangles != fanned polygons"

    from_radiosity = srgb8(radiosity / math.pi * scale)
    worst = int(np.abs(from_radiosity - rgb).max()) if n else 0
    assert worst <= 1, f"colours differ from the exposed radiosity by {worst}/255"
    line = f"{ply_path}: plyfile and trimesh read {n} vertices, {len(corners)} faces; colours = exposed radiosity within {worst}/255"

    if glb_path:
        doc, accessor = read_glb(glb_path)
        attrs = doc["meshes"][0]["primitives"][0]["attributes"]
        colour0 = accessor(attrs["COLOR_0"])
        assert colour0.shape[0] == n, f"{glb_path} has {colour0.shape[0]} vertices, the PLY {n}"
        assert colour0.min() >= 0.0 and colour0.max() <= 1.0, "COLOR_0 outside [0, 1]"
        assert np.array_equal(accessor(attrs["POSITION"]).astype(np.float32), xyz), "positions differ from the GLB's"
        assert np.array_equal(accessor(attrs["_RADIOSITY"]), radiosity), "_RADIOSITY differs from the PLY's radiosity"
        glb_worst = int(np.abs(srgb8(colour0) - rgb).max()) if n else 0
        assert glb_worst <= 1, f"colours differ from {glb_path}'s COLOR_0 by {glb_worst}/255"
        line += f"; = {glb_path}'s COLOR_0 within {glb_worst}/255"
    print(line)


def main():
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    failed = 0
    for arg in sys.argv[1:]:
        ply_path, _, glb_path = arg.partition("=")
        try:
            check(ply_path, glb_path or None)
        except Exception as e:  # report every file, then fail
            print(f"{ply_path}: FAILED: {type(e).__name__}: {e}", file=sys.stderr)
            failed += 1
    if failed:
        print(f"{failed} of {len(sys.argv) - 1} PLY file(s) failed", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
