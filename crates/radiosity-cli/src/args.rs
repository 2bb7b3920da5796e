//! The command line: clap's definitions of every command and flag. A module of both the binary
//! and the library (so that tests and fuzzing can parse argv without running anything).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use radiosity::compare::CompareMask;
use radiosity::enums::{FormFactorMethod, Meshing, PixelFilter, RenderMode, Shading, Solver, VertexRadiosity};
use radiosity::export::ExportFormat;
use radiosity::grid::{Region, WorkPlane};
use radiosity::options::help;
use radiosity::ray::RayBackend;
use radiosity::render::{Exposure, ToneMap};
use radiosity::scene;

#[derive(Parser)]
#[command(
    name = "radiosity",
    version,
    about = "Global illumination by the radiosity method",
    long_about = "Global illumination by the radiosity method: meshes a scene into patches and \
                  elements, computes form factors with visibility, solves B = E + ρFB, and renders \
                  the viewpoint-independent solution from any number of cameras.\n\n\
                  With no command, renders the built-in Cornell box to cornell-box.png."
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Option<Command>,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Solve a scene (or load a saved solution) and render it to an image (PNG, EXR or HDR by
    /// extension).
    Render(Box<RenderArgs>),
    /// Solve a scene and save the solution (.radsol) for `render --solution` and `export`.
    Solve(Box<SolveArgs>),
    /// Bake a solution (a .radsol, or a scene solved now) into a .glb or .ply with vertex colours;
    /// or write the scene itself as .obj (+ .mtl) or as a Mitsuba 3 scene (.xml + .ply meshes).
    Export(Box<ExportArgs>),
    /// Compare two images of one view (EXR, HDR or PNG): RMSE, mean relative error and ratio of
    /// means per channel, optionally without emitters or edges, and a false-colour difference.
    Compare(Box<CompareArgs>),
    /// Illuminance on a work plane: a CSV of grid points and a false-colour PNG with a legend.
    Grid(Box<GridArgs>),
    /// Watch the solve converge in a browser: a local server streams the mesh and radiosities
    /// to a three.js page with walk-through, false colour, render and relighting (docs/viewer.md).
    View(Box<ViewArgs>),
    /// List the built-in scenes.
    Scenes,
    /// Run the built-in suite of cases with known answers (closed forms, exact small systems,
    /// energy identities) over the solvers, form-factor methods and meshings each applies to;
    /// prints a table and exits 1 if any row fails.
    Validate(ValidateArgs),
    /// Render the lecture's comparison pictures from the built-in scenes into OUT_DIR, with an
    /// index.html showing them side by side with their settings and timings.
    Gallery(GalleryArgs),
}

#[derive(Args)]
pub(crate) struct CompareArgs {
    /// The image to judge (EXR/HDR linear; PNG decoded from sRGB).
    pub(crate) a: PathBuf,
    /// The reference image; the masks are computed from it alone.
    pub(crate) b: PathBuf,
    /// Pixels to leave out.
    #[arg(long, value_enum, default_value = "none")]
    pub(crate) mask: CompareMask,
    /// Also write a false-colour PNG of the luminance difference |Y(A) − Y(B)|, with a legend.
    #[arg(long, value_name = "OUT.png")]
    pub(crate) diff: Option<PathBuf>,
    /// Print the figures as one JSON object instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(Args)]
pub(crate) struct GridArgs {
    #[command(flatten)]
    pub(crate) scene: SceneArgs,

    /// The work plane: `y=H` (horizontal at height H m, facing up), or `x=…`/`z=…` (facing +x/+z).
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) plane: WorkPlane,

    /// Distance between grid points, m.
    #[arg(long, default_value_t = 0.25)]
    pub(crate) spacing: f32,

    /// The rectangle to cover, `u0,v0,u1,v1` in the plane's axes (x,z for `y=…`; z,y for `x=…`;
    /// x,y for `z=…`). Defaults to the scene's bounds.
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) region: Option<Region>,

    /// CSV output (x, y, z, illuminance r, g, b and luminance). Defaults to SCENE-grid.csv.
    #[arg(short, long)]
    pub(crate) output: Option<PathBuf>,

    /// False-colour PNG output. Defaults to the CSV's name with `.png`.
    #[arg(long)]
    pub(crate) png: Option<PathBuf>,

    /// Shadow rays per area light per grid point (rounded to a square).
    #[arg(long, default_value_t = 16)]
    pub(crate) light_rays: u32,

    /// Hemisphere rays per grid point for indirect light (rounded up to a square).
    #[arg(long, default_value_t = 256)]
    pub(crate) gather_rays: u32,

    /// Do not add the ambient term to an unconverged progressive solution.
    #[arg(long)]
    pub(crate) no_ambient: bool,
}

#[derive(Args)]
pub(crate) struct ViewArgs {
    #[command(flatten)]
    pub(crate) scene: SceneArgs,

    /// View a saved solution (from `radiosity solve`) instead of solving a scene.
    #[arg(long, value_name = "FILE.radsol", conflicts_with = "scene")]
    pub(crate) solution: Option<PathBuf>,

    /// Port to listen on; 0 picks a free one.
    #[arg(long, default_value_t = 0)]
    pub(crate) port: u16,

    /// Listen on this address instead of 127.0.0.1 (e.g. 0.0.0.0): the URL then carries a
    /// random access token, and requests without it are refused.
    #[arg(long, value_name = "ADDR")]
    pub(crate) listen: Option<std::net::IpAddr>,

    /// Do not open the page in a browser.
    #[arg(long)]
    pub(crate) no_open: bool,
}

#[derive(Args)]
pub(crate) struct ValidateArgs {
    /// Coarse meshes and the main solvers only (well under a minute).
    #[arg(long)]
    pub(crate) quick: bool,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
    /// Run only these cases (repeatable; `radiosity validate --list` names them).
    #[arg(long = "case", value_name = "NAME")]
    pub(crate) cases: Vec<String>,
    /// List the cases and what each checks, and exit.
    #[arg(long)]
    pub(crate) list: bool,
}

#[derive(Args)]
pub(crate) struct GalleryArgs {
    /// Folder for the images and index.html (created if missing).
    pub(crate) out_dir: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 320)]
    pub(crate) width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 320)]
    pub(crate) height: u32,
    /// Samples per pixel of the path-traced references.
    #[arg(long, default_value_t = 256)]
    pub(crate) spp: u32,
    /// Hemisphere rays per shading point for final gather.
    #[arg(long, default_value_t = 64)]
    pub(crate) gather_rays: u32,
}

/// Where the scene comes from and how it is meshed and solved: shared by `render`, `solve`,
/// `export` and `grid`. The options named like a `[settings]` key override it; their help is
/// the library's doc of that key (`radiosity::options`).
#[derive(Args)]
pub(crate) struct SceneArgs {
    /// A scene file (.toml or .json), a mesh file with emitters (.obj, .gltf, .glb), or the name
    /// of a built-in scene (see `radiosity scenes`); `export` also takes a saved solution
    /// (.radsol). Defaults to `cornell-box`.
    pub(crate) scene: Option<String>,

    /// Target element count: a generated scene (`office`) picks its desk grid and element size
    /// to meet it; any other scene its uniform element and patch edge (keeping their ratio).
    #[arg(long)]
    pub(crate) size: Option<usize>,

    #[arg(long, value_enum, help = help("solver"))]
    pub(crate) solver: Option<Solver>,
    #[arg(long = "form-factors", value_enum, help = help("form_factors"))]
    pub(crate) form_factors: Option<FormFactorMethod>,
    #[arg(long, help = help("element_size"))]
    pub(crate) element_size: Option<f32>,
    #[arg(long, help = help("patch_size"))]
    pub(crate) patch_size: Option<f32>,
    #[arg(long, help = help("threshold"))]
    pub(crate) threshold: Option<f32>,
    #[arg(long, help = help("max_iterations"))]
    pub(crate) max_iterations: Option<usize>,
    #[arg(long, help = help("shadow_rays"))]
    pub(crate) shadow_rays: Option<u32>,
    #[arg(long, help = help("adaptive_shadow_rays"))]
    pub(crate) adaptive_shadow_rays: Option<bool>,
    #[arg(long, help = help("shaft_culling"))]
    pub(crate) shaft_culling: Option<bool>,
    #[arg(long, help = help("hemicube_resolution"))]
    pub(crate) hemicube_resolution: Option<u32>,
    #[arg(long, help = help("seed"))]
    pub(crate) seed: Option<u64>,
    #[arg(long, value_enum, help = help("meshing"))]
    pub(crate) meshing: Option<Meshing>,
    #[arg(long, value_enum, help = help("vertex_radiosity"))]
    pub(crate) vertex_radiosity: Option<VertexRadiosity>,
    #[arg(long, help = help("adaptive_threshold"))]
    pub(crate) adaptive_threshold: Option<f32>,
    #[arg(long, help = help("adaptive_absolute"))]
    pub(crate) adaptive_absolute: Option<f32>,
    #[arg(long, help = help("min_element_size"))]
    pub(crate) min_element_size: Option<f32>,
    #[arg(long, help = help("max_subdivisions"))]
    pub(crate) max_subdivisions: Option<u8>,
    #[arg(long, help = help("hierarchical_epsilon"))]
    pub(crate) hierarchical_epsilon: Option<f32>,
    #[arg(long, help = help("hierarchical_min_area"))]
    pub(crate) hierarchical_min_area: Option<f32>,
    #[arg(long, help = help("hierarchical_tolerance"))]
    pub(crate) hierarchical_tolerance: Option<f32>,
    #[arg(long, help = help("hierarchical_final_gather"))]
    pub(crate) hierarchical_final_gather: Option<bool>,
    #[arg(long, value_enum, help = help("filter"))]
    pub(crate) filter: Option<PixelFilter>,
    #[arg(long, help = help("filter_radius"))]
    pub(crate) filter_radius: Option<f32>,
    #[arg(long, help = help("filter_stddev"))]
    pub(crate) filter_stddev: Option<f32>,
    #[arg(long, help = help("filter_b"))]
    pub(crate) filter_b: Option<f32>,
    #[arg(long, help = help("filter_c"))]
    pub(crate) filter_c: Option<f32>,

    /// Largest full form-factor matrix to allocate, in GiB (matrix solvers) [default: 8].
    #[arg(long)]
    pub(crate) matrix_memory_gib: Option<f64>,

    /// Ray-casting backend (embree where the CLI is built with its `embree` feature).
    #[arg(long, value_enum, default_value_t = RayBackend::DEFAULT)]
    pub(crate) ray_backend: RayBackend,

    /// No progress bar.
    #[arg(short, long)]
    pub(crate) quiet: bool,
}

impl SceneArgs {
    /// The options that change the mesh or the solve, by flag, where given: they make no sense
    /// for a solution that is already solved.
    pub(crate) fn solve_options_given(&self) -> Vec<String> {
        let mut given = Vec::new();
        let mut check = |key: &str, is: bool| {
            if is {
                given.push(format!("--{}", key.replace('_', "-")));
            }
        };
        check("size", self.size.is_some());
        check("matrix_memory_gib", self.matrix_memory_gib.is_some());
        let mut probe = scene::Settings::default();
        let before = probe.clone();
        // Every `[settings]` key of a meshing or solving stage that the flags would change.
        self.apply(&mut probe);
        for o in radiosity::options::OPTIONS {
            if o.stage != radiosity::options::Stage::Display && changed(&before, &probe, o.key) {
                check(o.key, true);
            }
        }
        given
    }

    /// Copies the given overrides into a scene file's settings; an element size alone also
    /// raises the patch size to it.
    pub(crate) fn apply(&self, s: &mut scene::Settings) {
        macro_rules! copy {
            ($($field:ident),+) => {
                $(if let Some(v) = self.$field {
                    s.$field = v;
                })+
            };
        }
        if let Some(v) = self.element_size {
            s.element_size = v;
            if self.patch_size.is_none() {
                s.patch_size = s.patch_size.max(v);
            }
        }
        copy!(
            solver,
            form_factors,
            meshing,
            vertex_radiosity,
            patch_size,
            threshold,
            max_iterations,
            shadow_rays,
            adaptive_shadow_rays,
            shaft_culling,
            hemicube_resolution,
            seed,
            adaptive_threshold,
            adaptive_absolute,
            min_element_size,
            max_subdivisions,
            hierarchical_epsilon,
            hierarchical_min_area,
            hierarchical_tolerance,
            hierarchical_final_gather,
            filter,
            filter_radius,
            filter_stddev,
            filter_b,
            filter_c
        );
    }

    /// `f` with the given filter flags: a new kind or standard deviation without a radius
    /// takes the filter's default radius.
    pub(crate) fn filter_over(&self, f: radiosity::render::filter::Filter) -> radiosity::render::filter::Filter {
        let kind = self.filter.unwrap_or(f.kind);
        let stddev = self.filter_stddev.unwrap_or(f.stddev);
        let default_radius = kind != f.kind || stddev != f.stddev;
        let radius = self
            .filter_radius
            .unwrap_or(if default_radius { 0.0 } else { f.radius });
        radiosity::render::filter::Filter::with(
            kind,
            radius,
            stddev,
            self.filter_b.unwrap_or(f.b),
            self.filter_c.unwrap_or(f.c),
        )
    }

    pub(crate) fn scene_spec(&self) -> &str {
        self.scene.as_deref().unwrap_or("cornell-box")
    }

    /// The input files this command reads (an output must not be one of them).
    pub(crate) fn inputs(&self) -> Vec<PathBuf> {
        let path = PathBuf::from(self.scene_spec());
        let mut inputs = vec![path.clone()];
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
            inputs.push(path.with_extension("mtl"));
        }
        inputs
    }
}

/// Whether the setting `key` differs between `a` and `b` (compared as TOML values, so every
/// key of [`radiosity::options::OPTIONS`] is covered without a list of its own).
pub(crate) fn changed(a: &scene::Settings, b: &scene::Settings, key: &str) -> bool {
    let table = |s: &scene::Settings| toml::Table::try_from(s).ok().and_then(|t| t.get(key).cloned());
    table(a) != table(b)
}

#[derive(Args)]
pub(crate) struct RenderArgs {
    #[command(flatten)]
    pub(crate) scene: SceneArgs,

    /// Render a saved solution (from `radiosity solve`) instead of solving a scene.
    #[arg(long, value_name = "FILE.radsol", conflicts_with = "scene")]
    pub(crate) solution: Option<PathBuf>,

    /// Finish an unfinished saved solve (see `solve --checkpoint-every`), then render it.
    #[arg(long, value_name = "FILE.radsol", conflicts_with_all = ["scene", "solution"])]
    pub(crate) resume: Option<PathBuf>,

    /// Output image; `.png` is sRGB with exposure, `.exr`/`.hdr` linear radiance in W/(m²·sr).
    /// Defaults to SCENE.png. With several cameras, `-CAMERA` is added before the extension.
    #[arg(short, long)]
    pub(crate) output: Option<PathBuf>,

    /// Camera to render: a camera name from the scene, or `all`. Defaults to the first camera.
    #[arg(long)]
    pub(crate) camera: Option<String>,

    #[arg(long, value_enum, help = help("shading"))]
    pub(crate) shading: Option<Shading>,

    /// Image width in pixels.
    #[arg(long, default_value_t = 512)]
    pub(crate) width: u32,

    /// Image height in pixels.
    #[arg(long, default_value_t = 512)]
    pub(crate) height: u32,

    /// Supersampling: N×N primary rays per pixel (1 to 16).
    #[arg(long, default_value_t = 2)]
    pub(crate) supersampling: u32,

    /// N×N primary rays (up to 16) in pixels near which the pixel centres differ in luminance by
    /// more than 4× (an emitter's outline, a hard shadow), in the radiosity, indirect and gather
    /// modes; 0: off.
    #[arg(long, default_value_t = 8)]
    pub(crate) edge_supersampling: u32,

    /// How to make the image from the solution (or, for `whitted` and `path`, from the scene alone).
    #[arg(long, value_enum, default_value = "radiosity")]
    pub(crate) render: RenderMode,

    /// Samples per pixel of the path tracer (`--render path`).
    #[arg(long, default_value_t = 256)]
    pub(crate) spp: u32,

    /// Hemisphere rays per shading point for final gather (`--render gather`).
    #[arg(long, default_value_t = 64)]
    pub(crate) gather_rays: u32,

    /// Exposure for PNG output: `auto`, or EV stops (radiance × 2^EV).
    #[arg(long, default_value = "auto", allow_hyphen_values = true)]
    pub(crate) exposure: Exposure,

    /// Draw the element edges over the image.
    #[arg(long)]
    pub(crate) show_mesh: bool,

    /// Tone curve for PNG output.
    #[arg(long, value_enum, default_value = "clamp")]
    pub(crate) tonemap: ToneMap,

    /// Do not add the ambient term to an unconverged progressive solution.
    #[arg(long)]
    pub(crate) no_ambient: bool,
}

#[derive(Args)]
pub(crate) struct SolveArgs {
    #[command(flatten)]
    pub(crate) scene: SceneArgs,

    /// The saved solution (.radsol); defaults to SCENE.radsol (or the --resume file).
    #[arg(short, long)]
    pub(crate) output: Option<PathBuf>,

    /// Save the solve so far to the output every SECONDS (atomically, marked unfinished), so a
    /// killed solve can go on with --resume. Uniform and discontinuity meshing.
    #[arg(long, value_name = "SECONDS")]
    pub(crate) checkpoint_every: Option<f64>,

    /// Go on with an unfinished solve saved by --checkpoint-every or an interrupted `solve`,
    /// with its own settings, to the same answer an uninterrupted solve gives.
    #[arg(long, value_name = "FILE.radsol", conflicts_with = "scene")]
    pub(crate) resume: Option<PathBuf>,
}

#[derive(Args)]
pub(crate) struct ExportArgs {
    #[command(flatten)]
    pub(crate) scene: SceneArgs,

    /// Output: `.glb` (binary glTF 2.0) or `.ply` (binary PLY), with the solution baked into
    /// vertex colours; `.obj` (+ `.mtl`), the scene's surfaces and materials; or `.xml`, a
    /// Mitsuba 3 scene with one `.ply` per material beside it (no solve).
    #[arg(short, long)]
    pub(crate) output: PathBuf,

    /// The format, when not the output's extension: `mitsuba` needs an `.xml` output.
    #[arg(long, value_enum)]
    pub(crate) format: Option<ExportFormat>,

    /// Film width of the Mitsuba sensors, pixels.
    #[arg(long, default_value_t = 512)]
    pub(crate) width: u32,

    /// Film height of the Mitsuba sensors, pixels.
    #[arg(long, default_value_t = 512)]
    pub(crate) height: u32,

    /// Samples per pixel of the Mitsuba sensors.
    #[arg(long, default_value_t = 256)]
    pub(crate) spp: u32,

    /// `gouraud`: vertex radiosities averaged over the elements around each vertex; `flat`: every
    /// element its own vertices and colour. Defaults to the scene's shading.
    #[arg(long, value_enum)]
    pub(crate) shading: Option<Shading>,

    /// Exposure of the baked colours: `auto`, or EV stops (radiance × 2^EV).
    #[arg(long, default_value = "auto", allow_hyphen_values = true)]
    pub(crate) exposure: Exposure,

    /// Do not add the ambient term to an unconverged progressive solution.
    #[arg(long)]
    pub(crate) no_ambient: bool,

    /// Also bake a lightmap atlas (OUTPUT with `.lightmap.exr`: linear radiance B/π, as
    /// `--shading` displays it); a .glb gets its coordinates as TEXCOORD_1 and embeds it as an
    /// 8-bit sRGB PNG (the exposure of COLOR_0) bound as the emissive texture on texCoord 1.
    #[arg(long)]
    pub(crate) lightmap: bool,

    /// Lightmap texel density, texels per metre on every chart (lowered when the atlas would
    /// exceed 8192 texels a side).
    #[arg(long, default_value_t = 128.0)]
    pub(crate) texels_per_metre: f32,

    /// Lightmap gutter around each chart, texels (filled from the chart's edge texels).
    #[arg(long, default_value_t = 2)]
    pub(crate) lightmap_padding: u32,

    /// Write a new flat mesh even when the scene's geometry came from a glTF file (by default a
    /// .glb export of such a scene, without --lightmap, keeps that document: its nodes, names,
    /// materials and textures, with COLOR_0 and _RADIOSITY added).
    #[arg(long)]
    pub(crate) flat: bool,
}

impl ExportArgs {
    pub(crate) fn lightmap_settings(&self) -> radiosity::export::lightmap::LightmapSettings {
        radiosity::export::lightmap::LightmapSettings {
            texels_per_metre: self.texels_per_metre,
            padding: self.lightmap_padding,
            ..Default::default()
        }
    }
}
