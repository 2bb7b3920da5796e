//! Saved solutions and baked exports: round trips, bad files, and the baked values read back with
//! independent readers (the `gltf` crate; a small PLY reader here).

use radiosity::Rgb;
use radiosity::enums::{RenderMode, Shading};
use radiosity::export::solution::{self, SavedSolution, SolutionFileError};
use radiosity::export::{self, BakeSettings, BakedMesh};
use radiosity::mesh::Mesh;
use radiosity::pipeline::{self, ImageSettings};
use radiosity::prepared::PreparedScene;
use radiosity::render::Exposure;
use radiosity::scene::SceneDescription;
use radiosity::solve::{Silent, Solution};

/// The Cornell box, coarsely meshed and solved to 5 % unshot (an unconverged progressive
/// solution, so the ambient term is not zero), with its patch size a little over the element size.
fn solved() -> (SceneDescription, PreparedScene, Mesh, Solution) {
    let mut desc = radiosity::scene::builtin::builtin("cornell-box").unwrap();
    desc.settings.element_size = 0.12;
    desc.settings.patch_size = 0.25;
    desc.settings.threshold = 0.05;
    desc.settings.shadow_rays = 4;
    let scene = PreparedScene::new(&desc).unwrap();
    let (mesh, sol, _) = pipeline::mesh_and_solve(
        &scene,
        &pipeline::mesh_settings(&desc.settings),
        &pipeline::solve_settings(&desc.settings),
        &Silent,
    )
    .unwrap();
    (desc, scene, mesh, sol)
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("radiosity-export-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn radsol_round_trips_every_field() {
    let (desc, scene, mesh, sol) = solved();
    let dir = temp_dir("round-trip");
    let path = dir.join("box.radsol");
    solution::write(&path, &desc, &scene, &mesh, &sol).unwrap();
    // Atomic write leaves no temporary file behind.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("box.radsol")]);
    let back = solution::read(&path).unwrap();
    assert_eq!(back.scene, desc);
    assert_eq!(back.surface_count as usize, scene.surfaces.len());
    // Mesh (vertices, elements, patches and the rebuilt adjacency) and solution (every field,
    // stats included) compare bit for bit.
    assert_eq!(back.mesh, mesh);
    assert_eq!(back.solution, sol);
    assert!(sol.ambient.max_element() > 0.0 && sol.stats.iterations > 0 && !sol.stats.history.is_empty());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn adaptive_mesh_round_trips_with_its_levels_and_hanging_vertices() {
    let mut desc = radiosity::scene::builtin::builtin("cornell-box").unwrap();
    desc.settings.element_size = 0.12;
    desc.settings.meshing = radiosity::enums::Meshing::Adaptive;
    desc.settings.threshold = 0.05;
    let scene = PreparedScene::new(&desc).unwrap();
    let (mesh, sol, _) = pipeline::mesh_and_solve(
        &scene,
        &pipeline::mesh_settings(&desc.settings),
        &pipeline::solve_settings(&desc.settings),
        &Silent,
    )
    .unwrap();
    assert!(mesh.elements.iter().any(|e| e.level > 0) && !mesh.hanging.is_empty());
    let back = solution::decode(&solution::encode(&desc, &scene, &mesh, &sol).unwrap()).unwrap();
    assert_eq!(back.mesh, mesh);
    assert_eq!(back.solution, sol);
}

#[test]
fn reloaded_solution_renders_the_identical_image() {
    let (desc, scene, mesh, sol) = solved();
    let bytes = solution::encode(&desc, &scene, &mesh, &sol).unwrap();
    let saved = solution::decode(&bytes).unwrap();
    let rescene = saved.prepare(radiosity::ray::RayBackend::Obvhs).unwrap();
    let camera = scene.cameras[0].clone();
    for (mode, shading) in [
        (RenderMode::Radiosity, Shading::Gouraud),
        (RenderMode::Radiosity, Shading::Flat),
        (RenderMode::Gather, Shading::Gouraud),
    ] {
        let settings = ImageSettings {
            mode,
            width: 40,
            height: 32,
            supersampling: 1,
            edge_supersampling: 4,
            path_samples: 1,
            shading,
            vertex_radiosity: radiosity::enums::VertexRadiosity::Average,
            ambient: true,
            gather_rays: 8,
            seed: 3,
            show_mesh: false,
            filter: Default::default(),
        };
        let direct = pipeline::render_image(&scene, Some((&mesh, &sol)), &camera, &settings).unwrap();
        let reloaded =
            pipeline::render_image(&rescene, Some((&saved.mesh, &saved.solution)), &camera, &settings).unwrap();
        assert!(direct.mean().max_element() > 0.0);
        assert_eq!(direct, reloaded, "{mode} {shading}");
    }
}

#[test]
fn bad_files_give_their_specific_errors() {
    let (desc, scene, mesh, sol) = solved();
    let good = solution::encode(&desc, &scene, &mesh, &sol).unwrap();
    let e = |b: &[u8]| solution::decode(b).unwrap_err();

    assert!(matches!(e(b"PNG\x89 not a solution"), SolutionFileError::NotASolution));
    assert!(matches!(e(b""), SolutionFileError::NotASolution));

    // A version from the future (this build writes 2 and reads 1 and 2).
    let mut v3 = good.clone();
    v3[6..10].copy_from_slice(&3u32.to_le_bytes());
    let err = e(&v3);
    assert!(
        matches!(err, SolutionFileError::UnsupportedVersion { found: 3, supported: 2 }),
        "{err}"
    );
    assert!(err.to_string().contains("version 3"));

    // Truncated anywhere: in the header, or in the payload.
    for cut in [8, 20, 33, 34, 100, good.len() / 2, good.len() - 1] {
        match e(&good[..cut]) {
            SolutionFileError::Truncated { actual, .. } => assert_eq!(actual, cut as u64),
            other => panic!("cut at {cut}: {other}"),
        }
    }
    let mut longer = good.clone();
    longer.extend_from_slice(b"junk");
    assert!(matches!(e(&longer), SolutionFileError::TrailingBytes { extra: 4 }));

    // A flipped payload bit fails the checksum.
    let mut flipped = good.clone();
    let at = good.len() - 100;
    flipped[at] ^= 0x10;
    assert!(matches!(e(&flipped), SolutionFileError::Checksum { .. }));

    // Hostile counts are refused before decoding.
    let mut huge = good.clone();
    huge[14..18].copy_from_slice(&60_000_000u32.to_le_bytes());
    assert!(matches!(
        e(&huge),
        SolutionFileError::TooLarge {
            what: "elements",
            count: 60_000_000,
            ..
        }
    ));
    // A header count that disagrees with the payload (checksum still right) is a length mismatch.
    let mut fewer = good.clone();
    fewer[10..14].copy_from_slice(&(mesh.vertices.len() as u32 - 1).to_le_bytes());
    assert!(matches!(
        e(&fewer),
        SolutionFileError::LengthMismatch { what: "vertices", .. }
    ));

    // A mesh that breaks its invariants (an element's stored area) fails Mesh::validate.
    let mut bad_mesh = mesh.clone();
    bad_mesh.elements[5].area *= 2.0;
    let bytes = solution::encode(&desc, &scene, &bad_mesh, &sol).unwrap();
    let err = e(&bytes);
    assert!(matches!(err, SolutionFileError::InvalidMesh(_)), "{err}");

    // Corrupt bytes under a matching checksum (a careless writer) never panic: every single-byte
    // change is either still a valid file or a typed error.
    let mut typed = 0;
    for at in (34..good.len()).step_by(37) {
        let mut b = good.clone();
        b[at] = b[at].wrapping_add(0x55);
        let crc = crc32(&b[34..]);
        b[30..34].copy_from_slice(&crc.to_le_bytes());
        if solution::decode(&b).is_err() {
            typed += 1;
        }
    }
    assert!(typed > 0);
}

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), bit by bit: independent of the crate.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { (c >> 1) ^ 0xEDB8_8320 } else { c >> 1 };
        }
    }
    !c
}

#[test]
fn header_checksum_is_standard_crc32() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    let (desc, scene, mesh, sol) = solved();
    let b = solution::encode(&desc, &scene, &mesh, &sol).unwrap();
    assert_eq!(u32::from_le_bytes(b[30..34].try_into().unwrap()), crc32(&b[34..]));
}

/// Gouraud vertex radiosities computed here from the mesh alone: Σ w_e B_e / Σ w_e over the
/// elements having the vertex as a corner, w_e = 1/|c_e − v|² (c_e the element's centre), with
/// B_e the displayed radiosity (ambient included).
fn expected_vertex_radiosity(mesh: &Mesh, sol: &Solution) -> Vec<(usize, Rgb)> {
    let mut sum = vec![(Rgb::ZERO, 0.0f32); mesh.vertices.len()];
    for (i, e) in mesh.elements.iter().enumerate() {
        let b = sol.radiosity[i] + e.reflectance * sol.ambient;
        for v in e.corner_ids() {
            let w = 1.0 / (e.center - mesh.vertices[v.0 as usize]).length_squared();
            sum[v.0 as usize].0 += b * w;
            sum[v.0 as usize].1 += w;
        }
    }
    sum.iter()
        .enumerate()
        .filter(|(_, (_, a))| *a > 0.0)
        .map(|(v, (b, a))| (v, *b / *a))
        .collect()
}

fn auto_scale(radiance: &[Rgb]) -> f32 {
    let mut l: Vec<f32> = radiance
        .iter()
        .map(|c| 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z)
        .filter(|l| *l > 0.0)
        .collect();
    l.sort_by(f32::total_cmp);
    0.9 / l[((l.len() - 1) as f32 * 0.97) as usize]
}

fn close(a: Rgb, b: Rgb) -> bool {
    (a - b).abs().max_element() <= 1e-5 * b.abs().max_element().max(1e-3)
}

#[test]
fn glb_reads_back_with_the_gltf_crate() {
    let (_, _, mesh, sol) = solved();
    let baked = BakedMesh::new(&mesh, &sol, &BakeSettings::default());
    let dir = temp_dir("glb");
    let path = dir.join("box.glb");
    export::write(&path, &baked).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = gltf.blob.as_deref().unwrap();

    // Independent expectations from the mesh.
    let expected = expected_vertex_radiosity(&mesh, &sol);
    let triangles: usize = mesh.elements.iter().map(|e| e.corner_count as usize - 2).sum();
    let extras: serde_json::Value = serde_json::from_str(gltf.as_json().asset.extras.as_ref().unwrap().get()).unwrap();
    let scale = extras["exposure_scale"].as_f64().unwrap() as f32;
    let radiance: Vec<Rgb> = expected.iter().map(|(_, b)| *b / std::f32::consts::PI).collect();
    assert!((scale - auto_scale(&radiance)).abs() <= 1e-6 * scale, "{scale}");
    assert!(extras["color_0"].as_str().unwrap().contains("B/pi"));

    let meshes: Vec<_> = gltf.meshes().collect();
    assert_eq!(meshes.len(), 1);
    let prim = meshes[0].primitives().next().unwrap();
    assert_eq!(prim.mode(), gltf::mesh::Mode::Triangles);
    let reader = prim.reader(|_| Some(blob));
    let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
    let colors: Vec<[f32; 3]> = reader.read_colors(0).unwrap().into_rgb_f32().collect();
    let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    assert_eq!(positions.len(), expected.len());
    assert_eq!(normals.len(), expected.len());
    assert_eq!(indices.len(), 3 * triangles);
    println!(
        "glb: {} vertices (mesh {}), {} triangles from {} elements, exposure scale {scale}",
        positions.len(),
        mesh.vertices.len(),
        triangles,
        mesh.elements.len()
    );

    // The custom attribute _RADIOSITY, read straight from its buffer view.
    let acc = prim
        .get(&gltf::Semantic::Extras("RADIOSITY".into()))
        .expect("_RADIOSITY attribute");
    let view = acc.view().unwrap();
    let raw = &blob[view.offset() + acc.offset()..][..acc.count() * 12];
    let radiosity: Vec<Rgb> = raw
        .chunks_exact(12)
        .map(|c| {
            let f = |k: usize| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap());
            Rgb::new(f(0), f(1), f(2))
        })
        .collect();

    // glTF vertex k is the k-th mesh vertex used by an element.
    for (k, (v, b)) in expected.iter().enumerate() {
        assert_eq!(positions[k], mesh.vertices[*v].to_array());
        assert!(close(radiosity[k], *b), "vertex {v}: {} vs {b}", radiosity[k]);
        let c = Rgb::from(colors[k]);
        let want = (*b / std::f32::consts::PI * scale).clamp(Rgb::ZERO, Rgb::ONE);
        assert!(close(c, want), "vertex {v}: {c} vs {want}");
        let n = glam::Vec3::from(normals[k]);
        assert!((n.length() - 1.0).abs() < 1e-5);
    }
    // Triangles are each element's fan, through the vertex renumbering.
    let renumber: std::collections::HashMap<usize, u32> =
        expected.iter().enumerate().map(|(k, (v, _))| (*v, k as u32)).collect();
    let mut t = 0;
    for e in &mesh.elements {
        let ids: Vec<u32> = e.corner_ids().iter().map(|v| renumber[&(v.0 as usize)]).collect();
        for k in 1..ids.len() - 1 {
            assert_eq!(&indices[t..t + 3], &[ids[0], ids[k], ids[k + 1]]);
            t += 3;
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn flat_glb_splits_every_element() {
    let (_, _, mesh, sol) = solved();
    let baked = BakedMesh::new(
        &mesh,
        &sol,
        &BakeSettings {
            shading: Shading::Flat,
            ambient: false,
            exposure: Exposure::Ev(-1.0),
        },
    );
    let bytes = export::gltf::to_glb(&baked).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = gltf.blob.as_deref().unwrap();
    let prim = gltf.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|_| Some(blob));
    let colors: Vec<[f32; 3]> = reader.read_colors(0).unwrap().into_rgb_f32().collect();
    let corners: usize = mesh.elements.iter().map(|e| e.corner_count as usize).sum();
    assert_eq!(colors.len(), corners);
    let mut k = 0;
    for (i, e) in mesh.elements.iter().enumerate() {
        for _ in e.corner_ids() {
            let want = (sol.radiosity[i] / std::f32::consts::PI * 0.5).clamp(Rgb::ZERO, Rgb::ONE);
            assert!(close(Rgb::from(colors[k]), want));
            k += 1;
        }
    }
}

/// A minimal binary little-endian PLY reader: the header's elements and properties, then the body.
struct Ply {
    header: Vec<String>,
    vertices: Vec<(Vec<f32>, [u8; 3])>,
    faces: Vec<Vec<u32>>,
}

fn read_ply(bytes: &[u8]) -> Ply {
    let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header: Vec<String> = std::str::from_utf8(&bytes[..end])
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(header[0], "ply");
    assert_eq!(header[1], "format binary_little_endian 1.0");
    let count = |name: &str| -> usize {
        header
            .iter()
            .find_map(|l| l.strip_prefix(&format!("element {name} ")))
            .unwrap()
            .parse()
            .unwrap()
    };
    let (nv, nf) = (count("vertex"), count("face"));
    let props: Vec<&str> = header
        .iter()
        .filter_map(|l| l.strip_prefix("property "))
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    assert_eq!(
        props,
        [
            "float", "float", "float", "float", "float", "float", "uchar", "uchar", "uchar", "float", "float", "float",
            "list"
        ]
    );
    let mut at = end;
    let f32_at = |at: &mut usize| {
        let v = f32::from_le_bytes(bytes[*at..*at + 4].try_into().unwrap());
        *at += 4;
        v
    };
    let mut vertices = Vec::with_capacity(nv);
    for _ in 0..nv {
        let mut f: Vec<f32> = (0..6).map(|_| f32_at(&mut at)).collect();
        let rgb = [bytes[at], bytes[at + 1], bytes[at + 2]];
        at += 3;
        f.extend((0..3).map(|_| f32_at(&mut at)));
        vertices.push((f, rgb));
    }
    let mut faces = Vec::with_capacity(nf);
    for _ in 0..nf {
        let n = bytes[at] as usize;
        at += 1;
        faces.push(
            (0..n)
                .map(|_| {
                    let v = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
                    at += 4;
                    v
                })
                .collect(),
        );
    }
    assert_eq!(at, bytes.len(), "PLY body has the declared size");
    Ply {
        header,
        vertices,
        faces,
    }
}

fn srgb8(linear: f32) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let v = if c <= 0.0031308 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (v * 255.0).round() as u8
}

#[test]
fn ply_header_counts_and_values_parse_back() {
    let (_, _, mesh, sol) = solved();
    let baked = BakedMesh::new(&mesh, &sol, &BakeSettings::default());
    let dir = temp_dir("ply");
    let path = dir.join("box.ply");
    export::write(&path, &baked).unwrap();
    let ply = read_ply(&std::fs::read(&path).unwrap());
    let expected = expected_vertex_radiosity(&mesh, &sol);
    assert_eq!(ply.vertices.len(), expected.len());
    // Faces are triangles (trimesh reads binary face lists of one length only): each element
    // fanned from its first corner.
    let triangles: usize = mesh.elements.iter().map(|e| e.corner_count as usize - 2).sum();
    assert_eq!(ply.faces.len(), triangles);
    let scale: f32 = ply
        .header
        .iter()
        .find_map(|l| l.strip_prefix("comment exposure_scale "))
        .unwrap()
        .parse()
        .unwrap();
    for (k, (v, b)) in expected.iter().enumerate() {
        let (f, rgb) = &ply.vertices[k];
        assert_eq!(&f[..3], &mesh.vertices[*v].to_array());
        assert!(close(Rgb::new(f[6], f[7], f[8]), *b));
        // srgb8 clamps: the 8-bit colour is the display colour, clipped at white.
        let c = *b / std::f32::consts::PI * scale;
        for (got, want) in rgb.iter().zip([c.x, c.y, c.z]) {
            assert!((*got as i32 - srgb8(want) as i32).abs() <= 1, "{got} vs {want}");
        }
    }
    let renumber: std::collections::HashMap<usize, u32> =
        expected.iter().enumerate().map(|(k, (v, _))| (*v, k as u32)).collect();
    let mut faces = ply.faces.iter();
    for e in &mesh.elements {
        let ids: Vec<u32> = e.corner_ids().iter().map(|v| renumber[&(v.0 as usize)]).collect();
        for k in 1..ids.len() - 1 {
            assert_eq!(faces.next().unwrap(), &[ids[0], ids[k], ids[k + 1]]);
        }
    }
    println!(
        "ply: {} vertices, {} faces, exposure scale {scale}",
        ply.vertices.len(),
        ply.faces.len()
    );
    assert!(matches!(
        export::write(&dir.join("x.obj"), &baked),
        Err(export::ExportError::UnsupportedFormat { .. })
    ));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn saved_solution_checks_its_scene_matches() {
    let (desc, scene, mesh, sol) = solved();
    let mut saved: SavedSolution = solution::decode(&solution::encode(&desc, &scene, &mesh, &sol).unwrap()).unwrap();
    saved.surface_count += 1;
    assert!(matches!(
        saved.prepare(radiosity::ray::RayBackend::Obvhs),
        Err(SolutionFileError::SceneMismatch { .. })
    ));
}

#[test]
fn lightmapped_glb_carries_atlas_coordinates_that_sample_the_vertex_radiosity() {
    let (_, scene, mesh, sol) = solved();
    let map = export::lightmap::Lightmap::bake(&scene, &mesh, &sol, &Default::default(), true);
    let baked = BakedMesh::new(&mesh, &sol, &BakeSettings::default()).with_lightmap(&map);
    let bytes = export::gltf::to_glb(&baked).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = gltf.blob.as_deref().unwrap();
    let prim = gltf.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|_| Some(blob));
    // The atlas is the second UV set; the first holds the surface coordinates in metres.
    let uv: Vec<[f32; 2]> = reader.read_tex_coords(1).unwrap().into_f32().collect();
    assert_eq!(uv.len(), baked.positions.len());
    let surface_uv: Vec<[f32; 2]> = reader.read_tex_coords(0).unwrap().into_f32().collect();
    assert_eq!(surface_uv.len(), baked.positions.len());
    // At a vertex the atlas holds the Gouraud value of the vertex itself (the texels around it
    // interpolate the same bilinear field): within 3 % of the brightest radiance.
    let peak = baked.radiosity.iter().map(|b| b.max_element()).fold(0.0, f32::max) / std::f32::consts::PI;
    // TEXCOORD_0 maps each surface isometrically (its own orthonormal axes, metres): along every
    // element edge (both corners on one surface) the UV distance is the 3D distance, to f32
    // rounding of coordinates of about 1 m (1e-5 m is some 100 ulps).
    for f in &baked.faces {
        for k in 0..f.len() {
            let (a, b) = (f[k] as usize, f[(k + 1) % f.len()] as usize);
            let d3 = (glam::Vec3::from(baked.positions[a]) - glam::Vec3::from(baked.positions[b])).length();
            let d2 = (glam::Vec2::from(surface_uv[a]) - glam::Vec2::from(surface_uv[b])).length();
            assert!((d3 - d2).abs() < 1e-5, "edge {a}-{b}: {d3} m vs {d2}");
        }
    }
    for (v, t) in uv.iter().enumerate() {
        assert!((0.0..=1.0).contains(&t[0]) && (0.0..=1.0).contains(&t[1]));
        let expected = baked.radiosity[v] / std::f32::consts::PI;
        assert!(
            (map.sample(*t) - expected).abs().max_element() < 0.03 * peak,
            "vertex {v}"
        );
    }
}

/// The `_RADIOSITY` attribute of a primitive, read straight from its buffer view, after checking
/// it is a float VEC3 under a custom (underscore) name.
fn read_radiosity_attribute(prim: &gltf::Primitive, blob: &[u8]) -> Vec<Rgb> {
    let acc = prim
        .get(&gltf::Semantic::Extras("RADIOSITY".into()))
        .expect("_RADIOSITY attribute");
    assert_eq!(acc.data_type(), gltf::accessor::DataType::F32);
    assert_eq!(acc.dimensions(), gltf::accessor::Dimensions::Vec3);
    let view = acc.view().unwrap();
    assert!(view.stride().is_none());
    let raw = &blob[view.offset() + acc.offset()..][..acc.count() * 12];
    raw.chunks_exact(12)
        .map(|c| {
            let f = |k: usize| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap());
            Rgb::new(f(0), f(1), f(2))
        })
        .collect()
}

#[test]
fn color_0_is_clamped_to_unit_range_with_a_bright_emitter() {
    // The Cornell box's light is far brighter than the 97th percentile that auto exposure maps to
    // 0.9, and +2 EV more pushes much of the room past white too.
    let (_, _, mesh, sol) = solved();
    for exposure in [Exposure::Auto, Exposure::Ev(2.0)] {
        let baked = BakedMesh::new(
            &mesh,
            &sol,
            &BakeSettings {
                exposure,
                ..Default::default()
            },
        );
        let bytes = export::gltf::to_glb(&baked).unwrap();
        let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
        let blob = gltf.blob.as_deref().unwrap();
        let extras: serde_json::Value =
            serde_json::from_str(gltf.as_json().asset.extras.as_ref().unwrap().get()).unwrap();
        let scale = extras["exposure_scale"].as_f64().unwrap() as f32;
        assert!(extras["color_0"].as_str().unwrap().contains("clamped to [0, 1]"));
        let prim = gltf.meshes().next().unwrap().primitives().next().unwrap();
        let colors: Vec<[f32; 3]> = prim
            .reader(|_| Some(blob))
            .read_colors(0)
            .unwrap()
            .into_rgb_f32()
            .collect();
        let radiosity = read_radiosity_attribute(&prim, blob);
        let expected = expected_vertex_radiosity(&mesh, &sol);
        assert_eq!(colors.len(), expected.len());
        let mut clipped = 0;
        for (k, (v, b)) in expected.iter().enumerate() {
            let c = Rgb::from(colors[k]);
            assert!(c.min_element() >= 0.0 && c.max_element() <= 1.0, "vertex {v}: {c}");
            let exposed = *b / std::f32::consts::PI * scale;
            if exposed.max_element() > 1.0 {
                clipped += 1;
                // The HDR attribute keeps what the colour clips.
                assert!((radiosity[k] / std::f32::consts::PI * scale).max_element() > 1.0);
            }
            assert!(
                close(c, exposed.clamp(Rgb::ZERO, Rgb::ONE)),
                "vertex {v}: {c} vs {exposed}"
            );
        }
        assert!(
            clipped > 0,
            "{exposure:?}: no vertex brighter than white, the test tests nothing"
        );
    }
}

#[test]
fn radiosity_attribute_is_the_display_radiosity_at_the_vertices() {
    let (_, _, mesh, sol) = solved();
    // Flat: every corner of element i carries B_i + rho_i * ambient (the display radiosity,
    // ambient included), computed here from the solution's fields.
    let baked = BakedMesh::new(
        &mesh,
        &sol,
        &BakeSettings {
            shading: Shading::Flat,
            ..Default::default()
        },
    );
    let bytes = export::gltf::to_glb(&baked).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = gltf.blob.as_deref().unwrap();
    let prim = gltf.meshes().next().unwrap().primitives().next().unwrap();
    let radiosity = read_radiosity_attribute(&prim, blob);
    let mut k = 0;
    for (i, e) in mesh.elements.iter().enumerate() {
        let want = sol.radiosity[i] + e.reflectance * sol.ambient;
        for _ in e.corner_ids() {
            assert!(close(radiosity[k], want), "element {i}: {} vs {want}", radiosity[k]);
            k += 1;
        }
    }
    assert_eq!(k, radiosity.len());
    // Gouraud: the vertex average computed independently above.
    let baked = BakedMesh::new(&mesh, &sol, &BakeSettings::default());
    let bytes = export::gltf::to_glb(&baked).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = gltf.blob.as_deref().unwrap();
    let prim = gltf.meshes().next().unwrap().primitives().next().unwrap();
    let radiosity = read_radiosity_attribute(&prim, blob);
    let expected = expected_vertex_radiosity(&mesh, &sol);
    assert_eq!(radiosity.len(), expected.len());
    for (k, (v, b)) in expected.iter().enumerate() {
        assert!(close(radiosity[k], *b), "vertex {v}: {} vs {b}", radiosity[k]);
    }
    let extras: serde_json::Value =
        serde_json::from_str(gltf.meshes().next().unwrap().extras().as_ref().unwrap().get()).unwrap();
    assert!(extras["_RADIOSITY"].as_str().unwrap().contains("W/m^2"));
}

/// A strict PLY header grammar, written here from the PLY format's description: `ply`, one
/// `format`, then `comment`/`obj_info` lines, `element NAME COUNT` each followed by its
/// `property TYPE NAME` / `property list TYPE TYPE NAME` lines, and `end_header`. Returns the
/// comments and, per element, its count and (type, name) properties.
#[allow(clippy::type_complexity)]
fn parse_ply_header(header: &str) -> Result<(Vec<String>, Vec<(String, usize, Vec<(String, String)>)>), String> {
    const SCALARS: [&str; 16] = [
        "char", "uchar", "short", "ushort", "int", "uint", "float", "double", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "float32", "float64",
    ];
    let mut lines = header.split('\n');
    if lines.next() != Some("ply") {
        return Err("first line is not `ply`".into());
    }
    let (mut comments, mut elements) = (Vec::new(), Vec::<(String, usize, Vec<(String, String)>)>::new());
    let mut format = None;
    for line in lines.by_ref() {
        let words: Vec<&str> = line.split(' ').collect();
        match words[0] {
            "format" if words.len() == 3 && format.is_none() => format = Some(words[1].to_string()),
            "comment" | "obj_info" => comments.push(line[words[0].len()..].trim_start().to_string()),
            "element" if words.len() == 3 => {
                let count = words[2].parse().map_err(|_| format!("bad count in `{line}`"))?;
                elements.push((words[1].to_string(), count, Vec::new()));
            }
            "property" => {
                let element = elements.last_mut().ok_or("a property before any element")?;
                let ok = match words[..] {
                    [_, t, _] => SCALARS.contains(&t),
                    [_, "list", a, b, _] => SCALARS.contains(&a) && SCALARS.contains(&b),
                    _ => false,
                };
                if !ok {
                    return Err(format!("bad property line `{line}`"));
                }
                element
                    .2
                    .push((words[1..words.len() - 1].join(" "), words[words.len() - 1].to_string()));
            }
            "end_header" if words.len() == 1 => break,
            _ => return Err(format!("unexpected header line `{line}`")),
        }
    }
    if format.as_deref() != Some("binary_little_endian") {
        return Err(format!("format {format:?}"));
    }
    Ok((comments, elements))
}

#[test]
fn ply_header_is_ascii_with_one_comment_per_line() {
    let (_, _, mesh, sol) = solved();
    for shading in [Shading::Gouraud, Shading::Flat] {
        let baked = BakedMesh::new(
            &mesh,
            &sol,
            &BakeSettings {
                shading,
                ..Default::default()
            },
        );
        let bytes = export::ply::to_ply(&baked);
        let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let header = &bytes[..end];
        // Printable ASCII and line feeds only: no UTF-8 (a `²` once broke plyfile), no CR, no tab.
        for (i, b) in header.iter().enumerate() {
            assert!(*b == b'\n' || (0x20..0x7f).contains(b), "header byte {i} is {b:#x}");
        }
        let header = std::str::from_utf8(header).unwrap();
        let (comments, elements) = parse_ply_header(header).unwrap();
        assert_eq!(comments.len(), 4, "{comments:?}");
        assert!(comments[0].starts_with("radiosity "));
        assert!(
            comments[1].contains("clamped to [0, 1]")
                && comments[1].contains("1/distance^2") == (shading == Shading::Gouraud)
        );
        let scale: f32 = comments[3].strip_prefix("exposure_scale ").unwrap().parse().unwrap();
        assert_eq!(scale, baked.exposure_scale);
        let names: Vec<(&str, usize)> = elements.iter().map(|(n, c, _)| (n.as_str(), *c)).collect();
        assert_eq!(
            names,
            [("vertex", baked.positions.len()), ("face", baked.triangles().len() / 3)]
        );
        let props: Vec<(&str, &str)> = elements[0].2.iter().map(|(t, n)| (t.as_str(), n.as_str())).collect();
        assert_eq!(
            props,
            [
                ("float", "x"),
                ("float", "y"),
                ("float", "z"),
                ("float", "nx"),
                ("float", "ny"),
                ("float", "nz"),
                ("uchar", "red"),
                ("uchar", "green"),
                ("uchar", "blue"),
                ("float", "radiosity_r"),
                ("float", "radiosity_g"),
                ("float", "radiosity_b"),
            ]
        );
        assert_eq!(
            elements[1].2,
            [("list uchar uint".to_string(), "vertex_indices".to_string())]
        );
        // And the body has exactly the size the header declares: 39 bytes a vertex, 1 + 3 * 4 a
        // triangle (the corners of the elements, fanned).
        let triangles: usize = baked.faces.iter().map(|f| f.len() - 2).sum();
        let body = 39 * baked.positions.len() + 13 * triangles;
        assert_eq!(bytes.len() - end, body);
    }
    // Anything not printable ASCII in a comment's text becomes `?`, newlines included.
    assert_eq!(export::ply::comment("1/d²\nnext"), "1/d??next");
}

#[test]
fn lightmapped_glb_embeds_the_atlas_as_an_srgb_png_on_the_second_uv_set() {
    let (_, scene, mesh, sol) = solved();
    let settings = export::lightmap::LightmapSettings {
        texels_per_metre: 32.0,
        ..Default::default()
    };
    let map = export::lightmap::Lightmap::bake(&scene, &mesh, &sol, &settings, true);
    let baked = BakedMesh::new(&mesh, &sol, &BakeSettings::default()).with_lightmap(&map);
    let bytes = export::gltf::to_glb(&baked).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = gltf.blob.as_deref().unwrap();

    // The material binds texture 0 as its emissive texture on TEXCOORD_1, and stays unlit.
    let material = gltf.materials().next().unwrap();
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let doc: serde_json::Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    assert!(doc["materials"][0]["extensions"]["KHR_materials_unlit"].is_object());
    let info = material.emissive_texture().expect("emissive texture");
    assert_eq!(info.tex_coord(), 1);
    let texture = info.texture();
    assert_eq!(texture.index(), 0);
    assert_eq!(texture.sampler().mag_filter(), Some(gltf::texture::MagFilter::Linear));
    let extras: serde_json::Value = serde_json::from_str(material.extras().as_ref().unwrap().get()).unwrap();
    assert!(extras["lightmap"]["encoding"].as_str().unwrap().contains("8-bit sRGB"));
    assert!(extras["lightmap"]["hdr"].as_str().unwrap().contains(".lightmap.exr"));

    // The image lives in the BIN chunk as a PNG the `image` crate decodes, the atlas's size.
    let gltf::image::Source::View { view, mime_type } = texture.source().source() else {
        panic!("the lightmap is not embedded");
    };
    assert_eq!(mime_type, "image/png");
    let png = &blob[view.offset()..view.offset() + view.length()];
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let decoded = image::load_from_memory_with_format(png, image::ImageFormat::Png)
        .unwrap()
        .to_rgb8();
    assert_eq!(decoded.dimensions(), (map.image.width, map.image.height));
    // Each texel is the sRGB encoding (the independent `srgb8` here) of the atlas's radiance
    // times the mesh's exposure scale, clamped: the mapping of COLOR_0. Within 1 step: the two
    // encoders round ties and the power function's last bits differently.
    let k = baked.exposure_scale;
    for (p, q) in map.image.pixels.iter().zip(decoded.pixels()) {
        let c = *p * k;
        for (got, want) in q.0.iter().zip([c.x, c.y, c.z]) {
            assert!((*got as i32 - srgb8(want) as i32).abs() <= 1, "{got} vs {want}");
        }
    }
}
