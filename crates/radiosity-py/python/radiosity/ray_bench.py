"""Frames per second of a walk-through on Ray against the plain package, and Ray's cost per task.

    python -m radiosity.ray_bench [--scene cornell-box] [--frames 16] [--size 256] [--workers 1 2]

Solves the scene once, then renders ``--frames`` cameras on an orbit: in this process with the
plain package (all cores, then one thread in a child process: the work of one 1-CPU task),
and with :func:`radiosity.ray.render_frames` on a local Ray instance of 1, 2, … CPUs (one
single-threaded task per frame). Each Ray figure is the second of two runs, so worker start-up
and the one transfer of the solution are left out; the first run's time is printed beside it.
The overhead per task is (Ray with 1 CPU − plain with 1 thread) / frames.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

import radiosity


def orbit(n: int, scene: radiosity.Session) -> list[radiosity.Camera]:
    base = scene.cameras[0]
    target = np.asarray(base.look_at)
    offset = np.asarray(base.position) - target
    radius, height = float(np.hypot(offset[0], offset[2])), float(offset[1])
    start = float(np.arctan2(offset[0], offset[2]))
    cameras = []
    for i in range(n):
        a = start + 0.6 * (i / max(1, n - 1) - 0.5)
        position = target + np.array([radius * np.sin(a), height, radius * np.cos(a)])
        cameras.append(radiosity.Camera(tuple(position), tuple(target), base.up, base.fov_deg, name=f"orbit {i}"))
    return cameras


def plain(session: radiosity.Session, cameras, size: int) -> float:
    t = time.perf_counter()
    for c in cameras:
        session.render(c, width=size, height=size)
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scene", default="cornell-box")
    p.add_argument("--frames", type=int, default=16)
    p.add_argument("--size", type=int, default=256, help="image side, pixels")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="Ray CPU counts to run")
    p.add_argument("--child", help=argparse.SUPPRESS)
    args = p.parse_args(argv)

    if args.child:
        # The one-thread baseline, in a process whose thread pool has one thread.
        session = radiosity.Session.from_bytes(open(args.child, "rb").read())
        print(json.dumps({"seconds": plain(session, orbit(args.frames, session), args.size)}))
        return

    import ray

    import radiosity.ray as rray

    session = radiosity.load(args.scene).solve()
    cameras = orbit(args.frames, session)
    print(f"scene {args.scene}: {session.counts['elements']} elements; {args.frames} frames of {args.size}²")
    plain(session, cameras[:1], args.size)  # warm caches
    t_all = plain(session, cameras, args.size)
    print(f"plain package, {os.cpu_count()} threads: {args.frames / t_all:7.2f} frames/s")

    path = f"/tmp/radiosity-bench-{os.getpid()}.radsol"
    session.save(path)
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    out = subprocess.run(
        [sys.executable, "-m", "radiosity.ray_bench", "--child", path, "--frames", str(args.frames), "--size", str(args.size)],
        env=env, capture_output=True, text=True, check=True,
    )
    os.remove(path)
    t_one = json.loads(out.stdout)["seconds"]
    print(f"plain package, 1 thread:   {args.frames / t_one:7.2f} frames/s")

    for workers in args.workers:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        try:
            t = time.perf_counter()
            rray.render_frames(session, cameras, width=args.size, height=args.size)
            cold = time.perf_counter() - t
            t = time.perf_counter()
            frames = rray.render_frames(session, cameras, width=args.size, height=args.size)
            warm = time.perf_counter() - t
        finally:
            ray.shutdown()
        assert len(frames) == args.frames
        line = f"Ray, {workers} CPU{'s' if workers > 1 else ' '}:          {args.frames / warm:7.2f} frames/s (first run {cold:.2f} s)"
        if workers == 1:
            line += f"; overhead {1000 * (warm - t_one) / args.frames:.1f} ms per task"
        print(line)


if __name__ == "__main__":
    main()
