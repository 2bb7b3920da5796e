//! The page's assets, embedded at build time (see `build.rs`): only these are ever served.

include!(concat!(env!("OUT_DIR"), "/assets.rs"));

const INDEX: &str = include_str!("../web/index.html");
const APP: &[u8] = include_bytes!("../web/app.js");
const MISSING: &str = "<!doctype html><meta charset=utf-8><title>radiosity view</title>\
<h1>The viewer's page was built without three.js</h1>\
<p>Install node and npm, run <code>npm ci</code> in <code>crates/radiosity-viewer/web</code>, \
and rebuild (<code>cargo build --release</code>).</p>";

/// The asset at a request path: (content type, bytes). Nothing else exists.
pub fn get(path: &str) -> Option<(&'static str, &'static [u8])> {
    const JS: &str = "text/javascript; charset=utf-8";
    match path {
        "/" | "/index.html" if THREE_EMBEDDED => Some(("text/html; charset=utf-8", INDEX.as_bytes())),
        "/" | "/index.html" => Some(("text/html; charset=utf-8", MISSING.as_bytes())),
        "/app.js" => Some((JS, APP)),
        _ => {
            let name = path.strip_prefix('/')?;
            THREE_FILES
                .iter()
                .find(|(n, _)| *n == name)
                .filter(|_| THREE_EMBEDDED)
                .map(|(_, bytes)| (JS, *bytes))
        }
    }
}
