//! The table of settings: every option of the scene file's `[settings]` (and of the CLI flag
//! named like it) with its stage, its one doc string and its rule. The scene-file checks, the
//! stage settings' `validate()`, the CLI's help and `docs/cli.md` all read this one table.

use crate::error::Invalid;

/// The stage an option steers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Cutting surfaces into patches and elements ([`crate::mesh`]).
    Mesh,
    /// Form factors and the solver ([`crate::form_factor`], [`crate::solve`]).
    Solve,
    /// Turning element radiosities into displayed values ([`crate::render`], [`crate::export`]).
    Display,
}

/// What values an option accepts.
#[derive(Clone, Copy, Debug)]
pub enum Rule {
    /// A finite number above zero.
    Positive,
    /// A finite number for which the test holds; the text says which.
    Range(&'static str, fn(f64) -> bool),
    /// A name from a closed set, a seed or a switch: the type says it all.
    Any,
}

/// One option of `[settings]`.
#[derive(Clone, Copy, Debug)]
pub struct OptionSpec {
    /// The key in `[settings]`; the CLI flag is the same with `-` for `_`.
    pub key: &'static str,
    pub stage: Stage,
    /// One line: what it does, with units.
    pub help: &'static str,
    pub rule: Rule,
}

macro_rules! options {
    ($($key:literal, $stage:ident, $rule:expr, $help:literal;)+) => {
        /// Every option of `[settings]`, in the order of the scene-file reference.
        pub const OPTIONS: &[OptionSpec] = &[$(OptionSpec { key: $key, stage: Stage::$stage, help: $help, rule: $rule }),+];
    };
}

options! {
    "meshing", Mesh, Rule::Any,
        "how surfaces are cut into elements: uniform, adaptive (split where radiosity changes fast, re-solve), discontinuity (shadow outlines and contact lines as element edges), discontinuity-adaptive (both)";
    "element_size", Mesh, Rule::Positive,
        "largest element edge, m (uniform meshing of receivers)";
    "patch_size", Mesh, Rule::Positive,
        "largest patch edge, m (shooters of progressive refinement); raised to element_size if smaller";
    "adaptive_threshold", Mesh, Rule::Range("in (0, 1]", |v| v > 0.0 && v <= 1.0),
        "adaptive meshing: split elements whose value and the interpolation of their corners differ by more than this fraction of the larger";
    "adaptive_absolute", Mesh, Rule::Range("≥ 0 W/m²", |v| v >= 0.0),
        "adaptive meshing: and by more than this, W/m²";
    "min_element_size", Mesh, Rule::Positive,
        "adaptive and discontinuity meshing: smallest element edge, m";
    "max_subdivisions", Mesh, Rule::Range("at most 8", |v| v <= 8.0),
        "adaptive meshing: most splits of a start element (each split quarters it)";
    "solver", Solve, Rule::Any,
        "how B = E + ρFB is solved: auto (progressive up to 2·10⁷ element–patch pairs, hierarchical beyond), progressive, jacobi, gauss-seidel or hierarchical";
    "form_factors", Solve, Rule::Any,
        "how form factors are computed: ray-cast or hemicube";
    "threshold", Solve, Rule::Range("in (0, 1)", |v| v > 0.0 && v < 1.0),
        "stop when unshot (progressive) or residual (matrix solvers) power falls below this fraction of the emitted power";
    "max_iterations", Solve, Rule::Range("at least 1", |v| v >= 1.0),
        "most shots (progressive) or sweeps (matrix solvers)";
    "shadow_rays", Solve, Rule::Range("between 1 and 1024", |v| (1.0..=1024.0).contains(&v)),
        "shadow rays per element–patch pair for ray-cast visibility (rounded to a square)";
    "adaptive_shadow_rays", Solve, Rule::Any,
        "ray-cast visibility: cast a quarter of the shadow rays first (one per 2×2 block of strata) and the rest only for pairs they find partly visible (an even square root of shadow_rays, at least 4)";
    "shaft_culling", Solve, Rule::Any,
        "ray-cast visibility: pairs whose shaft (the convex hull of receiver and source) no surface crosses take the unoccluded factor with no shadow rays (Haines & Wallace 1991)";
    "hemicube_resolution", Solve, Rule::Range("between 8 and 4096", |v| (8.0..=4096.0).contains(&v)),
        "hemicube top-face resolution, pixels";
    "seed", Solve, Rule::Any,
        "seed of every random choice (shadow-ray jitter, pixel jitter); same seed, same image";
    "hierarchical_epsilon", Solve, Rule::Positive,
        "hierarchical solver: refine a link while the radiosity it may carry exceeds this fraction of the mean initial radiosity (smaller: more links, less error)";
    "hierarchical_min_area", Solve, Rule::Range("≥ 0 m²", |v| v >= 0.0),
        "hierarchical solver: do not split nodes of at most this area, m² (0: down to elements)";
    "hierarchical_tolerance", Solve, Rule::Range("in (0, 1)", |v| v > 0.0 && v < 1.0),
        "hierarchical solver: stop when no element's radiosity changes by more than this fraction of the mean radiosity in an iteration";
    "hierarchical_final_gather", Solve, Rule::Any,
        "hierarchical solver: after convergence, gather every element from the links above it (one more bounce at element resolution: less error, about twice the time)";
    "shading", Display, Rule::Any,
        "how element radiosities are shown: flat, gouraud or quadratic (quadratic also makes adaptive meshing judge the quadratic interpolation)";
    "vertex_radiosity", Display, Rule::Any,
        "Gouraud vertex values (and the adaptive criterion's): auto (direct while vertices and elements × emitting patches is at most 10⁶, else average), average of the elements around each vertex, gather at the vertex from lights and the solution, or direct light from emitters and lights at the vertex with the rest averaged";
    "filter", Display, Rule::Any,
        "pixel reconstruction filter of every render mode (Mitsuba 3's rfilter names): box, tent, gaussian or mitchell; each sample weighs f(dx)f(dy) into every pixel within the radius";
    "filter_radius", Display, Rule::Range("in [0, 8] px", |v| (0.0..=8.0).contains(&v)),
        "filter radius, px; 0: the filter's default (box 0.5, tent 1, gaussian 4 stddev as Mitsuba, mitchell 2; pbrt-v4's gaussian is 1.5)";
    "filter_stddev", Display, Rule::Range("in [0.05, 4] px", |v| (0.05..=4.0).contains(&v)),
        "gaussian filter: standard deviation, px (Mitsuba's stddev, pbrt's sigma)";
    "filter_b", Display, Rule::Range("in [0, 1]", |v| (0.0..=1.0).contains(&v)),
        "mitchell filter: B of Mitchell-Netravali (1/3 recommended; B = 1, C = 0 is the cubic B-spline)";
    "filter_c", Display, Rule::Range("in [0, 1]", |v| (0.0..=1.0).contains(&v)),
        "mitchell filter: C of Mitchell-Netravali (1/3 recommended; B = 0, C = 0.5 is Catmull-Rom)";
}

/// The option named `key`.
///
/// # Panics
/// If no option has that key: keys are written in code, never read from input.
pub fn spec(key: &str) -> &'static OptionSpec {
    OPTIONS
        .iter()
        .find(|o| o.key == key)
        .unwrap_or_else(|| panic!("no option `{key}` in options::OPTIONS"))
}

/// The doc string of option `key` (for the CLI's `help = …`).
pub fn help(key: &str) -> &'static str {
    spec(key).help
}

/// Checks `value` against the rule of option `key`.
pub fn check(key: &'static str, value: f64) -> Result<(), Invalid> {
    match spec(key).rule {
        Rule::Positive if !value.is_finite() => Err(Invalid::NonFinite {
            what: key,
            value: value as f32,
        }),
        Rule::Positive if value <= 0.0 => Err(Invalid::OutOfRange {
            what: key,
            requirement: "> 0",
            value,
        }),
        Rule::Range(requirement, ok) if !(value.is_finite() && ok(value)) => Err(Invalid::OutOfRange {
            what: key,
            requirement,
            value,
        }),
        _ => Ok(()),
    }
}

/// A setting of a stage that breaks its option's rule.
#[derive(Debug, thiserror::Error)]
#[error("setting `{key}`: {kind}")]
pub struct SettingError {
    pub key: &'static str,
    pub kind: Invalid,
}

/// [`check`] as a stage's `validate()` reports it.
pub fn check_setting(key: &'static str, value: f64) -> Result<(), SettingError> {
    check(key, value).map_err(|kind| SettingError { key, kind })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_unique_and_help_is_one_line() {
        for (i, o) in OPTIONS.iter().enumerate() {
            assert!(OPTIONS[..i].iter().all(|p| p.key != o.key), "duplicate {}", o.key);
            assert!(!o.help.is_empty() && !o.help.contains('\n'), "{}", o.key);
        }
    }

    #[test]
    fn rules_accept_and_refuse() {
        assert!(check("element_size", 0.1).is_ok());
        assert!(matches!(check("element_size", 0.0), Err(Invalid::OutOfRange { .. })));
        assert!(matches!(
            check("element_size", f64::NAN),
            Err(Invalid::NonFinite { .. })
        ));
        assert!(check("threshold", 1.0).is_err());
        assert!(check("shadow_rays", 1024.0).is_ok());
        assert!(check("shadow_rays", 1025.0).is_err());
        assert!(check("solver", f64::NAN).is_ok());
    }
}
