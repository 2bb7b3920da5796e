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
}
