//! End-to-end: the binary renders built-in scenes and reports bad input with a non-zero exit.

use std::process::Command;

fn radiosity() -> Command {
    Command::new(env!("CARGO_BIN_EXE_radiosity"))
}

/// Mean 8-bit channel value of a PNG, checking its size.
fn mean_brightness(path: &std::path::Path, width: u32, height: u32) -> f64 {
    let img = image::open(path).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (width, height));
    img.pixels()
        .map(|p| p.0.iter().map(|&c| c as f64).sum::<f64>() / 3.0)
        .sum::<f64>()
        / (width * height) as f64
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("radiosity-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn renders_the_cornell_box_with_a_plausible_image() {
    let dir = temp_dir("cornell");
    let out = dir.join("box.png");
    let status = radiosity()
        .args([
            "render",
            "cornell-box",
            "--width",
            "96",
            "--height",
            "64",
            "--element-size",
            "0.06",
            "--quiet",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(
        stdout.contains("elements") && stdout.contains("energy"),
        "summary: {stdout}"
    );
    let mean = mean_brightness(&out, 96, 64);
    // Not black, not saturated: a lit room under auto exposure.
    assert!(mean > 20.0 && mean < 235.0, "mean {mean}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn renders_every_camera_of_the_mug_scene_from_one_solve() {
    let dir = temp_dir("mug");
    let out = dir.join("mug.png");
    let status = radiosity()
        .args([
            "render",
            "mug-in-a-box",
            "--camera",
            "all",
            "--width",
            "48",
            "--height",
            "48",
            "--quiet",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    for name in ["mug-front.png", "mug-close-up.png"] {
        let mean = mean_brightness(&dir.join(name), 48, 48);
        // Each camera is inside the room and sees lit front faces.
        assert!(mean > 20.0 && mean < 235.0, "{name}: mean {mean}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_scene_file_exits_non_zero_with_file_and_line() {
    let dir = temp_dir("bad");
    let scene = dir.join("bad.toml");
    std::fs::write(
        &scene,
        "[[material]]\nname = \"white\"\nreflectance = [0.5, 1.5, 0.5]\nemission = [1, 1, 1]\n",
    )
    .unwrap();
    let out = radiosity().arg("render").arg(&scene).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml:3:") && err.contains("reflectance"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unknown_scene_and_bad_options_are_errors() {
    let out = radiosity().args(["render", "no-such-scene"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cornell-box"));
    let out = radiosity()
        .args(["render", "cornell-box", "--element-size=-1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("element_size"));
    let out = radiosity()
        .args(["render", "cornell-box", "--solver", "magic"])
        .output()
        .unwrap();
    assert!(!out.status.success());
}

#[test]
fn every_render_mode_makes_a_plausible_image() {
    let dir = temp_dir("modes");
    for mode in ["radiosity", "indirect", "gather", "whitted", "path"] {
        let out = dir.join(format!("{mode}.png"));
        let status = radiosity()
            .args([
                "render",
                "cornell-specular",
                "--render",
                mode,
                "--width",
                "40",
                "--height",
                "40",
            ])
            .args([
                "--element-size",
                "0.08",
                "--spp",
                "16",
                "--gather-rays",
                "16",
                "--quiet",
                "-o",
            ])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            status.status.success(),
            "{mode}: {}",
            String::from_utf8_lossy(&status.stderr)
        );
        let mean = mean_brightness(&out, 40, 40);
        assert!(mean > 20.0 && mean < 235.0, "{mode}: mean {mean}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn gallery_writes_every_picture_and_an_index() {
    let dir = temp_dir("gallery");
    let status = radiosity()
        .arg("gallery")
        .arg(&dir)
        .args(["--width", "24", "--height", "24", "--spp", "4", "--gather-rays", "4"])
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    let images: Vec<&str> = html
        .split("<img src=\"")
        .skip(1)
        .map(|s| &s[..s.find('"').unwrap()])
        .collect();
    // Ambient comparison (3), mug pair (2), bounces (8), flat/Gouraud (2), modes (5), meshing (8),
    // specular (4).
    assert_eq!(images.len(), 33, "{images:?}");
    for img in images {
        assert!(dir.join(img).exists(), "{img}");
    }
    for section in [
        "Bounce by bounce",
        "Flat vs Gouraud",
        "Render modes",
        "Meshing problems and fixes",
        "Radiosity vs ray tracing",
    ] {
        assert!(html.contains(section), "{section}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn adaptive_meshing_reports_elements_per_level_and_draws_the_mesh() {
    let dir = temp_dir("adaptive");
    let (plain, meshed) = (dir.join("plain.png"), dir.join("meshed.png"));
    for (out, extra) in [(&plain, None), (&meshed, Some("--show-mesh"))] {
        let mut cmd = radiosity();
        cmd.args([
            "render",
            "cornell-box",
            "--meshing",
            "adaptive",
            "--element-size",
            "0.1",
        ])
        .args(["--width", "64", "--height", "64", "--quiet", "-o"])
        .arg(out);
        if let Some(flag) = extra {
            cmd.arg(flag);
        }
        let status = cmd.output().unwrap();
        assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
        assert!(String::from_utf8_lossy(&status.stdout).contains("per level"));
    }
    // Mesh lines darken some pixels and brighten none.
    let (a, b) = (
        image::open(&plain).unwrap().to_rgb8(),
        image::open(&meshed).unwrap().to_rgb8(),
    );
    let sum = |p: &image::Rgb<u8>| p.0.iter().map(|&c| c as u32).sum::<u32>();
    let darker = a.pixels().zip(b.pixels()).filter(|(p, q)| sum(q) < sum(p)).count();
    assert!(darker > 100, "{darker} pixels darkened");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn discontinuity_meshing_renders_with_the_mesh_overlay() {
    let dir = temp_dir("discontinuity");
    for meshing in ["discontinuity", "discontinuity-adaptive"] {
        let out = dir.join(format!("{meshing}.png"));
        let status = radiosity()
            .args([
                "render",
                "cornell-box",
                "--meshing",
                meshing,
                "--element-size",
                "0.1",
                "--show-mesh",
            ])
            .args(["--width", "48", "--height", "48", "--quiet", "-o"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
        assert!(out.exists());
        let stdout = String::from_utf8_lossy(&status.stdout);
        assert!(stdout.contains(meshing), "{stdout}");
        if meshing == "discontinuity-adaptive" {
            assert!(stdout.contains("per level"), "{stdout}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn vertex_radiosity_flag_switches_gouraud_values_and_rejects_unknown_names() {
    let dir = temp_dir("vertex-radiosity");
    let mut images = Vec::new();
    for mode in ["average", "gather"] {
        let out = dir.join(format!("{mode}.png"));
        let status = radiosity()
            .args([
                "render",
                "cornell-box",
                "--element-size",
                "0.1",
                "--vertex-radiosity",
                mode,
            ])
            .args(["--width", "48", "--height", "48", "--quiet", "-o"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
        images.push(image::open(&out).unwrap().to_rgb8());
    }
    // Gathered vertex values differ from averaged ones (most at borders and corners).
    let differing = images[0]
        .pixels()
        .zip(images[1].pixels())
        .filter(|(p, q)| p != q)
        .count();
    assert!(differing > 100, "{differing} pixels differ");
    let status = radiosity()
        .args(["render", "cornell-box", "--vertex-radiosity", "nearest", "-o"])
        .arg(dir.join("x.png"))
        .output()
        .unwrap();
    assert!(!status.status.success());
    assert!(String::from_utf8_lossy(&status.stderr).contains("gather"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn quadratic_shading_renders_and_refines_adaptively() {
    let dir = temp_dir("quadratic");
    let run = |shading: &str| {
        let out = dir.join(format!("{shading}.png"));
        let output = radiosity()
            .args([
                "render",
                "cornell-box",
                "--element-size",
                "0.12",
                "--meshing",
                "adaptive",
                "--vertex-radiosity",
                "gather",
                "--shading",
                shading,
            ])
            .args(["--width", "48", "--height", "48", "-o"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        let stdout = String::from_utf8_lossy(&output.stdout).to_string();
        (image::open(&out).unwrap().to_rgb8(), stdout)
    };
    let (gouraud, gouraud_out) = run("gouraud");
    let (quadratic, quadratic_out) = run("quadratic");
    assert!(quadratic_out.contains("quadratic shading"), "{quadratic_out}");
    // Same start mesh, different criterion: the summaries' element counts differ, and so do
    // the images.
    let elements = |s: &str| {
        s.lines()
            .find(|l| l.starts_with("mesh:"))
            .and_then(|l| l.split_whitespace().nth(1).map(str::to_string))
            .unwrap_or_default()
    };
    assert_ne!(
        elements(&gouraud_out),
        elements(&quadratic_out),
        "{gouraud_out}\n{quadratic_out}"
    );
    let differing = gouraud.pixels().zip(quadratic.pixels()).filter(|(p, q)| p != q).count();
    assert!(differing > 100, "{differing} pixels differ");
    std::fs::remove_dir_all(&dir).ok();
}

/// A 4 m × 3 m room lit by a 1000 cd point light: a photometric scene.
const OFFICE: &str = r#"
[settings]
element_size = 0.5
patch_size = 1.0

[[material]]
name = "wall"
reflectance = [0.6, 0.6, 0.6]

[[object]]
name = "room"
material = "wall"
shape = { type = "box", min = [0, 0, 0], max = [4, 2.8, 3], inside = true }

[[light]]
type = "point"
name = "bulb"
position = [2, 2.5, 1.5]
candela = 1000
"#;

#[test]
fn grid_writes_a_csv_in_lux_a_png_and_prints_the_summary() {
    let dir = temp_dir("grid");
    let scene = dir.join("office.toml");
    std::fs::write(&scene, OFFICE).unwrap();
    let csv = dir.join("office.csv");
    let png = dir.join("office.png");
    let out = radiosity()
        .arg("grid")
        .arg(&scene)
        .args([
            "--plane",
            "y=0.8",
            "--spacing",
            "0.5",
            "--gather-rays",
            "64",
            "--quiet",
            "-o",
        ])
        .arg(&csv)
        .arg("--png")
        .arg(&png)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("illuminance:") && stdout.contains(" lx") && stdout.contains("U0 = min/mean"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().ends_with(",illuminance [lx]"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // 8 × 6 points over the room's 4 m × 3 m floor plan.
    assert_eq!(rows.len(), 48);
    for r in &rows {
        assert_eq!(r.len(), 7);
        assert_eq!(r[1], 0.8);
        // Direct light alone: I cos θ / r² = 1000 · 1.7 / r³. The closed room (ρ = 0.6) adds
        // interreflected light, most in the corners where direct light is weakest.
        let d2 = (r[0] - 2.0).powi(2) + 1.7f64.powi(2) + (r[2] - 1.5).powi(2);
        let direct = 1000.0 * 1.7 / d2.powf(1.5);
        assert!(
            r[6] > direct * (1.0 - 1e-5) && r[6] < 10.0 * direct,
            "{r:?}: direct {direct}"
        );
    }
    let img = image::open(&png).unwrap();
    assert!(img.width() > 300 && img.height() > 200);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn solve_then_render_solution_matches_a_direct_render_and_exports() {
    let dir = temp_dir("radsol");
    let sol = dir.join("box.radsol");
    let common = [
        "--element-size",
        "0.12",
        "--patch-size",
        "0.25",
        "--threshold",
        "0.05",
        "--quiet",
    ];
    let image = ["--width", "40", "--height", "32", "--supersampling", "1"];
    let out = radiosity()
        .args(["solve", "cornell-box"])
        .args(common)
        .arg("-o")
        .arg(&sol)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("box.radsol"));

    let (from_file, direct) = (dir.join("file.exr"), dir.join("direct.exr"));
    let out = radiosity()
        .args(["render", "--solution"])
        .arg(&sol)
        .args(image)
        .arg("-o")
        .arg(&from_file)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = radiosity()
        .args(["render", "cornell-box"])
        .args(common)
        .args(image)
        .arg("-o")
        .arg(&direct)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Linear EXR pixels, bit for bit.
    let a = image::open(&from_file).unwrap().to_rgb32f();
    let b = image::open(&direct).unwrap().to_rgb32f();
    assert_eq!(a.dimensions(), (40, 32));
    assert!(a.as_raw().iter().any(|x| *x > 0.0));
    assert_eq!(a.as_raw(), b.as_raw());

    // Exports, from the solution and from a scene solved on the spot.
    let glb = dir.join("box.glb");
    let out = radiosity()
        .arg("export")
        .arg(&sol)
        .arg("-o")
        .arg(&glb)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(&std::fs::read(&glb).unwrap()[..4], b"glTF");
    let ply = dir.join("box.ply");
    let out = radiosity()
        .args(["export", "cornell-box"])
        .args(common)
        .arg("-o")
        .arg(&ply)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        std::fs::read(&ply)
            .unwrap()
            .starts_with(b"ply\nformat binary_little_endian 1.0\n")
    );

    // Solve options with a saved solution, and a truncated file, are errors.
    let out = radiosity()
        .args(["render", "--solver", "jacobi", "--solution"])
        .arg(&sol)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--solver"));
    let cut = dir.join("cut.radsol");
    let bytes = std::fs::read(&sol).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = radiosity().args(["render", "--solution"]).arg(&cut).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("truncated"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn grid_refuses_bad_planes_and_regions_before_solving() {
    for (args, message) in [
        (vec!["--plane", "w=1"], "the axis must be x, y or z"),
        (vec!["--plane", "y"], "expected AXIS=OFFSET"),
        (vec!["--plane", "y=high"], "the offset is not a number"),
        (vec!["--plane", "y=0.8", "--region", "0,0,1"], "expected four numbers"),
        (vec!["--plane", "y=0.8", "--spacing", "0"], "spacing must be a positive"),
    ] {
        let out = radiosity().args(["grid", "cornell-box"]).args(&args).output().unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?} should fail before the solve");
    }
}

#[test]
fn renders_the_generated_office_with_the_hierarchical_solver() {
    let dir = temp_dir("office");
    let out = dir.join("office.png");
    let output = radiosity()
        .args([
            "render", "office", "--size", "1500", "--width", "64", "--height", "48", "--quiet", "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(text.contains("hierarchical with"), "{text}");
    assert!(text.contains("hierarchy:") && text.contains("links"), "{text}");
    let gathered = |text: &str| -> u64 {
        let line = text
            .lines()
            .find(|l| l.starts_with("hierarchy:"))
            .expect("a hierarchy line");
        let before = line.split(" element–link pairs gathered").next().unwrap();
        before.rsplit(' ').next().unwrap().parse().expect("a pair count")
    };
    assert!(gathered(&text) > 0, "the final gather is on by default: {text}");
    // Lit by its ceiling panels: not black.
    assert!(mean_brightness(&out, 64, 48) > 10.0);
    let alone = radiosity()
        .args([
            "solve",
            "office",
            "--size",
            "1500",
            "--hierarchical-final-gather",
            "false",
            "--quiet",
            "-o",
        ])
        .arg(dir.join("alone.radsol"))
        .output()
        .unwrap();
    assert!(alone.status.success(), "{}", String::from_utf8_lossy(&alone.stderr));
    assert_eq!(gathered(&String::from_utf8_lossy(&alone.stdout)), 0);
    // Any scene takes the solver.
    let cornell = radiosity()
        .args([
            "solve",
            "cornell-box",
            "--solver",
            "hierarchical",
            "--hierarchical-epsilon",
            "0.2",
            "--quiet",
            "-o",
        ])
        .arg(dir.join("box.radsol"))
        .output()
        .unwrap();
    assert!(cornell.status.success(), "{}", String::from_utf8_lossy(&cornell.stderr));
    let bad = radiosity()
        .args(["render", "office", "--hierarchical-epsilon=-1"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("hierarchical_epsilon"));
}

/// The element count of a `mesh:` line.
fn meshed_elements(stdout: &str) -> usize {
    let line = stdout.lines().find(|l| l.starts_with("mesh:")).expect("a mesh line");
    line.split_whitespace()
        .nth(1)
        .unwrap()
        .parse()
        .expect("an element count")
}

#[test]
fn sizes_the_mesh_of_any_scene_to_an_element_count() {
    let dir = temp_dir("sized");
    let obj = dir.join("box.obj");
    let export = radiosity()
        .args(["export", "cornell-box", "-o"])
        .arg(&obj)
        .output()
        .unwrap();
    assert!(export.status.success(), "{}", String::from_utf8_lossy(&export.stderr));
    let solve = |scene: &std::ffi::OsStr, extra: &[&str]| {
        radiosity()
            .arg("solve")
            .arg(scene)
            .args(extra)
            .args(["--quiet", "-o"])
            .arg(dir.join("out.radsol"))
            .output()
            .unwrap()
    };
    for scene in [std::ffi::OsStr::new("cornell-box"), obj.as_os_str()] {
        let out = solve(scene, &["--size", "2500"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let n = meshed_elements(&String::from_utf8_lossy(&out.stdout));
        // The box's five equal walls step the count together, 2186 to 2636 elements near
        // 2500: the nearest is 5.4 % off (the library's test checks the search finds it).
        assert!((n as f64 / 2500.0 - 1.0).abs() < 0.12, "{scene:?}: {n} elements");
    }
    // Fewer than the surfaces allow: the coarsest mesh, and a warning saying so.
    let few = solve(obj.as_os_str(), &["--size", "3"]);
    assert!(few.status.success(), "{}", String::from_utf8_lossy(&few.stderr));
    assert!(meshed_elements(&String::from_utf8_lossy(&few.stdout)) >= 17);
    assert!(String::from_utf8_lossy(&few.stderr).contains("below what the scene's 17 surfaces allow"));
    // A large mesh for a solver that is not linear gets a note (one shot is enough to see it);
    // the default, `auto`, picks the hierarchical solver there itself.
    let large = solve(
        obj.as_os_str(),
        &["--size", "60000", "--max-iterations", "1", "--solver", "progressive"],
    );
    assert!(large.status.success(), "{}", String::from_utf8_lossy(&large.stderr));
    assert!(String::from_utf8_lossy(&large.stderr).contains("`--solver hierarchical` grows linearly"));
    for (args, says) in [
        (&["--size", "2500", "--element-size", "0.1"][..], "not both"),
        (&["--size", "0"][..], "out of range"),
    ] {
        let out = solve(obj.as_os_str(), args);
        assert!(!out.status.success(), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(says),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(out.stdout.is_empty(), "{args:?} should fail before preparing");
    }
}

/// Waits until `path` exists (a first checkpoint), at most 60 s.
fn wait_for(path: &std::path::Path, child: &mut std::process::Child) -> bool {
    let start = std::time::Instant::now();
    while start.elapsed() < std::time::Duration::from_secs(60) {
        if path.exists() {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return path.exists();
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    false
}

#[test]
fn a_killed_or_interrupted_solve_resumes_to_the_uninterrupted_answer() {
    use radiosity::export::solution::read;
    let dir = temp_dir("resume");
    let scene = ["solve", "cornell-box", "--element-size", "0.05", "--quiet"];
    let reference = dir.join("ref.radsol");
    let status = radiosity().args(scene).arg("-o").arg(&reference).status().unwrap();
    assert!(status.success());
    let reference = read(&reference).unwrap();
    assert!(reference.checkpoint.is_none());

    // SIGKILL after the first checkpoint: the file holds a whole earlier state.
    let killed = dir.join("killed.radsol");
    let mut child = radiosity()
        .args(scene)
        .args(["--checkpoint-every", "0.05", "-o"])
        .arg(&killed)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    assert!(wait_for(&killed, &mut child), "no checkpoint was written");
    child.kill().unwrap();
    child.wait().unwrap();
    let checkpoint = read(&killed).unwrap();
    if checkpoint.checkpoint.is_none() {
        eprintln!("the solve finished before it was killed: only the finished file is compared");
    }
    let done = dir.join("done.radsol");
    let out = radiosity()
        .args(["solve", "--quiet", "--resume"])
        .arg(&killed)
        .arg("-o")
        .arg(&done)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let done = read(&done).unwrap();
    assert!(done.checkpoint.is_none(), "the resumed solve finished");
    assert_eq!(done.solution.radiosity, reference.solution.radiosity, "bit for bit");
    assert_eq!(done.solution.stats.iterations, reference.solution.stats.iterations);

    // SIGINT once: the solve stops, keeps its work as an unfinished file and exits 130.
    let interrupted = dir.join("interrupted.radsol");
    let progress = dir.join("progress.radsol");
    let mut child = radiosity()
        .args(scene)
        .args(["--checkpoint-every", "0.05", "-o"])
        .arg(&progress)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    assert!(wait_for(&progress, &mut child));
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    if out.status.code() == Some(0) {
        eprintln!("the solve finished before the interrupt arrived");
    } else {
        assert_eq!(out.status.code(), Some(130), "{stdout}");
        assert!(stdout.contains("interrupted"), "{stdout}");
        let saved = read(&progress).unwrap();
        assert!(saved.checkpoint.is_some(), "an interrupted solve is saved unfinished");
        std::fs::rename(&progress, &interrupted).unwrap();
        let out = radiosity()
            .args(["solve", "--quiet", "--resume"])
            .arg(&interrupted)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let finished = read(&interrupted).unwrap();
        assert!(finished.checkpoint.is_none());
        assert_eq!(finished.solution.radiosity, reference.solution.radiosity, "bit for bit");
    }
    std::fs::remove_dir_all(&dir).ok();
}

// --- Nothing lost, nothing overwritten, no abort (issue 19) ---------------------------------

/// Names in `dir` that look like temporary files of the atomic writer.
fn temp_files(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".radiosity-tmp") || n.ends_with(".tmp"))
        .collect()
}

/// A quick image of the Cornell box: Whitted ray tracing needs no solve.
const QUICK_RENDER: &[&str] = &[
    "render",
    "cornell-box",
    "--render",
    "whitted",
    "--width",
    "64",
    "--height",
    "64",
    "--quiet",
];

#[test]
fn writing_to_dev_full_fails_and_leaves_no_temp_file() {
    if !std::path::Path::new("/dev/full").exists() {
        eprintln!("skipped: no /dev/full on this machine");
        return;
    }
    let dir = temp_dir("dev-full");
    for name in ["x.png", "x.exr", "x.hdr"] {
        let out = dir.join(name);
        std::os::unix::fs::symlink("/dev/full", &out).unwrap();
        let run = radiosity().args(QUICK_RENDER).arg("-o").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{name}: exit 0 writing to /dev/full");
        assert!(err.contains("No space left on device"), "{name}: {err}");
        // The OS error is printed once, not repeated by the message and its cause.
        assert_eq!(err.matches("os error").count(), 1, "{err}");
        assert!(!String::from_utf8_lossy(&run.stdout).contains("image:"));
        assert!(temp_files(&dir).is_empty(), "{:?}", temp_files(&dir));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_render_that_cannot_write_keeps_the_old_file_byte_identical() {
    // A file-size limit makes every write past 8 blocks fail with EFBIG, as a full disk fails
    // with ENOSPC; SIGXFSZ is ignored (inherited through exec) so that the write returns the
    // error instead of killing the process. The 64×64 float EXR (49 KiB of pixels) is larger
    // than the limit in either unit `ulimit -f` may use (512 or 1024 bytes).
    let dir = temp_dir("keep");
    let keep = dir.join("keep.exr");
    let good = b"a good file from an earlier run".to_vec();
    std::fs::write(&keep, &good).unwrap();
    let run = Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 8 && exec \"$@\"")
        .arg("sh")
        .arg(env!("CARGO_BIN_EXE_radiosity"))
        .args(QUICK_RENDER)
        .arg("-o")
        .arg(&keep)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "exit 0: {err}");
    assert!(err.contains("keep.exr") && err.contains("too large"), "{err}");
    assert_eq!(std::fs::read(&keep).unwrap(), good);
    assert!(temp_files(&dir).is_empty(), "{:?}", temp_files(&dir));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_output_that_is_an_input_fails_before_solving() {
    let dir = temp_dir("overwrite");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, OFFICE).unwrap();
    let obj = dir.join("m.obj");
    let mtl = dir.join("m.mtl");
    std::fs::write(&obj, "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 0 1\nusemtl lamp\nf 1 3 2\n").unwrap();
    std::fs::write(&mtl, "newmtl lamp\nKd 0.5 0.5 0.5\nKe 1 1 1\n").unwrap();
    // Links are other names of the same file: `a.radsol`, `a.csv` are the scene, `o.mtl` is
    // the OBJ's material library.
    for (link, target) in [("a.radsol", &scene), ("a.csv", &scene), ("o.mtl", &mtl)] {
        std::os::unix::fs::symlink(target, dir.join(link)).unwrap();
    }
    let cases: &[(&str, &std::path::Path, &str, &str)] = &[
        ("solve", &scene, "s.toml", "unsupported extension"),
        ("solve", &scene, "a.radsol", "is an input"),
        ("grid", &scene, "s.toml", "unsupported extension"),
        ("grid", &scene, "a.csv", "is an input"),
        ("export", &obj, "m.obj", "is an input"),
        ("export", &obj, "o.obj", "o.mtl: is an input"),
    ];
    for &(command, input, output, says) in cases {
        let mut cmd = radiosity();
        cmd.arg(command)
            .arg(input)
            .arg("--quiet")
            .arg("-o")
            .arg(dir.join(output));
        if command == "grid" {
            cmd.args(["--plane", "y=0.8"]);
        }
        let run = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{command} -o {output}");
        assert!(err.contains(says), "{command} -o {output}: {err}");
        // Refused before the scene is even prepared (that prints the `scene:` line).
        assert!(run.stdout.is_empty(), "{command} -o {output}");
    }
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), OFFICE);
    assert!(std::fs::read_to_string(&mtl).unwrap().starts_with("newmtl lamp"));
    assert!(std::fs::read_to_string(&obj).unwrap().starts_with("mtllib m.mtl"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn impossible_meshes_grids_and_matrices_fail_at_once_with_the_estimate_and_the_limit() {
    let dir = temp_dir("fail-fast");
    let cases: &[(&[&str], &[&str])] = &[
        // The Cornell box's walls at 1 nm: about 10¹⁹ elements, past 2³² − 1.
        (
            &["render", "cornell-box", "--element-size", "1e-9"],
            &["elements, more than the limit of 4294967295", "larger element size"],
        ),
        (
            &["grid", "cornell-box", "--plane", "y=0.5", "--spacing", "1e-9"],
            &["points, more than 4000000"],
        ),
        (
            &[
                "grid",
                "cornell-box",
                "--plane",
                "y=0.5",
                "--region",
                "-1e30,-1e30,1e30,1e30",
            ],
            &["points, more than 4000000"],
        ),
        // 10⁶ elements: a 4·10¹² byte (3.6 TiB) matrix, allowed by the limit given but more
        // than any test machine has available.
        (
            &[
                "render",
                "cornell-box",
                "--solver",
                "jacobi",
                "--size",
                "1000000",
                "--matrix-memory-gib",
                "100000",
            ],
            &["full form-factor matrix", "are available", "--solver progressive"],
        ),
        // Under the default 8 GiB limit: the limit in the message.
        (
            &["render", "cornell-box", "--solver", "jacobi", "--size", "50000"],
            &["more than the limit of 8589934592 bytes"],
        ),
    ];
    for &(args, says) in cases {
        let t = std::time::Instant::now();
        let output = if args[0] == "grid" { "x.csv" } else { "x.png" };
        let run = radiosity()
            .args(args)
            .arg("--quiet")
            .arg("-o")
            .arg(dir.join(output))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{args:?}");
        // An error, not an abort (134) or a panic (101).
        assert_eq!(run.status.code(), Some(1), "{args:?}: {err}");
        for s in says {
            assert!(err.contains(s), "{args:?}: {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
        // Before any meshing: the solves these would start take minutes, the checks
        // milliseconds; 20 s leaves room for a loaded test machine.
        assert!(t.elapsed().as_secs() < 20, "{args:?}: {:?}", t.elapsed());
        assert!(!String::from_utf8_lossy(&run.stdout).contains("meshing:"), "{args:?}");
    }
    assert!(!dir.join("x.png").exists() && !dir.join("x.csv").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_matrix_the_system_will_not_allocate_is_an_error_not_an_abort() {
    // Under `ulimit -v` (3 GiB of address space) the 40 000-element matrix (6.4 GB, under the
    // 8 GiB limit and, on most machines, under the memory available) cannot be allocated: the
    // fallible allocation reports it.
    let run = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 3145728 && exec \"$@\"")
        .arg("sh")
        .arg(env!("CARGO_BIN_EXE_radiosity"))
        .args([
            "solve",
            "cornell-box",
            "--solver",
            "jacobi",
            "--size",
            "40000",
            "--quiet",
            "-o",
        ])
        .arg(std::env::temp_dir().join(format!("radiosity-ulimit-{}.radsol", std::process::id())))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    if err.contains("are available") {
        eprintln!("skipped: this machine has less than 6.4 GB available, refused before meshing");
        return;
    }
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert!(err.contains("refused to allocate"), "{err}");
}

#[test]
fn the_default_camera_of_a_closed_room_sees_the_lit_room() {
    let dir = temp_dir("room-camera");
    let scene = dir.join("room.toml");
    // The office room has no camera: the outside camera would see the back of a wall.
    std::fs::write(&scene, OFFICE).unwrap();
    let out = dir.join("room.png");
    let run = radiosity()
        .arg("render")
        .arg(&scene)
        .args(["--width", "48", "--height", "32", "--quiet", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(!err.contains("entirely black"), "{err}");
    let mean = mean_brightness(&out, 48, 32);
    // Lit walls under auto exposure; a black image would be 0.
    assert!(mean > 20.0 && mean < 235.0, "mean {mean}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_black_image_of_an_emitting_scene_gets_a_warning() {
    let dir = temp_dir("black");
    let scene = dir.join("room.toml");
    // A camera outside the closed room, facing the back of its −z wall.
    let text = format!("{OFFICE}\n[[camera]]\nname = \"outside\"\nposition = [2, 1.4, -5]\nlook_at = [2, 1.4, 1.5]\n");
    std::fs::write(&scene, text).unwrap();
    let run = radiosity()
        .arg("render")
        .arg(&scene)
        .args([
            "--render", "whitted", "--width", "16", "--height", "16", "--quiet", "-o",
        ])
        .arg(dir.join("black.png"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("entirely black"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn patch_size_below_element_size_is_an_error_when_both_are_given_and_a_warning_otherwise() {
    let both = radiosity()
        .args([
            "solve",
            "cornell-box",
            "--element-size",
            "0.5",
            "--patch-size",
            "0.25",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(!both.status.success());
    assert!(String::from_utf8_lossy(&both.stderr).contains("--patch-size 0.25 is smaller than --element-size 0.5"));
    let dir = temp_dir("patch");
    let raised = radiosity()
        .args(["solve", "cornell-box", "--element-size", "2", "--quiet", "-o"])
        .arg(dir.join("s.radsol"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&raised.stderr);
    assert!(raised.status.success(), "{err}");
    assert!(
        err.contains("warning: --element-size 2 is larger than the scene's patch_size"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn docs_cli_names_every_flag_of_every_command() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/cli.md")).unwrap();
    for command in ["render", "solve", "export", "grid", "gallery", "compare"] {
        let out = radiosity().args([command, "--help"]).output().unwrap();
        assert!(out.status.success());
        let help = String::from_utf8_lossy(&out.stdout);
        for line in help.lines() {
            let line = line.trim_start();
            let bytes = line.as_bytes();
            let flag = if line.starts_with("--") {
                line
            } else if bytes.len() > 5 && bytes[0] == b'-' && bytes[1].is_ascii_alphabetic() && &line[2..6] == ", --" {
                // `-o, --output <OUTPUT>`
                &line[4..]
            } else {
                continue;
            };
            let name: String = flag
                .chars()
                .take_while(|c| *c == '-' || c.is_ascii_alphanumeric())
                .collect();
            if name.len() > 2 && name != "--help" {
                assert!(
                    doc.contains(&format!("`{name}")),
                    "docs/cli.md does not document `{command} {name}`"
                );
            }
        }
    }
}

#[test]
fn zero_and_out_of_range_counts_are_refused() {
    for args in [
        &["render", "--spp", "0"][..],
        &["render", "--supersampling", "0"],
        &["render", "--supersampling", "100000"],
        &["render", "--gather-rays", "0"],
        &["render", "--width", "0"],
        &["grid", "--plane", "y=0.5", "--gather-rays", "0"],
        &["grid", "--plane", "y=0.5", "--light-rays", "0"],
        &["render", "--shadow-rays", "0"],
        &["gallery", "/nonexistent-radiosity-dir", "--spp", "0"],
    ] {
        let run = radiosity().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("out of range") || err.contains("must be"),
            "{args:?}: {err}"
        );
        assert!(run.stdout.is_empty(), "{args:?}: refused before any work");
    }
}

#[test]
fn a_scene_that_is_not_a_regular_file_is_refused_like_a_mesh_file() {
    // Read whole, /dev/zero would exhaust memory; scene files have the mesh files' limits.
    let run = radiosity().args(["render", "/dev/zero", "--quiet"]).output().unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert!(err.contains("/dev/zero") && err.contains("not a regular file"), "{err}");
}

/// The percentages of the `energy:` line of a summary, by label.
fn energy_percent(stdout: &str, label: &str) -> f64 {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("energy:"))
        .unwrap_or_else(|| panic!("no energy line: {stdout}"));
    let at = line.find(label).unwrap_or_else(|| panic!("no `{label}` in {line}")) + label.len();
    line[at..]
        .split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no number after `{label}` in {line}"))
}

#[test]
fn energy_report_separates_openings_from_the_form_factor_deficit() {
    let dir = temp_dir("energy");
    let room = dir.join("room.toml");
    std::fs::write(&room, OFFICE).unwrap();
    // The closed room: no light leaves it, whatever the mesh; a coarse mesh (1.4 m elements,
    // centre-point form factors between neighbours at the corners) creates power, a fine one
    // conserves it within 1 %.
    for (size, warned) in [("1.4", true), ("0.25", false)] {
        let run = radiosity()
            .arg("solve")
            .arg(&room)
            .args(["--element-size", size, "--patch-size", "1.4", "--quiet", "-o"])
            .arg(dir.join("room.radsol"))
            .output()
            .unwrap();
        let (out, err) = (
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr),
        );
        assert!(run.status.success(), "{err}");
        assert_eq!(energy_percent(&out, "escaped through openings"), 0.0, "{out}");
        let deficit = energy_percent(&out, "form-factor deficit");
        assert_eq!(deficit.abs() > 1.0, warned, "element size {size}: {out}");
        assert_eq!(err.contains("refine the mesh"), warned, "element size {size}: {err}");
        assert_eq!(err.contains("--meshing discontinuity"), warned, "{err}");
    }
    // An open scene: a 4 m square floor (ρ = 0.5) 1 m under a point light. The light sends
    // Ω/4π of its power to the floor, Ω = 4·atan(a²/(h·√(h² + 2a²))) with a = 2, h = 1; the
    // floor sees nothing, so everything it reflects escapes too: 1 − (1 − ρ)·Ω/4π.
    let open = dir.join("open.toml");
    std::fs::write(
        &open,
        r#"
[[material]]
name = "floor"
reflectance = [0.5, 0.5, 0.5]

[[object]]
name = "floor"
material = "floor"
shape = { type = "quad", corner = [-2, 0, 2], edge_u = [4, 0, 0], edge_v = [0, 0, -4] }

[[light]]
type = "point"
name = "bulb"
position = [0, 1, 0]
power = [10, 10, 10]
"#,
    )
    .unwrap();
    let run = radiosity()
        .arg("solve")
        .arg(&open)
        .args(["--element-size", "0.1", "--quiet", "-o"])
        .arg(dir.join("open.radsol"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let omega = 4.0 * (4.0f64 / 3.0).atan();
    let expected = 100.0 * (1.0 - 0.5 * omega / (4.0 * std::f64::consts::PI));
    let escaped = energy_percent(&out, "escaped through openings");
    // Printed to 0.1 %; up to the 1 % threshold's unshot 0.1 % is not sent yet; 4096 light
    // rays and 0.1 m elements add ~0.1 %: 0.3 points covers them.
    assert!(
        (escaped - expected).abs() < 0.3,
        "escaped {escaped} % vs {expected} %: {out}"
    );
    assert!(energy_percent(&out, "form-factor deficit").abs() < 1.0, "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Sends `signal` (a `kill` name) to a child.
fn send(child: &std::process::Child, signal: &str) {
    let sent = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
}

#[test]
fn sigterm_keeps_the_old_output_removes_temp_files_and_exits_143() {
    use radiosity::export::solution::read;
    let dir = temp_dir("sigterm");
    let out = dir.join("x.radsol");
    let old = b"an old output the user wants kept".to_vec();
    // During the solve: the old file is untouched.
    std::fs::write(&out, &old).unwrap();
    let child = radiosity()
        .args(["solve", "cornell-box", "--element-size", "0.01", "--quiet", "-o"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(500));
    send(&child, "TERM");
    let run = child.wait_with_output().unwrap();
    assert_eq!(run.status.code(), Some(143), "{}", String::from_utf8_lossy(&run.stderr));
    assert_eq!(std::fs::read(&out).unwrap(), old);
    assert!(temp_files(&dir).is_empty(), "{:?}", temp_files(&dir));

    // During a write: checkpoints of a large mesh are written all the time; SIGTERM as soon
    // as a temporary file appears. The target is then the old file or a whole checkpoint.
    let mut caught = 0;
    for _ in 0..3 {
        std::fs::write(&out, &old).unwrap();
        let mut child = radiosity()
            .args(["solve", "cornell-box", "--element-size", "0.01", "--quiet"])
            .args(["--checkpoint-every", "0.001", "-o"])
            .arg(&out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let start = std::time::Instant::now();
        while temp_files(&dir).is_empty() && start.elapsed() < std::time::Duration::from_secs(60) {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        let writing = !temp_files(&dir).is_empty();
        send(&child, "TERM");
        let status = child.wait().unwrap();
        if status.code() == Some(143) && writing {
            caught += 1;
        }
        assert!(temp_files(&dir).is_empty(), "{:?}", temp_files(&dir));
        let now = std::fs::read(&out).unwrap();
        assert!(
            now == old || read(&out).is_ok(),
            "x.radsol is neither the old file nor a whole solution"
        );
    }
    assert!(caught > 0, "no SIGTERM arrived during a write");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn warnings_before_a_failing_error_are_printed_first() {
    let dir = temp_dir("warn-then-fail");
    let obj = dir.join("dark.obj");
    std::fs::write(
        &obj,
        "mtllib gone.mtl\nusemtl lamp\nv 0 0 0\nv 1 0 0\nv 1 0 1\nf 1 2 3\n",
    )
    .unwrap();
    let run = radiosity().arg("render").arg(&obj).arg("--quiet").output().unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    let warning = err.find("warning:").unwrap_or_else(|| panic!("no warning: {err}"));
    let error = err.find("error:").unwrap_or_else(|| panic!("no error: {err}"));
    assert!(warning < error, "{err}");
    assert!(err[warning..error].contains("gone.mtl"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_grid_outside_the_scene_warns_that_it_sees_nothing() {
    let dir = temp_dir("grid-outside");
    let scene = dir.join("office.toml");
    std::fs::write(&scene, OFFICE).unwrap();
    let run = radiosity()
        .arg("grid")
        .arg(&scene)
        .args(["--plane", "y=100", "--spacing", "1", "--quiet", "-o"])
        .arg(dir.join("g.csv"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("outside the scene"), "{err}");
    assert!(err.contains("every value of the grid is zero"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn exports_a_mitsuba_scene_without_solving_and_refuses_a_format_its_extension_contradicts() {
    let dir = temp_dir("mitsuba");
    let xml = dir.join("box.xml");
    let out = radiosity()
        .args([
            "export",
            "cornell-box",
            "--format",
            "mitsuba",
            "--width",
            "64",
            "--height",
            "48",
            "-o",
        ])
        .arg(&xml)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&xml).unwrap();
    assert!(text.contains("<scene version=\"3.0.0\">"), "{text}");
    // Every PLY the XML names was written beside it.
    let named: Vec<&str> = text
        .split("name=\"filename\" value=\"")
        .skip(1)
        .map(|s| &s[..s.find('"').unwrap()])
        .collect();
    assert!(!named.is_empty());
    for f in named {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        assert!(bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n"), "{f}");
    }
    let bad = radiosity()
        .args(["export", "cornell-box", "--format", "mitsuba", "-o"])
        .arg(dir.join("box.glb"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("box.glb") && err.contains(".xml"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn compare_reports_the_figures_of_two_images_as_json_and_writes_the_difference() {
    let dir = temp_dir("compare");
    // A: 0.5 everywhere; B: 0.25 everywhere (linear EXR): ratio of means 2, RMSE 0.25, relative
    // error 1.
    let write = |name: &str, v: f32| {
        let img = image::Rgb32FImage::from_pixel(8, 6, image::Rgb([v, v, v]));
        let p = dir.join(name);
        image::DynamicImage::ImageRgb32F(img).save(&p).unwrap();
        p
    };
    let (a, b) = (write("a.exr", 0.5), write("b.exr", 0.25));
    let diff = dir.join("diff.png");
    let out = radiosity()
        .arg("compare")
        .arg(&a)
        .arg(&b)
        .arg("--json")
        .arg("--diff")
        .arg(&diff)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for c in 0..3 {
        assert!((v["ratio_of_means"][c].as_f64().unwrap() - 2.0).abs() < 1e-6);
        assert!((v["rmse"][c].as_f64().unwrap() - 0.25).abs() < 1e-6);
    }
    assert!((v["mean_relative_error"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    assert_eq!(v["pixels"], 48);
    assert!(image::open(&diff).is_ok());
    // Different sizes: an error naming both.
    let small = dir.join("small.exr");
    image::DynamicImage::ImageRgb32F(image::Rgb32FImage::new(4, 4))
        .save(&small)
        .unwrap();
    let bad = radiosity().arg("compare").arg(&a).arg(&small).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("8×6 against 4×4"));
    std::fs::remove_dir_all(&dir).ok();
}
