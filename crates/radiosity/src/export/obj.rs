//! Writing a prepared scene as Wavefront OBJ with an MTL library: one `o` per object, one face
//! per surface (planar convex polygons, anticlockwise about their normals), and per material
//! `Kd` (reflectance ρ) and `Ke` (exitance E, W/m², the convention the importer reads back).

use std::fmt::Write as _;
use std::path::Path;

use super::ExportError;
use crate::prepared::PreparedScene;

/// The OBJ text (referencing `mtl_name`) and the MTL text of a scene's surfaces.
pub fn to_obj(scene: &PreparedScene, mtl_name: &str) -> (String, String) {
    let mut obj = format!("# radiosity {}\nmtllib {mtl_name}\n", env!("CARGO_PKG_VERSION"));
    let mut mtl = String::from("# radiosity materials: Kd = diffuse reflectance, Ke = exitance in W/m^2\n");
    for m in &scene.materials {
        let _ = writeln!(
            mtl,
            "newmtl {}\nKd {} {} {}\nKe {} {} {}\n",
            m.name.replace(char::is_whitespace, "_"),
            m.reflectance.x,
            m.reflectance.y,
            m.reflectance.z,
            m.emission.x,
            m.emission.y,
            m.emission.z
        );
    }
    let mut next_vertex = 1usize;
    let mut current_object = None;
    for s in &scene.surfaces {
        if current_object != Some(&s.object) {
            let _ = writeln!(obj, "o {}", s.object.replace(char::is_whitespace, "_"));
            current_object = Some(&s.object);
        }
        let material = &scene.materials[s.material.0 as usize].name;
        let _ = writeln!(obj, "usemtl {}", material.replace(char::is_whitespace, "_"));
        for v in &s.vertices {
            let _ = writeln!(obj, "v {} {} {}", v.x, v.y, v.z);
        }
        let _ = write!(obj, "f");
        for k in 0..s.vertices.len() {
            let _ = write!(obj, " {}", next_vertex + k);
        }
        obj.push('\n');
        next_vertex += s.vertices.len();
    }
    (obj, mtl)
}

/// Writes `path` (.obj) and the MTL beside it (same name, `.mtl`), each atomically
/// ([`crate::output::write_atomically`]); the MTL first, so that a new OBJ never names a
/// library that failed to write.
pub fn write(path: &Path, scene: &PreparedScene) -> Result<(), ExportError> {
    let mtl_path = path.with_extension("mtl");
    let mtl_name = mtl_path.file_name().and_then(|n| n.to_str()).unwrap_or("materials.mtl");
    let (obj, mtl) = to_obj(scene, mtl_name);
    for (p, text) in [(mtl_path.as_path(), mtl), (path, obj)] {
        crate::output::write_bytes_atomically(p, text.as_bytes()).map_err(|source| ExportError::Io {
            file: p.to_path_buf(),
            source,
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scene_written_to_obj_reads_back_with_the_same_surfaces_and_materials() {
        let desc = crate::scene::builtin::builtin("cornell-box").unwrap();
        let scene = crate::testing::prepare(&desc);
        let dir = std::env::temp_dir().join(format!("radiosity-obj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cornell.obj");
        write(&path, &scene).unwrap();
        let back = crate::testing::prepare(&crate::scene::load_file(&path).unwrap());
        assert_eq!(back.surfaces.len(), scene.surfaces.len());
        // Surfaces in the same order: same vertices (printed with Rust's shortest round-trip
        // formatting, so exact), normals and materials.
        for (a, b) in scene.surfaces.iter().zip(&back.surfaces) {
            assert_eq!(a.vertices, b.vertices);
            assert!((a.normal - b.normal).length() < 1e-6);
            let (ma, mb) = (
                scene.material(crate::prepared::SurfaceId(0)),
                &back.materials[b.material.0 as usize],
            );
            let _ = ma;
            let ma = &scene.materials[a.material.0 as usize];
            assert_eq!(ma.reflectance, mb.reflectance);
            assert_eq!(ma.emission, mb.emission);
            assert!(
                mb.name.ends_with(&ma.name.replace(' ', "_")),
                "{} vs {}",
                mb.name,
                ma.name
            );
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
