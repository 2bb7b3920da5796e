//! Closed sets of choices (solver, form-factor method, shading), each built from one table of
//! `(variant, name, help)` so the scene file, the CLI and the docs agree on the spelling. With
//! the `clap` feature each is a `clap::ValueEnum` (the CLI's typed flags).

/// Declares a closed enum with its name table, `FromStr`, `Display` and serde by name.
macro_rules! named_enum {
    ($(#[$meta:meta])* pub enum $name:ident { $($(#[$vmeta:meta])* $variant:ident => ($text:literal, $help:literal)),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $name { $($(#[$vmeta])* $variant),+ }

        impl $name {
            /// Every variant with its name and a one-line description.
            pub const ALL: &'static [($name, &'static str, &'static str)] = &[$(($name::$variant, $text, $help)),+];

            /// The name used in scene files and on the command line.
            pub fn name(self) -> &'static str {
                match self { $($name::$variant => $text),+ }
            }

            /// All names, for error messages and CLI value lists.
            pub fn names() -> Vec<&'static str> {
                Self::ALL.iter().map(|(_, n, _)| *n).collect()
            }
        }

        #[cfg(feature = "clap")]
        impl clap::ValueEnum for $name {
            fn value_variants<'a>() -> &'a [Self] {
                &[$($name::$variant),+]
            }

            fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
                let help = Self::ALL.iter().find(|(v, _, _)| v == self).map_or("", |(_, _, h)| *h);
                Some(clap::builder::PossibleValue::new(self.name()).help(help))
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl std::str::FromStr for $name {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                Self::ALL
                    .iter()
                    .find(|(_, n, _)| *n == s)
                    .map(|(v, _, _)| *v)
                    .ok_or_else(|| format!("unknown {} `{s}`; expected one of: {}", stringify!($name), Self::names().join(", ")))
            }
        }

        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = String::deserialize(d)?;
                s.parse().map_err(serde::de::Error::custom)
            }
        }
    };
}

named_enum! {
    /// How the radiosity system B = E + ρ F B is solved.
    pub enum Solver {
        /// Progressive refinement for small problems, hierarchical radiosity for large ones
        /// ([`crate::solve::resolve_solver`]).
        Auto => ("auto", "progressive while patches × elements is at most 2·10⁷ (a few seconds of form factors), hierarchical beyond (the choice is printed)"),
        /// Progressive refinement, Cohen, Chen, Wallace & Greenberg 1988.
        Progressive => ("progressive", "progressive refinement: shoot the patch with most unshot power (Cohen et al. 1988)"),
        /// Full matrix, Jacobi iteration.
        Jacobi => ("jacobi", "full matrix, Jacobi iteration on (I - rho F) B = E"),
        /// Full matrix, Gauss–Seidel iteration.
        GaussSeidel => ("gauss-seidel", "full matrix, Gauss-Seidel iteration on (I - rho F) B = E"),
        /// Hierarchical radiosity with clustering, Hanrahan et al. 1991, Sillion 1995.
        Hierarchical => ("hierarchical", "hierarchical radiosity: links between clusters, surfaces and elements refined by a BF oracle (Hanrahan et al. 1991, Sillion 1995)"),
    }
}

named_enum! {
    /// How form factors F_ij (with visibility) are estimated.
    pub enum FormFactorMethod {
        /// Analytic point-to-polygon factor times stratified shadow-ray visibility (Wallace et al. 1989).
        RayCast => ("ray-cast", "analytic point-to-polygon factor times stratified shadow-ray visibility (Wallace et al. 1989)"),
        /// Hemicube rendered in software (Cohen & Greenberg 1985).
        Hemicube => ("hemicube", "software hemicube with z-buffer visibility (Cohen & Greenberg 1985)"),
    }
}

named_enum! {
    /// How surfaces are cut into elements.
    pub enum Meshing {
        /// Elements no larger than the element size everywhere.
        Uniform => ("uniform", "elements no larger than the element size everywhere"),
        /// Uniform start, then split where radiosity changes fast (Cohen et al. 1986).
        Adaptive => ("adaptive", "uniform start mesh, then split where radiosity changes fast, re-solving (Cohen et al. 1986)"),
        /// Shadow outlines and contact lines as element edges, before solving (Heckbert 1992).
        Discontinuity => ("discontinuity", "shadow outlines and contact lines as edges of a constrained Delaunay mesh, before solving (Heckbert 1992; Lischinski et al. 1992)"),
        /// The discontinuity mesh as the start of adaptive refinement.
        DiscontinuityAdaptive => ("discontinuity-adaptive", "discontinuity mesh as the start mesh, then adaptive splitting between the discontinuities"),
    }
}

named_enum! {
    /// Where the vertex radiosities of Gouraud display come from.
    pub enum VertexRadiosity {
        /// Inverse-square-distance average of the elements around each vertex.
        Average => ("average", "average of the elements around each vertex (weighted by inverse square distance)"),
        /// Gathered at each vertex from the solution (Wallace et al. 1989).
        Gather => ("gather", "gathered at each vertex from lights and the solution's patches with shadow rays (Wallace et al. 1989)"),
        /// `Direct` while its gather is cheap, `Average` beyond
        /// ([`crate::solve::vertex_direct::resolve`]).
        Auto => ("auto", "direct while points × emitting patches is at most 10⁶ (about a second), average beyond"),
        /// Direct light from emitters and lights evaluated at each vertex, indirect averaged.
        Direct => ("direct", "direct light from emitters and lights evaluated at each vertex with shadow rays, indirect light averaged from the elements"),
    }
}

named_enum! {
    /// How element radiosities are shown on screen.
    pub enum Shading {
        /// One colour per element.
        Flat => ("flat", "one colour per element"),
        /// Vertex radiosities interpolated over each element.
        Gouraud => ("gouraud", "vertex radiosities interpolated over each element (Gouraud 1971)"),
        /// Radiosity gathered at corners, edge midpoints and centres, interpolated quadratically.
        Quadratic => (
            "quadratic",
            "radiosity gathered at element corners, edge midpoints and centres, interpolated quadratically (Lischinski et al. 1992)"
        ),
    }
}

named_enum! {
    /// How an image is made from a scene and its radiosity solution.
    pub enum RenderMode {
        /// The solution displayed directly (flat or Gouraud).
        Radiosity => ("radiosity", "the radiosity solution displayed directly (flat or Gouraud)"),
        /// Radiosity for indirect light only; direct light re-traced per pixel.
        Indirect => ("indirect", "radiosity for indirect light; direct light re-traced per pixel (soft and sharp shadows)"),
        /// Final gather: direct re-traced, indirect gathered over the hemisphere from the solution.
        Gather => ("gather", "final gather: direct light re-traced, indirect gathered from every patch as a light source"),
        /// Whitted ray tracing with constant ambient.
        Whitted => ("whitted", "Whitted ray tracing: point lights, sharp shadows, mirrors, refraction, constant ambient"),
        /// Unbiased path tracing with next-event estimation: the reference.
        Path => ("path", "path tracing with next-event estimation: the complete L(D|S)*E reference"),
    }
}

named_enum! {
    /// How the samples of a pixel's neighbourhood are weighted into it (its reconstruction filter;
    /// the names are Mitsuba 3's `rfilter` plugins).
    pub enum PixelFilter {
        /// Equal weights within the radius (0.5 px: each pixel averages its own samples).
        Box => ("box", "equal weights within the radius (default radius 0.5 px: each pixel averages its own samples)"),
        /// Weights falling linearly to zero at the radius.
        Tent => ("tent", "weights falling linearly to zero at the radius (default 1 px)"),
        /// Truncated Gaussian, shifted to zero at the radius (Mitsuba 3, pbrt).
        Gaussian => ("gaussian", "Gaussian of standard deviation filter_stddev, shifted to reach zero at the radius (default 4 stddev, Mitsuba's; pbrt-v4 uses 1.5 px)"),
        /// Mitchell–Netravali cubic with parameters B, C (Mitchell & Netravali 1988).
        Mitchell => ("mitchell", "Mitchell-Netravali cubic with filter_b, filter_c (default 1/3, 1/3; radius 2 px), negative lobes included (Mitchell & Netravali 1988)"),
    }
}

impl PixelFilter {
    /// The scene file's default: Mitsuba 3's (and so the Mitsuba export's), chosen by
    /// docs/experiments/2026-12-22-pixel-filters.md.
    pub const DEFAULT: PixelFilter = PixelFilter::Gaussian;
    /// Mitsuba's Gaussian standard deviation, px.
    pub const DEFAULT_STDDEV: f32 = 0.5;
    /// Mitchell and Netravali's recommended B = C = 1/3.
    pub const DEFAULT_MITCHELL: f32 = 1.0 / 3.0;
}

impl RenderMode {
    /// Whether the mode reads a radiosity solution (the others trace the scene alone).
    pub fn needs_solution(self) -> bool {
        use RenderMode::*;
        matches!(self, Radiosity | Indirect | Gather)
    }
}

pub(crate) use named_enum;
