"""Global illumination by the radiosity method, with numpy in and out.

    import radiosity
    session = radiosity.load("cornell-box").solve()
    image = session.render()                 # (512, 512, 3) float32, W/(m²·sr)
    b = session.radiosity                    # (elements, 3) float32, W/m²

A thin layer over the Rust library: scenes come from files, built-in names, dicts with the
scene file's schema or numpy arrays; settings are keyword arguments named like the scene
file's ``[settings]`` keys (``radiosity.options()`` lists them); solves release the GIL, report
progress to a callback (or a tqdm bar) and stop on Ctrl-C keeping their work.
``radiosity.ray`` spreads renders, grids and solves over a Ray cluster.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from . import _radiosity
from ._radiosity import (
    ExportError,
    RadiosityError,
    RenderError,
    SceneError,
    SolutionFileError,
    SolveError,
)

if TYPE_CHECKING:  # the typed settings, for type checkers only (no runtime dependency)
    from typing_extensions import Unpack

    from .settings import Settings

__version__ = _radiosity.__version__

__all__ = [
    "Camera",
    "ExportError",
    "RadiosityError",
    "RenderError",
    "Scene",
    "SceneError",
    "Session",
    "SolutionFileError",
    "SolveError",
    "builtin_scenes",
    "default_settings",
    "load",
    "load_solution",
    "options",
    "render_modes",
]

#: The render modes, as ``render(mode=...)`` takes them.
render_modes = ("radiosity", "indirect", "gather", "whitted", "path")


def options() -> list[tuple[str, str, str]]:
    """Every ``[settings]`` key as ``(key, stage, help)``: the keyword arguments of ``solve``."""
    return list(_radiosity.options())


def default_settings() -> dict[str, Any]:
    """The scene file's default ``[settings]``."""
    return _radiosity.default_settings()


def builtin_scenes() -> list[tuple[str, str, bool]]:
    """The built-in scenes as ``(name, about, generated)``; generated ones take ``size``."""
    return list(_radiosity.builtin_scenes())


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: position and look-at point in metres, vertical field of view in degrees."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov_deg: float = 40.0
    name: str = "python"

    @staticmethod
    def _from(d: Mapping[str, Any]) -> "Camera":
        # The library keeps float32: print them as the shortest decimals that round-trip.
        def short(xs: Sequence[float]) -> tuple[float, ...]:
            return tuple(float(f"{x:.7g}") for x in xs)

        return Camera(
            position=short(d["position"]),
            look_at=short(d["look_at"]),
            up=short(d["up"]),
            fov_deg=short([d["fov_deg"]])[0],
            name=d["name"],
        )


def _settings_doc() -> str:
    lines = []
    for key, stage, text in _radiosity.options():
        default = _radiosity.default_settings().get(key)
        lines.append(f"    {key} ({stage}, default {default!r}): {text}")
    return "\n".join(lines)


class Scene:
    """An editable scene: materials, objects, lights, cameras and ``[settings]``.

    Make one with :func:`load`, :meth:`Scene.from_dict` or :meth:`Scene.from_arrays`; it is
    immutable (``with_settings`` returns a new one) and picklable.
    """

    __slots__ = ("_native",)

    def __init__(self, native: _radiosity.Scene):
        self._native = native

    # Construction -------------------------------------------------------------------------

    @staticmethod
    def from_dict(scene: Mapping[str, Any], name: str = "dict") -> "Scene":
        """A scene from a dict with the scene file's schema (``material``, ``object``,
        ``camera``, ``light``, ``settings``, ``mesh`` lists and tables, as in TOML)."""
        try:
            text = json.dumps(scene, indent=1, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise SceneError(f"the scene dict cannot be read as a scene file: {e}") from None
        return Scene(_radiosity.Scene._from_json(text, name))

    @staticmethod
    def from_arrays(
        vertices: Any,
        faces: Any,
        reflectance: Any,
        emission: Any = None,
        *,
        cameras: Iterable[Camera] = (),
        settings: Mapping[str, Any] | None = None,
        two_sided: bool = False,
        name: str = "arrays",
    ) -> "Scene":
        """A scene of planar convex polygons from numpy arrays.

        vertices: (n, 3) positions in metres. faces: (m, k) vertex indices (triangles,
        quads), or a sequence of index sequences of any length ≥ 3, anticlockwise seen from
        the front. reflectance: ρ per face, (m, 3), (m,) grey, or (3,) for all faces, each in
        [0, 1). emission: radiant exitance per face in W/m², same shapes (default 0).
        Errors name the array and the index.
        """
        v = np.ascontiguousarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise SceneError(f"vertices must have shape (n, 3), got {v.shape}")
        indices, starts = _polygons(faces)
        m = len(starts) - 1
        rho = _per_face("reflectance", reflectance, m)
        emit = _per_face("emission", 0.0 if emission is None else emission, m)
        native = _radiosity.Scene._from_arrays(
            v, indices, starts, rho, emit, list(cameras), name, two_sided
        )
        scene = Scene(native)
        return scene.with_settings(**settings) if settings else scene

    # What it holds ------------------------------------------------------------------------

    @property
    def name(self) -> str:
        return self._native.name

    @property
    def settings(self) -> dict[str, Any]:
        """The ``[settings]`` table."""
        return self._native.settings

    @property
    def cameras(self) -> list[Camera]:
        """The scene's own cameras (a solve adds a framing one when there are none)."""
        return [Camera._from(c) for c in self._native._cameras]

    @property
    def counts(self) -> dict[str, int]:
        return self._native.counts

    def to_dict(self) -> dict[str, Any]:
        """The scene as a scene-file dict (meshes it referenced are imported into it)."""
        return json.loads(self._native._to_json())

    def with_settings(self, **settings: Unpack[Settings]) -> "Scene":
        """The scene with other ``[settings]``, checked as a scene file's are."""
        return Scene(self._native.with_settings(**settings))

    # Solving ------------------------------------------------------------------------------

    def session(self, **settings: Unpack[Settings]) -> "Session":
        """Prepares and meshes the scene for a solve that the caller steps or runs."""
        return Session(self._native.session(**settings), self.name)

    def solve(
        self,
        progress: Callable[[dict], Any] | bool | None = None,
        timeout: float | None = None,
        **settings: Unpack[Settings],
    ) -> "Session":
        """Meshes and solves the scene; returns the solved :class:`Session`.

        progress: a callable given a dict (iteration, unshot_fraction, elements, round, stage,
        stage_done, seconds, finished) about ten times a second (returning ``False`` stops),
        or ``True`` for a tqdm bar. timeout: seconds, after which the solve stops with its work
        so far. Ctrl-C stops it too, with a warning, keeping the partial solution.
        Keyword arguments override the scene's ``[settings]``; also ``size`` (a target element
        count) and ``matrix_memory_gib``.

        Settings:
        {settings}
        """
        session = self.session(**settings)
        session.run(progress=progress, timeout=timeout)
        return session

    def render(self, camera: str | Camera | None = None, **image: Any) -> np.ndarray:
        """Ray-traces the scene without a solve (``mode="whitted"`` or ``"path"``); see
        :meth:`Session.render` for the image settings."""
        image.setdefault("mode", "path")
        return self._native.render(camera, image)

    def __repr__(self) -> str:
        return repr(self._native)

    def __reduce__(self):
        return (Scene, (self._native,))


def _polygons(faces: Any) -> tuple[np.ndarray, np.ndarray]:
    """Faces as flat indices and the start of each polygon."""
    if isinstance(faces, np.ndarray) and faces.ndim == 2:
        f = np.asarray(faces)
        if not np.issubdtype(f.dtype, np.integer):
            raise SceneError(f"faces must hold integer vertex indices, got {f.dtype}")
        m, k = f.shape
        if k < 3:
            raise SceneError(f"faces must have at least 3 columns (triangles), got shape {f.shape}")
        return np.ascontiguousarray(f.reshape(-1), dtype=np.int64), np.arange(m + 1, dtype=np.int64) * k
    polygons = [np.asarray(p) for p in faces]
    for i, p in enumerate(polygons):
        if p.ndim != 1 or len(p) < 3 or not np.issubdtype(p.dtype, np.integer):
            raise SceneError(f"faces[{i}] must be 3 or more integer vertex indices, got {p.tolist()}")
    starts = np.zeros(len(polygons) + 1, dtype=np.int64)
    starts[1:] = np.cumsum([len(p) for p in polygons])
    flat = np.concatenate(polygons).astype(np.int64) if polygons else np.zeros(0, dtype=np.int64)
    return np.ascontiguousarray(flat), starts


def _per_face(name: str, values: Any, m: int) -> np.ndarray:
    """(m, 3) float64 from (m, 3), (m,), (3,) or a scalar."""
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 0:
        a = np.full((m, 3), float(a))
    elif a.shape == (3,):
        a = np.tile(a, (m, 1))
    elif a.shape == (m,):
        a = np.repeat(a[:, None], 3, axis=1)
    if a.shape != (m, 3):
        raise SceneError(f"{name} must have shape ({m}, 3), ({m},) or (3,), got {a.shape}")
    return np.ascontiguousarray(a)


class Session:
    """A scene being solved, or solved: its mesh, solution, images, grids and files.

    Arrays are float32 numpy arrays made fresh on each access; the session is picklable (as
    its ``.radsol`` bytes) and a context manager that frees its memory on exit.
    """

    __slots__ = ("_native", "_name")

    def __init__(self, native: _radiosity.Session, name: str | None = None):
        self._native = native
        self._name = name or native.name

    # Solving ------------------------------------------------------------------------------

    def step(self) -> str:
        """One shot, sweep, hierarchical solve or adaptive round; returns the status."""
        return self._native.step()

    def run(
        self,
        progress: Callable[[dict], Any] | bool | None = None,
        timeout: float | None = None,
        interval: float = 0.1,
    ) -> str:
        """Solves on until the end, ``timeout`` seconds, :meth:`cancel`, Ctrl-C or a progress
        callback returning ``False``; returns ``"finished"``, ``"running"`` or ``"cancelled"``.
        See :meth:`Scene.solve` for ``progress``."""
        if progress is True:
            return _with_tqdm(self, timeout, interval)
        return self._native.run(progress or None, timeout, interval)

    def solve(self, **kwargs: Any) -> "Session":
        """Runs to the end (see :meth:`run`) and returns the session itself."""
        self.run(**kwargs)
        return self

    def set_reflectance(self, material: str, reflectance: float | Sequence[float]) -> int:
        """Changes ``material``'s diffuse reflectance ρ (one value or RGB, each in [0, 1)) and
        goes on from the current solution: the next :meth:`run` shoots only the difference
        (negative where ρ fell) instead of solving from zero. Returns the elements changed."""
        rho = np.broadcast_to(np.asarray(reflectance, dtype=np.float32), (3,))
        return self._native.set_reflectance(material, tuple(float(x) for x in rho))

    def cancel(self) -> None:
        """Stops a solve running on another thread at its next check."""
        self._native.cancel()

    @property
    def status(self) -> str:
        return self._native.status

    @property
    def iteration(self) -> int:
        return self._native.iteration

    @property
    def unshot_fraction(self) -> float:
        return self._native.unshot_fraction

    @property
    def history(self) -> np.ndarray:
        """Unshot (or residual) fraction after each iteration."""
        return self._native.history

    @property
    def name(self) -> str:
        return self._name

    @property
    def settings(self) -> dict[str, Any]:
        return self._native.settings

    @property
    def counts(self) -> dict[str, int]:
        return self._native.counts

    # Results ------------------------------------------------------------------------------

    radiosity = property(lambda self: self._native.radiosity, doc="B per element, (n, 3) W/m².")
    irradiance = property(lambda self: self._native.irradiance, doc="H per element, (n, 3) W/m².")
    direct_irradiance = property(
        lambda self: self._native.direct_irradiance, doc="Direct part of H, (n, 3) W/m²."
    )
    unshot = property(lambda self: self._native.unshot, doc="Unshot ΔB (or residual), (n, 3) W/m².")
    ambient = property(lambda self: self._native.ambient, doc="Ambient term, (3,) W/m².")
    areas = property(lambda self: self._native.areas, doc="Element areas, (n,) m².")
    centroids = property(lambda self: self._native.centroids, doc="Element centroids, (n, 3) m.")
    normals = property(lambda self: self._native.normals, doc="Element unit normals, (n, 3).")
    reflectance = property(lambda self: self._native.reflectance, doc="Element ρ, (n, 3).")
    emission = property(lambda self: self._native.emission, doc="Element E, (n, 3) W/m².")
    element_ids = property(
        lambda self: self._native.element_ids, doc="Patch and surface of each element, (n,) uint32."
    )
    energy = property(lambda self: self._native.energy, doc="Where the emitted power went, W.")

    def display_mesh(self, shading: str | None = None, ambient: bool = True) -> dict[str, np.ndarray]:
        """Vertices (v, 3), triangles (t, 3) uint32, normals and displayed radiosity (v, 3)."""
        return self._native.display_mesh(shading, ambient)

    @property
    def cameras(self) -> list[Camera]:
        """The scene's cameras, or one that frames the scene when it has none."""
        return [Camera._from(c) for c in self._native._cameras]

    def render(
        self,
        camera: str | Camera | None = None,
        *,
        mode: str = "radiosity",
        width: int = 512,
        height: int = 512,
        supersampling: int = 2,
        edge_supersampling: int = 8,
        spp: int = 256,
        gather_rays: int = 64,
        shading: str | None = None,
        vertex_radiosity: str | None = None,
        ambient: bool = True,
        show_mesh: bool = False,
        with_error: bool = False,
    ) -> np.ndarray:
        """An image, (height, width, 3) float32 linear radiance in W/(m²·sr).

        camera: a camera name, a :class:`Camera`, or ``None`` for the first. mode: one of
        :data:`render_modes`. supersampling: N×N rays per pixel; edge_supersampling: N×N rays
        on contrasty edges, an emitter's outline (0: off); spp: path-tracer samples;
        gather_rays: final-gather rays per shading point; shading and vertex_radiosity
        default to the solve's. The defaults are the CLI's (``radiosity render``), so the
        same settings give the same pixels. With ``with_error``, returns ``(image, error)``,
        the Monte Carlo modes' mean relative standard error (``None`` for the others).
        """
        image = dict(
            mode=mode,
            width=width,
            height=height,
            supersampling=supersampling,
            edge_supersampling=edge_supersampling,
            spp=spp,
            gather_rays=gather_rays,
            shading=shading,
            vertex_radiosity=vertex_radiosity,
            ambient=ambient,
            show_mesh=show_mesh,
            with_error=with_error,
        )
        return self._native._render(camera, image)

    def grid(
        self,
        plane: str,
        spacing: float = 0.25,
        region: tuple[float, float, float, float] | None = None,
        *,
        light_rays: int = 16,
        gather_rays: int = 256,
        ambient: bool = True,
        rows: tuple[int, int] | None = None,
    ) -> dict[str, Any]:
        """Illuminance on a work plane (``"y=0.8"``: horizontal at 0.8 m, facing up).

        Returns ``u``, ``v`` (grid coordinates, m), ``points`` (rows, cols, 3),
        ``illuminance`` and ``direct`` (rows, cols, 3) in lx for photometric scenes or W/m²,
        ``luminance`` (rows, cols), ``inside`` (points inside solids) and ``units``; as
        ``radiosity grid`` computes it. ``rows=(a, b)`` computes only those rows, with the
        same values (how ``radiosity.ray`` splits a grid into tiles).
        """
        return self._native.grid(plane, spacing, region, light_rays, gather_rays, ambient, rows)

    def grid_shape(
        self, plane: str, spacing: float = 0.25, region: tuple[float, float, float, float] | None = None
    ) -> tuple[int, int]:
        """``(columns, rows)`` of the grid :meth:`grid` makes, without computing it."""
        return self._native.grid_shape(plane, spacing, region)

    def summary(self) -> str:
        """The CLI's summary of the solve."""
        return self._native.summary()

    # Files --------------------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> None:
        """Writes the solution as a ``.radsol`` (atomically); unfinished ones can be resumed."""
        self._native.save(os.fspath(path))

    def to_bytes(self) -> bytes:
        """The ``.radsol`` file as bytes."""
        return self._native.to_bytes()

    @staticmethod
    def from_bytes(data: bytes, name: str = "solution") -> "Session":
        """A session from ``.radsol`` bytes (finished, or going on where it stopped)."""
        return Session(_radiosity.Session.from_bytes(data, name))

    def export(
        self,
        path: str | os.PathLike,
        exposure: str | float = "auto",
        *,
        shading: str | None = None,
        ambient: bool = True,
        lightmap: bool = False,
        texels_per_metre: float = 128.0,
        lightmap_padding: int = 2,
    ) -> dict[str, Any]:
        """Bakes the solution into a ``.glb`` or ``.ply`` with vertex colours, as ``radiosity
        export`` does; ``lightmap=True`` also bakes an atlas (``PATH.lightmap.exr``, and in a
        ``.glb`` the lightmap on TEXCOORD_1 as an embedded sRGB PNG). Returns what was written:
        counts, the exposure scale, and the atlas's size, charts, fill rate and seam mismatch."""
        return self._native.export(
            os.fspath(path), str(exposure), shading, ambient, lightmap, texels_per_metre, lightmap_padding
        )

    def close(self) -> None:
        """Frees the mesh and solution."""
        self._native.close()

    @property
    def closed(self) -> bool:
        return self._native.closed

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        return repr(self._native)

    def __reduce__(self):
        return (Session.from_bytes, (self.to_bytes(), self._name))


def _with_tqdm(session: Session, timeout: float | None, interval: float) -> str:
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("progress=True needs tqdm (pip install tqdm)") from None
    with tqdm(total=100, unit="%", desc=f"solve {session.name}") as bar:

        def update(p: dict) -> None:
            done = 100.0 * (1.0 - min(1.0, float(p["unshot_fraction"])))
            if p["iteration"] == 0:
                done = 0.0
            bar.n = round(done, 2)
            bar.set_postfix(iteration=p["iteration"], stage=p["stage"] or "")
            bar.refresh()

        return session._native.run(update, timeout, interval)


def load(spec: str | os.PathLike, size: int | None = None) -> Scene | Session:
    """A scene file (.toml, .json), a mesh file (.obj, .gltf, .glb), a built-in scene name
    (see :func:`builtin_scenes`), or a saved solution (.radsol, returned as a solved
    :class:`Session`). ``size``: a generated scene's element count, or any other scene's
    target element count for its uniform mesh."""
    spec = os.fspath(spec)
    if spec.endswith(".radsol"):
        return load_solution(spec)
    return Scene(_radiosity.Scene.load(spec, size))


def load_solution(path: str | os.PathLike) -> Session:
    """A saved solution (``.radsol``): finished, or an unfinished solve that ``run`` goes on with."""
    return Session(_radiosity.Session.load(os.fspath(path)))


Scene.solve.__doc__ = Scene.solve.__doc__.replace("{settings}", _settings_doc().lstrip())
