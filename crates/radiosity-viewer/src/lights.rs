//! Light groups for relighting. The solution is linear in the emission, so the scene solved
//! with one group's emitters alone (every other emitting material's emission zeroed, every
//! other point or spot light removed) gives that group's share of B and H; the page mixes the
//! shares with one weight per group, with no new solve.

use radiosity::scene::SceneDescription;
use serde::Serialize;

/// One emitting material or one point/spot light.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LightGroup {
    pub name: String,
    /// `material` or `light`.
    pub kind: &'static str,
}

/// The scene's light groups, or why relighting is not offered.
pub fn groups(desc: &SceneDescription) -> Result<Vec<LightGroup>, String> {
    if !desc.meshes.is_empty() {
        return Err("relighting is not offered for scenes with mesh files (their emitters are not split)".into());
    }
    let materials = desc
        .materials
        .iter()
        .filter(|m| m.radiant_emission().iter().any(|&e| e > 0.0))
        .map(|m| LightGroup {
            name: m.name.clone(),
            kind: "material",
        });
    let lights = desc.lights.iter().map(|l| LightGroup {
        name: l.name().to_string(),
        kind: "light",
    });
    Ok(materials.chain(lights).collect())
}

/// The scene with only `group` emitting.
pub fn alone(desc: &SceneDescription, group: &LightGroup) -> SceneDescription {
    let mut d = desc.clone();
    for m in &mut d.materials {
        if !(group.kind == "material" && m.name == group.name) {
            m.emission = [0.0; 3];
            m.emission_lm_m2 = None;
            m.emission_color = None;
        }
    }
    d.lights.retain(|l| group.kind == "light" && l.name() == group.name);
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use radiosity::scene::builtin::builtin;

    #[test]
    fn each_group_alone_emits_its_share() {
        let desc = builtin("cornell-box").unwrap();
        let g = groups(&desc).unwrap();
        assert_eq!(
            g.len(),
            1,
            "the Cornell box has one emitting material and no point lights"
        );
        let whole = radiosity::PreparedScene::new(&desc).unwrap().emitted_power();
        let part = radiosity::PreparedScene::new(&alone(&desc, &g[0]))
            .unwrap()
            .emitted_power();
        assert_eq!(whole, part);
        let other = LightGroup {
            name: "none".into(),
            kind: "light",
        };
        assert_eq!(
            radiosity::PreparedScene::new(&alone(&desc, &other))
                .map(|s| s.emitted_power())
                .unwrap_or_default(),
            radiosity::Rgb::ZERO
        );
    }

    #[test]
    fn the_groups_solved_alone_add_up_to_the_whole() {
        // The premise of relighting: B is linear in the emission. The Cornell box with a point
        // light beside its ceiling light; Gauss–Seidel to a residual of 1e-6, so the sum and
        // the whole agree to far better than the 1e-3 asserted (f32 sums of ~1e3 terms).
        let mut desc = builtin("cornell-box").unwrap();
        desc.lights.push(radiosity::scene::LightDesc::point(
            "bulb",
            [0.15, 0.3, -0.25],
            [0.5, 0.4, 0.3],
        ));
        desc.settings.element_size = 0.14;
        desc.settings.patch_size = 0.14;
        desc.settings.solver = radiosity::Solver::GaussSeidel;
        desc.settings.threshold = 1e-6;
        let g = groups(&desc).unwrap();
        assert_eq!(g.len(), 2);
        let settings = radiosity::StageSettings::from_file(&desc.settings);
        let solve = |d: SceneDescription| {
            let mut s = radiosity::Session::new(d, &settings).unwrap();
            s.run().unwrap();
            s.solution().radiosity.clone()
        };
        let whole = solve(desc.clone());
        let parts: Vec<_> = g.iter().map(|group| solve(alone(&desc, group))).collect();
        let peak = whole.iter().map(|b| b.max_element()).fold(0.0f32, f32::max);
        for (e, b) in whole.iter().enumerate() {
            let sum = parts[0][e] + parts[1][e];
            assert!(
                (sum - *b).abs().max_element() <= 1e-3 * peak,
                "element {e}: {sum} vs {b}"
            );
        }
        assert!(
            parts[1].iter().any(|b| b.max_element() > 1e-3 * peak),
            "the bulb lights something"
        );
    }

    #[test]
    fn an_imported_file_has_a_group_per_emitting_material() {
        // A scene file bringing in an OBJ with two emitting materials beside its own: loading
        // resolves the mesh into objects and `PREFIX/NAME` materials, so each imported emitter
        // is a group, and the groups alone add up to the whole emitted power.
        let dir = std::env::temp_dir().join(format!("radiosity-viewer-groups-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("lamps.mtl"),
            "newmtl warm\nKd 0.5 0.5 0.5\nKe 4 3 2\nnewmtl cold\nKd 0.5 0.5 0.5\nKe 1 2 5\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("lamps.obj"),
            "mtllib lamps.mtl\nv 0.2 1.9 0.2\nv 0.2 1.9 0.6\nv 0.6 1.9 0.6\nv 0.6 1.9 0.2\n\
             v 1.2 1.9 1.2\nv 1.2 1.9 1.6\nv 1.6 1.9 1.6\nv 1.6 1.9 1.2\n\
             usemtl warm\nf 1 4 3 2\nusemtl cold\nf 5 8 7 6\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("scene.toml"),
            "[[material]]\nname = \"white\"\nreflectance = [0.6, 0.6, 0.6]\n\n\
             [[object]]\nname = \"room\"\nmaterial = \"white\"\n\
             shape = { type = \"box\", min = [0, 0, 0], max = [2, 2, 2], inside = true }\n\n\
             [[mesh]]\nfile = \"lamps.obj\"\n",
        )
        .unwrap();
        let desc = radiosity::load_file(&dir.join("scene.toml")).unwrap();
        let g = groups(&desc).unwrap();
        let names: Vec<&str> = g.iter().map(|g| g.name.as_str()).collect();
        assert_eq!(names.len(), 2, "{names:?}");
        assert!(names.iter().all(|n| n.starts_with("lamps")), "{names:?}");
        let power = |d: &SceneDescription| radiosity::PreparedScene::new(d).unwrap().emitted_power();
        let parts = g
            .iter()
            .map(|group| power(&alone(&desc, group)))
            .fold(radiosity::Rgb::ZERO, |a, b| a + b);
        let whole = power(&desc);
        assert!(
            (parts - whole).abs().max_element() <= 1e-5 * whole.max_element(),
            "{parts} vs {whole}"
        );
        assert!(g.iter().all(|group| power(&alone(&desc, group)).max_element() > 0.0));
        std::fs::remove_dir_all(&dir).ok();
    }
}
