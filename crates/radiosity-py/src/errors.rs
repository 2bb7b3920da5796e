//! Library errors as Python exceptions. The message is the error with its causes, as the CLI
//! prints it (`file:line:column: what`, or the array and index for arrays).

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    radiosity,
    RadiosityError,
    PyException,
    "Base class of the renderer's errors; the message is the library's located error."
);
create_exception!(
    radiosity,
    SceneError,
    RadiosityError,
    "A scene (file, dict or arrays) or a setting that cannot be used: says where and why."
);
create_exception!(
    radiosity,
    SolveError,
    RadiosityError,
    "Meshing or solving failed (an empty mesh, a matrix too large for memory, …)."
);
create_exception!(
    radiosity,
    RenderError,
    RadiosityError,
    "An image or grid that cannot be made."
);
create_exception!(
    radiosity,
    SolutionFileError,
    RadiosityError,
    "A saved solution (.radsol) that cannot be read or written."
);
create_exception!(radiosity, ExportError, RadiosityError, "A file that cannot be written.");

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("RadiosityError", py.get_type::<RadiosityError>())?;
    m.add("SceneError", py.get_type::<SceneError>())?;
    m.add("SolveError", py.get_type::<SolveError>())?;
    m.add("RenderError", py.get_type::<RenderError>())?;
    m.add("SolutionFileError", py.get_type::<SolutionFileError>())?;
    m.add("ExportError", py.get_type::<ExportError>())?;
    Ok(())
}

/// `error: cause: cause`, each cause once.
pub fn message(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let part = s.to_string();
        if !text.contains(&part) {
            text.push_str(": ");
            text.push_str(&part);
        }
        source = s.source();
    }
    text
}

/// The Python exception of a library error.
pub fn to_py(e: radiosity::Error) -> PyErr {
    use radiosity::Error as E;
    let text = message(&e);
    match e {
        E::Scene(_) | E::Prepare(_) | E::Setting(_) => SceneError::new_err(text),
        E::Solve(_) | E::Resume(_) => SolveError::new_err(text),
        E::Render(_) => RenderError::new_err(text),
        E::SolutionFile(_) => SolutionFileError::new_err(text),
        E::Export(_) | E::Output(_) | E::OutputPath(_) => ExportError::new_err(text),
    }
}

/// Any stage's error, through the library's umbrella type.
pub fn py_err(e: impl Into<radiosity::Error>) -> PyErr {
    to_py(e.into())
}

pub fn scene_error(text: impl Into<String>) -> PyErr {
    SceneError::new_err(text.into())
}
