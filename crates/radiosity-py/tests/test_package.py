"""The Python package against independent values: closed forms, the CLI's own files (read by
OpenEXR and the csv module), pickling and file round trips, and located errors."""

from __future__ import annotations

import csv
import json
import pickle
import struct
import threading
import time
import warnings

import numpy as np
import pytest

import radiosity
from conftest import inward_box, need, ticking


@pytest.mark.parametrize("solver", ["progressive", "jacobi", "gauss-seidel"])
def test_furnace_from_numpy_arrays_gives_e_over_one_minus_rho(solver):
    rho, e = 0.6, 2.0
    vertices, faces = inward_box(1.0, cells=2)
    scene = radiosity.Scene.from_arrays(vertices, faces, reflectance=rho, emission=e)
    session = scene.solve(solver=solver, element_size=0.2, patch_size=0.4, threshold=1e-6)
    assert session.status == "finished"
    b = session.radiosity
    assert b.dtype == np.float32 and b.shape == (session.counts["elements"], 3)
    expected = e / (1 - rho)
    # Ray-cast rows of a convex closed box sum to 1 (point-to-polygon factors tile the
    # receiver's hemisphere), so B is uniform; 0.2 % covers f32 accumulation, as in the Rust
    # furnace test.
    assert np.abs(b - expected).max() / expected < 2e-3
    # Energy: everything emitted is absorbed in a closed box, up to the same tolerance, and
    # no ray from inside finds an opening.
    energy = session.energy
    assert abs(energy["absorbed_fraction"] - 1.0) < 2e-3
    assert energy["escaped_fraction"] == 0.0 and energy["warning"] is None
    areas = session.areas
    assert abs(areas.sum() - 6.0) < 1e-4


def test_image_equals_the_cli_exr_bit_for_bit(cornell, cli, tmp_path):
    OpenEXR = need("OpenEXR")

    image = cornell.render()
    assert image.shape == (512, 512, 3) and image.dtype == np.float32
    out = tmp_path / "cornell.exr"
    cli("render", "cornell-box", "-o", str(out), "--quiet")
    with OpenEXR.File(str(out)) as f:
        channels = f.channels()
        if "RGB" in channels:
            exr = channels["RGB"].pixels
        else:
            exr = np.stack([channels[c].pixels for c in "RGB"], axis=-1)
    assert exr.dtype == np.float32 and exr.shape == image.shape
    # Same library, same settings, same seed: the same float32 pixels.
    np.testing.assert_array_equal(image, exr)


def test_an_open_scene_escapes_one_minus_the_analytic_form_factor():
    # A 1 m square lamp (E = 1, ρ = 0) 1 m above a black 1 m square floor: the floor receives
    # F = 0.19982 of the lamp's power (parallel unit squares at unit distance, Howell's
    # catalogue C-11) and absorbs it all; the rest leaves through the open sides.
    vertices = np.array(
        [[0, 1, 0], [1, 1, 0], [1, 1, 1], [0, 1, 1], [0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]], dtype=float
    )
    faces = np.array([[0, 1, 2, 3], [4, 5, 6, 7]])
    lamp_down = np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])
    assert lamp_down[1] < 0
    scene = radiosity.Scene.from_arrays(vertices, faces, reflectance=0.0, emission=np.array([[1.0] * 3, [0.0] * 3]))
    energy = scene.solve(element_size=0.1, patch_size=0.1, threshold=1e-6).energy
    f = 0.19982
    # Ray-cast form factors of 0.1 m elements match the catalogue to about 0.5 %; the opening
    # rays are stratified samples of the lamp's hemisphere (≥ 4 per element over 100
    # elements), good to about 1 % of the emitted power.
    assert abs(energy["absorbed_fraction"] - f) < 0.005
    assert abs(energy["escaped_fraction"] - (1 - f)) < 0.01


def test_a_python_camera_equal_to_a_named_one_gives_the_same_image(cornell):
    front = next(c for c in cornell.cameras if c.name == "front")
    mine = radiosity.Camera(front.position, front.look_at, front.up, front.fov_deg, name="mine")
    a = cornell.render("front", width=64, height=48)
    b = cornell.render(mine, width=64, height=48)
    assert a.shape == (48, 64, 3)
    np.testing.assert_array_equal(a, b)


def test_every_render_mode_gives_a_finite_image(cornell):
    for mode in radiosity.render_modes:
        image, error = cornell.render("front", mode=mode, width=24, height=24, spp=4, gather_rays=8, with_error=True)
        assert image.shape == (24, 24, 3) and np.isfinite(image).all() and image.max() > 0, mode
        assert (error is None) == (mode in ("radiosity", "whitted")), (mode, error)


def test_grid_equals_the_cli_csv(cornell, cli, tmp_path):
    out = tmp_path / "g.csv"
    cli("grid", "cornell-box", "--plane", "y=0.1", "--spacing", "0.1", "-o", str(out), "--quiet")
    with open(out, newline="") as f:
        rows = list(csv.reader(f))[1:]
    csv_values = np.array([[float(x) for x in r] for r in rows], dtype=np.float64)
    g = cornell.grid("y=0.1", 0.1)
    n = g["illuminance"].shape[0] * g["illuminance"].shape[1]
    assert len(rows) == n
    # The CSV prints each f32 in its shortest round-trip form, so parsing gives the same f32.
    np.testing.assert_array_equal(np.float32(csv_values[:, 0:3]), g["points"].reshape(n, 3))
    np.testing.assert_array_equal(np.float32(csv_values[:, 3:6]), g["illuminance"].reshape(n, 3))
    np.testing.assert_array_equal(np.float32(csv_values[:, 6]), g["luminance"].reshape(n))
    assert g["units"] in ("W/m^2", "lx")


def test_grid_bands_stack_to_the_whole_grid(cornell):
    whole = cornell.grid("y=0.2", 0.1, gather_rays=16)
    cols, rows = cornell.grid_shape("y=0.2", 0.1)
    assert whole["illuminance"].shape == (rows, cols, 3)
    bands = [cornell.grid("y=0.2", 0.1, gather_rays=16, rows=(a, a + 2)) for a in range(0, rows, 2)]
    stacked = np.concatenate([b["illuminance"] for b in bands], axis=0)
    np.testing.assert_array_equal(stacked, whole["illuminance"])


def test_progress_callback_is_called_and_false_stops_the_solve():
    calls = []

    def progress(p):
        calls.append(p)
        return False if p["iteration"] >= 5 else None

    session = radiosity.load("cornell-box").session(element_size=0.02)
    status = session.run(progress=progress, interval=0.001)
    assert calls, "the progress callback was never called"
    assert {"iteration", "unshot_fraction", "elements", "stage", "seconds"} <= calls[0].keys()
    assert status == "cancelled"
    stopped_at = session.iteration
    assert stopped_at >= 5
    # The partial solution is kept, and running again goes on from it.
    assert session.radiosity.max() > 0
    assert session.run() == "finished"
    assert session.iteration > stopped_at


def test_an_exception_in_the_callback_stops_the_solve_and_is_raised():
    session = radiosity.load("cornell-box").session()

    def progress(p):
        raise ValueError("stop here")

    with pytest.raises(ValueError, match="stop here"):
        session.run(progress=progress, interval=0.001)
    assert session.status == "cancelled"


def test_the_gil_is_released_and_cancel_works_from_another_thread():
    session = radiosity.load("cornell-box").session(element_size=0.015, threshold=1e-6)
    timer = threading.Timer(0.5, session.cancel)
    timer.start()
    t = time.time()
    with ticking() as ticks:
        status = session.run()
    assert status == "cancelled"
    assert time.time() - t < 30
    # Python ran in the other thread while the solve worked.
    assert ticks[0] > 50


def test_keyboard_interrupt_stops_the_solve_and_keeps_the_work():
    import _thread

    session = radiosity.load("cornell-box").session(element_size=0.015, threshold=1e-6)
    timer = threading.Timer(0.5, _thread.interrupt_main)
    timer.start()
    with pytest.warns(UserWarning, match="interrupted"):
        status = session.run()
    assert status == "cancelled"
    assert session.iteration > 0 and session.radiosity.max() > 0


def test_step_by_step_equals_run():
    a = radiosity.load("cornell-box").session(max_iterations=30)
    while a.step() == "running":
        pass
    b = radiosity.load("cornell-box").session(max_iterations=30)
    b.run()
    assert a.iteration == b.iteration == 30
    np.testing.assert_array_equal(a.radiosity, b.radiosity)


def test_a_dict_scene_solves_as_the_built_in_one():
    builtin = radiosity.load("cornell-box")
    from_dict = radiosity.Scene.from_dict(builtin.to_dict())
    a = builtin.solve(max_iterations=50)
    b = from_dict.solve(max_iterations=50)
    np.testing.assert_array_equal(a.radiosity, b.radiosity)
    assert from_dict.settings == builtin.settings


def test_settings_are_keyword_arguments_with_the_scene_files_names_and_defaults():
    keys = [k for k, _, _ in radiosity.options()]
    defaults = radiosity.default_settings()
    assert set(keys) <= set(defaults)
    # A scene without its own settings takes the scene file's defaults.
    vertices, faces = inward_box()
    scene = radiosity.Scene.from_arrays(vertices, faces, 0.5, 1.0)
    assert scene.settings == defaults
    with pytest.warns(UserWarning, match="patch size raised"):
        s = scene.with_settings(solver="jacobi", element_size=0.5)
    assert s.settings["solver"] == "jacobi" and s.settings["patch_size"] == 0.5
    assert "element_size" in radiosity.Scene.solve.__doc__
    session = s.session()
    assert session.settings["solver"] == "jacobi"


def test_save_load_and_pickle_round_trips(cornell, tmp_path):
    path = tmp_path / "c.radsol"
    cornell.save(path)
    loaded = radiosity.load(path)
    assert isinstance(loaded, radiosity.Session) and loaded.status == "finished"
    np.testing.assert_array_equal(loaded.radiosity, cornell.radiosity)
    again = pickle.loads(pickle.dumps(cornell))
    np.testing.assert_array_equal(again.radiosity, cornell.radiosity)
    np.testing.assert_array_equal(again.render(width=32, height=32), cornell.render(width=32, height=32))
    scene = pickle.loads(pickle.dumps(radiosity.load("cornell-box")))
    assert scene.to_dict() == radiosity.load("cornell-box").to_dict()


def test_an_unfinished_solve_resumes_to_the_uninterrupted_answer(tmp_path):
    full = radiosity.load("cornell-box").solve(max_iterations=60)
    part = radiosity.load("cornell-box").session(max_iterations=60)
    for _ in range(20):
        part.step()
    part.save(tmp_path / "part.radsol")
    resumed = radiosity.load_solution(tmp_path / "part.radsol")
    assert resumed.status == "running"
    resumed.run()
    # Progressive refinement resumes bit for bit (the session's own guarantee).
    np.testing.assert_array_equal(resumed.radiosity, full.radiosity)


def test_export_writes_a_gltf_with_the_display_mesh(cornell, tmp_path):
    path = tmp_path / "c.glb"
    cornell.export(path)
    data = path.read_bytes()
    magic, version, length = struct.unpack("<4sII", data[:12])
    assert magic == b"glTF" and version == 2 and length == len(data)
    chunk_length, chunk_type = struct.unpack("<II", data[12:20])
    assert chunk_type == 0x4E4F534A  # JSON
    gltf = json.loads(data[20 : 20 + chunk_length])
    mesh = cornell.display_mesh()
    position = gltf["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    assert gltf["accessors"][position]["count"] == len(mesh["vertices"])
    assert mesh["triangles"].max() < len(mesh["vertices"])
    assert mesh["triangles"].dtype == np.uint32


def test_a_lightmapped_export_equals_the_cli_one(cornell, cli, tmp_path):
    OpenEXR = need("OpenEXR")
    mine = tmp_path / "mine.glb"
    report = cornell.export(mine, lightmap=True, texels_per_metre=32)
    assert report["vertices"] > 0 and 0 < report["fill_rate"] <= 1
    theirs = tmp_path / "theirs.glb"
    cli("export", "cornell-box", "-o", str(theirs), "--lightmap", "--texels-per-metre", "32", "--quiet")
    # One library bake of the same solve: the same bytes, and the same atlas pixels.
    assert mine.read_bytes() == theirs.read_bytes()
    with OpenEXR.File(str(report["lightmap"])) as a, OpenEXR.File(str(theirs.with_suffix(".lightmap.exr"))) as b:
        pa, pb = a.channels(), b.channels()
        for key in pa:
            np.testing.assert_array_equal(pa[key].pixels, pb[key].pixels)
    with pytest.raises(radiosity.RadiosityError, match=r"\.glb"):
        cornell.export(tmp_path / "x.fbx")


def test_display_mesh_holds_the_element_values_when_flat(cornell):
    mesh = cornell.display_mesh(shading="flat", ambient=False)
    # Flat: each element its own vertices, so every displayed value is some element's B.
    b = {tuple(row) for row in cornell.radiosity.tolist()}
    values = {tuple(row) for row in mesh["radiosity"].tolist()}
    assert values <= b


def test_errors_carry_the_file_line_and_column(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        '[[material]]\nname = "wall"\nreflectance = [0.5, 1.5, 0.5]\n\n'
        '[[object]]\nmaterial = "wall"\nshape = { type = "quad", corner = [0,0,0], edge_u = [1,0,0], edge_v = [0,0,1] }\n'
    )
    with pytest.raises(radiosity.SceneError, match=r"bad\.toml:3:\d+.*reflectance"):
        radiosity.load(path)
    with pytest.raises(radiosity.SceneError, match="unknown built-in scene"):
        radiosity.load("no-such-scene")


def test_array_errors_name_the_array_and_index():
    vertices, faces = inward_box()
    rho = np.full((6, 3), 0.5)
    rho[3, 1] = 1.2
    with pytest.raises(radiosity.SceneError, match=r"reflectance\[3, 1\] = 1\.2"):
        radiosity.Scene.from_arrays(vertices, faces, rho, 1.0)
    bad = faces.copy()
    bad[2, 0] = 99
    with pytest.raises(radiosity.SceneError, match=r"faces\[2\] refers to vertex 99"):
        radiosity.Scene.from_arrays(vertices, bad, 0.5, 1.0)
    v = vertices.copy()
    v[5, 2] = np.nan
    with pytest.raises(radiosity.SceneError, match=r"vertices\[5, 2\] is NaN"):
        radiosity.Scene.from_arrays(v, faces, 0.5, 1.0)
    flat = vertices.copy()
    flat[faces[0]] = flat[faces[0][0]]
    with pytest.raises(radiosity.SceneError, match=r"faces\[0\]"):
        radiosity.Scene.from_arrays(flat, faces, 0.5, 1.0)


def test_setting_errors_name_the_setting():
    scene = radiosity.load("cornell-box")
    with pytest.raises(radiosity.SceneError, match="unknown setting `element_sise`"):
        scene.solve(element_sise=0.1)
    with pytest.raises(radiosity.SceneError, match="solver"):
        scene.session(solver="magic")
    with pytest.raises(radiosity.SceneError, match="element_size"):
        scene.session(element_size=-1.0)
    solved = scene.solve(max_iterations=1)
    with pytest.raises(radiosity.RadiosityError, match="width"):
        solved.render(width=0)
    with pytest.raises(radiosity.SceneError, match="mode"):
        solved.render(mode="cartoon")


def test_context_manager_frees_the_session():
    with radiosity.load("cornell-box").session(max_iterations=1) as s:
        s.run()
        assert not s.closed
    assert s.closed
    with pytest.raises(RuntimeError, match="closed"):
        _ = s.radiosity
    assert "closed" in repr(s)


def test_reprs_say_what_they_hold(cornell):
    assert "cornell-box" in repr(radiosity.load("cornell-box"))
    text = repr(cornell)
    assert "elements" in text and "finished" in text


def test_scene_render_traces_without_a_solve():
    image = radiosity.load("cornell-box").render("front", mode="whitted", width=16, height=16)
    assert image.shape == (16, 16, 3) and image.max() > 0
    with pytest.raises(radiosity.SceneError, match="needs a solution"):
        radiosity.load("cornell-box").render(mode="radiosity")


def test_progress_true_draws_a_tqdm_bar(capsys):
    need("tqdm")
    session = radiosity.load("cornell-box").solve(progress=True, max_iterations=40)
    assert session.iteration == 40
    # tqdm writes its bar to stderr: the description and the percentage sign show it ran.
    err = capsys.readouterr().err
    assert "solve cornell-box" in err and "%" in err


def test_rendering_releases_the_gil(cornell):
    with ticking() as ticks:
        cornell.render("front", mode="gather", width=96, height=96, gather_rays=32)
    assert ticks[0] > 20


def test_a_reflectance_change_goes_on_to_the_fresh_solve_of_the_new_scene():
    settings = dict(element_size=0.14, patch_size=0.14, threshold=1e-5)
    scene = radiosity.load("cornell-box")
    session = scene.solve(**settings)
    before = session.iteration
    assert session.set_reflectance("red", (0.2, 0.05, 0.05)) > 0
    assert session.status == "running"
    assert session.run() == "finished" and session.iteration > before
    # The independent twin: the scene with the new ρ (through its dict) solved from zero on
    # the same mesh and seeded form factors; both left under 1e-5 of the power unshot, they
    # agree far within the 1e-3 of the peak B asserted.
    d = scene.to_dict()
    next(m for m in d["material"] if m["name"] == "red")["reflectance"] = [0.2, 0.05, 0.05]
    fresh = radiosity.Scene.from_dict(d).solve(**settings)
    assert np.abs(session.radiosity - fresh.radiosity).max() <= 1e-3 * fresh.radiosity.max()
    with pytest.raises(radiosity.SceneError, match="reflectance"):
        session.set_reflectance("red", 1.5)
    with pytest.raises(radiosity.SceneError, match="unknown material"):
        session.set_reflectance("marble", 0.5)
