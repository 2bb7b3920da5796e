//! IES LM-63 photometric files (LM-63-1986, -1991, -1995, -2002, -2019): a luminaire's candela
//! table over (vertical, horizontal) angles, read, checked and interpolated bilinearly in the two
//! angles as the standard describes, with its lateral symmetry unfolded and its tilt data and
//! multipliers applied.
//!
//! Angles, in the luminaire's frame (X its length, the 0° horizontal plane; Y its width; Z up,
//! the luminaire aimed down −Z, its nadir):
//! - type C (`1`, architectural): vertical γ from nadir (0°) to zenith (180°), horizontal C about
//!   the Z axis from +X toward +Y;
//! - type B (`2`, floodlights): polar axis Y; horizontal H rotates the nadir about Y toward +X,
//!   vertical V is the elevation toward +Y: d = (cos V sin H, sin V, −cos V cos H);
//! - type A (`3`, automotive): polar axis X; d = (sin V, cos V sin H, −cos V cos H).
//!
//! Intensities outside the table's angles are zero (a table of γ in [0°, 90°] lights the lower
//! hemisphere only). Lumens are the integral ∫ I dω of the interpolated table.

use std::path::{Path, PathBuf};

use glam::Vec3;

/// The most angles along either axis of a table.
pub const MAX_ANGLES: usize = 10_000;
/// The most candela values of a table.
pub const MAX_VALUES: usize = 1_000_000;

/// How the table's angles are laid on the sphere (LM-63 "photometric type").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhotometricType {
    /// `1`: vertical axis polar (architectural luminaires).
    C,
    /// `2`: lateral axis polar (floodlights).
    B,
    /// `3`: longitudinal axis polar (automotive).
    A,
}

/// A parsed, checked LM-63 file.
#[derive(Clone, Debug, PartialEq)]
pub struct IesProfile {
    /// The standard named on the first line (`LM-63-2002`), or `LM-63-1986` when none.
    pub standard: String,
    /// Keyword lines (`[MANUFAC] …`) in file order, keyword without brackets.
    pub keywords: Vec<(String, String)>,
    pub photometric_type: PhotometricType,
    /// Vertical angles, degrees, strictly increasing.
    pub vertical: Vec<f32>,
    /// Horizontal angles as written, degrees, strictly increasing.
    pub horizontal: Vec<f32>,
    /// Candela, `horizontal.len()` rows of `vertical.len()` values, with the candela multiplier,
    /// the ballast factor and the tilt factor at the luminaire's design orientation applied.
    pub candela: Vec<f32>,
    /// Rated lumens of all lamps (count × lumens per lamp), `None` for absolute photometry (`-1`).
    pub lamp_lumens: Option<f32>,
    /// Input watts.
    pub input_watts: f32,
    /// Luminous opening width, length, height, m (converted from feet where the file says so).
    pub opening_m: [f32; 3],
}

/// A located error in an IES file.
#[derive(Debug, thiserror::Error)]
#[error("{}:{line}: {kind}", path.display())]
pub struct IesError {
    pub path: PathBuf,
    /// 1-based line number (0: the file as a whole).
    pub line: usize,
    pub kind: IesErrorKind,
}

/// What is wrong with an IES file.
#[derive(Debug, thiserror::Error)]
pub enum IesErrorKind {
    #[error("cannot read the file: {0}")]
    Io(#[source] std::io::Error),
    #[error("no `TILT=` line")]
    NoTilt,
    #[error("cannot read the tilt file {}: {source}", path.display())]
    TiltFile {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the file ends before {0}")]
    End(&'static str),
    #[error("{what}: `{text}` is not a number")]
    Number { what: &'static str, text: String },
    #[error("{what} {value} is invalid: {requirement}")]
    Invalid {
        what: &'static str,
        value: f64,
        requirement: &'static str,
    },
    #[error("{0} angles must increase strictly")]
    Unordered(&'static str),
    #[error("{axis} angles of a type {kind:?} table must {rule}")]
    Range {
        axis: &'static str,
        kind: PhotometricType,
        rule: &'static str,
    },
    #[error("{0} numbers after the candela table")]
    Trailing(usize),
}

/// Numbers of the data section with their line numbers.
struct Tokens<'a> {
    items: Vec<(usize, &'a str)>,
    next: usize,
    last_line: usize,
}

impl<'a> Tokens<'a> {
    fn new(lines: &[(usize, &'a str)]) -> Self {
        let items = lines
            .iter()
            .flat_map(|(n, l)| {
                l.split(|c: char| c.is_whitespace() || c == ',')
                    .filter(|t| !t.is_empty())
                    .map(move |t| (*n, t))
            })
            .collect();
        Tokens {
            items,
            next: 0,
            last_line: lines.last().map_or(0, |l| l.0),
        }
    }

    fn number(&mut self, what: &'static str) -> Result<(usize, f64), (usize, IesErrorKind)> {
        let Some(&(line, text)) = self.items.get(self.next) else {
            return Err((self.last_line, IesErrorKind::End(what)));
        };
        self.next += 1;
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok((line, v)),
            _ => Err((
                line,
                IesErrorKind::Number {
                    what,
                    text: text.chars().take(40).collect(),
                },
            )),
        }
    }

    fn count(&mut self, what: &'static str, max: usize) -> Result<usize, (usize, IesErrorKind)> {
        let (line, v) = self.number(what)?;
        if v.fract() != 0.0 || v < 1.0 || v > max as f64 {
            return Err((
                line,
                IesErrorKind::Invalid {
                    what,
                    value: v,
                    requirement: "a whole number from 1 to 10000",
                },
            ));
        }
        Ok(v as usize)
    }

    fn angles(&mut self, what: &'static str, n: usize) -> Result<Vec<f32>, (usize, IesErrorKind)> {
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let (line, v) = self.number(what)?;
            if !(-360.0..=360.0).contains(&v) {
                return Err((
                    line,
                    IesErrorKind::Invalid {
                        what,
                        value: v,
                        requirement: "in [-360, 360] degrees",
                    },
                ));
            }
            if out.last().is_some_and(|&p: &f32| v as f32 <= p) {
                return Err((line, IesErrorKind::Unordered(what)));
            }
            out.push(v as f32);
        }
        Ok(out)
    }
}

/// Reads and parses the IES file at `path`; a `TILT=<file>` is read relative to its folder.
pub fn load(path: &Path) -> Result<IesProfile, IesError> {
    let text = std::fs::read(path).map_err(|e| IesError {
        path: path.to_path_buf(),
        line: 0,
        kind: IesErrorKind::Io(e),
    })?;
    // LM-63 files are ASCII; older ones are often Latin-1 in their keywords.
    let text = String::from_utf8_lossy(&text);
    parse(&text, path, &|p: &Path| std::fs::read_to_string(p))
}

/// Reads and checks the IES file at `path` ([`load`]) and returns its text with a `TILT=<file>`
/// replaced by `TILT=INCLUDE` and that file's data, so it parses again without the folder.
pub fn load_self_contained(path: &Path) -> Result<String, IesError> {
    load(path)?;
    let text = String::from_utf8_lossy(&std::fs::read(path).map_err(|e| IesError {
        path: path.to_path_buf(),
        line: 0,
        kind: IesErrorKind::Io(e),
    })?)
    .into_owned();
    let mut out = String::with_capacity(text.len());
    let mut lines = text.lines();
    for line in lines.by_ref() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("TILT=").or_else(|| t.strip_prefix("TILT =")) {
            let rest = rest.trim();
            if rest.eq_ignore_ascii_case("NONE") || rest.eq_ignore_ascii_case("INCLUDE") {
                out += line;
            } else {
                let file = path.parent().unwrap_or(Path::new("")).join(rest);
                // `load` has read it already; a failure now is a race, reported the same way.
                let tilt = std::fs::read_to_string(&file).map_err(|source| IesError {
                    path: path.to_path_buf(),
                    line: 0,
                    kind: IesErrorKind::TiltFile { path: file, source },
                })?;
                out += "TILT=INCLUDE\n";
                out += tilt.trim_end();
            }
            out += "\n";
            break;
        }
        out += line;
        out += "\n";
    }
    for line in lines {
        out += line;
        out += "\n";
    }
    Ok(out)
}

/// Parses LM-63 `text` (named `path` in errors); `read_tilt` reads a `TILT=<file>` (resolved
/// against `path`'s folder).
pub fn parse(
    text: &str,
    path: &Path,
    read_tilt: &dyn Fn(&Path) -> std::io::Result<String>,
) -> Result<IesProfile, IesError> {
    let located = |(line, kind): (usize, IesErrorKind)| IesError {
        path: path.to_path_buf(),
        line,
        kind,
    };
    let lines: Vec<(usize, &str)> = text.lines().enumerate().map(|(i, l)| (i + 1, l)).collect();
    let mut standard = "LM-63-1986".to_string();
    let mut keywords = Vec::new();
    let mut tilt_at = None;
    for (i, (n, l)) in lines.iter().enumerate() {
        let t = l.trim();
        if i == 0 && t.to_ascii_uppercase().starts_with("IESNA") {
            standard = t.split_once(':').map_or(t, |(_, s)| s.trim()).to_string();
        } else if let Some(rest) = t.strip_prefix("TILT=").or_else(|| t.strip_prefix("TILT =")) {
            tilt_at = Some((i, *n, rest.trim().to_string()));
            break;
        } else if let Some(rest) = t.strip_prefix('[')
            && let Some((key, value)) = rest.split_once(']')
        {
            keywords.push((key.to_string(), value.trim().to_string()));
        }
    }
    let Some((tilt_index, tilt_line, tilt)) = tilt_at else {
        return Err(located((0, IesErrorKind::NoTilt)));
    };
    let data = &lines[tilt_index + 1..];
    let mut tokens = Tokens::new(data);
    // Tilt: INCLUDE reads the data here, a file name reads it there, NONE has none.
    let tilt_table = match tilt.to_ascii_uppercase().as_str() {
        "NONE" => None,
        "INCLUDE" => Some(read_tilt_table(&mut tokens).map_err(located)?),
        _ => {
            let file = path.parent().unwrap_or(Path::new("")).join(&tilt);
            let text = read_tilt(&file).map_err(|source| {
                located((
                    tilt_line,
                    IesErrorKind::TiltFile {
                        path: file.clone(),
                        source,
                    },
                ))
            })?;
            let tilt_lines: Vec<(usize, &str)> = text.lines().enumerate().map(|(i, l)| (i + 1, l)).collect();
            let mut t = Tokens::new(&tilt_lines);
            Some(read_tilt_table(&mut t).map_err(|(line, kind)| IesError {
                path: file.clone(),
                line,
                kind,
            })?)
        }
    };
    let t = &mut tokens;
    let (line, lamps) = t.number("number of lamps").map_err(located)?;
    if lamps < 1.0 || lamps.fract() != 0.0 {
        return Err(located((
            line,
            IesErrorKind::Invalid {
                what: "number of lamps",
                value: lamps,
                requirement: "a whole number ≥ 1",
            },
        )));
    }
    let (line, per_lamp) = t.number("lumens per lamp").map_err(located)?;
    if per_lamp <= 0.0 && per_lamp != -1.0 {
        return Err(located((
            line,
            IesErrorKind::Invalid {
                what: "lumens per lamp",
                value: per_lamp,
                requirement: "> 0, or -1 for absolute photometry",
            },
        )));
    }
    let (line, multiplier) = t.number("candela multiplier").map_err(located)?;
    positive(line, "candela multiplier", multiplier).map_err(located)?;
    let nv = t.count("number of vertical angles", MAX_ANGLES).map_err(located)?;
    let nh = t.count("number of horizontal angles", MAX_ANGLES).map_err(located)?;
    if nv * nh > MAX_VALUES {
        return Err(located((
            line,
            IesErrorKind::Invalid {
                what: "candela value count",
                value: (nv * nh) as f64,
                requirement: "at most 1000000",
            },
        )));
    }
    let (line, kind) = t.number("photometric type").map_err(located)?;
    let kind = match kind {
        1.0 => PhotometricType::C,
        2.0 => PhotometricType::B,
        3.0 => PhotometricType::A,
        v => {
            return Err(located((
                line,
                IesErrorKind::Invalid {
                    what: "photometric type",
                    value: v,
                    requirement: "1 (C), 2 (B) or 3 (A)",
                },
            )));
        }
    };
    let (line, units) = t.number("units type").map_err(located)?;
    let metres_per_unit = match units {
        1.0 => 0.3048,
        2.0 => 1.0,
        v => {
            return Err(located((
                line,
                IesErrorKind::Invalid {
                    what: "units type",
                    value: v,
                    requirement: "1 (feet) or 2 (metres)",
                },
            )));
        }
    };
    let mut opening_m = [0.0f32; 3];
    for (o, what) in opening_m.iter_mut().zip(["width", "length", "height"]) {
        *o = (t.number(what).map_err(located)?.1 * metres_per_unit) as f32;
    }
    let (line, ballast) = t.number("ballast factor").map_err(located)?;
    positive(line, "ballast factor", ballast).map_err(located)?;
    // LM-63-1995/2002: ballast-lamp photometric factor; 2019: future use (1). Both multiply.
    let (line, ballast_lamp) = t.number("ballast-lamp factor").map_err(located)?;
    positive(line, "ballast-lamp factor", ballast_lamp).map_err(located)?;
    let (_, input_watts) = t.number("input watts").map_err(located)?;
    let vertical = t.angles("vertical", nv).map_err(located)?;
    let vertical_line = tokens_line(t);
    let horizontal = t.angles("horizontal", nh).map_err(located)?;
    let horizontal_line = tokens_line(t);
    check_ranges(kind, &vertical, &horizontal, vertical_line, horizontal_line).map_err(located)?;
    let tilt_factor = tilt_table.map_or(1.0, |tt| tt.factor_at(0.0));
    let scale = multiplier * ballast * ballast_lamp * tilt_factor as f64;
    let mut candela = Vec::with_capacity(nv * nh);
    for _ in 0..nv * nh {
        let (line, v) = t.number("candela value").map_err(located)?;
        if v < 0.0 {
            return Err(located((
                line,
                IesErrorKind::Invalid {
                    what: "candela value",
                    value: v,
                    requirement: "≥ 0",
                },
            )));
        }
        candela.push((v * scale) as f32);
    }
    let rest = t.items.len() - t.next;
    if rest > 0 {
        return Err(located((t.items[t.next].0, IesErrorKind::Trailing(rest))));
    }
    Ok(IesProfile {
        standard,
        keywords,
        photometric_type: kind,
        vertical,
        horizontal,
        candela,
        lamp_lumens: (per_lamp > 0.0).then_some((lamps * per_lamp) as f32),
        input_watts: input_watts as f32,
        opening_m,
    })
}

fn tokens_line(t: &Tokens) -> usize {
    t.items.get(t.next.saturating_sub(1)).map_or(t.last_line, |i| i.0)
}

fn positive(line: usize, what: &'static str, v: f64) -> Result<(), (usize, IesErrorKind)> {
    if v > 0.0 {
        Ok(())
    } else {
        Err((
            line,
            IesErrorKind::Invalid {
                what,
                value: v,
                requirement: "> 0",
            },
        ))
    }
}

/// The lamp output factor against lamp tilt.
struct TiltTable {
    angles: Vec<f32>,
    factors: Vec<f32>,
}

impl TiltTable {
    /// The factor at `angle` degrees, linear between the table's angles, clamped at its ends.
    fn factor_at(&self, angle: f32) -> f32 {
        let a = &self.angles;
        if angle <= a[0] {
            return self.factors[0];
        }
        for i in 1..a.len() {
            if angle <= a[i] {
                let t = (angle - a[i - 1]) / (a[i] - a[i - 1]);
                return self.factors[i - 1] * (1.0 - t) + self.factors[i] * t;
            }
        }
        *self.factors.last().unwrap_or(&1.0)
    }
}

fn read_tilt_table(t: &mut Tokens) -> Result<TiltTable, (usize, IesErrorKind)> {
    let (line, geometry) = t.number("lamp-to-luminaire geometry")?;
    if ![1.0, 2.0, 3.0].contains(&geometry) {
        return Err((
            line,
            IesErrorKind::Invalid {
                what: "lamp-to-luminaire geometry",
                value: geometry,
                requirement: "1, 2 or 3",
            },
        ));
    }
    let n = t.count("number of tilt angles", MAX_ANGLES)?;
    let angles = t.angles("tilt", n)?;
    let mut factors = Vec::with_capacity(n);
    for _ in 0..n {
        let (line, f) = t.number("tilt multiplying factor")?;
        if f < 0.0 {
            return Err((
                line,
                IesErrorKind::Invalid {
                    what: "tilt multiplying factor",
                    value: f,
                    requirement: "≥ 0",
                },
            ));
        }
        factors.push(f as f32);
    }
    Ok(TiltTable { angles, factors })
}

fn check_ranges(
    kind: PhotometricType,
    v: &[f32],
    h: &[f32],
    v_line: usize,
    h_line: usize,
) -> Result<(), (usize, IesErrorKind)> {
    let (vf, vl, hf, hl) = (v[0], v[v.len() - 1], h[0], h[h.len() - 1]);
    let range = |line, axis, rule| Err((line, IesErrorKind::Range { axis, kind, rule }));
    match kind {
        PhotometricType::C => {
            if !(vf >= 0.0 && vl <= 180.0) {
                return range(v_line, "vertical", "lie in [0, 180]");
            }
            let ok = (hf == 0.0 && [0.0, 90.0, 180.0, 360.0].contains(&hl)) || (hf == 90.0 && hl == 270.0);
            if !ok {
                return range(
                    h_line,
                    "horizontal",
                    "run from 0 to 0, 90, 180 or 360 (or from 90 to 270)",
                );
            }
        }
        PhotometricType::A | PhotometricType::B => {
            if !((vf == -90.0 || vf == 0.0) && vl == 90.0) && !(v.len() == 1 && vf == 0.0) {
                return range(v_line, "vertical", "run from -90 or 0 to 90");
            }
            if !((hf == -90.0 || hf == 0.0) && hl == 90.0) && !(h.len() == 1 && hf == 0.0) {
                return range(h_line, "horizontal", "run from -90 or 0 to 90");
            }
        }
    }
    Ok(())
}

/// Where `x` falls in the increasing `angles`: (index, fraction) for linear interpolation, or
/// `None` outside them. One angle: every `x` equal to it maps to it.
fn locate(angles: &[f32], x: f32) -> Option<(usize, f32)> {
    let (first, last) = (angles[0], angles[angles.len() - 1]);
    if angles.len() == 1 {
        return ((x - first).abs() < 1e-4).then_some((0, 0.0));
    }
    if x < first - 1e-4 || x > last + 1e-4 {
        return None;
    }
    let x = x.clamp(first, last);
    let i = angles.partition_point(|&a| a <= x).clamp(1, angles.len() - 1) - 1;
    Some((i, (x - angles[i]) / (angles[i + 1] - angles[i])))
}

impl IesProfile {
    fn value(&self, h: usize, v: usize) -> f32 {
        self.candela[h * self.vertical.len() + v]
    }

    /// Candela at table angles (vertical, horizontal), degrees, in the type's convention, with
    /// the table's lateral symmetry unfolded; bilinear in the two angles, zero outside the
    /// table.
    pub fn candela_at(&self, vertical: f32, horizontal: f32) -> f32 {
        let (hf, hl) = (self.horizontal[0], self.horizontal[self.horizontal.len() - 1]);
        let (h, v) = match self.photometric_type {
            PhotometricType::C => {
                let c = horizontal.rem_euclid(360.0);
                let h = if self.horizontal.len() == 1 {
                    hf
                } else if hf == 90.0 {
                    // Symmetric about the 90–270 plane: C and 180 − C are alike.
                    if c < 90.0 {
                        180.0 - c
                    } else if c > 270.0 {
                        540.0 - c
                    } else {
                        c
                    }
                } else if hl == 360.0 {
                    c
                } else {
                    // Symmetric about the 0–180 plane, and for 90 about the 90–270 plane too.
                    let c = if c > 180.0 { 360.0 - c } else { c };
                    if hl == 90.0 && c > 90.0 { 180.0 - c } else { c }
                };
                (h, vertical)
            }
            PhotometricType::A | PhotometricType::B => {
                let h = if hf == 0.0 { horizontal.abs() } else { horizontal };
                let v = if self.vertical[0] == 0.0 {
                    vertical.abs()
                } else {
                    vertical
                };
                (h, v)
            }
        };
        let (Some((hi, ht)), Some((vi, vt))) = (locate(&self.horizontal, h), locate(&self.vertical, v)) else {
            return 0.0;
        };
        let at = |h: usize, v: usize| {
            let h = h.min(self.horizontal.len() - 1);
            let v = v.min(self.vertical.len() - 1);
            self.value(h, v)
        };
        let lo = at(hi, vi) * (1.0 - vt) + at(hi, vi + 1) * vt;
        let hi_v = at(hi + 1, vi) * (1.0 - vt) + at(hi + 1, vi + 1) * vt;
        lo * (1.0 - ht) + hi_v * ht
    }

    /// The table's angles (vertical, horizontal), degrees, of the unit direction `d` in the
    /// luminaire's frame (Z up, aimed down −Z).
    pub fn angles_of(&self, d: Vec3) -> (f32, f32) {
        let d = d.normalize_or_zero();
        match self.photometric_type {
            PhotometricType::C => ((-d.z).clamp(-1.0, 1.0).acos().to_degrees(), d.y.atan2(d.x).to_degrees()),
            PhotometricType::B => (d.y.clamp(-1.0, 1.0).asin().to_degrees(), d.x.atan2(-d.z).to_degrees()),
            PhotometricType::A => (d.x.clamp(-1.0, 1.0).asin().to_degrees(), d.y.atan2(-d.z).to_degrees()),
        }
    }

    /// Candela toward the unit direction `d` of the luminaire's frame.
    pub fn candela_toward(&self, d: Vec3) -> f32 {
        let (v, h) = self.angles_of(d);
        self.candela_at(v, h)
    }

    /// Total luminous flux of the table, lm: ∫ I dω by the midpoint rule on a 720 × 360 grid
    /// uniform in (z, azimuth) (equal solid angles).
    pub fn lumens(&self) -> f64 {
        let (nz, nphi) = (720usize, 360usize);
        let dω = 4.0 * std::f64::consts::PI / (nz * nphi) as f64;
        let mut sum = 0.0f64;
        for i in 0..nz {
            let z = -1.0 + (i as f64 + 0.5) * 2.0 / nz as f64;
            let s = (1.0 - z * z).max(0.0).sqrt();
            for j in 0..nphi {
                let phi = (j as f64 + 0.5) * std::f64::consts::TAU / nphi as f64;
                let d = Vec3::new((s * phi.cos()) as f32, (s * phi.sin()) as f32, z as f32);
                sum += self.candela_toward(d) as f64;
            }
        }
        sum * dω
    }

    /// The largest candela value of the table.
    pub fn peak(&self) -> f32 {
        self.candela.iter().copied().fold(0.0, f32::max)
    }
}

/// A luminaire placed in the scene: its profile and its frame.
#[derive(Clone, Debug, PartialEq)]
pub struct IesLight {
    pub profile: IesProfile,
    /// World directions of the luminaire's X (0° horizontal), Y and Z (up, away from the aim).
    pub frame: [Vec3; 3],
}

impl IesLight {
    /// The luminaire aimed along `aim` (its nadir), rotated `rotation_deg` about it: the 0°
    /// horizontal plane is world +X projected off the aim (world +Z when the aim is along X),
    /// turned by the rotation.
    pub fn new(profile: IesProfile, aim: Vec3, rotation_deg: f32) -> Self {
        let a = aim.normalize();
        let reference = if a.x.abs() > 0.99 { Vec3::Z } else { Vec3::X };
        let x0 = (reference - reference.dot(a) * a).normalize();
        let (s, c) = rotation_deg.to_radians().sin_cos();
        let y0 = (-a).cross(x0);
        let x = x0 * c + y0 * s;
        let z = -a;
        IesLight {
            profile,
            frame: [x, z.cross(x), z],
        }
    }

    /// Candela toward the unit world direction `dir`.
    pub fn candela(&self, dir: Vec3) -> f32 {
        let [x, y, z] = self.frame;
        self.profile
            .candela_toward(Vec3::new(dir.dot(x), dir.dot(y), dir.dot(z)))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// An LM-63-2002 file of `kind` (1 C, 2 B, 3 A) with candela `f(vertical, horizontal)` at
    /// the given angles (degrees), `tilt` the text after `TILT=`, `extra` inserted after it.
    pub(crate) fn write_ies(
        kind: u32,
        vertical: &[f32],
        horizontal: &[f32],
        tilt: &str,
        extra: &str,
        f: impl Fn(f32, f32) -> f32,
    ) -> String {
        let mut s = format!("IESNA:LM-63-2002\n[TEST] written by the test\n[MANUFAC] none\nTILT={tilt}\n{extra}");
        s += &format!(
            "1 -1 1 {} {} {kind} 2 0.1 0.2 0\n1 1 50\n",
            vertical.len(),
            horizontal.len()
        );
        let join = |a: &[f32]| a.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(" ");
        s += &join(vertical);
        s += "\n";
        s += &join(horizontal);
        s += "\n";
        for h in horizontal {
            let row: Vec<f32> = vertical.iter().map(|v| f(*v, *h)).collect();
            s += &join(&row);
            s += "\n";
        }
        s
    }

    pub(crate) fn parse_str(text: &str) -> Result<IesProfile, IesError> {
        parse(text, Path::new("test.ies"), &|p: &Path| {
            Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("{} not here", p.display()),
            ))
        })
    }

    pub(crate) fn steps(from: f32, to: f32, step: f32) -> Vec<f32> {
        let n = ((to - from) / step).round() as usize;
        (0..=n).map(|i| from + i as f32 * step).collect()
    }

    fn random_dirs(n: usize) -> Vec<Vec3> {
        let mut rng = rand_pcg::Pcg32::seed_from_u64(4);
        (0..n)
            .map(|_| {
                let z = rng.random::<f32>() * 2.0 - 1.0;
                let phi = rng.random::<f32>() * std::f32::consts::TAU;
                let s = (1.0 - z * z).sqrt();
                Vec3::new(s * phi.cos(), s * phi.sin(), z)
            })
            .collect()
    }

    #[test]
    fn an_isotropic_table_is_four_pi_candela_lumens() {
        let p = parse_str(&write_ies(1, &steps(0.0, 180.0, 5.0), &[0.0], "NONE", "", |_, _| 100.0)).unwrap();
        assert_eq!(p.standard, "LM-63-2002");
        assert_eq!(p.keywords[1], ("MANUFAC".to_string(), "none".to_string()));
        assert_eq!(p.lamp_lumens, None);
        for d in random_dirs(200) {
            assert!((p.candela_toward(d) - 100.0).abs() < 1e-3);
        }
        // A constant is integrated exactly by the midpoint rule: f64 sums, 1e-6 relative.
        let expected = 4.0 * std::f64::consts::PI * 100.0;
        assert!((p.lumens() - expected).abs() < 1e-6 * expected, "{}", p.lumens());
    }

    #[test]
    fn a_cosine_table_is_pi_candela_lumens_in_the_lower_hemisphere() {
        // I = I0 cos γ below the luminaire: Φ = π I0. The bilinear table on 2.5° steps misses
        // cos by at most h²/8 ≈ 2.4e-4 of I0; the 720-zone rule adds less: 1e-3 relative.
        let p = parse_str(&write_ies(1, &steps(0.0, 90.0, 2.5), &[0.0], "NONE", "", |v, _| {
            1000.0 * v.to_radians().cos().max(0.0)
        }))
        .unwrap();
        let expected = std::f64::consts::PI * 1000.0;
        assert!((p.lumens() - expected).abs() < 1e-3 * expected, "{}", p.lumens());
        assert_eq!(p.candela_toward(Vec3::Z), 0.0, "nothing upward");
        assert!((p.candela_toward(-Vec3::Z) - 1000.0).abs() < 1e-3);
    }

    #[test]
    fn a_narrow_spot_is_dark_outside_its_cone() {
        let p = parse_str(&write_ies(1, &steps(0.0, 90.0, 1.0), &[0.0], "NONE", "", |v, _| {
            if v <= 10.0 { 5000.0 } else { 0.0 }
        }))
        .unwrap();
        for d in random_dirs(2000) {
            let gamma = (-d.z).acos().to_degrees();
            let i = p.candela_toward(d);
            if gamma >= 11.0 {
                assert_eq!(i, 0.0, "γ = {gamma}");
            } else if gamma <= 10.0 {
                assert!((i - 5000.0).abs() < 1e-2, "γ = {gamma}: {i}");
            }
        }
    }

    #[test]
    fn symmetric_tables_equal_the_full_table() {
        // Each pair: a distribution with the symmetry, written in full and in the short form.
        let v = steps(0.0, 180.0, 10.0);
        let quadrant = |g: f32, c: f32| 100.0 + 40.0 * (2.0 * c.to_radians()).cos() * g.to_radians().sin() + g / 9.0;
        let bilateral = |g: f32, c: f32| 100.0 + 40.0 * c.to_radians().cos() * g.to_radians().sin();
        let plane_90 = |g: f32, c: f32| 100.0 + 40.0 * c.to_radians().sin() * g.to_radians().sin();
        let full = |f: &dyn Fn(f32, f32) -> f32| {
            parse_str(&write_ies(1, &v, &steps(0.0, 360.0, 15.0), "NONE", "", f)).unwrap()
        };
        type Candela<'a> = &'a dyn Fn(f32, f32) -> f32;
        let cases: [(Candela, Vec<f32>); 3] = [
            (&quadrant, steps(0.0, 90.0, 15.0)),
            (&bilateral, steps(0.0, 180.0, 15.0)),
            (&plane_90, steps(90.0, 270.0, 15.0)),
        ];
        for (f, short) in cases {
            let a = full(f);
            let b = parse_str(&write_ies(1, &v, &short, "NONE", "", f)).unwrap();
            for d in random_dirs(500) {
                // The same grid nodes and the same bilinear cells, mirrored: equal to rounding.
                let (x, y) = (a.candela_toward(d), b.candela_toward(d));
                assert!((x - y).abs() < 1e-3, "{short:?} {d}: {x} vs {y}");
            }
        }
        // Rotational symmetry: one horizontal angle.
        let round = |g: f32, _c: f32| 50.0 + g;
        let a = full(&round);
        let b = parse_str(&write_ies(1, &v, &[0.0], "NONE", "", round)).unwrap();
        for d in random_dirs(200) {
            assert!((a.candela_toward(d) - b.candela_toward(d)).abs() < 1e-3);
        }
    }

    #[test]
    fn types_b_and_a_place_a_round_beam_like_type_c() {
        // A beam round about the aim, I = 1000 cos⁸ψ, ψ the angle from nadir: written as type
        // C (ψ = γ) and as types B and A (cos ψ = cos V cos H). On 1° grids the bilinear tables
        // miss cos⁸ by at most f''h²/8 ≈ 2.5 cd: within 10 cd of each other.
        let beam = |cos_psi: f32| 1000.0 * cos_psi.max(0.0).powi(8);
        let c = parse_str(&write_ies(1, &steps(0.0, 90.0, 1.0), &[0.0], "NONE", "", |g, _| {
            beam(g.to_radians().cos())
        }))
        .unwrap();
        let ab = |kind| {
            let s = steps(-90.0, 90.0, 1.0);
            parse_str(&write_ies(kind, &s, &s, "NONE", "", |v, h| {
                beam(v.to_radians().cos() * h.to_radians().cos())
            }))
            .unwrap()
        };
        let (b, a) = (ab(2), ab(3));
        assert_eq!(b.photometric_type, PhotometricType::B);
        for d in random_dirs(1000) {
            let expected = c.candela_toward(d);
            assert!((b.candela_toward(d) - expected).abs() < 10.0, "B {d}");
            assert!((a.candela_toward(d) - expected).abs() < 10.0, "A {d}");
        }
        // A type B table symmetric in H (0..90) equals the full one for a beam symmetric in H.
        let half = parse_str(&write_ies(
            2,
            &steps(-90.0, 90.0, 1.0),
            &steps(0.0, 90.0, 1.0),
            "NONE",
            "",
            |v, h| beam(v.to_radians().cos() * h.to_radians().cos()),
        ))
        .unwrap();
        for d in random_dirs(300) {
            assert!((half.candela_toward(d) - b.candela_toward(d)).abs() < 1e-3);
        }
        // An asymmetric type B beam: brighter toward +H (+X) than −H.
        let skew = parse_str(&write_ies(
            2,
            &[-90.0, 0.0, 90.0],
            &[-90.0, 0.0, 90.0],
            "NONE",
            "",
            |v, h| {
                if v == 0.0 { 100.0 + h } else { 0.0 }
            },
        ))
        .unwrap();
        let toward = |x: f32| Vec3::new(x, 0.0, -1.0).normalize();
        assert!(skew.candela_toward(toward(1.0)) > skew.candela_toward(toward(-1.0)));
    }

    #[test]
    fn multipliers_and_tilt_scale_the_table() {
        let base = write_ies(1, &[0.0, 90.0], &[0.0], "NONE", "", |_, _| 10.0);
        // Candela multiplier 3 (third number), ballast factor 0.5, ballast-lamp factor 0.8.
        let scaled = base
            .replace("1 -1 1 2 1 1 2", "1 -1 3 2 1 1 2")
            .replace("\n1 1 50\n", "\n0.5 0.8 50\n");
        let p = parse_str(&scaled).unwrap();
        assert!((p.candela_at(0.0, 0.0) - 10.0 * 3.0 * 0.5 * 0.8).abs() < 1e-4);
        // TILT=INCLUDE: the factor at 0° tilt (0.9) multiplies the table.
        let tilted = write_ies(
            1,
            &[0.0, 90.0],
            &[0.0],
            "INCLUDE",
            "1\n3\n0 45 90\n0.9 0.7 0.5\n",
            |_, _| 10.0,
        );
        let p = parse_str(&tilted).unwrap();
        assert!((p.candela_at(0.0, 0.0) - 9.0).abs() < 1e-4);
        // TILT=<file>: read relative to the IES file; missing, a located error at the TILT line.
        let named = write_ies(1, &[0.0, 90.0], &[0.0], "lamp.tlt", "", |_, _| 10.0);
        let e = parse_str(&named).unwrap_err();
        assert_eq!(e.line, 4);
        assert!(
            matches!(&e.kind, IesErrorKind::TiltFile { path, .. } if path.ends_with("lamp.tlt")),
            "{e}"
        );
        let p = parse(&named, Path::new("/lights/a.ies"), &|p: &Path| {
            assert_eq!(p, Path::new("/lights/lamp.tlt"));
            Ok("2\n2\n0 90\n0.5 0.25\n".into())
        })
        .unwrap();
        assert!((p.candela_at(0.0, 0.0) - 5.0).abs() < 1e-4);
    }

    #[test]
    fn lamp_lumens_and_feet() {
        let text = write_ies(1, &[0.0, 90.0], &[0.0], "NONE", "", |_, _| 10.0)
            .replace("1 -1 1 2 1 1 2 0.1 0.2 0", "2 1500 1 2 1 1 1 1 2 0");
        let p = parse_str(&text).unwrap();
        assert_eq!(p.lamp_lumens, Some(3000.0));
        assert!((p.opening_m[0] - 0.3048).abs() < 1e-6 && (p.opening_m[1] - 0.6096).abs() < 1e-6);
    }

    #[test]
    fn malformed_files_get_located_errors() {
        let good = write_ies(1, &[0.0, 45.0, 90.0], &[0.0, 90.0], "NONE", "", |v, _| 100.0 - v);
        assert!(parse_str(&good).is_ok());
        // Line 5 holds the counts, 7 the vertical angles, 8 the horizontal ones, 9–10 candela.
        let cases: [(&str, &str, usize); 8] = [
            ("TILT=NONE", "TILT-NONE", 0),
            ("1 -1 1 3 2 1 2", "1 -1 1 3 2 7 2", 5),
            ("1 -1 1 3 2 1 2", "1 -1 x 3 2 1 2", 5),
            ("1 -1 1 3 2 1 2", "1 -1 1 3 2 1 5", 5),
            ("\n0 45 90\n", "\n0 90 45\n", 7),
            ("\n0 90\n", "\n0 100\n", 8),
            ("\n100 55 10\n", "\n100 -55 10\n", 9),
            ("\n100 55 10\n100 55 10\n", "\n100 55 10\n100 55 10 7\n", 10),
        ];
        for (from, to, line) in cases {
            let bad = good.replacen(from, to, 1);
            assert_ne!(bad, good, "{from}");
            let e = parse_str(&bad).unwrap_err();
            assert_eq!(e.line, line, "{to}: {e}");
            assert!(e.to_string().starts_with(&format!("test.ies:{line}: ")), "{e}");
        }
        // Truncated: the file ends before the last candela value.
        let cut = &good[..good.trim_end().rfind(' ').unwrap()];
        let e = parse_str(cut).unwrap_err();
        assert!(matches!(e.kind, IesErrorKind::End("candela value")), "{e}");
    }

    #[test]
    fn seeded_mutations_never_panic() {
        // Byte flips, deletions and duplications of a valid file: every result parses or gives
        // an error, and a parsed table has finite, non-negative candela everywhere.
        let good = write_ies(
            1,
            &steps(0.0, 90.0, 15.0),
            &steps(0.0, 180.0, 45.0),
            "INCLUDE",
            "1\n2\n0 90\n1 0.5\n",
            |v, h| 100.0 + v + h,
        );
        let mut rng = rand_pcg::Pcg32::seed_from_u64(22);
        let alphabet = b"0123456789 .-+e\nTILT=,[]x";
        for _ in 0..3000 {
            let mut bytes = good.clone().into_bytes();
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(0..bytes.len());
                match rng.random_range(0..3) {
                    0 => bytes[i] = alphabet[rng.random_range(0..alphabet.len())],
                    1 => {
                        bytes.remove(i);
                    }
                    _ => {
                        let j = (i + rng.random_range(0..8)).min(bytes.len());
                        let copy = bytes[i..j].to_vec();
                        bytes.splice(i..i, copy);
                    }
                }
            }
            let text = String::from_utf8_lossy(&bytes);
            if let Ok(p) = parse_str(&text) {
                for d in random_dirs(20) {
                    let i = p.candela_toward(d);
                    assert!(i.is_finite() && i >= 0.0, "{text}");
                }
            }
        }
    }

    /// A 3 m floor at y = 0 lit by `profile` hung 2 m above the origin, aimed straight down.
    fn lit_floor(profile: IesProfile) -> crate::prepared::PreparedScene {
        let floor = crate::scene::MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]);
        let light = crate::testing::point_light([0.0, 2.0, 0.0], [1.0; 3]);
        let mut scene = crate::testing::prepare(&crate::testing::floor_scene(floor, 3.0, vec![], vec![], vec![light]));
        let placed = IesLight::new(profile, -Vec3::Y, 0.0);
        scene.lights[0] =
            crate::prepared::PointLight::ies("lum", Vec3::new(0.0, 2.0, 0.0), placed, crate::photometry::WHITE);
        scene
    }

    #[test]
    fn luminaires_give_the_closed_form_irradiance_to_the_solve_and_the_ray_tracer() {
        // The solve's first shot (element_irradiance) and the ray-traced passes' direct light
        // (Lights::point_irradiance; the path tracer's next-event estimation calls the same)
        // both read PointLight::intensity_toward. Lux = 683 lm/W × W/m² for white light.
        let to_lux = |e: crate::color::Rgb| crate::photometry::luminous(e);
        // Isotropic 100 cd: E = I/d² = 25 lx below it; E = I cos θ / r² off to the side.
        let iso = parse_str(&write_ies(1, &steps(0.0, 180.0, 10.0), &[0.0], "NONE", "", |_, _| {
            100.0
        }))
        .unwrap();
        let scene = lit_floor(iso);
        let light = &scene.lights[0];
        assert!((crate::photometry::luminous(light.power) - 400.0 * std::f32::consts::PI).abs() < 0.01);
        let lights = crate::render::lights::Lights::new(&scene);
        let eps = scene.ray_offset();
        for (x, z) in [(0.0f32, 0.0f32), (1.0, 0.5), (-2.0, 1.5)] {
            let p = Vec3::new(x, 0.0, z);
            let r2 = x * x + z * z + 4.0;
            let expected = 100.0 * (2.0 / r2.sqrt()) / r2;
            let solve = to_lux(crate::form_factor::point_light::irradiance(
                light,
                p,
                Vec3::Y,
                scene.caster.as_ref(),
                eps,
            ));
            let traced = to_lux(lights.point_irradiance(p, Vec3::Y));
            // f32 conversions W ↔ lm: 1e-5 relative.
            assert!(
                (solve - expected).abs() < 1e-5 * expected && (traced - expected).abs() < 1e-5 * expected,
                "{p}: {solve} {traced} vs {expected}"
            );
        }
        // Cosine 1000 cd·cos γ: E = I0 cos γ cos θ / r² = I0 h² / r⁴ on the floor (h = 2 m), to
        // the table's interpolation error on 1° steps (h²/8 ≈ 4e-5 relative).
        let cosine = parse_str(&write_ies(1, &steps(0.0, 90.0, 1.0), &[0.0], "NONE", "", |v, _| {
            1000.0 * v.to_radians().cos().max(0.0)
        }))
        .unwrap();
        let scene = lit_floor(cosine);
        let mesh = crate::testing::mesh(&scene, 0.5, 1.0);
        let e = crate::form_factor::point_light::element_irradiance(&scene, &mesh);
        for (el, e) in mesh.elements.iter().zip(&e) {
            let c = el.center;
            let expected = if c.y.abs() < 1e-4 && el.normal.y > 0.5 {
                let r2 = c.x * c.x + c.z * c.z + 4.0;
                1000.0 * 4.0 / (r2 * r2)
            } else {
                continue;
            };
            assert!(
                (to_lux(*e) - expected).abs() < 1e-4 * expected + 1e-4,
                "{c}: {} vs {expected}",
                to_lux(*e)
            );
        }
        // A 10° spot: dark outside the cone on the floor (beyond 2 tan 11° from below it).
        let spot = parse_str(&write_ies(1, &steps(0.0, 90.0, 1.0), &[0.0], "NONE", "", |v, _| {
            if v <= 10.0 { 5000.0 } else { 0.0 }
        }))
        .unwrap();
        let scene = lit_floor(spot);
        let lights = crate::render::lights::Lights::new(&scene);
        let edge = 2.0 * 11f32.to_radians().tan();
        assert_eq!(
            lights.point_irradiance(Vec3::new(edge + 0.01, 0.0, 0.0), Vec3::Y),
            crate::color::Rgb::ZERO
        );
        let inside = to_lux(lights.point_irradiance(Vec3::new(0.0, 0.0, 0.0), Vec3::Y));
        assert!((inside - 5000.0 / 4.0).abs() < 1e-2, "{inside}");
    }

    #[test]
    fn a_scene_file_reads_its_ies_file_beside_it_and_keeps_the_text() {
        let dir = std::env::temp_dir().join(format!("radiosity-ies-test-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("lights")).unwrap();
        // 200 cd everywhere below, with a tilt file of factor 0.5 at 0°: 100 cd.
        let table = write_ies(1, &steps(0.0, 90.0, 15.0), &[0.0], "lamp.tlt", "", |_, _| 200.0);
        std::fs::write(dir.join("lights/lamp.ies"), &table).unwrap();
        std::fs::write(dir.join("lights/lamp.tlt"), "1\n2\n0 90\n0.5 0.25\n").unwrap();
        let scene = r#"
[[material]]
name = "floor"
reflectance = [0.5, 0.5, 0.5]

[[object]]
material = "floor"
shape = { type = "quad", corner = [-3, 0, 3], edge_u = [6, 0, 0], edge_v = [0, 0, -6] }

[[light]]
type = "point"
name = "luminaire"
position = [0, 2, 0]
ies = "lights/lamp.ies"
look_at = [0, 0, 0]
rotation_deg = 30
"#;
        std::fs::write(dir.join("scene.toml"), scene).unwrap();
        let desc = crate::scene::load_file(&dir.join("scene.toml")).unwrap();
        assert!(desc.is_photometric());
        let prepared = crate::testing::prepare(&desc);
        let light = &prepared.lights[0];
        // 100 cd straight down: 25 lx on the floor 2 m below; the hemisphere's lumens 2π·100.
        let e = crate::form_factor::point_light::irradiance(
            light,
            Vec3::ZERO,
            Vec3::Y,
            prepared.caster.as_ref(),
            prepared.ray_offset(),
        );
        assert!((crate::photometry::luminous(e) - 25.0).abs() < 1e-3, "{e}");
        let lumens = crate::photometry::luminous(light.power) as f64;
        let expected = std::f64::consts::TAU * 100.0;
        assert!((lumens - expected).abs() < 1e-4 * expected, "{lumens}");
        // The description keeps the text with the tilt data included: it prepares again
        // without the folder (as a saved solution's scene does).
        let json = serde_json::to_string(&desc).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let again: crate::scene::SceneDescription = serde_json::from_str(&json).unwrap();
        let prepared = crate::testing::prepare(&again);
        assert!((crate::photometry::luminous(prepared.lights[0].power) as f64 - lumens).abs() < 1e-6 * lumens);
        // A missing IES file: an error naming the light and the file.
        let missing = crate::scene::parse_toml(
            &scene.replace("lights/lamp.ies", "nowhere.ies"),
            Some(&dir.join("scene.toml")),
        )
        .unwrap_err();
        let chain = format!(
            "{missing}: {}",
            std::error::Error::source(&missing)
                .map(|s| s.to_string())
                .unwrap_or_default()
        );
        assert!(chain.contains("luminaire") && chain.contains("nowhere.ies"), "{chain}");
        // An IES luminaire takes no power.
        let inline = write_ies(1, &[0.0, 90.0], &[0.0], "NONE", "", |_, _| 10.0);
        let inline = scene.replace(
            "ies = \"lights/lamp.ies\"",
            &format!("ies_data = \"\"\"\n{inline}\"\"\""),
        );
        assert!(crate::scene::parse_toml(&inline, None).is_ok());
        let bad = inline.replace("rotation_deg = 30", "rotation_deg = 30\npower = [1, 1, 1]");
        let e = crate::scene::parse_toml(&bad, None).unwrap_err().to_string();
        assert!(e.contains("power") && e.contains("IES"), "{e}");
    }
}
