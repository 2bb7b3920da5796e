"""Scale-out on a Ray cluster: the work around one solve that outgrows a machine.

* :func:`render_frames`: the frames of a camera path (a walk-through) from one solution;
* :func:`grid_tiles`: a large illuminance grid in bands of rows;
* :func:`solve_many` and :func:`sweep`: lists of scenes and parameter sweeps, one solve per task.

A solution travels once, as its ``.radsol`` bytes in Ray's object store; each worker process
reads it once and keeps it for the tasks that follow. Every task is seeded as the local call
is, so results equal a single-process run; a task whose worker dies is retried by Ray
(``max_retries``). Call ``ray.init()`` (or ``ray.init(address=...)`` for a cluster) first, or
let these functions start a local instance.
"""

from __future__ import annotations

import hashlib
import os
from typing import Any, Callable, Iterable, Sequence

import numpy as np

try:
    import ray
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError("radiosity.ray needs Ray: pip install 'ray>=2.9'") from e

from . import Camera, Scene, Session

__all__ = ["grid_tiles", "render_frames", "solve_many", "sweep"]

#: Retries of a task whose worker process died (Ray's own default is 3 as well).
MAX_RETRIES = 3

# Solutions read by this worker process, by the digest of their bytes.
_SESSIONS: dict[str, Session] = {}


class _Shared:
    """A solution put in the object store once, with its digest (the workers' cache key)."""

    def __init__(self, session: Session):
        data = session.to_bytes()
        self.digest = hashlib.sha256(data).hexdigest()
        # Inside a list, so Ray passes the reference instead of fetching the bytes for every
        # task: a worker that has the solution already never fetches it.
        self.ref = [ray.put(data)]


def _session(digest: str, ref: list) -> Session:
    session = _SESSIONS.get(digest)
    if session is None:
        session = Session.from_bytes(ray.get(ref[0]))
        _SESSIONS.clear()  # one solution per worker at a time bounds its memory
        _SESSIONS[digest] = session
    return session


def _crash_once(key: str) -> None:
    """Fault injection for tests: with ``RADIOSITY_RAY_CRASH_ONCE`` naming a folder, the first
    attempt of each task kills its worker process, so Ray must retry it."""
    folder = os.environ.get("RADIOSITY_RAY_CRASH_ONCE")
    if not folder:
        return
    marker = os.path.join(folder, hashlib.sha256(key.encode()).hexdigest()[:16])
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    os.close(fd)
    os._exit(1)


def _options(threads: int, runtime_env: dict | None) -> dict:
    env = dict(runtime_env or {})
    env_vars = dict(env.get("env_vars", {}))
    # Each task renders with `threads` threads on `threads` CPUs of Ray's accounting.
    env_vars.setdefault("RAYON_NUM_THREADS", str(threads))
    env["env_vars"] = env_vars
    return {"num_cpus": threads, "max_retries": MAX_RETRIES, "runtime_env": env}


def _ensure_ray() -> None:
    if not ray.is_initialized():
        ray.init()


@ray.remote
def _render_task(digest: str, ref: list, camera: Any, image: dict, key: str) -> np.ndarray:
    _crash_once(key)
    return _session(digest, ref).render(camera, **image)


def render_frames(
    session: Session,
    cameras: Sequence[str | Camera],
    *,
    threads_per_task: int = 1,
    runtime_env: dict | None = None,
    **image: Any,
) -> list[np.ndarray]:
    """Renders each camera (a name or a :class:`Camera`) from ``session``'s solution, one Ray
    task per frame; returns the images in order, each equal to ``session.render(camera,
    **image)``. ``image`` takes :meth:`Session.render`'s settings."""
    _ensure_ray()
    shared = _Shared(session)
    options = _options(threads_per_task, runtime_env)
    tasks = [
        _render_task.options(**options).remote(shared.digest, shared.ref, camera, image, f"render {i} {shared.digest}")
        for i, camera in enumerate(cameras)
    ]
    return ray.get(tasks)


@ray.remote
def _grid_task(digest: str, ref: list, args: dict, rows: tuple[int, int], key: str) -> dict:
    _crash_once(key)
    return _session(digest, ref).grid(rows=rows, **args)


def grid_tiles(
    session: Session,
    plane: str,
    spacing: float = 0.25,
    region: tuple[float, float, float, float] | None = None,
    *,
    rows_per_tile: int = 16,
    threads_per_task: int = 1,
    runtime_env: dict | None = None,
    **grid: Any,
) -> dict[str, Any]:
    """:meth:`Session.grid` in bands of ``rows_per_tile`` rows, one Ray task each, stacked:
    equal to the grid computed in one piece (each point is seeded by its index in the grid)."""
    if rows_per_tile < 1:
        raise ValueError(f"rows_per_tile must be at least 1, got {rows_per_tile}")
    _ensure_ray()
    args = dict(plane=plane, spacing=spacing, region=region, **grid)
    _columns, rows = session.grid_shape(plane, spacing, region)
    shared = _Shared(session)
    options = _options(threads_per_task, runtime_env)
    bands = [(a, min(a + rows_per_tile, rows)) for a in range(0, rows, rows_per_tile)]
    parts = ray.get(
        [
            _grid_task.options(**options).remote(shared.digest, shared.ref, args, band, f"grid {band} {shared.digest}")
            for band in bands
        ]
    )
    out = dict(parts[0])
    for key in ("v", "points", "illuminance", "direct", "luminance", "inside"):
        out[key] = np.concatenate([p[key] for p in parts], axis=0)
    return out


@ray.remote
def _solve_task(scene: Scene, settings: dict, cameras: list, image: dict, keep: bool, key: str) -> dict:
    _crash_once(key)
    return _result(scene.solve(**settings), cameras, image, keep)


@ray.remote
def _sweep_task(make_scene: Callable, params: Any, settings: dict, cameras: list, image: dict, keep: bool, key: str) -> dict:
    _crash_once(key)
    scene = make_scene(params)
    if not isinstance(scene, Scene):
        raise TypeError(f"make_scene({params!r}) returned {type(scene).__name__}, not a radiosity.Scene")
    result = _result(scene.solve(**settings), cameras, image, keep)
    result["params"] = params
    return result


def _result(session: Session, cameras: list, image: dict, keep: bool) -> dict:
    out = {
        "name": session.name,
        "status": session.status,
        "iterations": session.iteration,
        "radiosity": session.radiosity,
        "areas": session.areas,
        "energy": session.energy,
        "images": [session.render(c, **image) for c in cameras],
    }
    if keep:
        out["solution"] = session.to_bytes()
    return out


def solve_many(
    scenes: Iterable[Scene | tuple[Scene, dict]],
    *,
    cameras: Sequence[str | Camera] = (),
    image: dict | None = None,
    keep_solutions: bool = False,
    threads_per_task: int = 1,
    runtime_env: dict | None = None,
) -> list[dict]:
    """Solves each scene (or ``(scene, settings)`` pair) in its own Ray task. Each result holds
    ``name``, ``status``, ``iterations``, ``radiosity``, ``areas``, ``energy``, the ``images``
    of ``cameras`` rendered with ``image`` settings, and with ``keep_solutions`` the
    ``solution`` as ``.radsol`` bytes (``Session.from_bytes``)."""
    _ensure_ray()
    options = _options(threads_per_task, runtime_env)
    tasks = []
    for i, item in enumerate(scenes):
        scene, settings = item if isinstance(item, tuple) else (item, {})
        tasks.append(
            _solve_task.options(**options).remote(scene, dict(settings), list(cameras), dict(image or {}), keep_solutions, f"solve {i} {scene.name}")
        )
    return ray.get(tasks)


def sweep(
    make_scene: Callable[[Any], Scene],
    params: Iterable[Any],
    *,
    settings: dict | None = None,
    cameras: Sequence[str | Camera] = (),
    image: dict | None = None,
    keep_solutions: bool = False,
    threads_per_task: int = 1,
    runtime_env: dict | None = None,
) -> list[dict]:
    """A parameter sweep: ``make_scene(p)`` builds each scene on a worker (reflectances,
    luminaire powers, geometry), solved with ``settings``; results as :func:`solve_many`'s,
    each with its ``params``."""
    _ensure_ray()
    options = _options(threads_per_task, runtime_env)
    tasks = [
        _sweep_task.options(**options).remote(make_scene, p, dict(settings or {}), list(cameras), dict(image or {}), keep_solutions, f"sweep {i} {p!r}")
        for i, p in enumerate(params)
    ]
    return ray.get(tasks)
