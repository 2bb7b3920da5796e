#!/usr/bin/env python3
"""Time and image error of the project's render modes against Mitsuba 3's path tracer.

For each scene: export it with `radiosity export --format mitsuba` (or, for `mitsuba-cornell-box`,
take Mitsuba 3's own `mi.cornell_box()` and write it for the project as OBJ + MTL and a scene
file: `mitsuba_cornell_box.py`), render a converged Mitsuba reference (unlimited depth), Mitsuba
at a ladder of sample counts, and the project's render modes with default settings; print wall time and error (RMSE of linear radiance over the
non-emitter pixels, mean of the channels, from `radiosity compare --mask emitters --json`) for
each, and for each project mode the time Mitsuba needs for the same error (its error falls as
1/sqrt(spp), so t(e) = t_k (e_k / e)^2 from its largest-spp run) over the project's time.

Usage (from the repository root, with Mitsuba 3 from PyPI in a venv):

    .venv-mitsuba/bin/python benches/vs_mitsuba.py [--radiosity target/release/radiosity]
        [--scenes cornell-box,mug-in-a-box,mitsuba-cornell-box] [--size 256] [--reference-spp 4096]
        [--spp 16,64,256] [--variant llvm_ad_rgb] [--extra 'MODE:FLAGS' ...] [--keep DIR]

Times are wall-clock seconds of each command as a user runs it (process start, scene load,
Mitsuba's JIT compilation and the project's solve included), on whatever machine runs it.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time


def run(cmd):
    t = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    elapsed = time.perf_counter() - t
    if done.returncode != 0:
        sys.exit(f"failed ({done.returncode}): {' '.join(cmd)}\n{done.stdout}\n{done.stderr}")
    return elapsed


def reference(a, path, cmd):
    """Renders the reference with `cmd`, or with --reuse-reference takes the one at `path`."""
    if a.reuse_reference and os.path.exists(path):
        return float("nan")
    return run(cmd)


def error(radiosity, image, reference):
    out = subprocess.run(
        [radiosity, "compare", image, reference, "--mask", "emitters", "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return sum(json.loads(out)["rmse"]) / 3.0


BUILTIN = os.path.join(os.path.dirname(os.path.abspath(__file__)), "mitsuba_cornell_box.py")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--radiosity", default="target/release/radiosity")
    p.add_argument("--mitsuba", default=os.path.join(os.path.dirname(sys.executable), "mitsuba"))
    p.add_argument("--scenes", default="cornell-box,mug-in-a-box,mitsuba-cornell-box")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--reference-spp", type=int, default=4096)
    p.add_argument("--spp", default="16,64,256")
    p.add_argument("--variant", default="llvm_ad_rgb")
    p.add_argument("--modes", default="radiosity,indirect,gather,path")
    p.add_argument("--extra", action="append", default=[], metavar="MODE:FLAGS",
                   help="also run --render MODE with these flags (repeatable), e.g. 'radiosity:--shadow-rays 4'")
    p.add_argument("--keep", help="keep the images in this folder")
    p.add_argument("--reuse-reference", action="store_true",
                   help="take the references already in the --keep folder (same size and spp)")
    a = p.parse_args()
    out = a.keep or tempfile.mkdtemp(prefix="vs-mitsuba-")
    os.makedirs(out, exist_ok=True)
    size = ["--width", str(a.size), "--height", str(a.size)]
    ladder = [int(s) for s in a.spp.split(",")]
    print(f"# {a.size}x{a.size}, Mitsuba {a.variant}, reference {a.reference_spp} spp; images in {out}")
    for scene in a.scenes.split(","):
        ref = os.path.join(out, f"{scene}-reference.exr")
        rows = []
        if scene == "mitsuba-cornell-box":
            # Mitsuba renders its own scene description; the project reads it as OBJ.
            builtin = [sys.executable, BUILTIN]
            run([*builtin, "write", a.variant, str(a.size), out])
            target = os.path.join(out, "mitsuba-cornell-box.toml")
            t_ref = reference(a, ref, [*builtin, "render", a.variant, str(a.size), str(a.reference_spp), "7919", ref])
            for spp in ladder:
                img = os.path.join(out, f"{scene}-mitsuba-{spp}.exr")
                t = run([*builtin, "render", a.variant, str(a.size), str(spp), "0", img])
                rows.append((f"mitsuba {spp} spp", t, error(a.radiosity, img, ref)))
        else:
            target = scene
            xml = os.path.join(out, f"{scene}.xml")
            run([a.radiosity, "export", scene, "--format", "mitsuba", "-o", xml, *size,
                 "--spp", str(a.reference_spp), "--quiet"])
            # The reference's sampler gets its own seed, so that its first samples are not those
            # of the ladder's images (which would understate their error).
            with open(xml) as f:
                text = f.read()
            seeded = text.replace('<sampler type="independent">',
                                  '<sampler type="independent"><integer name="seed" value="7919"/>', 1)
            if seeded == text:
                sys.exit(f"{xml}: no independent sampler to seed")
            with open(xml, "w") as f:
                f.write(seeded)
            t_ref = reference(a, ref, [a.mitsuba, "-m", a.variant, xml, "-o", ref])
            for spp in ladder:
                img = os.path.join(out, f"{scene}-mitsuba-{spp}.exr")
                xml_k = os.path.join(out, f"{scene}-{spp}.xml")
                run([a.radiosity, "export", scene, "--format", "mitsuba", "-o", xml_k, *size,
                     "--spp", str(spp), "--quiet"])
                t = run([a.mitsuba, "-m", a.variant, xml_k, "-o", img])
                rows.append((f"mitsuba {spp} spp", t, error(a.radiosity, img, ref)))
        mitsuba_t, mitsuba_e = rows[-1][1], rows[-1][2]
        runs = [(mode, []) for mode in a.modes.split(",")]
        runs += [(e.split(":", 1)[0], e.split(":", 1)[1].split()) for e in a.extra]
        for k, (mode, flags) in enumerate(runs):
            img = os.path.join(out, f"{scene}-{mode}-{k}.exr")
            t = run([a.radiosity, "render", target, "--render", mode, *flags, *size, "-o", img, "--quiet"])
            rows.append((" ".join(["radiosity --render", mode, *flags]), t, error(a.radiosity, img, ref)))
        took = "reused" if t_ref != t_ref else f"{t_ref:.1f} s"
        print(f"\n## {scene} (reference: {took})\n")
        print("| renderer | time, s | error (RMSE) | Mitsuba's time at this error / this time |")
        print("| --- | ---: | ---: | ---: |")
        for name, t, e in rows:
            equal = mitsuba_t * (mitsuba_e / e) ** 2 / t
            print(f"| {name} | {t:.2f} | {e:.5f} | {equal:.2f} |")
    if not a.keep:
        shutil.rmtree(out)


if __name__ == "__main__":
    main()
