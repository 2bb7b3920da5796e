"""Render an exported Mitsuba 3 scene with independent seeds and check its mean radiance against
the project's path tracer (scripts/check-mitsuba.sh runs it).

Usage: check_mitsuba.py SCENE.xml SPP SEEDS OUT_DIR OURS.exr [OURS.exr ...]

Renders SCENE.xml SEEDS times at SPP samples per pixel (sensor 0, the variant in $MI_VARIANT),
writes each as OUT_DIR/mitsuba-<k>.exr and their average as OUT_DIR/mitsuba.exr, and reads the
project's renders (independent seeds too). Each set's image means are independent samples of the
image mean, so the standard error of a set's grand mean is the sample standard deviation of its
means over sqrt(n). It fails when, in any channel, the two grand means differ by more than
Z standard errors of their difference (Z = 4.5: with n = 8 a sample standard deviation is itself
uncertain, and a Student t with ~14 degrees of freedom exceeds 4.5 with probability ~5e-4; a real
mismatch of a few per cent is tens of standard errors here).
"""

import os
import sys

import numpy as np
import mitsuba as mi

Z = 4.5


def read_exr(path):
    bitmap = mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    return np.array(bitmap)


def main():
    scene_path, spp, seeds, out_dir = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    ours_paths = sys.argv[5:]
    scene = mi.load_file(scene_path)
    renders = []
    for seed in range(seeds):
        image = np.array(mi.render(scene, spp=spp, seed=seed))
        mi.Bitmap(image).write(os.path.join(out_dir, f"mitsuba-{seed}.exr"))
        renders.append(image)
    mi.Bitmap(np.mean(renders, axis=0).astype(np.float32)).write(os.path.join(out_dir, "mitsuba.exr"))
    ours = [read_exr(p) for p in ours_paths]

    def grand(images):
        means = np.array([im.reshape(-1, 3).mean(axis=0) for im in images])
        return means.mean(axis=0), means.std(axis=0, ddof=1) / np.sqrt(len(means))

    (m_mi, se_mi), (m_ours, se_ours) = grand(renders), grand(ours)
    se = np.sqrt(se_mi**2 + se_ours**2)
    z = np.abs(m_ours - m_mi) / np.maximum(se, 1e-12)
    print(f"check-mitsuba: variant {mi.variant()}, {renders[0].shape[1]}x{renders[0].shape[0]}")
    print(f"check-mitsuba: Mitsuba mean {m_mi} +- {se_mi} ({seeds} x {spp} spp)")
    print(f"check-mitsuba: project mean {m_ours} +- {se_ours} ({len(ours)} renders)")
    print(f"check-mitsuba: ratio project/Mitsuba {m_ours / m_mi}, |difference| / standard error {z}")
    if not np.all(z < Z):
        print(f"check-mitsuba: FAILED: the means differ by more than {Z} standard errors", file=sys.stderr)
        sys.exit(1)
    print("check-mitsuba: the means agree within their noise")


if __name__ == "__main__":
    mi.set_variant(os.environ.get("MI_VARIANT", "scalar_rgb"))
    main()
