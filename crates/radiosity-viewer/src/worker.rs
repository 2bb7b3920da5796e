//! The solve thread: steps the session in small time budgets, sends an update frame several
//! times a second (less often for large meshes), obeys pause / step / restart, and once the
//! solve ends solves each light group alone for relighting.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use axum::body::Bytes;
use radiosity::scene::SceneDescription;
use radiosity::{CancelToken, Meshing, Session, Solver, StageSettings, Status};
use serde_json::json;
use tokio::sync::broadcast;

use crate::lights::{self, LightGroup};
use crate::protocol::{self, CameraMsg};

/// A message to every page.
#[derive(Clone, Debug)]
pub enum Out {
    Text(String),
    Binary(Bytes),
}

/// What a page that connects now is sent first.
#[derive(Default)]
pub struct Latest {
    pub hello: String,
    pub mesh: Option<Bytes>,
    pub update: Option<Bytes>,
    pub progress: Option<String>,
    pub groups: Vec<Bytes>,
}

/// Requests to the solve thread.
#[derive(Default)]
pub struct Control {
    pub paused: bool,
    pub steps: usize,
    pub restart: Option<Restart>,
    pub quit: bool,
    /// Steps a second, when paced.
    pub pace: Option<f32>,
    /// Reflectance changes to apply, in order: (material, ρ).
    pub edits: Vec<(String, [f32; 3])>,
}

#[derive(Clone, Copy, Debug, Default)]
pub struct Restart {
    pub solver: Option<Solver>,
    pub meshing: Option<Meshing>,
    pub element_size: Option<f32>,
}

/// State shared by the server and the solve thread.
pub struct Hub {
    pub tx: broadcast::Sender<Out>,
    pub latest: Mutex<Latest>,
    pub control: Mutex<Control>,
    pub wake: Condvar,
    pub session: Mutex<Session>,
    cancel: Mutex<CancelToken>,
    pub name: String,
    /// Figures of the last update, for the report: (bytes, milliseconds to build).
    pub last_update_cost: Mutex<(usize, f64)>,
}

/// Locks, recovering from a panicked holder (the data are plain values).
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Hub {
    pub fn new(session: Session, name: String) -> Arc<Self> {
        let (tx, _) = broadcast::channel(64);
        let cancel = session.cancel_token();
        Arc::new(Hub {
            tx,
            latest: Mutex::new(Latest::default()),
            control: Mutex::new(Control::default()),
            wake: Condvar::new(),
            session: Mutex::new(session),
            cancel: Mutex::new(cancel),
            name,
            last_update_cost: Mutex::new((0, 0.0)),
        })
    }

    /// Sends to every page (none listening is fine).
    pub fn send(&self, out: Out) {
        let _ = self.tx.send(out);
    }

    /// Changes the control under its lock and wakes the solve thread.
    pub fn control(&self, f: impl FnOnce(&mut Control)) {
        f(&mut lock(&self.control));
        self.wake.notify_all();
    }

    /// Stops the solve thread (and a long step inside it).
    pub fn quit(&self) {
        self.control(|c| c.quit = true);
        lock(&self.cancel).cancel();
    }

    /// Asks for a restart, cancelling the step in progress.
    pub fn restart(&self, r: Restart) {
        self.control(|c| {
            c.restart = Some(r);
            c.paused = false;
        });
        lock(&self.cancel).cancel();
    }
}

/// The description and settings a restart starts from.
pub struct Base {
    pub description: SceneDescription,
    pub settings: StageSettings,
}

enum Action {
    Run,
    Step,
    Restart(Restart),
    Edit(String, [f32; 3]),
    Groups,
}

/// Runs the solve thread until [`Hub::quit`].
pub fn run(hub: Arc<Hub>, mut base: Base) {
    let mut groups_done = false;
    let mut last_update = Instant::now() - Duration::from_secs(1);
    let mut interval = Duration::from_millis(150);
    let started = Instant::now();
    let mut clock = Instant::now();
    publish_update(&hub, &started, &mut interval);
    loop {
        let status = lock(&hub.session).status();
        let action = {
            let mut c = lock(&hub.control);
            loop {
                if c.quit {
                    return;
                }
                if let Some(r) = c.restart.take() {
                    break Action::Restart(r);
                }
                if !c.edits.is_empty() {
                    let (material, rho) = c.edits.remove(0);
                    break Action::Edit(material, rho);
                }
                let unfinished = status != Status::Finished;
                if unfinished && !c.paused {
                    break Action::Run;
                }
                if unfinished && c.steps > 0 {
                    c.steps -= 1;
                    break Action::Step;
                }
                if !unfinished && !groups_done {
                    break Action::Groups;
                }
                c = hub
                    .wake
                    .wait_timeout(c, Duration::from_millis(500))
                    .map(|r| r.0)
                    .unwrap_or_else(|p| p.into_inner().0);
            }
        };
        match action {
            Action::Run | Action::Step => {
                let pace = lock(&hub.control).pace;
                let result = {
                    let mut session = lock(&hub.session);
                    session.cancel_token().reset();
                    if matches!(action, Action::Step) || pace.is_some() {
                        session.step()
                    } else {
                        session.run_for(Duration::from_millis(40))
                    }
                };
                match result {
                    Err(e) => {
                        error(&hub, &format!("solve failed: {e}"));
                        hub.control(|c| c.paused = true);
                    }
                    Ok(s) => {
                        if s != Status::Running || matches!(action, Action::Step) || last_update.elapsed() >= interval {
                            publish_update(&hub, &clock, &mut interval);
                            last_update = Instant::now();
                        }
                    }
                }
                if let (Some(p), Action::Run) = (pace, &action) {
                    // Waits out the pace, woken early by any command.
                    let c = lock(&hub.control);
                    let _ = hub.wake.wait_timeout(c, Duration::from_secs_f32(1.0 / p));
                }
            }
            Action::Restart(r) => {
                if let Err(e) = restart(&hub, &mut base, r) {
                    error(&hub, &e);
                    continue;
                }
                groups_done = false;
                clock = Instant::now();
                publish_mesh(&hub);
                publish_update(&hub, &clock, &mut interval);
            }
            Action::Edit(material, rho) => {
                if edit(&hub, &mut base, &material, rho) {
                    groups_done = false;
                    publish_update(&hub, &clock, &mut interval);
                }
            }
            Action::Groups => {
                solve_groups(&hub, &base);
                groups_done = true;
            }
        }
    }
}

/// Replaces the session with one meshed and solved with the changed settings.
fn restart(hub: &Hub, base: &mut Base, r: Restart) -> Result<(), String> {
    let mut settings = base.settings;
    if let Some(s) = r.solver {
        settings.solve.solver = s;
    }
    if let Some(m) = r.meshing {
        settings.mesh.meshing = m;
    }
    if let Some(e) = r.element_size {
        let patch = settings.mesh.uniform.patch_size.max(e);
        settings.mesh.set_sizes(e, patch);
    }
    settings.validate().map_err(|e| format!("restart: {e}"))?;
    let scene = radiosity::PreparedScene::new(&base.description).map_err(|e| format!("restart: {e}"))?;
    radiosity::pipeline::check_resources(&scene, &settings).map_err(|e| format!("restart: {e}"))?;
    hub.send(Out::Text(json!({"type": "status", "text": "meshing…"}).to_string()));
    let session =
        Session::with_prepared(base.description.clone(), scene, &settings).map_err(|e| format!("restart: {e}"))?;
    *lock(&hub.cancel) = session.cancel_token();
    *lock(&hub.session) = session;
    base.settings = settings;
    lock(&hub.latest).groups.clear();
    Ok(())
}

/// Changes a material's ρ in the session, which goes on from its current solution; the light
/// groups are solved again once it converges. Returns whether it changed.
fn edit(hub: &Hub, base: &mut Base, material: &str, rho: [f32; 3]) -> bool {
    let mut session = lock(&hub.session);
    let elements = match session.set_reflectance(material, rho) {
        Ok(n) => n,
        Err(e) => {
            drop(session);
            error(hub, &format!("reflectance: {e}"));
            return false;
        }
    };
    base.description = session.description().clone();
    let (hello, mesh) = hello_and_mesh(hub, &session);
    let frame = Bytes::from(protocol::reflectance_frame(session.mesh()));
    drop(session);
    let mut latest = lock(&hub.latest);
    latest.hello = hello;
    latest.mesh = Some(mesh);
    latest.groups.clear();
    drop(latest);
    hub.send(Out::Binary(frame));
    let text = json!({"type": "edited", "material": material, "reflectance": rho, "elements": elements});
    hub.send(Out::Text(text.to_string()));
    true
}

fn error(hub: &Hub, text: &str) {
    hub.send(Out::Text(json!({"type": "error", "text": text}).to_string()));
}

/// The hello message and the mesh frame of the current session, to every page (first called
/// before the server accepts a connection, so a page never finds them missing).
pub fn publish_mesh(hub: &Hub) {
    let session = lock(&hub.session);
    let (hello, frame) = hello_and_mesh(hub, &session);
    drop(session);
    let mut latest = lock(&hub.latest);
    latest.hello = hello.clone();
    latest.mesh = Some(frame.clone());
    latest.update = None;
    drop(latest);
    hub.send(Out::Text(hello));
    hub.send(Out::Binary(frame));
}

/// The hello message and the mesh frame of `session`.
fn hello_and_mesh(hub: &Hub, session: &Session) -> (String, Bytes) {
    let mesh = session.mesh();
    let settings = session.settings();
    let photometric = session.scene().photometric;
    let groups = lights::groups(session.description());
    let materials: Vec<_> = session
        .description()
        .materials
        .iter()
        .map(|m| json!({"name": m.name, "reflectance": m.reflectance, "emitting": m.radiant_emission().iter().any(|&e| e > 0.0)}))
        .collect();
    let hello = json!({
        "type": "hello",
        "scene": hub.name,
        "cameras": session.cameras().iter().map(CameraMsg::from_camera).collect::<Vec<_>>(),
        "photometric": photometric,
        "unit": if photometric { "lx" } else { "W/m²" },
        "elements": mesh.elements.len(),
        "vertices": mesh.vertices.len(),
        "groups": groups.as_ref().ok(),
        "relight_unavailable": groups.as_ref().err(),
        "materials": materials,
        "settings": {
            "solver": settings.solve.solver,
            "meshing": settings.mesh.meshing,
            "element_size": settings.mesh.uniform.element_size,
            "shading": settings.display.shading,
        },
        "solvers": Solver::names(),
        "meshings": Meshing::names(),
        "render_modes": radiosity::RenderMode::names(),
    })
    .to_string();
    (hello, Bytes::from(protocol::mesh_frame(mesh)))
}

/// The current solution as an update frame and a progress message, to every page; adapts the
/// update interval to the frame's cost.
fn publish_update(hub: &Hub, clock: &Instant, interval: &mut Duration) {
    let t = Instant::now();
    let session = lock(&hub.session);
    let solution = session.solution();
    let photometric = session.scene().photometric;
    let frame = protocol::solution_frame(
        b"RAD0",
        session.iteration() as u32,
        session.mesh(),
        &solution,
        photometric,
    );
    let status = session.status();
    let (iteration, unshot) = (session.iteration(), solution.stats.unshot_fraction);
    drop(solution);
    drop(session);
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let progress = json!({
        "type": "progress",
        "iteration": iteration,
        "unshot": unshot,
        "seconds": clock.elapsed().as_secs_f64(),
        "status": match status { Status::Running => "running", Status::Finished => "finished", Status::Cancelled => "stopped" },
        "update_bytes": frame.len(),
        "update_ms": ms,
        "interval_ms": interval.as_secs_f64() * 1e3,
    })
    .to_string();
    *lock(&hub.last_update_cost) = (frame.len(), ms);
    // Several updates a second for small meshes; for large ones at most ~1/8 of the time spent
    // building them, and no more than ~25 MB/s for the page to decode.
    *interval = Duration::from_millis(150)
        .max(Duration::from_secs_f64(8.0 * ms / 1e3))
        .max(Duration::from_secs_f64(frame.len() as f64 / 25e6));
    let frame = Bytes::from(frame);
    let mut latest = lock(&hub.latest);
    latest.update = Some(frame.clone());
    latest.progress = Some(progress.clone());
    drop(latest);
    hub.send(Out::Binary(frame));
    hub.send(Out::Text(progress));
}

/// Solves each light group alone and sends its `GRP0` frame (one group: the solution itself).
fn solve_groups(hub: &Hub, base: &Base) {
    let Ok(groups) = lights::groups(&base.description) else {
        return;
    };
    let (photometric, n_elements, n_vertices) = {
        let s = lock(&hub.session);
        (s.scene().photometric, s.mesh().elements.len(), s.mesh().vertices.len())
    };
    let send = |frame: Vec<u8>| {
        let frame = Bytes::from(frame);
        lock(&hub.latest).groups.push(frame.clone());
        hub.send(Out::Binary(frame));
    };
    if groups.len() == 1 {
        let s = lock(&hub.session);
        send(protocol::solution_frame(
            b"GRP0",
            0,
            s.mesh(),
            &s.solution(),
            photometric,
        ));
        return;
    }
    let settings = *lock(&hub.session).settings();
    for (k, group) in groups.iter().enumerate() {
        let text = format!("relighting: solving {} alone ({}/{})", group.name, k + 1, groups.len());
        hub.send(Out::Text(json!({"type": "status", "text": text}).to_string()));
        match solve_alone(hub, &base.description, group, &settings) {
            Ok(Some(s)) if s.mesh().elements.len() == n_elements && s.mesh().vertices.len() == n_vertices => {
                send(protocol::solution_frame(
                    b"GRP0",
                    k as u32,
                    s.mesh(),
                    &s.solution(),
                    photometric,
                ));
            }
            Ok(Some(_)) => {
                return error(
                    hub,
                    "relighting: a light group meshed differently (use uniform meshing)",
                );
            }
            Ok(None) => return,
            Err(e) => return error(hub, &format!("relighting: {e}")),
        }
    }
}

/// One group's solve; `None` when a restart or quit came first.
fn solve_alone(
    hub: &Hub,
    desc: &SceneDescription,
    group: &LightGroup,
    settings: &StageSettings,
) -> Result<Option<Session>, String> {
    let mut s = Session::new(lights::alone(desc, group), settings).map_err(|e| e.to_string())?;
    *lock(&hub.cancel) = s.cancel_token();
    let status = s.run();
    *lock(&hub.cancel) = lock(&hub.session).cancel_token();
    match status.map_err(|e| e.to_string())? {
        Status::Cancelled => Ok(None),
        _ => Ok(Some(s)),
    }
}
