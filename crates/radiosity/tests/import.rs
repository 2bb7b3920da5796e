//! Importing OBJ/MTL and glTF files: files the tests write themselves, checked against values
//! worked out by hand.

use std::f32::consts::PI;
use std::path::{Path, PathBuf};

use glam::Vec3;
use radiosity::SceneError;
use radiosity::import::{self, DEFAULT_REFLECTANCE, ImportOptions, Imported, Limits};
use radiosity::prepared::PreparedScene;
use radiosity::scene::{self, LightDesc, SceneDescription};

/// A fresh folder for one test's files.
fn folder(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("import").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const ROOM_MTL: &str = "\
newmtl white
Kd 0.7 0.7 0.7
newmtl red
Kd 1.2 0.1 0.1
newmtl lamp
Kd 0.5 0.5 0.5
Ke 10 20 30
";

/// A 2 × 3 × 4 m room's floor, ceiling and back wall, a lamp written against its normals, an
/// L-shaped and a bent face, and faces that must be dropped.
const ROOM_OBJ: &str = "\
# written by the import test
mtllib room.mtl
v 0 0 0
v 2 0 0
v 2 0 4
v 0 0 4
v 0 3 0
v 2 3 0
v 2 3 4
v 0 3 4
vn 0 1 0
vn 0 -1 0
o floor
usemtl white
f 1//1 4//1 3//1 2//1
# the same face again: dropped as a duplicate
f 1 4 3 2
o ceiling
usemtl white
f 5//2 6//2 7//2 8//2
o back
usemtl red
f 4 8 7 3
o lamp
usemtl lamp
v 0.5 2.9 1.5
v 1.5 2.9 1.5
v 1.5 2.9 2.5
v 0.5 2.9 2.5
# wound to face up, but its normals point down: flipped
f -1//2 -2//2 -3//2 -4//2
o left
usemtl white
v 0 0 0.001
v 0 2 0.001
v 0 2 1
v 0 1 1
v 0 1 2
v 0 0 2
f 13 14 15 16 17 18
o bent
usemtl white
v 2 0 0.001
v 2 0 1
v 2 1 1
v 2.1 1 0
f 19 20 21 22
o junk
usemtl white
v 1 0 0
v nan 0 0
f 1 23 2
f 1 2 2
f 1 2 24
";

fn imported_room(dir: &Path) -> Imported {
    write(dir, "room.mtl", ROOM_MTL);
    let obj = write(dir, "room.obj", ROOM_OBJ);
    import::import_file(&obj, "room.obj", &ImportOptions::default()).unwrap()
}

fn surfaces_of<'a>(scene: &'a PreparedScene, object: &str) -> Vec<&'a radiosity::prepared::Surface> {
    scene.surfaces.iter().filter(|s| s.object == object).collect()
}

#[test]
fn obj_room_reads_back_with_its_surfaces_and_materials() {
    let dir = folder("obj_room");
    let imported = imported_room(&dir);
    let r = imported.report;
    assert_eq!(
        r.polygons,
        4 + 4 + 2,
        "floor, ceiling, back, lamp; L in 4 triangles; bent quad in 2"
    );
    assert_eq!(r.triangulated, 2);
    assert_eq!(r.flipped, 1);
    assert_eq!(r.dropped_duplicate, 1);
    assert_eq!(r.dropped_degenerate, 2);
    assert_eq!(r.dropped_non_finite, 1);
    assert!(
        imported
            .warnings
            .iter()
            .any(|w| w.contains("red") && w.contains("clamped")),
        "{:?}",
        imported.warnings
    );

    let names: Vec<&str> = imported.materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["room.obj/white", "room.obj/red", "room.obj/lamp"]);
    assert_eq!(imported.materials[0].reflectance, [0.7; 3]);
    assert_eq!(imported.materials[1].reflectance, [0.999, 0.1, 0.1]);
    assert_eq!(imported.materials[2].emission, [10.0, 20.0, 30.0]);

    let scene = PreparedScene::new(&imported.into_description()).unwrap();
    let one = |object: &str, area: f32, normal: Vec3| {
        let s = surfaces_of(&scene, object);
        assert_eq!(s.len(), 1, "{object}");
        assert!((s[0].area - area).abs() < 1e-5, "{object}: area {}", s[0].area);
        assert!(
            (s[0].normal - normal).length() < 1e-6,
            "{object}: normal {}",
            s[0].normal
        );
        assert_eq!(s[0].vertices.len(), 4, "{object} stays a quad");
    };
    one("room.obj/floor", 8.0, Vec3::Y);
    one("room.obj/ceiling", 8.0, -Vec3::Y);
    one("room.obj/back", 6.0, -Vec3::Z);
    one("room.obj/lamp", 1.0, -Vec3::Y);
    let lamp = surfaces_of(&scene, "room.obj/lamp")[0];
    assert_eq!(scene.materials[lamp.material.0 as usize].name, "room.obj/lamp");

    let left = surfaces_of(&scene, "room.obj/left");
    assert_eq!(left.len(), 4);
    let area: f32 = left.iter().map(|s| s.area).sum();
    // The L: 2 × 2 less a 1 × 1 corner, its bottom edge 1 mm in from z = 0.
    let expected = 2.0 * 1.999 - 1.0;
    assert!((area - expected).abs() < 1e-4, "L area {area}");
    assert!(left.iter().all(|s| (s.normal - Vec3::X).length() < 1e-6));
    assert_eq!(surfaces_of(&scene, "room.obj/bent").len(), 2);
}

#[test]
fn missing_mtl_warns_and_uses_the_default_material() {
    let dir = folder("missing_mtl");
    let obj = write(
        &dir,
        "tri.obj",
        "mtllib nowhere.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl white\nf 1 2 3\n",
    );
    let imported = import::import_file(&obj, "tri.obj", &ImportOptions::default()).unwrap();
    assert!(
        imported
            .warnings
            .iter()
            .any(|w| w.contains("nowhere.mtl") && w.contains("not found")),
        "{:?}",
        imported.warnings
    );
    assert_eq!(imported.materials.len(), 1);
    assert_eq!(imported.materials[0].name, "tri.obj/default");
    assert_eq!(imported.materials[0].reflectance, DEFAULT_REFLECTANCE);
    assert_eq!(imported.objects.len(), 1);
    assert_eq!(imported.objects[0].material, "tri.obj/default");
}

fn import_error(result: Result<Imported, SceneError>) -> (PathBuf, String, String) {
    match result {
        Err(SceneError::Import { file, element, message }) => (file, element, message),
        Err(e) => panic!("expected an import error, got {e}"),
        Ok(_) => panic!("expected an import error, got a scene"),
    }
}

#[test]
fn malformed_obj_and_mtl_files_name_the_line() {
    let options = ImportOptions::default();
    let obj = |text: &str| import_error(import::obj::from_bytes(text.as_bytes(), &options));

    let (_, element, message) = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    assert_eq!(element, "line 4");
    assert!(
        message.contains("vertex index 9 is out of range: 3 defined"),
        "{message}"
    );

    let (_, element, message) = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 0 1 2\n");
    assert_eq!(element, "line 5");
    assert!(message.contains("index 0"), "{message}");

    let (_, element, message) = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 -2 -1\n");
    assert_eq!(element, "line 4");
    assert!(message.contains("-4 is out of range"), "{message}");

    // Truncated mid-line: a vertex with two coordinates.
    let (_, element, message) = obj("v 0 0 0\nv 1 0 0\nv 0 1");
    assert_eq!(element, "line 3");
    assert!(message.contains("position parse error"), "{message}");

    let (_, element, message) = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n");
    assert_eq!(element, "line 4");
    assert!(message.contains("`x` is not an integer"), "{message}");

    let small = ImportOptions {
        limits: Limits {
            max_vertices: 3,
            max_faces: 1,
            ..Limits::default()
        },
        ..ImportOptions::default()
    };
    let (_, element, message) = import_error(import::obj::from_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n", &small));
    assert_eq!(element, "line 4");
    assert!(message.contains("more than the limit of 3 vertices"), "{message}");
    let (_, element, message) = import_error(import::obj::from_bytes(
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 3 2 1\n",
        &small,
    ));
    assert_eq!(element, "line 5");
    assert!(message.contains("more than the limit of 1 faces"), "{message}");

    // A bad MTL is an error of the MTL file, at its line.
    let dir = folder("bad_mtl");
    let mtl = write(&dir, "bad.mtl", "newmtl a\nKd 0.5 0.5 0.5\nnewmtl b\nKd 0.5 zero\n");
    let path = write(
        &dir,
        "bad.obj",
        "mtllib bad.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
    );
    let (file, element, message) = import_error(import::import_file(&path, "bad.obj", &options));
    assert_eq!(file, mtl);
    assert_eq!(element, "line 4");
    assert!(message.contains("material parse error"), "{message}");

    write(&dir, "bad.mtl", "newmtl a\nKd nan 0.5 0.5\n");
    let (file, element, message) = import_error(import::import_file(&path, "bad.obj", &options));
    assert_eq!(file, path);
    assert_eq!(element, "material `a`");
    assert!(message.contains("not finite"), "{message}");
}

/// Standard base64, written here independently of the importer's decoder.
fn base64(bytes: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// One triangle (0,0,0), (1,0,0), (0,1,0) with u16 indices, as a data URI.
fn triangle_buffer(indices: [u16; 3], positions: [[f32; 3]; 3]) -> (String, usize) {
    let mut bytes = Vec::new();
    for p in positions {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in indices {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    bytes.extend_from_slice(&[0, 0]);
    let n = bytes.len();
    (format!("data:application/octet-stream;base64,{}", base64(&bytes)), n)
}

const UNIT_TRIANGLE: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

/// A glTF document: a parent node (translate (1, 2, 3)) with a child mesh node (scale 2), a
/// camera turned 90° about +y, a point and a spot light, an emissive material.
fn gltf_document(indices: [u16; 3], positions: [[f32; 3]; 3], count: usize) -> String {
    let (uri, length) = triangle_buffer(indices, positions);
    let s = std::f32::consts::FRAC_1_SQRT_2;
    format!(
        r#"{{
  "asset": {{ "version": "2.0" }},
  "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_emissive_strength"],
  "extensions": {{ "KHR_lights_punctual": {{ "lights": [
    {{ "name": "bulb", "type": "point", "color": [1.0, 0.5, 0.25], "intensity": 10.0 }},
    {{ "name": "spot", "type": "spot", "intensity": 3.0, "spot": {{ "innerConeAngle": 0.0, "outerConeAngle": 0.7853982 }} }}
  ] }} }},
  "scene": 0,
  "scenes": [{{ "nodes": [0, 2, 3, 4] }}],
  "nodes": [
    {{ "name": "parent", "translation": [1.0, 2.0, 3.0], "children": [1] }},
    {{ "name": "panel", "mesh": 0, "scale": [2.0, 2.0, 2.0] }},
    {{ "name": "eye", "camera": 0, "translation": [0.0, 1.0, 5.0], "rotation": [0.0, {s}, 0.0, {s}] }},
    {{ "name": "bulb node", "translation": [0.5, 2.5, 0.5], "extensions": {{ "KHR_lights_punctual": {{ "light": 0 }} }} }},
    {{ "name": "spot node", "translation": [0.0, 3.0, 0.0], "rotation": [-{s}, 0.0, 0.0, {s}], "extensions": {{ "KHR_lights_punctual": {{ "light": 1 }} }} }}
  ],
  "cameras": [{{ "name": "eye", "type": "perspective", "perspective": {{ "yfov": 0.6981317, "znear": 0.1 }} }}],
  "meshes": [{{ "name": "panel", "primitives": [{{ "attributes": {{ "POSITION": 0 }}, "indices": 1, "material": 0 }}] }}],
  "materials": [{{
    "name": "glow",
    "pbrMetallicRoughness": {{ "baseColorFactor": [0.5, 0.25, 0.125, 1.0] }},
    "emissiveFactor": [1.0, 0.5, 0.0],
    "extensions": {{ "KHR_materials_emissive_strength": {{ "emissiveStrength": 4.0 }} }}
  }}],
  "buffers": [{{ "byteLength": {length}, "uri": "{uri}" }}],
  "bufferViews": [
    {{ "buffer": 0, "byteOffset": 0, "byteLength": 36 }},
    {{ "buffer": 0, "byteOffset": 36, "byteLength": 6 }}
  ],
  "accessors": [
    {{ "bufferView": 0, "componentType": 5126, "count": {count}, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0] }},
    {{ "bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR" }}
  ]
}}"#
    )
}

fn close(a: [f32; 3], b: [f32; 3]) -> bool {
    (Vec3::from(a) - Vec3::from(b)).length() < 1e-5
}

#[test]
fn gltf_scene_imports_world_positions_camera_lights_and_emission() {
    let doc = gltf_document([0, 1, 2], UNIT_TRIANGLE, 3);
    let imported = import::gltf::from_bytes(doc.as_bytes(), &ImportOptions::default()).unwrap();
    assert!(imported.warnings.is_empty(), "{:?}", imported.warnings);

    // Triangle scaled by 2, then moved by the parent's (1, 2, 3).
    assert_eq!(imported.objects.len(), 1);
    let o = &imported.objects[0];
    assert_eq!(o.name.as_deref(), Some("gltf/panel"));
    let radiosity::scene::Shape::Polygon { vertices } = &o.shape else {
        panic!("not a polygon")
    };
    let expected = [[1.0, 2.0, 3.0], [3.0, 2.0, 3.0], [1.0, 4.0, 3.0]];
    for (v, e) in vertices.iter().zip(expected) {
        assert!(close(*v, e), "{v:?} vs {e:?}");
    }

    assert_eq!(imported.materials.len(), 1);
    let m = &imported.materials[0];
    assert_eq!(m.name, "gltf/glow");
    assert_eq!(m.reflectance, [0.5, 0.25, 0.125]);
    // Emissive × strength read as radiance, W/(m²·sr): exitance π·L.
    assert!(close(m.emission, [4.0 * PI, 2.0 * PI, 0.0]), "{:?}", m.emission);

    assert_eq!(imported.cameras.len(), 1);
    let c = &imported.cameras[0];
    assert!(close(c.position, [0.0, 1.0, 5.0]));
    // −z turned 90° about +y looks along −x.
    assert!(close(c.look_at, [-1.0, 1.0, 5.0]), "{:?}", c.look_at);
    assert!(close(c.up, [0.0, 1.0, 0.0]));
    assert!((c.fov_deg - 40.0).abs() < 1e-4);

    assert_eq!(imported.lights.len(), 2);
    match &imported.lights[0] {
        LightDesc::Point {
            name, position, power, ..
        } => {
            assert_eq!(name, "gltf/bulb");
            assert!(close(*position, [0.5, 2.5, 0.5]));
            // Candela read as W/sr: power 4π·I per channel.
            assert!(close(power.unwrap(), [40.0 * PI, 20.0 * PI, 10.0 * PI]), "{power:?}");
        }
        l => panic!("expected a point light, got {l:?}"),
    }
    match &imported.lights[1] {
        LightDesc::Spot {
            position,
            look_at,
            power,
            cone_deg,
            falloff_deg,
            ..
        } => {
            assert!(close(*position, [0.0, 3.0, 0.0]));
            // −z turned −90° about +x points down.
            assert!(close(*look_at, [0.0, 2.0, 0.0]), "{look_at:?}");
            assert!((cone_deg - 45.0).abs() < 1e-4);
            assert_eq!(*falloff_deg, Some(0.0));
            // A cone fading from the axis to 45°: Ω = 2π[(1 − cos 0) + (cos 0 − cos 45°)/2].
            let omega = 2.0 * PI * 0.5 * (1.0 - std::f32::consts::FRAC_1_SQRT_2);
            for p in power.unwrap() {
                assert!((p - 3.0 * omega).abs() < 1e-4, "{power:?}");
            }
        }
        l => panic!("expected a spot light, got {l:?}"),
    }

    // The prepared spot light has the file's intensity on its axis.
    let scene = PreparedScene::new(&imported.into_description()).unwrap();
    assert!((scene.lights[1].intensity.x - 3.0).abs() < 1e-4);
}

#[test]
fn malformed_gltf_files_name_the_element() {
    let options = ImportOptions::default();
    let gltf = |text: &str| import_error(import::gltf::from_bytes(text.as_bytes(), &options));

    // Truncated JSON.
    let doc = gltf_document([0, 1, 2], UNIT_TRIANGLE, 3);
    let (_, element, _) = gltf(&doc[..doc.len() / 2]);
    assert_eq!(element, "document");

    // An index past the vertices.
    let (_, element, message) = gltf(&gltf_document([0, 1, 7], UNIT_TRIANGLE, 3));
    assert_eq!(element, "mesh 0 primitive 0");
    assert!(message.contains("index 2 (accessor 1) is 7"), "{message}");

    // A vertex count past the buffer view, and one past the limit.
    let (_, element, message) = gltf(&gltf_document([0, 1, 2], UNIT_TRIANGLE, 4));
    assert_eq!(element, "mesh 0 primitive 0");
    assert!(message.contains("run past its buffer view"), "{message}");
    let (_, _, message) = gltf(&gltf_document([0, 1, 2], UNIT_TRIANGLE, 4_000_000_000));
    assert!(message.contains("more than the limit of 10000000"), "{message}");

    // A GLB header whose length is shorter than the header (found by the fuzzer).
    let mut glb = b"glTF".to_vec();
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&4u32.to_le_bytes());
    glb.extend_from_slice(b"{}");
    let (_, element, _) = import_error(import::gltf::from_bytes(&glb, &options));
    assert_eq!(element, "GLB header");

    // A POSITION accessor that does not exist (found by the fuzzer: gltf-json's checks panicked).
    let doc = gltf_document([0, 1, 2], UNIT_TRIANGLE, 3).replace("\"POSITION\": 0", "\"POSITION\": 5");
    let (_, element, message) = gltf(&doc);
    assert_eq!(element, "mesh 0 primitive 0");
    assert!(message.contains("POSITION accessor 5 does not exist"), "{message}");

    // A buffer shorter than it says.
    let doc = gltf_document([0, 1, 2], UNIT_TRIANGLE, 3).replace("\"byteLength\": 44", "\"byteLength\": 4400");
    let (_, element, message) = gltf(&doc);
    assert_eq!(element, "buffer 0");
    assert!(message.contains("fewer than the 4400"), "{message}");

    // A NaN vertex drops its face instead.
    let nan = [[0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let imported = import::gltf::from_bytes(gltf_document([0, 1, 2], nan, 3).as_bytes(), &options).unwrap();
    assert_eq!(imported.objects.len(), 0);
    assert_eq!(imported.report.dropped_non_finite, 1);
}

#[test]
fn scene_file_with_a_mesh_table_renders_end_to_end() {
    let dir = folder("mesh_table");
    write(&dir, "room.mtl", ROOM_MTL);
    write(&dir, "room.obj", ROOM_OBJ);
    let scene_path = write(
        &dir,
        "scene.toml",
        r#"
[settings]
element_size = 1.0
patch_size = 2.0

[[material]]
name = "plaster"
reflectance = [0.5, 0.5, 0.5]

[[mesh]]
file = "room.obj"
transform = { translate = [10.0, 0.0, 0.0] }
materials = { white = "plaster" }
"#,
    );
    let loaded = scene::load_file_with_warnings(&scene_path).unwrap();
    assert!(
        loaded.warnings.iter().any(|w| w.contains("clamped")),
        "{:?}",
        loaded.warnings
    );
    let desc = loaded.description;
    assert!(desc.meshes.is_empty());
    let names: Vec<&str> = desc.materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["plaster", "room.obj/red", "room.obj/lamp"]);

    let scene = PreparedScene::new(&desc).unwrap();
    let floor = surfaces_of(&scene, "room.obj/floor");
    assert_eq!(floor.len(), 1);
    assert_eq!(scene.materials[floor[0].material.0 as usize].name, "plaster");
    for v in &floor[0].vertices {
        assert!((10.0..=12.0).contains(&v.x), "translated: {v}");
    }
    // The lamp's 1 m² at E = (10, 20, 30) W/m² is all the scene emits.
    let power = scene.emitted_power();
    assert!((power - Vec3::new(10.0, 20.0, 30.0)).length() < 1e-4);

    let settings = radiosity::pipeline::solve_settings(&desc.settings);
    let (mesh, solution, _) = radiosity::pipeline::mesh_and_solve(
        &scene,
        &radiosity::pipeline::mesh_settings(&desc.settings),
        &settings,
        &radiosity::solve::Silent,
    )
    .unwrap();
    assert!(!mesh.elements.is_empty());
    assert!(solution.stats.iterations > 0);
}

#[test]
fn mesh_table_errors_point_at_the_scene_file() {
    let dir = folder("mesh_errors");
    write(&dir, "room.mtl", ROOM_MTL);
    write(&dir, "room.obj", ROOM_OBJ);
    let scene_path = write(
        &dir,
        "scene.toml",
        "[[mesh]]\nfile = \"room.obj\"\nmaterials = { white = \"nothing\" }\n",
    );
    let e = scene::load_file(&scene_path).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("unknown material `nothing`"), "{text}");
    assert_eq!(e.location().unwrap().line_column.map(|l| l.0), Some(3), "{text}");

    let scene_path = write(&dir, "missing.toml", "[[mesh]]\nfile = \"gone.obj\"\n");
    assert!(matches!(scene::load_file(&scene_path), Err(SceneError::Io { file, .. }) if file.ends_with("gone.obj")));

    // A description built in code must resolve its meshes first.
    let mut desc: SceneDescription = toml::from_str("[[mesh]]\nfile = \"room.obj\"\n").unwrap();
    let e = PreparedScene::new(&desc).err().unwrap().to_string();
    assert!(e.contains("was not imported"), "{e}");
    scene::resolve_meshes(&mut desc, &dir).unwrap();
    assert!(PreparedScene::new(&desc).is_ok());
}

#[test]
fn mesh_files_load_directly_when_they_emit() {
    let dir = folder("direct");
    write(&dir, "room.mtl", ROOM_MTL);
    let obj = write(&dir, "room.obj", ROOM_OBJ);
    let desc = scene::load_file(&obj).unwrap();
    assert!(desc.cameras.is_empty());
    assert_eq!(desc.objects.len(), 10);

    let dark = write(&dir, "dark.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    let text = scene::load_file(&dark).unwrap_err().to_string();
    assert!(
        text.contains("no emitter; add lights in a scene file that references this mesh"),
        "{text}"
    );

    let gltf = write(&dir, "panel.gltf", &gltf_document([0, 1, 2], UNIT_TRIANGLE, 3));
    let desc = scene::load_file(&gltf).unwrap();
    assert_eq!(desc.cameras.len(), 1);
    assert_eq!(desc.lights.len(), 2);
}

// --- Messages that name the real cause (issue 19) -------------------------------------------

#[test]
fn an_obj_face_of_two_vertices_is_dropped_with_a_warning_naming_its_line() {
    let dir = folder("two_vertex_face");
    write(&dir, "lamp.mtl", "newmtl lamp\nKd 0.5 0.5 0.5\nKe 1 1 1\n");
    let obj = write(
        &dir,
        "edge.obj",
        "mtllib lamp.mtl\nusemtl lamp\nv 0 0 0\nv 1 0 0\nv 1 0 1\nf 1 2\nf 1 2 3\n",
    );
    let loaded = scene::load_file_with_warnings(&obj).unwrap();
    assert_eq!(loaded.description.objects.len(), 1, "the triangle stays");
    let warning = format!("{}: line 6: face with 2 vertices dropped", obj.display());
    assert!(
        loaded.warnings.iter().any(|w| w.starts_with(&warning)),
        "{:?}",
        loaded.warnings
    );
}

#[test]
fn a_binary_file_named_obj_is_not_a_text_obj_file() {
    let dir = folder("binary_obj");
    let path = dir.join("image.obj");
    // The first bytes of a PNG file: the signature (with a NUL-free line end) and an IHDR chunk.
    std::fs::write(&path, b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x10").unwrap();
    let e = import::import_file(&path, "image", &ImportOptions::default()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}: line 1: not a text OBJ file (binary data)", path.display())
    );
}

#[test]
fn the_missing_mtl_warning_comes_with_the_error_it_explains() {
    let dir = folder("missing_mtl_error");
    // The emission was in the missing MTL file: the import has no emitter.
    let obj = write(
        &dir,
        "dark.obj",
        "mtllib gone.mtl\nusemtl lamp\nv 0 0 0\nv 1 0 0\nv 1 0 1\nf 1 2 3\n",
    );
    let e = scene::load_file_with_warnings(&obj).unwrap_err();
    assert!(e.to_string().contains("no emitter"), "{e}");
    assert!(
        !e.to_string().contains("gone.mtl"),
        "the warning is not folded into the message: {e}"
    );
    assert!(
        e.warnings().iter().any(|w| w.contains("`gone.mtl` not found")),
        "{:?}",
        e.warnings()
    );
}
