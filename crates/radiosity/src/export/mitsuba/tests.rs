use super::*;
use crate::scene::LightDesc;

/// The elements of an XML text as (tag, attributes), in document order, read back with
/// quick-xml's reader (so the text is well-formed XML).
fn elements(xml: &str) -> Vec<(String, Vec<(String, String)>)> {
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut out = Vec::new();
    loop {
        match reader.read_event().expect("well-formed XML") {
            Event::Start(e) | Event::Empty(e) => {
                let attrs = e
                    .attributes()
                    .map(|a| {
                        let a = a.unwrap();
                        (
                            a.key.as_ref().to_owned(),
                            a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                                .unwrap()
                                .into_owned(),
                        )
                    })
                    .collect();
                out.push((e.name().as_ref().to_owned(), attrs));
            }
            Event::Eof => break,
            _ => {}
        }
    }
    out
}

fn attr<'a>(e: &'a (String, Vec<(String, String)>), key: &str) -> Option<&'a str> {
    e.1.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
}

fn floats(s: &str) -> Vec<f32> {
    s.split(',').map(|x| x.trim().parse().unwrap()).collect()
}

/// The triangles of a PLY written by [`ply_bytes`], read by its header's counts.
fn ply_triangles(bytes: &[u8]) -> Vec<[Vec3; 3]> {
    let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    let count = |what: &str| -> usize {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {what} ")))
            .unwrap()
            .parse()
            .unwrap()
    };
    let (nv, nf) = (count("vertex"), count("face"));
    let f = |at: usize| f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    let verts: Vec<Vec3> = (0..nv)
        .map(|i| Vec3::new(f(end + 12 * i), f(end + 12 * i + 4), f(end + 12 * i + 8)))
        .collect();
    let mut at = end + 12 * nv;
    let mut tris = Vec::new();
    for _ in 0..nf {
        assert_eq!(bytes[at], 3);
        let idx = |k: usize| u32::from_le_bytes(bytes[at + 1 + 4 * k..at + 5 + 4 * k].try_into().unwrap()) as usize;
        tris.push([verts[idx(0)], verts[idx(1)], verts[idx(2)]]);
        at += 13;
    }
    assert_eq!(at, bytes.len(), "no bytes after the faces");
    tris
}

#[test]
fn the_cornell_box_exports_its_area_per_material_facing_out_of_the_front_and_emits_e_over_pi() {
    let scene = crate::testing::prepare(&crate::scene::builtin::builtin("cornell-box").unwrap());
    let settings = MitsubaSettings::default();
    let (xml, meshes) = to_mitsuba(&scene, "cornell", &settings);
    let els = elements(&xml);
    assert_eq!(els[0].0, "scene");
    assert_eq!(attr(&els[0], "version"), Some("3.0.0"));
    // Each material's PLY: the triangles' area (half the cross product, from the file's bytes)
    // is the area of its surfaces (the shoelace sum in the prepared scene), to f32 rounding; each
    // triangle's winding normal is its surface's normal.
    for (name, k, bytes) in &meshes {
        let tris = ply_triangles(bytes);
        let area: f32 = tris
            .iter()
            .map(|[a, b, c]| 0.5 * (*b - *a).cross(*c - *a).length())
            .sum();
        let expected: f32 = scene
            .surfaces
            .iter()
            .filter(|s| s.material.0 as usize == *k)
            .map(|s| s.area)
            .sum();
        assert!(
            (area - expected).abs() <= 1e-4 * expected,
            "{name}: {area} vs {expected}"
        );
        let normals: Vec<Vec3> = scene
            .surfaces
            .iter()
            .filter(|s| s.material.0 as usize == *k)
            .flat_map(|s| std::iter::repeat_n(s.normal, s.vertices.len() - 2))
            .collect();
        for (t, n) in tris.iter().zip(&normals) {
            let m = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
            assert!(m.dot(*n) > 0.999, "{name}: winding normal {m} vs {n}");
        }
        assert!(xml.contains(&format!("value=\"{name}\"")), "the XML names {name}");
    }
    // Area emitters: radiance L with π·L = E (a Lambertian emitter's exitance), and one per
    // emitting material.
    let emitting: Vec<&Material> = scene
        .materials
        .iter()
        .filter(|m| m.emission.max_element() > 0.0)
        .collect();
    let radiances: Vec<Vec<f32>> = els
        .windows(2)
        .filter(|w| w[0].0 == "emitter" && attr(&w[0], "type") == Some("area"))
        .map(|w| floats(attr(&w[1], "value").unwrap()))
        .collect();
    assert_eq!(radiances.len(), emitting.len());
    for (l, m) in radiances.iter().zip(&emitting) {
        for (l, e) in l.iter().zip(m.emission.to_array()) {
            assert!((l * std::f32::consts::PI - e).abs() <= 1e-5 * e);
        }
    }
    // One sensor per camera with its vertical field of view and the film size.
    let sensors: Vec<_> = els.iter().filter(|e| e.0 == "sensor").collect();
    assert_eq!(sensors.len(), scene.cameras.len());
    let fovs: Vec<f32> = els
        .iter()
        .filter(|e| e.0 == "float" && attr(e, "name") == Some("fov"))
        .map(|e| attr(e, "value").unwrap().parse().unwrap())
        .collect();
    assert_eq!(fovs, scene.cameras.iter().map(|c| c.fov_deg).collect::<Vec<_>>());
    let width = els.iter().find(|e| attr(e, "name") == Some("width")).unwrap();
    assert_eq!(attr(width, "value"), Some("512"));
    let filter = els.iter().find(|e| e.0 == "rfilter").unwrap();
    assert_eq!(attr(filter, "type"), Some("gaussian"));
}

#[test]
fn point_and_spot_lights_keep_their_intensity_and_cone_angles() {
    let mut desc = crate::scene::builtin::builtin("cornell-box").unwrap();
    desc.lights
        .push(LightDesc::point("bulb", [0.5, 0.5, 0.5], [4.0, 8.0, 12.0]));
    desc.lights.push(LightDesc::Spot {
        name: "spot".into(),
        position: [0.5, 0.9, 0.5],
        look_at: [0.5, 0.0, 0.5],
        power: Some([10.0; 3]),
        lumens: None,
        candela: None,
        color: None,
        cone_deg: 40.0,
        falloff_deg: Some(25.0),
    });
    let scene = crate::testing::prepare(&desc);
    let (xml, _) = to_mitsuba(&scene, "lights", &MitsubaSettings::default());
    let els = elements(&xml);
    let value = |i: usize, name: &str| -> Vec<f32> {
        let e = els[i..].iter().find(|e| attr(e, "name") == Some(name)).unwrap();
        floats(attr(e, "value").unwrap())
    };
    let point = els.iter().position(|e| attr(e, "type") == Some("point")).unwrap();
    // A point light radiates Φ/4π W/sr in every direction.
    let i = value(point, "intensity");
    for (c, p) in [4.0f32, 8.0, 12.0].iter().enumerate() {
        assert!((i[c] - p / (4.0 * std::f32::consts::PI)).abs() < 1e-6);
    }
    let spot = els.iter().position(|e| attr(e, "type") == Some("spot")).unwrap();
    assert!((value(spot, "cutoff_angle")[0] - 40.0).abs() < 1e-3);
    // Widened from 25° for the same power (the matched width is tested below), within the cone.
    let beam = value(spot, "beam_width")[0];
    assert!(beam > 25.0 && beam < 40.0, "{beam}");
    // On-axis intensity of a spot of power Φ: Φ over its weighted solid angle
    // 2π[(1 − cos 25°) + (cos 25° − cos 40°)/2] (the smoothstep averages one half).
    let (cb, cc) = (25f32.to_radians().cos(), 40f32.to_radians().cos());
    let omega = std::f32::consts::TAU * ((1.0 - cb) + 0.5 * (cb - cc));
    assert!((value(spot, "intensity")[0] - 10.0 / omega).abs() < 1e-4 * 10.0 / omega);
    let look = els[spot..].iter().find(|e| e.0 == "lookat").unwrap();
    assert_eq!(floats(attr(look, "origin").unwrap()), vec![0.5, 0.9, 0.5]);
    let t = floats(attr(look, "target").unwrap());
    assert!((t[1] - (0.9 - 1.0)).abs() < 1e-6 && t[0] == 0.5 && t[2] == 0.5);
}

/// The BSDF a node stands for, as (diffuse, mirror, dielectric) colours summed through the
/// blends: what Mitsuba evaluates, since every lobe is linear in its colour.
fn lobes(node: &Node) -> [Rgb; 3] {
    let colour = |n: &Node, name: &str| {
        let c = n
            .children
            .iter()
            .find(|c| c.attributes.iter().any(|(k, v)| *k == "name" && v == name))
            .unwrap();
        let v = floats(&c.attributes.iter().find(|(k, _)| *k == "value").unwrap().1);
        Rgb::new(v[0], v[1], v[2])
    };
    let kind = &node.attributes.iter().find(|(k, _)| *k == "type").unwrap().1;
    match kind.as_str() {
        "diffuse" => [colour(node, "reflectance"), Rgb::ZERO, Rgb::ZERO],
        "conductor" => [Rgb::ZERO, colour(node, "specular_reflectance"), Rgb::ZERO],
        "dielectric" => {
            assert_eq!(
                colour(node, "specular_reflectance"),
                colour(node, "specular_transmittance")
            );
            [Rgb::ZERO, Rgb::ZERO, colour(node, "specular_transmittance")]
        }
        "blendbsdf" => {
            let weight = node.children.iter().find(|c| c.name == "float").unwrap();
            let w = floats(&weight.attributes.iter().find(|(k, _)| *k == "value").unwrap().1)[0];
            let (a, b) = (lobes(&node.children[1]), lobes(&node.children[2]));
            [0, 1, 2].map(|k| a[k] * (1.0 - w) + b[k] * w)
        }
        other => panic!("unexpected BSDF {other}"),
    }
}

#[test]
fn blended_materials_sum_to_the_path_tracers_lobes() {
    let mut m = crate::testing::prepare(&crate::scene::builtin::builtin("cornell-box").unwrap()).materials[0].clone();
    for (rho, mirror, glass) in [
        (Rgb::new(0.6, 0.3, 0.1), Rgb::ZERO, Rgb::ZERO),
        (Rgb::new(0.5, 0.2, 0.2), Rgb::splat(0.3), Rgb::ZERO),
        (Rgb::ZERO, Rgb::new(0.9, 0.8, 0.7), Rgb::ZERO),
        (Rgb::splat(0.1), Rgb::splat(0.2), Rgb::new(0.6, 0.65, 0.7)),
    ] {
        (m.reflectance, m.mirror, m.transmission) = (rho, mirror, glass);
        let got = lobes(&bsdf(&m));
        for (g, want) in got.iter().zip([rho, mirror, glass]) {
            // f32 products and quotients of a few terms.
            assert!(
                (*g - want).abs().max_element() < 1e-6,
                "{got:?} vs {rho} {mirror} {glass}"
            );
        }
    }
}

#[test]
fn the_matched_beam_width_gives_mitsubas_spot_the_projects_power() {
    for (beam, cutoff) in [(25f32, 40f32), (0.0, 30.0), (10.0, 80.0), (30.0, 30.0)] {
        let (b, c) = ((beam as f64).to_radians(), (cutoff as f64).to_radians());
        let wide = matched_beam_width(b, c);
        assert!(wide >= b - 1e-12 && wide <= c + 1e-12);
        // Mitsuba's profile at the widened beam, integrated over the sphere by the midpoint rule
        // in θ (O(h²), h = c/20000: far below 1e-6 relative), against the project's own solid
        // angle of the same cone (photometry.rs, in f32: its cosines give ~1e-6 relative for
        // the narrowest ring here).
        let n = 20_000;
        let mut power = 0.0;
        for k in 0..n {
            let t = c * (k as f64 + 0.5) / n as f64;
            let profile = if t <= wide { 1.0 } else { (c - t) / (c - wide) };
            power += t.sin() * profile * c / n as f64;
        }
        let cone = crate::photometry::SpotCone {
            axis: Vec3::Y,
            cos_cone: cutoff.to_radians().cos(),
            cos_falloff: beam.to_radians().cos(),
        };
        let ours = cone.solid_angle() as f64 / std::f64::consts::TAU;
        assert!((power - ours).abs() < 1e-5 * ours, "{beam}/{cutoff}: {power} vs {ours}");
    }
}

#[test]
fn every_pixel_filter_maps_to_the_mitsuba_plugin_of_its_name() {
    use crate::enums::PixelFilter;
    use crate::render::filter::Filter;
    for kind in [
        PixelFilter::Box,
        PixelFilter::Tent,
        PixelFilter::Gaussian,
        PixelFilter::Mitchell,
    ] {
        let (plugin, _, exact) = mitsuba_rfilter(&Filter::new(kind));
        assert_eq!(plugin, kind.to_string(), "{kind}");
        // The defaults are Mitsuba's (filter.rs), so each maps exactly.
        assert!(exact, "{kind}");
    }
    let (_, params, exact) = mitsuba_rfilter(&Filter::with(PixelFilter::Gaussian, 0.0, 0.8, 0.0, 0.0));
    assert!(exact && params == vec![("stddev", 0.8)]);
    // A Gaussian cut at 1 px is not Mitsuba's (cut at 4 stddev = 2 px).
    assert!(!mitsuba_rfilter(&Filter::with(PixelFilter::Gaussian, 1.0, 0.5, 0.0, 0.0)).2);
    let (_, params, _) = mitsuba_rfilter(&Filter::with(PixelFilter::Mitchell, 0.0, 0.5, 0.2, 0.4));
    assert_eq!(params, vec![("B", 0.2), ("C", 0.4)]);
}
