//! The `.glb` export that keeps the imported glTF document (`export::gltf_keep`), read back
//! with the `gltf` crate. The input is the fixture `tests/data/keep.gltf` (written by
//! `tests/data/make_keep_fixture.py` with Python's standard library), placed and lit by the
//! scene file `tests/data/keep-scene.toml`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::{Mat4, Vec3};
use radiosity::Rgb;
use radiosity::export::{self, BakedMesh, gltf_keep};
use radiosity::render::Exposure;
use radiosity::session::Bake;
use radiosity::{Session, StageSettings, scene};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn solved() -> (Session, BakedMesh, scene::GltfSource) {
    solved_with(|_| {})
}

/// [`solved`] with the scene file's settings changed by `edit`.
fn solved_with(edit: impl FnOnce(&mut scene::Settings)) -> (Session, BakedMesh, scene::GltfSource) {
    let path = data("keep-scene.toml");
    let mut desc = scene::load_file(&path).unwrap();
    edit(&mut desc.settings);
    let settings = StageSettings::from_file(&desc.settings);
    let mut session = Session::new(desc, &settings).unwrap();
    session.run().unwrap();
    let (baked, _) = session.bake(&Bake {
        display: session.settings().display,
        ambient: true,
        exposure: Exposure::Auto,
        lightmap: None,
    });
    let sources = scene::gltf_sources(&path).unwrap();
    assert_eq!(sources.len(), 1, "{sources:?}");
    assert_eq!(sources[0].label, "model");
    (session, baked, sources[0].clone())
}

/// The float VEC3 values of an accessor, read by hand from the GLB binary chunk.
fn vec3s(accessor: &gltf::Accessor, blob: &[u8]) -> Vec<Vec3> {
    assert_eq!(accessor.data_type(), gltf::accessor::DataType::F32);
    assert_eq!(accessor.dimensions(), gltf::accessor::Dimensions::Vec3);
    let view = accessor.view().unwrap();
    let stride = view.stride().unwrap_or(12);
    let start = view.offset() + accessor.offset();
    (0..accessor.count())
        .map(|i| {
            let at = |k: usize| {
                let o = start + i * stride + 4 * k;
                f32::from_le_bytes(blob[o..o + 4].try_into().unwrap())
            };
            Vec3::new(at(0), at(1), at(2))
        })
        .collect()
}

/// World matrices of the nodes of the default scene, composed down from its roots.
fn world_matrices(doc: &gltf::Document) -> HashMap<usize, Mat4> {
    let mut out = HashMap::new();
    let mut stack: Vec<(gltf::Node, Mat4)> = doc
        .default_scene()
        .unwrap()
        .nodes()
        .map(|n| (n, Mat4::IDENTITY))
        .collect();
    while let Some((node, parent)) = stack.pop() {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        out.insert(node.index(), world);
        stack.extend(node.children().map(|c| (c, world)));
    }
    out
}

/// The triangles of a flat export: corners and their `_RADIOSITY`.
struct Flat {
    corners: Vec<[Vec3; 3]>,
    values: Vec<[Vec3; 3]>,
    /// The connected piece (triangles sharing vertices) each triangle is in: a surface, since
    /// the flat export's vertices are per surface.
    piece: Vec<usize>,
}

fn flat_export(baked: &BakedMesh) -> Flat {
    let bytes = export::gltf::to_glb(baked).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = gltf.blob.as_deref().unwrap();
    let prim = gltf.meshes().next().unwrap().primitives().next().unwrap();
    let positions = vec3s(&prim.get(&gltf::Semantic::Positions).unwrap(), blob);
    let radiosity = vec3s(&prim.get(&gltf::Semantic::Extras("RADIOSITY".into())).unwrap(), blob);
    let indices: Vec<u32> = prim.reader(|_| Some(blob)).read_indices().unwrap().into_u32().collect();
    let tri = |t: &[u32], v: &[Vec3]| [v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]];
    // Union-find over vertices joined by triangles.
    let mut parent: Vec<usize> = (0..positions.len()).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for t in indices.chunks(3) {
        for k in 1..3 {
            let (a, b) = (find(&mut parent, t[0] as usize), find(&mut parent, t[k] as usize));
            parent[a] = b;
        }
    }
    Flat {
        corners: indices.chunks(3).map(|t| tri(t, &positions)).collect(),
        values: indices.chunks(3).map(|t| tri(t, &radiosity)).collect(),
        piece: indices.chunks(3).map(|t| find(&mut parent, t[0] as usize)).collect(),
    }
}

impl Flat {
    /// The radiosity at `p` on a flat-export triangle facing `normal` that contains `p` (in
    /// surface `piece`, if given), interpolated linearly (as a GPU shows it), with its piece.
    fn at(&self, p: Vec3, normal: Vec3, piece: Option<usize>) -> Option<(Vec3, usize)> {
        for ((c, v), &q) in self.corners.iter().zip(&self.values).zip(&self.piece) {
            if piece.is_some_and(|x| x != q) {
                continue;
            }
            let n = (c[1] - c[0]).cross(c[2] - c[0]);
            let area2 = n.length();
            if area2 < 1e-12 || n.dot(normal) / area2 < 0.9 || (p - c[0]).dot(n / area2).abs() > 1e-4 {
                continue;
            }
            // Barycentric weights from the sub-triangles' signed areas.
            let w = [
                (c[2] - c[1]).cross(p - c[1]).dot(n) / (area2 * area2),
                (c[0] - c[2]).cross(p - c[2]).dot(n) / (area2 * area2),
                (c[1] - c[0]).cross(p - c[0]).dot(n) / (area2 * area2),
            ];
            if w.iter().all(|&x| x > -1e-4) {
                return Some((v[0] * w[0] + v[1] * w[1] + v[2] * w[2], q));
            }
        }
        None
    }
}

#[test]
fn kept_gltf_has_its_nodes_materials_and_textures_and_the_baked_light() {
    let (session, baked, source) = solved();
    let bytes = gltf_keep::to_glb(&source, session.scene(), &baked).unwrap();
    // The gltf crate validates the document as it reads it.
    let out = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = out.blob.as_deref().unwrap();

    // The input, read independently: its JSON and its external buffer.
    let input = gltf::Gltf::from_slice(&std::fs::read(data("keep.gltf")).unwrap()).unwrap();
    let input_bin = std::fs::read(data("keep.bin")).unwrap();

    // Nodes keep their indices, names, transforms and extras; the placement wraps them, and the
    // scene's own surfaces follow in one more node.
    for node in input.nodes() {
        let kept = out.nodes().nth(node.index()).unwrap();
        assert_eq!(kept.name(), node.name());
        assert_eq!(
            kept.transform().decomposed(),
            node.transform().decomposed(),
            "{:?}",
            node.name()
        );
        assert_eq!(
            kept.children().map(|c| c.index()).collect::<Vec<_>>(),
            node.children().map(|c| c.index()).collect::<Vec<_>>()
        );
    }
    let block = out.nodes().find(|n| n.name() == Some("Block")).unwrap();
    assert!(block.extras().as_ref().unwrap().get().contains("keep-me"));
    let roots: Vec<gltf::Node> = out.default_scene().unwrap().nodes().collect();
    let names: Vec<Option<&str>> = roots.iter().map(|n| n.name()).collect();
    assert_eq!(names, [Some("model"), Some(gltf_keep::SCENE_SURFACES_NODE)]);
    assert_eq!(roots[0].transform().decomposed().0, [0.0, 0.0, 0.5]);
    assert_eq!(
        roots[0].children().map(|c| c.name()).collect::<Vec<_>>(),
        [Some("Group")]
    );

    // Materials and the texture reference survive; the image is embedded byte for byte.
    let materials: Vec<Option<&str>> = out.materials().map(|m| m.name()).collect();
    assert_eq!(&materials[..2], [Some("Painted"), Some("Red")]);
    let painted = out.materials().next().unwrap();
    let texture = painted.pbr_metallic_roughness().base_color_texture().unwrap().texture();
    assert_eq!(texture.sampler().mag_filter(), Some(gltf::texture::MagFilter::Nearest));
    match texture.source().source() {
        gltf::image::Source::View { view, mime_type } => {
            assert_eq!(mime_type, "image/png");
            let png = std::fs::read(data("checker.png")).unwrap();
            assert_eq!(&blob[view.offset()..view.offset() + view.length()], png.as_slice());
        }
        s => panic!("image not embedded: {s:?}"),
    }
    let red = out
        .materials()
        .nth(1)
        .unwrap()
        .pbr_metallic_roughness()
        .base_color_factor();
    assert_eq!(red, [0.8, 0.1, 0.1, 1.0]);

    // Asset extras: the input's kept, the mapping added.
    let extras: serde_json::Value = serde_json::from_str(out.as_json().asset.extras.as_ref().unwrap().get()).unwrap();
    assert_eq!(extras["author"], "fixture");
    assert_eq!(
        extras["radiosity"]["exposure_scale"].as_f64().unwrap() as f32,
        baked.exposure_scale
    );

    // The baked light on the input's own primitives.
    let flat = flat_export(&baked);
    let worlds = world_matrices(&out.document);
    let mut largest_error = 0.0f32;
    let mut peak = 0.0f32;
    let mut block_top = Vec::new();
    let mut block_bottom = Vec::new();
    for node in input.nodes().filter(|n| n.mesh().is_some()) {
        let input_prim = node.mesh().unwrap().primitives().next().unwrap();
        let input_points: Vec<Vec3> = input_prim
            .reader(|_| Some(&input_bin))
            .read_positions()
            .unwrap()
            .map(Vec3::from)
            .collect();
        let indices: Vec<u32> = input_prim
            .reader(|_| Some(&input_bin))
            .read_indices()
            .unwrap()
            .into_u32()
            .collect();
        let kept = out.nodes().nth(node.index()).unwrap();
        let prim = kept.mesh().unwrap().primitives().next().unwrap();
        assert_eq!(prim.material().name(), input_prim.material().name());
        let positions = vec3s(&prim.get(&gltf::Semantic::Positions).unwrap(), blob);
        assert_eq!(positions, input_points);
        // The model's own attributes stay (the floor's texture coordinates).
        let input_uv = input_prim
            .reader(|_| Some(&input_bin))
            .read_tex_coords(0)
            .map(|t| t.into_f32().collect::<Vec<_>>());
        let kept_uv = prim
            .reader(|_| Some(blob))
            .read_tex_coords(0)
            .map(|t| t.into_f32().collect::<Vec<_>>());
        assert_eq!(kept_uv, input_uv);
        assert_eq!(node.name() == Some("Floor"), input_uv.is_some());
        let colors = vec3s(&prim.get(&gltf::Semantic::Colors(0)).unwrap(), blob);
        let radiosity = vec3s(&prim.get(&gltf::Semantic::Extras("RADIOSITY".into())).unwrap(), blob);
        assert_eq!(colors.len(), input_points.len());
        assert_eq!(radiosity.len(), input_points.len());
        for c in &colors {
            assert!(c.min_element() >= 0.0 && c.max_element() <= 1.0, "{c}");
        }

        // Each vertex in the scene: the file's hierarchy under the placement.
        let world = worlds[&node.index()];
        let points: Vec<Vec3> = input_points.iter().map(|p| world.transform_point3(*p)).collect();
        if node.name() == Some("Floor") {
            // (-0.5, 0, -0.5) scaled by (2, 1, 2), raised 0.1 by Group, moved 0.5 along +z.
            assert!(points[0].distance(Vec3::new(-1.0, 0.1, -0.5)) < 1e-6, "{}", points[0]);
        }
        // The solution at the vertex: on each of its triangles' surfaces (the surface under the
        // triangle's centroid), the flat export's value there (read back with the gltf crate),
        // averaged over the triangles.
        let mut sum = vec![Vec3::ZERO; points.len()];
        let mut count = vec![0u32; points.len()];
        for t in indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| points[t[k] as usize]);
            let normal = (b - a).cross(c - a).normalize();
            // The triangle's surface: the one under its centroid.
            let (_, piece) = flat
                .at((a + b + c) / 3.0, normal, None)
                .expect("a centroid on a baked triangle");
            for &v in t {
                let (value, _) = flat
                    .at(points[v as usize], normal, Some(piece))
                    .expect("a vertex on its surface");
                sum[v as usize] += value;
                count[v as usize] += 1;
            }
        }
        for v in 0..points.len() {
            let expected = sum[v] / count[v] as f32;
            largest_error = largest_error.max((radiosity[v] - expected).abs().max_element());
            peak = peak.max(expected.max_element());
            // COLOR_0 is B/π × the exposure scale, clamped.
            let color = (expected / std::f32::consts::PI * baked.exposure_scale).clamp(Vec3::ZERO, Vec3::ONE);
            assert!(
                (colors[v] - color).abs().max_element() < 1e-4,
                "{} vs {color}",
                colors[v]
            );
            if node.name() == Some("Block") {
                let up = world.transform_vector3(input_points[v]).y;
                // Vertices of the top face (all its triangles face +y) or of the bottom face.
                if up > 0.0 {
                    block_top.push(radiosity[v].x);
                } else {
                    block_bottom.push(radiosity[v].x);
                }
            }
        }
    }
    // Both sides sample the same baked triangles in f32; positions differ only by the rounding of
    // their transform compositions (~1e-7 m), so 1e-4 of the peak radiosity is ample.
    eprintln!("largest _RADIOSITY error {largest_error:.3e} W/m² (peak {peak:.3} W/m²)");
    assert!(peak > 0.0);
    assert!(largest_error <= 1e-4 * peak, "{largest_error} vs peak {peak}");
    // The lamp is above: the block's upper corners see it, its lower ones mostly the floor.
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    assert!(
        mean(&block_top) > mean(&block_bottom),
        "{block_top:?} vs {block_bottom:?}"
    );
}

#[test]
fn vertex_radiosity_lies_within_the_solution_around_it() {
    // Against the solved elements themselves: Gouraud values (the default averaged vertex
    // radiosity) are convex combinations of the elements around a vertex, so each baked vertex
    // lies between the least and the greatest element value on its surfaces within one element
    // (0.1 m) of it.
    // Averaged vertices: the direct-light default evaluates at the vertex itself, which at a
    // contact or border lies outside the range of the elements beside it.
    let (session, baked, source) = solved_with(|s| s.vertex_radiosity = radiosity::VertexRadiosity::Average);
    let bytes = gltf_keep::to_glb(&source, session.scene(), &baked).unwrap();
    let out = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = out.blob.as_deref().unwrap();
    let worlds = world_matrices(&out.document);
    let mesh = session.mesh();
    let solution = session.solution();
    let elements: Vec<(Vec3, Vec3, Rgb)> = (0..mesh.elements.len())
        .map(|e| {
            let el = &mesh.elements[e];
            (
                el.center,
                el.normal.normalize(),
                solution.display_radiosity(mesh, e, true),
            )
        })
        .collect();
    for name in ["Floor", "Block"] {
        let node = out.nodes().find(|n| n.name() == Some(name)).unwrap();
        let prim = node.mesh().unwrap().primitives().next().unwrap();
        let positions = vec3s(&prim.get(&gltf::Semantic::Positions).unwrap(), blob);
        let radiosity = vec3s(&prim.get(&gltf::Semantic::Extras("RADIOSITY".into())).unwrap(), blob);
        let indices: Vec<u32> = prim.reader(|_| Some(blob)).read_indices().unwrap().into_u32().collect();
        let points: Vec<Vec3> = positions
            .iter()
            .map(|p| worlds[&node.index()].transform_point3(*p))
            .collect();
        let mut normals: Vec<Vec<Vec3>> = vec![Vec::new(); points.len()];
        for t in indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| points[t[k] as usize]);
            for &v in t {
                normals[v as usize].push((b - a).cross(c - a).normalize());
            }
        }
        for (v, p) in points.iter().enumerate() {
            let near: Vec<Rgb> = elements
                .iter()
                .filter(|(c, n, _)| {
                    normals[v]
                        .iter()
                        .any(|m| n.dot(*m) > 0.9 && (*c - *p).dot(*m).abs() < 1e-3)
                        && c.distance(*p) < 0.1
                })
                .map(|e| e.2)
                .collect();
            assert!(!near.is_empty(), "{name} vertex {v} at {p}: no element near");
            let b = radiosity[v].x;
            let lo = near.iter().map(|r| r.x).fold(f32::INFINITY, f32::min);
            let hi = near.iter().map(|r| r.x).fold(f32::NEG_INFINITY, f32::max);
            // 1e-4 relative: f32 rounding of the weighted averages.
            assert!(
                b >= lo * (1.0 - 1e-4) && b <= hi * (1.0 + 1e-4),
                "{name} vertex {v}: {b} not in [{lo}, {hi}]"
            );
        }
    }
}

#[test]
fn a_scene_without_gltf_has_no_sources_and_a_bad_source_is_an_error() {
    assert!(scene::gltf_sources(Path::new("cornell-box")).unwrap().is_empty());
    let (session, baked, mut source) = solved();
    source.file = data("missing.gltf");
    let err = gltf_keep::to_glb(&source, session.scene(), &baked).unwrap_err();
    assert!(matches!(err, export::ExportError::Source { .. }), "{err}");
    assert!(err.to_string().contains("missing.gltf"), "{err}");
}
