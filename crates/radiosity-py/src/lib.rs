//! The native core of the `radiosity` Python package: a thin layer of PyO3 classes over the
//! library's [`radiosity::Session`]. Arrays go out as numpy `float32` owned by numpy (one copy
//! out of the solver's layout, none after), the GIL is released while the library works, and
//! every library error becomes a Python exception whose message is the library's located error.
//!
//! The Pythonic surface (keyword defaults, `Camera`, progress bars, Ray) lives in
//! `python/radiosity/`; this crate holds only what must touch the library.

// Closures handed to `Python::detach` return the library's umbrella error, which is turned
// into a Python exception once per call: boxing it would buy nothing.
#![allow(clippy::result_large_err)]

use pyo3::prelude::*;

mod convert;
mod errors;
mod scene;
mod session;

/// The table of `[settings]` options: `(key, stage, help)` per option, in the scene-file
/// reference's order (the docstrings and stubs of the Python package are made from it).
#[pyfunction]
fn options() -> Vec<(&'static str, &'static str, &'static str)> {
    radiosity::options::OPTIONS
        .iter()
        .map(|o| {
            let stage = match o.stage {
                radiosity::options::Stage::Mesh => "mesh",
                radiosity::options::Stage::Solve => "solve",
                radiosity::options::Stage::Display => "display",
            };
            (o.key, stage, o.help)
        })
        .collect()
}

/// The scene file's default `[settings]`, as a dict.
#[pyfunction]
fn default_settings(py: Python<'_>) -> PyResult<Py<PyAny>> {
    convert::settings_to_py(py, &radiosity::scene::description::Settings::default())
}

/// The names each closed setting takes, by key (`solver`, `meshing`, …, and `mode` of images).
#[pyfunction]
fn choices() -> Vec<(&'static str, Vec<&'static str>)> {
    use radiosity::enums::*;
    vec![
        ("meshing", Meshing::names()),
        ("solver", Solver::names()),
        ("form_factors", FormFactorMethod::names()),
        ("shading", Shading::names()),
        ("vertex_radiosity", VertexRadiosity::names()),
        ("filter", PixelFilter::names()),
        ("mode", RenderMode::names()),
    ]
}

/// The built-in scenes: `(name, about, generated)` each.
#[pyfunction]
fn builtin_scenes() -> Vec<(&'static str, &'static str, bool)> {
    use radiosity::scene::builtin::{BUILTIN_SCENES, GENERATED_SCENES};
    let mut all: Vec<_> = BUILTIN_SCENES
        .iter()
        .map(|(name, _, about)| (*name, *about, false))
        .collect();
    all.extend(GENERATED_SCENES.iter().map(|(name, about)| (*name, *about, true)));
    all
}

#[pymodule]
fn _radiosity(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(options, m)?)?;
    m.add_function(wrap_pyfunction!(default_settings, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_scenes, m)?)?;
    m.add_function(wrap_pyfunction!(choices, m)?)?;
    m.add_class::<scene::Scene>()?;
    m.add_class::<session::Session>()?;
    errors::register(m)?;
    Ok(())
}
