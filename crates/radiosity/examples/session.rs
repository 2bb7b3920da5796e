//! Load a scene, solve it with a progress callback and a cancel token, render two cameras, and
//! save the solution and a baked glTF: the library's whole API in a dozen lines.
//!
//! `cargo run --release -p radiosity --example session -- [OUT_DIR]`

use std::time::Duration;

use radiosity::{Event, Exposure, ImageSettings, Session, StageSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    let description = radiosity::load_file(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell-box.toml").as_ref())?;
    let mut session = Session::new(description.clone(), &StageSettings::from_file(&description.settings))?;
    session.on_event(|e| match e {
        Event::Iteration {
            iteration,
            unshot_fraction,
        } if iteration % 100 == 0 => {
            eprintln!("shot {iteration}: {:.2} % unshot", 100.0 * unshot_fraction)
        }
        Event::Finished { iterations, .. } => eprintln!("done after {iterations} shots"),
        _ => {}
    });
    let cancel = session.cancel_token(); // a Ctrl-C handler or a button would hold this
    std::thread::spawn(move || (std::thread::sleep(Duration::from_secs(120)), cancel.cancel()));
    session.run()?;
    for camera in session.cameras().iter().take(2) {
        let image = session.render(
            camera,
            &ImageSettings::default().with_display(&session.settings().display),
        )?;
        image.save(&out.join(format!("cornell-box-{}.png", camera.name)), Exposure::Auto)?;
    }
    session.save(&out.join("cornell-box.radsol"))?;
    session.export(&out.join("cornell-box.glb"), Exposure::Auto)?;
    Ok(())
}
