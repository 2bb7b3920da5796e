//! Bad scene input gives a specific error (file, line and column, object, what is wrong), never a
//! panic. Every scene here is a TOML text whose line numbers the assertions count from 1.

use std::path::{Path, PathBuf};

use radiosity::error::{Invalid, SceneError};
use radiosity::scene::{load_file, parse_json, parse_toml};

/// A light and its material, appended after each test's own lines (so their numbers hold), to
/// make otherwise valid scenes renderable.
const LAMP: &str = r#"
[[material]]
name = "lamp"
reflectance = [0.5, 0.5, 0.5]
emission = [10.0, 10.0, 10.0]

[[object]]
name = "lamp"
material = "lamp"
shape = { type = "quad", corner = [0.0, 1.0, 0.0], edge_u = [0.0, 0.0, 1.0], edge_v = [1.0, 0.0, 0.0] }
"#;

/// A material `red` (lines 1–3) to refer to from objects (which start on line 5).
const RED: &str = "[[material]]\nname = \"red\"\nreflectance = [0.5, 0.1, 0.1]\n\n";

fn parse(src: &str) -> SceneError {
    let src = format!("{src}{LAMP}");
    match parse_toml(&src, Some(Path::new("scene.toml"))) {
        Ok(_) => panic!("scene should be rejected:\n{src}"),
        Err(e) => e,
    }
}

/// Asserts the message starts with `scene.toml:LINE:COLUMN: OBJECT` and returns it.
fn message_at(e: &SceneError, line: usize, column: usize, object: &str) -> String {
    let message = e.to_string();
    let prefix = format!("scene.toml:{line}:{column}: {object}");
    assert!(message.starts_with(&prefix), "expected `{prefix}…`, got `{message}`");
    message
}

/// A validation error: its kind, after checking line, column and object in location and message.
fn invalid(src: &str, line: usize, column: usize, object: &str) -> (Invalid, String) {
    let e = parse(src);
    let message = message_at(&e, line, column, object);
    match e {
        SceneError::Invalid { kind, location } => {
            assert_eq!(location.file.as_deref(), Some(Path::new("scene.toml")));
            assert_eq!(location.line_column, Some((line, column)), "{message}");
            assert_eq!(location.object.as_deref(), Some(object), "{message}");
            (kind, message)
        }
        other => panic!("expected SceneError::Invalid, got {other:?}"),
    }
}

/// A syntax or deserialization error, after checking line, column and object; its message.
fn syntax(src: &str, line: usize, column: usize, object: &str) -> String {
    let e = parse(src);
    let display = message_at(&e, line, column, object);
    match e {
        SceneError::Syntax { location, message } => {
            assert_eq!(location.line_column, Some((line, column)), "{display}");
            assert_eq!(location.object.as_deref(), Some(object), "{display}");
            message
        }
        other => panic!("expected SceneError::Syntax, got {other:?}"),
    }
}

fn object(shape: &str) -> String {
    format!("{RED}[[object]]\nname = \"thing\"\nmaterial = \"red\"\nshape = {shape}\n")
}

fn camera(lines: &str) -> String {
    format!("[[camera]]\nname = \"eye\"\n{lines}")
}

// --- Unknown keys, wrong types, syntax -------------------------------------------------------

#[test]
fn unknown_top_level_key() {
    let m = syntax("colour = 1\n", 1, 1, "colour");
    assert!(m.contains("unknown field `colour`") && m.contains("`material`"), "{m}");
}

#[test]
fn unknown_key_in_material() {
    let m = syntax(
        "[[material]]\nname = \"red\"\nreflectance = [0.5, 0.1, 0.1]\nshine = 2.0\n",
        4,
        1,
        "material[0].shine (material \"red\")",
    );
    assert!(m.contains("unknown field `shine`") && m.contains("`emission`"), "{m}");
}

#[test]
fn unknown_key_in_object() {
    let src = format!("{RED}[[object]]\nname = \"ball\"\nmaterial = \"red\"\ncolor = \"red\"\n");
    let m = syntax(&src, 8, 1, "object[0].color (object \"ball\")");
    assert!(m.contains("unknown field `color`") && m.contains("`two_sided`"), "{m}");
}

#[test]
fn unknown_key_in_inline_shape_points_at_the_key() {
    let src = object(r#"{ type = "sphere", center = [0.0, 0.0, 0.0], raduis = 1.0 }"#);
    let m = syntax(&src, 8, 54, "object[0].shape.raduis (object \"thing\")");
    assert!(m.contains("unknown field `raduis`") && m.contains("`radius`"), "{m}");
}

#[test]
fn unknown_key_in_shape_table() {
    let src = format!(
        "{RED}[[object]]\nmaterial = \"red\"\n\n[object.shape]\ntype = \"sphere\"\nradius = 1.0\nraduis = 1.0\n"
    );
    let m = syntax(&src, 11, 1, "object[0].shape.raduis (object #1)");
    assert!(m.contains("unknown field `raduis`"), "{m}");
}

#[test]
fn unknown_shape_type() {
    let src = object(r#"{ type = "sphear", radius = 1.0 }"#);
    let m = syntax(&src, 8, 18, "object[0].shape.type (object \"thing\")");
    assert!(m.contains("unknown variant `sphear`") && m.contains("`sphere`"), "{m}");
}

#[test]
fn unknown_key_in_settings() {
    let m = syntax(
        "[settings]\nelement_size = 0.1\nthreshhold = 0.5\n",
        3,
        1,
        "settings.threshhold",
    );
    assert!(
        m.contains("unknown field `threshhold`") && m.contains("`threshold`"),
        "{m}"
    );
}

#[test]
fn wrong_type() {
    let m = syntax(
        "[[material]]\nname = \"red\"\nreflectance = \"red\"\n",
        3,
        15,
        "material[0].reflectance (material \"red\")",
    );
    assert!(m.contains("invalid type: string \"red\""), "{m}");
}

#[test]
fn negative_integer_setting() {
    let m = syntax("[settings]\nshadow_rays = -1\n", 2, 15, "settings.shadow_rays");
    assert!(m.contains("-1"), "{m}");
}

#[test]
fn toml_syntax_error() {
    // An unterminated string: still names the material it is in.
    let m = syntax(
        "[[material]]\nname = \"red\nreflectance = [0.5, 0.1, 0.1]\n",
        2,
        12,
        "material[0].name (material \"red\")",
    );
    assert!(m.contains("string"), "{m}");
}

#[test]
fn syntax_error_after_multibyte_characters_counts_characters() {
    let m = syntax("# é é\nx = \"éé\n", 2, 8, "x");
    assert!(m.contains("string"), "{m}");
}

// --- Materials ------------------------------------------------------------------------------

fn material(reflectance: &str, emission: &str) -> String {
    format!("[[material]]\nname = \"red\"\nreflectance = {reflectance}\nemission = {emission}\n")
}

#[test]
fn reflectance_of_one() {
    let (kind, m) = invalid(
        &material("[0.5, 1.0, 0.1]", "[0.0, 0.0, 0.0]"),
        3,
        21,
        "material[0].reflectance[1] (material \"red\")",
    );
    assert_eq!(kind, Invalid::ReflectanceOutOfRange { value: 1.0 });
    assert!(m.contains("outside [0, 1)"), "{m}");
}

#[test]
fn reflectance_above_one() {
    let (kind, m) = invalid(
        &material("[0.5, 0.1, 1.2]", "[0.0, 0.0, 0.0]"),
        3,
        26,
        "material[0].reflectance[2] (material \"red\")",
    );
    assert_eq!(kind, Invalid::ReflectanceOutOfRange { value: 1.2 });
    assert!(m.contains("reflectance 1.2 is outside [0, 1)"), "{m}");
}

#[test]
fn negative_reflectance() {
    let (kind, _) = invalid(
        &material("[-0.1, 0.1, 0.1]", "[0.0, 0.0, 0.0]"),
        3,
        16,
        "material[0].reflectance[0] (material \"red\")",
    );
    assert_eq!(kind, Invalid::ReflectanceOutOfRange { value: -0.1 });
}

#[test]
fn negative_emission() {
    let (kind, m) = invalid(
        &material("[0.5, 0.5, 0.5]", "[1.0, -2.0, 1.0]"),
        4,
        18,
        "material[0].emission[1] (material \"red\")",
    );
    assert_eq!(kind, Invalid::NegativeEmission { value: -2.0 });
    assert!(m.contains("emission -2 is negative"), "{m}");
}

#[test]
fn nan_reflectance() {
    let (kind, m) = invalid(
        &material("[nan, 0.1, 0.1]", "[0.0, 0.0, 0.0]"),
        3,
        16,
        "material[0].reflectance[0] (material \"red\")",
    );
    assert!(matches!(kind, Invalid::NonFinite { what: "reflectance", value } if value.is_nan()));
    assert!(m.contains("not a finite number (NaN)"), "{m}");
}

#[test]
fn infinite_emission() {
    let (kind, _) = invalid(
        &material("[0.5, 0.5, 0.5]", "[0.0, 0.0, inf]"),
        4,
        23,
        "material[0].emission[2] (material \"red\")",
    );
    assert_eq!(
        kind,
        Invalid::NonFinite {
            what: "emission",
            value: f32::INFINITY
        }
    );
}

#[test]
fn infinite_vertex() {
    let (kind, _) = invalid(
        &object(r#"{ type = "polygon", vertices = [[0.0, 0.0, 0.0], [1.0, -inf, 0.0], [0.0, 0.0, 1.0]] }"#),
        8,
        64,
        "object[0].shape.vertices[1][1] (object \"thing\")",
    );
    assert!(matches!(
        kind,
        Invalid::NonFinite {
            what: "vertex coordinate",
            ..
        }
    ));
}

#[test]
fn duplicate_material() {
    let src = format!("{RED}{RED}");
    let (kind, m) = invalid(&src, 6, 8, "material[1].name (material \"red\")");
    assert_eq!(
        kind,
        Invalid::DuplicateName {
            kind: "material",
            name: "red".into()
        }
    );
    assert!(m.contains("material name `red` is defined twice"), "{m}");
}

#[test]
fn unknown_material_lists_the_known_ones() {
    let src = format!(
        "{RED}[[object]]\nname = \"floor\"\nmaterial = \"blue\"\nshape = {{ type = \"disk\", radius = 1.0 }}\n"
    );
    let (kind, m) = invalid(&src, 7, 12, "object[0].material (object \"floor\")");
    assert_eq!(
        kind,
        Invalid::UnknownMaterial {
            name: "blue".into(),
            known: "lamp, red".into()
        }
    );
    assert!(
        m.contains("unknown material `blue`; defined materials: lamp, red"),
        "{m}"
    );
}

#[test]
fn unknown_box_face_material() {
    let (kind, _) = invalid(
        &object(r#"{ type = "box", min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 1.0], faces = { top = "blu" } }"#),
        8,
        87,
        "object[0].shape.faces.top (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::UnknownMaterial { name, .. } if name == "blu"));
}

// --- Polygons -------------------------------------------------------------------------------

fn polygon(vertices: &str) -> String {
    object(&format!("{{ type = \"polygon\", vertices = {vertices} }}"))
}

#[test]
fn polygon_with_two_vertices() {
    let (kind, m) = invalid(
        &polygon("[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]"),
        8,
        40,
        "object[0].shape.vertices (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::DegeneratePolygon { .. }));
    assert!(m.contains("2 vertices; a polygon needs at least 3"), "{m}");
}

#[test]
fn polygon_with_no_vertices() {
    let (kind, _) = invalid(&polygon("[]"), 8, 40, "object[0].shape.vertices (object \"thing\")");
    assert!(matches!(kind, Invalid::DegeneratePolygon { reason } if reason.starts_with("0 vertices")));
}

#[test]
fn collinear_polygon() {
    let (kind, m) = invalid(
        &polygon("[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]"),
        8,
        40,
        "object[0].shape.vertices (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::DegeneratePolygon { .. }));
    assert!(m.contains("zero area"), "{m}");
}

#[test]
fn coincident_vertices() {
    // Vertex 2 (column 75) repeats vertex 1.
    let (kind, m) = invalid(
        &polygon("[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]"),
        8,
        75,
        "object[0].shape.vertices[2] (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::DegeneratePolygon { .. }));
    assert!(m.contains("vertices 1 and 2 coincide"), "{m}");
}

#[test]
fn non_planar_quadrilateral() {
    let (kind, _) = invalid(
        &polygon("[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.2, 1.0], [0.0, 0.0, 1.0]]"),
        8,
        92,
        "object[0].shape.vertices[3] (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::NonPlanarPolygon { vertex: 3, distance_m } if distance_m > 0.05));
}

const NON_CONVEX: &str = "[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.0, 0.2], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0]]";

#[test]
fn non_convex_polygon() {
    let (kind, m) = invalid(
        &polygon(NON_CONVEX),
        8,
        75,
        "object[0].shape.vertices[2] (object \"thing\")",
    );
    assert_eq!(kind, Invalid::NonConvexPolygon { vertex: 2 });
    assert!(m.contains("not convex at vertex 2"), "{m}");
}

#[test]
fn mirrored_polygon_reports_the_vertex_as_written() {
    // The dent is vertex 1; a mirroring transform reverses the winding internally.
    let vertices = "[[0.0, 0.0, 0.0], [0.5, 0.0, 0.2], [1.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0]]";
    let src = format!(
        "{RED}[[object]]\nname = \"thing\"\nmaterial = \"red\"\ntransform = {{ scale = [-1.0, 1.0, 1.0] }}\nshape = {{ type = \"polygon\", vertices = {vertices} }}\n"
    );
    let (kind, _) = invalid(&src, 9, 58, "object[0].shape.vertices[1] (object \"thing\")");
    assert_eq!(kind, Invalid::NonConvexPolygon { vertex: 1 });
}

#[test]
fn zero_area_quad_points_at_the_shape() {
    let (kind, _) = invalid(
        &object(r#"{ type = "quad", corner = [0.0, 0.0, 0.0], edge_u = [1.0, 0.0, 0.0], edge_v = [2.0, 0.0, 0.0] }"#),
        8,
        9,
        "object[0].shape (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::DegeneratePolygon { .. }));
}

// --- Shapes ---------------------------------------------------------------------------------

#[test]
fn box_with_max_not_above_min() {
    let (kind, m) = invalid(
        &object(r#"{ type = "box", min = [0.0, 0.5, 0.0], max = [1.0, 0.5, 1.0] }"#),
        8,
        60,
        "object[0].shape.max[1] (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::BadBox { .. }));
    assert!(
        m.contains("box is invalid: max[1] = 0.5 is not greater than min[1] = 0.5"),
        "{m}"
    );
}

#[test]
fn box_omitting_an_unknown_face() {
    let (kind, m) = invalid(
        &object(r#"{ type = "box", min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 1.0], faces = { omit = ["frnt"] } }"#),
        8,
        89,
        "object[0].shape.faces.omit[0] (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::BadBox { .. }));
    assert!(m.contains("`frnt` is not a box face"), "{m}");
}

#[test]
fn sphere_with_zero_radius() {
    let (kind, m) = invalid(
        &object(r#"{ type = "sphere", center = [0.0, 0.0, 0.0], radius = 0.0 }"#),
        8,
        63,
        "object[0].shape.radius (object \"thing\")",
    );
    assert_eq!(
        kind,
        Invalid::OutOfRange {
            what: "radius",
            requirement: "> 0",
            value: 0.0
        }
    );
    assert!(m.contains("radius must be > 0, got 0"), "{m}");
}

#[test]
fn sphere_with_too_many_slices() {
    let (kind, _) = invalid(
        &object(r#"{ type = "sphere", center = [0.0, 0.0, 0.0], radius = 1.0, slices = 5000 }"#),
        8,
        77,
        "object[0].shape.slices (object \"thing\")",
    );
    assert!(matches!(
        kind,
        Invalid::OutOfRange {
            what: "slices",
            value: 5000.0,
            ..
        }
    ));
}

#[test]
fn cylinder_with_zero_radius() {
    let (kind, _) = invalid(
        &object(r#"{ type = "cylinder", radius = 0.0, height = 1.0 }"#),
        8,
        39,
        "object[0].shape.radius (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::OutOfRange { what: "radius", .. }));
}

#[test]
fn cylinder_with_too_many_slices() {
    let (kind, m) = invalid(
        &object(r#"{ type = "cylinder", radius = 1.0, height = 1.0, slices = 100000 }"#),
        8,
        67,
        "object[0].shape.slices (object \"thing\")",
    );
    assert!(matches!(kind, Invalid::OutOfRange { what: "slices", .. }));
    assert!(m.contains("slices must be between 3 and 4096, got 100000"), "{m}");
}

#[test]
fn zero_scale() {
    let src = format!(
        "{RED}[[object]]\nname = \"thing\"\nmaterial = \"red\"\ntransform = {{ scale = [1.0, 0.0, 1.0] }}\nshape = {{ type = \"disk\", radius = 1.0 }}\n"
    );
    let (kind, _) = invalid(&src, 8, 29, "object[0].transform.scale[1] (object \"thing\")");
    assert!(matches!(kind, Invalid::OutOfRange { what: "scale", .. }));
}

// --- Whole scene ----------------------------------------------------------------------------

fn parse_alone(src: &str) -> SceneError {
    parse_toml(src, Some(Path::new("scene.toml"))).expect_err("scene should be rejected")
}

#[test]
fn no_emitter() {
    let src = object(r#"{ type = "disk", radius = 1.0 }"#);
    let e = parse_alone(&src);
    assert!(
        matches!(
            e,
            SceneError::Invalid {
                kind: Invalid::NoEmitter,
                ..
            }
        ),
        "{e:?}"
    );
    let m = e.to_string();
    assert!(m.starts_with("scene.toml:1:1: ") && m.contains("no emitter"), "{m}");
}

#[test]
fn no_objects() {
    let src = "[[material]]\nname = \"lamp\"\nreflectance = [0.5, 0.5, 0.5]\nemission = [1.0, 1.0, 1.0]\n";
    let e = parse_alone(src);
    let SceneError::Invalid {
        kind: Invalid::NoSurfaces,
        location,
    } = &e
    else {
        panic!("expected NoSurfaces, got {e:?}");
    };
    assert_eq!(location.line_column, Some((1, 1)));
    let m = e.to_string();
    assert!(
        m.starts_with("scene.toml:1:1: object: ") && m.contains("no surfaces"),
        "{m}"
    );
}

#[test]
fn empty_scene() {
    let e = parse_alone("");
    assert!(
        matches!(
            e,
            SceneError::Invalid {
                kind: Invalid::NoSurfaces,
                ..
            }
        ),
        "{e:?}"
    );
}

// --- Cameras --------------------------------------------------------------------------------

#[test]
fn duplicate_camera() {
    let one = "position = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 1.0]\n\n";
    let src = format!("{}{}", camera(one), camera(one));
    let (kind, m) = invalid(&src, 7, 8, "camera[1].name (camera \"eye\")");
    assert_eq!(
        kind,
        Invalid::DuplicateName {
            kind: "camera",
            name: "eye".into()
        }
    );
    assert!(m.contains("camera name `eye` is defined twice"), "{m}");
}

#[test]
fn camera_looking_at_itself() {
    let (kind, m) = invalid(
        &camera("position = [1.0, 2.0, 3.0]\nlook_at = [1.0, 2.0, 3.0]\n"),
        4,
        11,
        "camera[0].look_at (camera \"eye\")",
    );
    assert!(matches!(kind, Invalid::BadCamera { .. }));
    assert!(m.contains("look_at equals position"), "{m}");
}

#[test]
fn camera_up_parallel_to_view() {
    let (kind, m) = invalid(
        &camera("position = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 1.0]\nup = [0.0, 0.0, 2.0]\n"),
        5,
        6,
        "camera[0].up (camera \"eye\")",
    );
    assert!(matches!(kind, Invalid::BadCamera { .. }));
    assert!(m.contains("parallel to the viewing direction"), "{m}");
}

#[test]
fn camera_default_up_parallel_to_view_points_at_the_camera() {
    // `up` is not written (it defaults to +y): the location is the camera's table.
    let src = format!(
        "{RED}{}",
        camera("position = [0.0, 0.0, 0.0]\nlook_at = [0.0, -1.0, 0.0]\n")
    );
    let (kind, m) = invalid(&src, 5, 1, "camera[0].up (camera \"eye\")");
    assert!(matches!(kind, Invalid::BadCamera { .. }));
    assert!(m.contains("up [0.0, 1.0, 0.0]"), "{m}");
}

#[test]
fn camera_field_of_view_out_of_range() {
    for (fov, line) in [("180.0", 5), ("0.0", 5), ("-10.0", 5), ("nan", 5)] {
        let (kind, m) = invalid(
            &camera(&format!(
                "position = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 1.0]\nfov_deg = {fov}\n"
            )),
            line,
            11,
            "camera[0].fov_deg (camera \"eye\")",
        );
        assert!(matches!(kind, Invalid::OutOfRange { what: "fov_deg", .. }), "{m}");
        assert!(m.contains("fov_deg must be in (0, 180) degrees"), "{m}");
    }
}

// --- Settings -------------------------------------------------------------------------------

fn setting(line: &str, column: usize, object: &str) -> (Invalid, String) {
    invalid(&format!("[settings]\n{line}\n"), 2, column, object)
}

#[test]
fn element_size_not_positive() {
    for value in ["0.0", "-0.1"] {
        let (kind, m) = setting(&format!("element_size = {value}"), 16, "settings.element_size");
        assert!(matches!(
            kind,
            Invalid::OutOfRange {
                what: "element_size",
                requirement: "> 0",
                ..
            }
        ));
        assert!(m.contains("element_size must be > 0"), "{m}");
    }
}

#[test]
fn threshold_outside_unit_interval() {
    for value in ["0.0", "1.0", "1.5", "-0.5"] {
        let (kind, m) = setting(&format!("threshold = {value}"), 13, "settings.threshold");
        assert!(matches!(kind, Invalid::OutOfRange { what: "threshold", .. }));
        assert!(m.contains("threshold must be in (0, 1)"), "{m}");
    }
}

#[test]
fn zero_shadow_rays() {
    let (kind, m) = setting("shadow_rays = 0", 15, "settings.shadow_rays");
    assert!(matches!(
        kind,
        Invalid::OutOfRange {
            what: "shadow_rays",
            value: 0.0,
            ..
        }
    ));
    assert!(m.contains("shadow_rays must be between 1 and 1024, got 0"), "{m}");
}

#[test]
fn nan_patch_size() {
    let (kind, _) = setting("patch_size = nan", 14, "settings.patch_size");
    assert!(matches!(kind, Invalid::NonFinite { what: "patch_size", .. }));
}

// --- Photometric units ----------------------------------------------------------------------

fn light(lines: &str) -> String {
    format!("[[light]]\ntype = \"point\"\nname = \"bulb\"\nposition = [0.0, 1.0, 0.0]\n{lines}")
}

#[test]
fn light_with_both_power_and_lumens() {
    let (kind, m) = invalid(
        &light("power = [10.0, 10.0, 10.0]\nlumens = 800.0\n"),
        6,
        10,
        "light[0].lumens (light \"bulb\")",
    );
    assert!(
        matches!(
            kind,
            Invalid::ConflictingKeys {
                first: "power",
                second: "lumens",
                ..
            }
        ),
        "{kind:?}"
    );
    assert!(
        m.contains("`power` and `lumens` are both given; they are alternatives, give only one"),
        "{m}"
    );
}

#[test]
fn light_with_both_lumens_and_candela() {
    let (kind, _) = invalid(
        &light("lumens = 800.0\ncandela = 60.0\n"),
        6,
        11,
        "light[0].candela (light \"bulb\")",
    );
    assert!(
        matches!(kind, Invalid::ConflictingKeys { second: "candela", .. }),
        "{kind:?}"
    );
}

#[test]
fn light_without_output() {
    let (kind, m) = invalid(&light(""), 1, 1, "light[0] (light \"bulb\")");
    assert!(matches!(kind, Invalid::MissingKey { .. }), "{kind:?}");
    assert!(m.contains("give one of power (W), lumens (lm) or candela (cd)"), "{m}");
}

#[test]
fn light_colour_with_power_or_without_luminance() {
    let (kind, m) = invalid(
        &light("power = [10.0, 10.0, 10.0]\ncolor = [1.0, 0.5, 0.5]\n"),
        6,
        9,
        "light[0].color (light \"bulb\")",
    );
    assert!(matches!(kind, Invalid::KeyWithout { key: "color", .. }), "{kind:?}");
    assert!(m.contains("`color` applies only with lumens or candela"), "{m}");
    let (kind, _) = invalid(
        &light("lumens = 800.0\ncolor = [0.0, 0.0, 0.0]\n"),
        6,
        9,
        "light[0].color (light \"bulb\")",
    );
    assert_eq!(kind, Invalid::ColorWithoutLuminance { value: [0.0; 3] });
    let (kind, _) = invalid(&light("candela = -5.0\n"), 5, 11, "light[0].candela (light \"bulb\")");
    assert!(matches!(kind, Invalid::OutOfRange { what: "candela", .. }), "{kind:?}");
}

#[test]
fn material_with_both_emission_and_lumens_per_square_metre() {
    let src = "[[material]]\nname = \"panel\"\nreflectance = [0.5, 0.5, 0.5]\nemission = [1.0, 1.0, 1.0]\nemission_lm_m2 = 500.0\n";
    let (kind, m) = invalid(src, 5, 18, "material[0].emission_lm_m2 (material \"panel\")");
    assert!(
        matches!(
            kind,
            Invalid::ConflictingKeys {
                first: "emission",
                second: "emission_lm_m2",
                ..
            }
        ),
        "{kind:?}"
    );
    assert!(m.contains("`emission` and `emission_lm_m2` are both given"), "{m}");
    let src = "[[material]]\nname = \"panel\"\nreflectance = [0.5, 0.5, 0.5]\nemission_color = [1.0, 0.9, 0.8]\n";
    let (kind, _) = invalid(src, 4, 18, "material[0].emission_color (material \"panel\")");
    assert!(
        matches!(
            kind,
            Invalid::KeyWithout {
                key: "emission_color",
                ..
            }
        ),
        "{kind:?}"
    );
}

#[test]
fn photometric_scene_loads_with_its_conversions() {
    let src = "[[material]]\nname = \"panel\"\nreflectance = [0.0, 0.0, 0.0]\nemission_lm_m2 = 683.0\n\
               [[object]]\nmaterial = \"panel\"\nshape = { type = \"quad\", corner = [0, 1, 0], edge_u = [0, 0, 1], edge_v = [1, 0, 0] }\n\
               [[light]]\ntype = \"spot\"\nname = \"s\"\nposition = [0, 2, 0]\nlook_at = [0, 0, 0]\ncone_deg = 30\ncandela = 100\n";
    let desc = parse_toml(src, None).unwrap();
    assert!(desc.is_photometric());
    assert_eq!(desc.materials[0].radiant_emission(), [1.0, 1.0, 1.0]);
}

// --- JSON -----------------------------------------------------------------------------------

#[test]
fn json_syntax_error_has_line_and_column() {
    let src = "{\n  \"material\": [\n    { \"name\": \"red\", }\n  ]\n}\n";
    let e = parse_json(src, Some(Path::new("scene.json"))).unwrap_err();
    let SceneError::Syntax { location, message } = &e else {
        panic!("expected Syntax, got {e:?}");
    };
    assert_eq!(location.line_column, Some((3, 22)));
    assert_eq!(message, "trailing comma");
    assert_eq!(e.to_string(), "scene.json:3:22: trailing comma");
}

#[test]
fn json_unknown_field() {
    let src = "{\n  \"material\": [\n    { \"name\": \"red\", \"shine\": 1 }\n  ]\n}\n";
    let e = parse_json(src, Some(Path::new("scene.json"))).unwrap_err();
    assert!(
        matches!(&e, SceneError::Syntax { location, .. } if location.line_column.is_some_and(|(l, _)| l == 3)),
        "{e:?}"
    );
    assert!(e.to_string().contains("unknown field `shine`"), "{e}");
}

#[test]
fn json_value_error_names_the_object_path() {
    let src = r#"{"material": [{"name": "red", "reflectance": [0.5, 1.5, 0.5]}]}"#;
    let e = parse_json(src, Some(Path::new("scene.json"))).unwrap_err();
    let SceneError::Invalid {
        kind: Invalid::ReflectanceOutOfRange { value },
        location,
    } = &e
    else {
        panic!("expected ReflectanceOutOfRange, got {e:?}");
    };
    assert_eq!(*value, 1.5);
    assert_eq!(location.line_column, None);
    assert_eq!(
        e.to_string(),
        "scene.json: material[0].reflectance[1] (material \"red\"): reflectance 1.5 is outside [0, 1): \
         a surface cannot reflect all (or more than all) the light it receives"
    );
}

#[test]
fn json_number_too_large_for_f32_is_not_finite() {
    let src = r#"{"material": [{"name": "red", "reflectance": [0.5, 0.5, 0.5], "emission": [1e39, 0, 0]}]}"#;
    let e = parse_json(src, None).unwrap_err();
    assert!(
        matches!(
            e,
            SceneError::Invalid {
                kind: Invalid::NonFinite { what: "emission", .. },
                ..
            }
        ),
        "{e:?}"
    );
}

// --- Files ----------------------------------------------------------------------------------

fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("radiosity-scene-errors-{}-{name}", std::process::id()))
}

#[test]
fn missing_file_is_an_io_error_naming_the_path() {
    let path = temp_path("missing.toml");
    let e = load_file(&path).unwrap_err();
    let SceneError::Io { file, .. } = &e else {
        panic!("expected Io, got {e:?}");
    };
    assert_eq!(file, &path);
    let m = e.to_string();
    assert!(m.starts_with(&format!("{}: cannot read", path.display())), "{m}");
}

#[test]
fn json_file_is_read_as_json() {
    let path = temp_path("bad.json");
    std::fs::write(&path, "{\n  \"material\": [\n    { \"name\": \"red\" }\n  ]\n}\n").unwrap();
    let e = load_file(&path).unwrap_err();
    std::fs::remove_file(&path).ok();
    let SceneError::Syntax { location, message } = &e else {
        panic!("expected Syntax, got {e:?}");
    };
    assert_eq!(location.file.as_deref(), Some(path.as_path()));
    assert_eq!(location.line_column.map(|(l, _)| l), Some(3));
    assert!(message.contains("missing field `reflectance`"), "{message}");
    assert!(e.to_string().starts_with(&format!("{}:3:", path.display())), "{e}");
}

#[test]
fn toml_file_error_names_the_file() {
    let path = temp_path("bad.toml");
    std::fs::write(&path, "[[material]]\nname = \"red\"\nreflectance = [0.5, 1.2, 0.5]\n").unwrap();
    let e = load_file(&path).unwrap_err();
    std::fs::remove_file(&path).ok();
    assert!(matches!(
        e,
        SceneError::Invalid {
            kind: Invalid::ReflectanceOutOfRange { .. },
            ..
        }
    ));
    let expected = format!(
        "{}:3:21: material[0].reflectance[1] (material \"red\"): reflectance 1.2",
        path.display()
    );
    assert!(e.to_string().starts_with(&expected), "{e}");
}

#[test]
fn built_in_scene_files_load() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for name in ["cornell-box.toml", "mug-in-a-box.toml"] {
        let scene = load_file(&dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(!scene.objects.is_empty() && !scene.cameras.is_empty(), "{name}");
    }
}

// --- Messages that name the real cause (issue 19) -------------------------------------------

/// A red quad object named `name`, four lines long.
fn quad_object(name: &str) -> String {
    format!(
        "[[object]]\nname = \"{name}\"\nmaterial = \"red\"\nshape = {{ type = \"quad\", corner = [0, 0, 0], edge_u = [1, 0, 0], edge_v = [0, 0, 1] }}\n"
    )
}

#[test]
fn two_objects_with_one_name_are_refused_like_two_materials() {
    let e = parse(&format!("{RED}{}\n{}", quad_object("wall"), quad_object("wall")));
    assert!(
        matches!(e.invalid_kind(), Some(Invalid::DuplicateName { kind: "object", name }) if name == "wall"),
        "{e:?}"
    );
    // RED is lines 1–4, the first object 5–8, a blank line, the second object from line 10.
    let m = e.to_string();
    assert!(m.starts_with("scene.toml:11:"), "{m}");
    assert!(m.contains("object name `wall` is defined twice"), "{m}");
}

#[test]
fn a_bow_tie_polygon_is_self_intersecting_not_collinear() {
    // In the y = 0 plane, (x, z): a symmetric bow-tie, whose signed areas cancel, and a lopsided
    // one, whose net area is not zero; edges 0–1 and 2–3 cross in both.
    for vertices in [
        "[[0, 0, 0], [1, 0, 1], [1, 0, 0], [0, 0, 1]]",
        "[[0, 0, 0], [3, 0, 1], [3, 0, 0], [0, 0, 2]]",
    ] {
        let e = parse(&format!(
            "{RED}[[object]]\nname = \"tie\"\nmaterial = \"red\"\nshape = {{ type = \"polygon\", vertices = {vertices} }}\n"
        ));
        let m = e.to_string();
        assert!(
            matches!(
                e.invalid_kind(),
                Some(Invalid::SelfIntersectingPolygon {
                    first: 0,
                    first_end: 1,
                    second: 2,
                    second_end: 3
                })
            ),
            "{vertices}: {e:?}"
        );
        assert!(m.contains("self-intersecting") && !m.contains("collinear"), "{m}");
    }
    // Really collinear vertices keep their own message.
    let e = parse(&format!(
        "{RED}[[object]]\nname = \"line\"\nmaterial = \"red\"\nshape = {{ type = \"polygon\", vertices = [[0, 0, 0], [1, 0, 0], [2, 0, 0]] }}\n"
    ));
    assert!(e.to_string().contains("zero area (collinear vertices)"), "{e}");
}

#[test]
fn a_huge_box_is_out_of_the_coordinate_range_not_coincident() {
    let e = parse(&format!(
        "{RED}[[object]]\nname = \"huge\"\nmaterial = \"red\"\nshape = {{ type = \"box\", min = [-1e30, -1e30, -1e30], max = [1e30, 1e30, 1e30] }}\n"
    ));
    let m = e.to_string();
    assert!(
        matches!(e.invalid_kind(), Some(Invalid::CoordinateOutOfRange { value, limit, .. }) if value.abs() == 1e30 && *limit == 1e9),
        "{e:?}"
    );
    assert!(
        m.contains("outside the supported range") && !m.contains("coincide"),
        "{m}"
    );
}

#[test]
fn json_type_errors_name_the_field_path() {
    let src = "{\n  \"material\": [\n    { \"name\": \"red\", \"reflectance\": \"red\" }\n  ]\n}\n";
    let e = parse_json(src, Some(Path::new("scene.json"))).unwrap_err();
    let m = e.to_string();
    assert!(m.starts_with("scene.json:3:"), "{m}");
    assert!(m.contains("at `material[0].reflectance`: invalid type: string"), "{m}");
}
