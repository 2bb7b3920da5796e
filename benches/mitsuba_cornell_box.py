#!/usr/bin/env python3
"""Mitsuba 3's own Cornell box (`mi.cornell_box()`), for `vs_mitsuba.py`; runs in the Mitsuba venv.

    python mitsuba_cornell_box.py render VARIANT SIZE SPP SEED IMAGE.exr
    python mitsuba_cornell_box.py write VARIANT SIZE FOLDER

`render` renders it at SIZE² with unlimited path depth; `write` writes it for the project as
OBJ + MTL (the triangles Mitsuba builds, in world space; ρ as `Kd`, exitance E = π·L as `Ke`)
and a scene file `mitsuba-cornell-box.toml` with Mitsuba's camera.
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


def write(size, folder):
    d = scene_dict(size)
    scene = mi.load_dict(d)
    obj, mtl, offset = ["mtllib cornell.mtl"], [], 1
    for k, shape in enumerate(scene.shapes()):
        p = mi.traverse(shape)
        v = [float(x) for x in p["vertex_positions"]]
        f = [int(x) for x in p["faces"]]
        bsdf = mi.traverse(shape.bsdf())
        rho = [float(x) for x in bsdf["reflectance.value"]] if "reflectance.value" in bsdf.keys() else [0.0] * 3
        exitance = [0.0] * 3
        if shape.emitter() is not None:
            exitance = [math.pi * float(x) for x in mi.traverse(shape.emitter())["radiance.value"]]
        name = f"m{k}"
        mtl += [f"newmtl {name}", "Kd %g %g %g" % tuple(rho), "Ke %g %g %g" % tuple(exitance)]
        obj += [f"o {shape.id() or name}", f"usemtl {name}"]
        obj += ["v %.7g %.7g %.7g" % tuple(v[i : i + 3]) for i in range(0, len(v), 3)]
        obj += ["f %d %d %d" % (f[i] + offset, f[i + 1] + offset, f[i + 2] + offset) for i in range(0, len(f), 3)]
        offset += len(v) // 3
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
