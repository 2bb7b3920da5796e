//! Embeds the page's assets: the hand-written page (web/index.html, web/app.js) and three.js
//! from npm (web/node_modules, made by `npm ci` here when missing and npm is installed). Without
//! three.js the viewer embeds a page that says how to build the assets, and the build goes on.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The three.js files the page imports, as (path under node_modules/three, served name).
const THREE_FILES: &[(&str, &str)] = &[
    ("build/three.module.js", "three.module.js"),
    ("build/three.core.js", "three.core.js"),
    ("examples/jsm/controls/OrbitControls.js", "OrbitControls.js"),
];

fn main() {
    let web = Path::new("web");
    for f in [
        "web/index.html",
        "web/app.js",
        "web/package.json",
        "web/package-lock.json",
    ] {
        println!("cargo:rerun-if-changed={f}");
    }
    println!("cargo:rerun-if-changed=web/node_modules/three/package.json");
    let three = web.join("node_modules/three");
    if !three.join(THREE_FILES[0].0).exists() {
        npm_ci(web);
    }
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let available = THREE_FILES.iter().all(|(p, _)| three.join(p).exists());
    let mut rs = String::new();
    rs.push_str(&format!(
        "/// Whether three.js was found at build time.\npub const THREE_EMBEDDED: bool = {available};\n"
    ));
    rs.push_str("/// (served name, bytes) of the three.js modules.\npub const THREE_FILES: &[(&str, &[u8])] = &[\n");
    for (path, name) in THREE_FILES {
        let dest = out.join(name);
        if available {
            std::fs::copy(three.join(path), &dest).expect("copy a three.js file into OUT_DIR");
        } else {
            std::fs::write(&dest, b"").expect("write into OUT_DIR");
        }
        rs.push_str(&format!(
            "    ({name:?}, include_bytes!(concat!(env!(\"OUT_DIR\"), \"/{name}\"))),\n"
        ));
    }
    rs.push_str("];\n");
    std::fs::write(out.join("assets.rs"), rs).expect("write assets.rs");
}

/// `npm ci` in `web`, when npm is installed; a warning otherwise or when it fails.
fn npm_ci(web: &Path) {
    let warn = |why: &str| {
        println!(
            "cargo:warning=radiosity-viewer: three.js is missing ({why}); `radiosity view` will serve a page that says so. Run `npm ci` in crates/radiosity-viewer/web (needs node and npm) and rebuild."
        )
    };
    match Command::new("npm")
        .args(["ci", "--no-audit", "--no-fund", "--omit=dev"])
        .current_dir(web)
        .status()
    {
        Ok(s) if s.success() => {}
        Ok(s) => warn(&format!("`npm ci` failed: {s}")),
        Err(_) => warn("npm is not installed"),
    }
}
