#!/usr/bin/env python3
"""Mitsuba 3's own Cornell box (`mi.cornell_box()`), for `vs_mitsuba.py`; runs in the Mitsuba venv.

    python mitsuba_cornell_box.py render VARIANT SIZE SPP SEED IMAGE.exr
    python mitsuba_cornell_box.py write VARIANT SIZE FOLDER

`render` renders it at SIZE² with unlimited path depth; `write` writes it for the project as
OBJ + MTL (its rectangles and cubes as world-space quads; ρ as `Kd`, exitance E = π·L as
`Ke`) and a scene file `mitsuba-cornell-box.toml` with Mitsuba's camera.
"""

import math
import sys

import mitsuba as mi


def scene_dict(size):
    scene = mi.cornell_box()
    scene["integrator"] = {"type": "path", "max_depth": -1}
    scene["sensor"]["film"]["width"] = size
    scene["sensor"]["film"]["height"] = size
    return scene


def render(size, spp, seed, image):
    scene = mi.load_dict(scene_dict(size))
    mi.Bitmap(mi.render(scene, spp=spp, seed=seed)).write(image)


def vector(p):
    return "[%.7g, %.7g, %.7g]" % (p[0], p[1], p[2])


# Faces of Mitsuba's unit shapes in object space, counter-clockwise about their outward normals.
RECTANGLE = [[(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]]
CUBE = [
    [(1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)],
    [(-1, -1, -1), (-1, -1, 1), (-1, 1, 1), (-1, 1, -1)],
    [(-1, 1, -1), (-1, 1, 1), (1, 1, 1), (1, 1, -1)],
    [(-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1)],
    [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)],
    [(-1, -1, -1), (-1, 1, -1), (1, 1, -1), (1, -1, -1)],
]


def write(size, folder):
    d = scene_dict(size)
    obj, mtl, count = ["mtllib cornell.mtl"], [], 0
    for name, shape in d.items():
        if not isinstance(shape, dict) or shape.get("type") not in ("rectangle", "cube"):
            continue
        rho = d[shape["bsdf"]["id"]]["reflectance"]["value"]
        exitance = [math.pi * x for x in shape["emitter"]["radiance"]["value"]] if "emitter" in shape else [0.0] * 3
        mtl += [f"newmtl {name}", "Kd %g %g %g" % tuple(rho), "Ke %g %g %g" % tuple(exitance)]
        obj += [f"o {name}", f"usemtl {name}"]
        world = shape["to_world"]
        for face in RECTANGLE if shape["type"] == "rectangle" else CUBE:
            for corner in face:
                p = world @ mi.ScalarPoint3f(*corner)
                obj.append("v %.7g %.7g %.7g" % (p[0], p[1], p[2]))
            obj.append("f " + " ".join(str(count + i + 1) for i in range(len(face))))
            count += len(face)
    with open(f"{folder}/cornell.obj", "w") as out:
        out.write("\n".join(obj) + "\n")
    with open(f"{folder}/cornell.mtl", "w") as out:
        out.write("\n".join(mtl) + "\n")
    sensor = d["sensor"]
    world = sensor["to_world"]
    eye = world @ mi.ScalarPoint3f(0, 0, 0)
    ahead = world @ mi.ScalarPoint3f(0, 0, 1)
    up = world @ mi.ScalarVector3f(0, 1, 0)
    with open(f"{folder}/mitsuba-cornell-box.toml", "w") as out:
        out.write(
            '[[mesh]]\nfile = "cornell.obj"\nname = "cornell"\n\n'
            f'[[camera]]\nname = "mitsuba"\nposition = {vector(eye)}\nlook_at = {vector(ahead)}\n'
            f'up = {vector(up)}\nfov_deg = {float(sensor["fov"])}\n'
        )


if __name__ == "__main__":
    mi.set_variant(sys.argv[2])
    if sys.argv[1] == "render":
        render(int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6])
    else:
        write(int(sys.argv[3]), sys.argv[4])
