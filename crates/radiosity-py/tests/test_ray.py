"""radiosity.ray on a local Ray instance: every distributed result equals the local one."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import need

ray = need("ray")

import radiosity  # noqa: E402
import radiosity.ray as rray  # noqa: E402


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def orbit(n):
    return [
        radiosity.Camera((0.278 + 0.3 * np.sin(a), 0.3, -0.8 + 0.2 * np.cos(a)), (0.278, 0.25, 0.28), name=f"orbit {i}")
        for i, a in enumerate(np.linspace(0, 1, n))
    ]


def test_eight_frames_on_ray_equal_eight_local_renders(cornell):
    cameras = orbit(8)
    frames = rray.render_frames(cornell, cameras, width=48, height=48)
    assert len(frames) == 8
    for camera, frame in zip(cameras, frames):
        np.testing.assert_array_equal(frame, cornell.render(camera, width=48, height=48))


def test_a_task_whose_worker_dies_is_retried_and_the_run_completes(cornell, tmp_path):
    cameras = ["front", "corner", "front"]
    env = {"env_vars": {"RADIOSITY_RAY_CRASH_ONCE": str(tmp_path)}}
    frames = rray.render_frames(cornell, cameras, runtime_env=env, width=32, height=32)
    # Each task killed its worker once (a marker per task) and was run again by Ray.
    assert len(list(tmp_path.iterdir())) == 3
    for camera, frame in zip(cameras, frames):
        np.testing.assert_array_equal(frame, cornell.render(camera, width=32, height=32))


def test_a_grid_in_tiles_equals_the_whole_grid(cornell):
    whole = cornell.grid("y=0.15", 0.05, gather_rays=16)
    tiled = rray.grid_tiles(cornell, "y=0.15", 0.05, rows_per_tile=3, gather_rays=16)
    for key in ("points", "illuminance", "direct", "luminance", "inside", "u", "v"):
        np.testing.assert_array_equal(tiled[key], whole[key], err_msg=key)


def test_a_sweep_of_reflectances_equals_local_solves():
    def make(rho):
        d = radiosity.load("cornell-box").to_dict()
        for m in d["material"]:
            if m["name"] == "white":
                m["reflectance"] = [rho, rho, rho]
        return radiosity.Scene.from_dict(d)

    params = [0.3, 0.6]
    settings = {"max_iterations": 40}
    results = rray.sweep(make, params, settings=settings, cameras=["front"], image={"width": 16, "height": 16})
    for p, r in zip(params, results):
        local = make(p).solve(**settings)
        assert r["params"] == p
        np.testing.assert_array_equal(r["radiosity"], local.radiosity)
        np.testing.assert_array_equal(r["images"][0], local.render("front", width=16, height=16))
    # More reflective walls keep more light in the box.
    assert results[1]["radiosity"].mean() > results[0]["radiosity"].mean()


def test_solve_many_returns_solutions_that_load():
    scenes = [(radiosity.load("cornell-box"), {"max_iterations": 10}), radiosity.load("mug-in-a-box").with_settings(max_iterations=10)]
    results = rray.solve_many(scenes, keep_solutions=True)
    for (scene, r) in zip([scenes[0][0].with_settings(max_iterations=10), scenes[1]], results):
        np.testing.assert_array_equal(radiosity.Session.from_bytes(r["solution"]).radiosity, r["radiosity"])
        np.testing.assert_array_equal(r["radiosity"], scene.solve().radiosity)
