//! The case file (`case.toml`): what to mesh and how. Every table rejects
//! unknown keys; errors name the key and the line. Values left out take the
//! stage defaults. Paths are relative to the case file's folder.

use crate::patches::PatchSpec;
use crate::ArchmeshError;
use std::io::Read;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    /// The drawing (PNG, JPEG, BMP, TIFF, PGM), relative to the case file.
    pub image: Option<PathBuf>,
    /// Metres per pixel.
    pub pixel_size: Option<f64>,
    /// A title for reports.
    pub title: Option<String>,
    #[serde(default)]
    pub field: FieldTable,
    #[serde(default)]
    pub mesh: MeshTable,
    #[serde(default)]
    pub patches: PatchTable,
    #[serde(default)]
    pub output: OutputTable,
    #[serde(default)]
    pub boundary_layer: Option<LayerTable>,
    #[serde(default)]
    pub openfoam: Option<OpenfoamTable>,
    #[serde(default)]
    pub extension: Option<ExtensionTable>,
}

/// Extension to the ambient domain. Each extent is metres (a number) or
/// building heights (a string such as "5H"), measured from the solids'
/// bounding box; 0 leaves the side as drawn.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExtensionTable {
    /// Left side. Default "5H".
    pub upstream: Option<ExtentValue>,
    /// Right side. Default "15H".
    pub downstream: Option<ExtentValue>,
    /// Top side, above the tallest solid. Default "5H".
    pub above: Option<ExtentValue>,
    /// Bottom side. Default 0 (the ground).
    pub below: Option<ExtentValue>,
    /// Largest ratio of consecutive layer thicknesses. Default 1.2.
    pub max_ratio: Option<f64>,
}

/// Metres, or a multiple of H written "5H".
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(
    untagged,
    expecting = "give metres (a number, e.g. 200.0) or building heights (a string, e.g. \"5H\")"
)]
pub enum ExtentValue {
    Metres(f64),
    Text(String),
}

/// The runnable OpenFOAM case (`--openfoam-case` or
/// `output.openfoam_case = true`). Values left out come from
/// `[boundary_layer]` (velocity, fluid) or the defaults noted.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenfoamTable {
    /// "simpleFoam" (wind, k–ε; default) or "buoyantBoussinesqSimpleFoam"
    /// (natural convection, k–ω).
    pub solver: Option<String>,
    /// SIMPLE iterations. Default 500.
    pub iterations: Option<u32>,
    /// Inlet velocity, m/s. Default `boundary_layer.velocity`.
    pub inlet_velocity: Option<f64>,
    /// Inlet turbulence intensity, 0–1. Default 0.2.
    pub turbulence_intensity: Option<f64>,
    /// Turbulent length scale, m. Default 1.
    pub length_scale: Option<f64>,
    /// m²/s. Default `boundary_layer.viscosity / density`.
    pub kinematic_viscosity: Option<f64>,
    /// Wall patch name → K (buoyant); other walls are adiabatic.
    pub wall_temperatures: Option<std::collections::BTreeMap<String, f64>>,
    /// K. Default the mean of `wall_temperatures`.
    pub reference_temperature: Option<f64>,
    /// 1/K. Default 1/`reference_temperature` (ideal gas).
    pub beta: Option<f64>,
}

/// Boundary layers: give `first_height`, or a y+ target with the flow
/// (`yplus`, `velocity`, `length`, and `density` + `viscosity` or
/// `fluid = "air"` + `temperature`).
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerTable {
    /// First-layer height, metres.
    pub first_height: Option<f64>,
    pub layers: Option<u32>,
    pub growth: Option<f64>,
    /// Target y+ at the first cell centre.
    pub yplus: Option<f64>,
    /// Reference velocity, m/s.
    pub velocity: Option<f64>,
    /// Reference length for Re, m.
    pub length: Option<f64>,
    /// kg/m³.
    pub density: Option<f64>,
    /// Pa·s.
    pub viscosity: Option<f64>,
    /// "air" (with `temperature`).
    pub fluid: Option<String>,
    /// Kelvin.
    pub temperature: Option<f64>,
    /// schlichting (default), white, power-law, blasius.
    pub correlation: Option<String>,
    /// The paper's mode: [steps, step size] per layer, the first at the wall.
    pub paper_steps: Option<Vec<(u32, f64)>>,
    /// Layers on the frame sides whose patch is a wall (the ground) too.
    /// Default false.
    pub frame_walls: Option<bool>,
}

#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldTable {
    /// Isovalue α, 0–255 scale.
    pub isovalue: Option<f64>,
    /// Gaussian pre-smoothing σ, pixels.
    pub smoothing_sigma: Option<f64>,
    /// RGB of the fluid in a coloured drawing.
    #[serde(default, deserialize_with = "some_rgb")]
    pub fluid_color: Option<[u8; 3]>,
    /// RGB of the solids in a coloured drawing.
    #[serde(default, deserialize_with = "some_rgb")]
    pub solid_color: Option<[u8; 3]>,
    /// RGB distance counted as the same colour. Default 40.
    pub color_tolerance: Option<f64>,
}

#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshTable {
    pub level: Option<u32>,
    /// Starting cell size, metres.
    pub cell_size: Option<f64>,
    pub min_feature_px: Option<f64>,
    pub max_cell_px: Option<f64>,
    pub refine_levels: Option<u32>,
    /// Wall element size, metres.
    pub wall_cell_size: Option<f64>,
    pub smoothing_iterations: Option<u32>,
    /// Degrees.
    pub feature_angle: Option<f64>,
    pub cleanup_layer: Option<bool>,
    /// Spread chamfered corners' bunched wall points first. Default true.
    pub spread_chamfers: Option<bool>,
    /// Try a grid's other variants below this worst scaled Jacobian. Default 0.3.
    pub retry_below_quality: Option<f64>,
    /// Rebuild from half-size starting cells when the mesh fails the
    /// solvers' checks. Default true.
    pub finer_on_failed_checks: Option<bool>,
    /// Refuse runs estimated above this many cells. Default 20 million.
    pub max_cells: Option<u64>,
}

#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchTable {
    pub left: Option<PatchSpec>,
    pub right: Option<PatchSpec>,
    pub bottom: Option<PatchSpec>,
    pub top: Option<PatchSpec>,
    pub wall: Option<PatchSpec>,
    pub walls_per_object: Option<bool>,
    /// Colour-coded wall patches: `[[patches.by_color]]` entries.
    pub by_color: Option<Vec<ColorPatchTable>>,
}

/// One colour-coded patch: wall faces next to pixels of `color` get it.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorPatchTable {
    /// RGB of the marking pixels.
    #[serde(deserialize_with = "rgb")]
    pub color: [u8; 3],
    pub name: String,
    #[serde(rename = "type")]
    pub kind: archmesh_writers::PatchKind,
    /// RGB distance still counted as the colour. Default 40.
    pub tolerance: Option<f64>,
}

#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputTable {
    /// Any of "msh", "foam", "vtu".
    pub formats: Option<Vec<String>>,
    /// Also write a binary Fluent file.
    pub fluent_binary: Option<bool>,
    /// The polyMesh's encoding: "binary" (default) or "ascii".
    pub foam_format: Option<archmesh_writers::foam::FoamFormat>,
    /// OpenFOAM extrusion thickness, metres.
    pub extrusion: Option<f64>,
    /// Write the runnable OpenFOAM case (see `[openfoam]`).
    pub openfoam_case: Option<bool>,
    /// Refuse a mesh that checkMesh or Fluent's check would fail.
    pub require_solver_checks: Option<bool>,
}

/// Reads and parses a case file; errors name the file, key and line.
pub fn read_case(path: &Path) -> Result<CaseFile, ArchmeshError> {
    let bad = |why: String| ArchmeshError::Case {
        path: path.to_path_buf(),
        why,
    };
    let cannot = |e: std::io::Error| bad(format!("cannot read it ({e})"));
    let mut text = String::new();
    // Read one byte past the limit to tell a file at it from one beyond.
    std::io::Read::take(
        std::fs::File::open(path).map_err(cannot)?,
        MAX_CASE_BYTES + 1,
    )
    .read_to_string(&mut text)
    .map_err(cannot)?;
    if text.len() as u64 > MAX_CASE_BYTES {
        return Err(bad(format!(
            "is larger than {} kB, which no case file needs (a few tables of settings); give the case's .toml, not the drawing or a mesh",
            MAX_CASE_BYTES >> 10
        )));
    }
    parse_case(&text).map_err(bad)
}

/// The largest case file read: 254 colour patches take about 30 kB.
pub const MAX_CASE_BYTES: u64 = 1 << 20;

/// Parses case-file text; the error is one line with the line number and,
/// for a value of the wrong type or range, the key that holds it (its path
/// through the tables, tracked by `serde_path_to_error`).
pub fn parse_case(text: &str) -> Result<CaseFile, String> {
    let de = toml::Deserializer::new(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let e = e.into_inner();
        let line = e
            .span()
            // Newlines before the span, plus one: `lines()` on the prefix
            // missed the line when the span starts it (an unknown key).
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
        let msg = e.message().replace('\n', " ");
        // An unknown key is named by the message itself; its path ends at
        // the table that refused it.
        let key = if path != "." && !msg.starts_with("unknown field") {
            format!("key `{path}`: ")
        } else {
            String::new()
        };
        match line {
            Some(l) => format!("line {l}: {key}{msg}"),
            None => format!("{key}{msg}"),
        }
    })
}

/// Exactly three components, red, green and blue: a `[u8; 3]` field takes
/// the first three of a longer list and drops the rest without a word (an
/// RGBA colour's alpha, say).
fn rgb<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[u8; 3], D::Error> {
    let v: Vec<u8> = serde::Deserialize::deserialize(d)?;
    <[u8; 3]>::try_from(v.as_slice()).map_err(|_| {
        serde::de::Error::invalid_length(v.len(), &"3 components: red, green, blue (0-255)")
    })
}

fn some_rgb<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[u8; 3]>, D::Error> {
    rgb(d).map(Some)
}

#[cfg(test)]
mod tests {
    use super::parse_case;

    fn line_of(text: &str) -> String {
        let e = parse_case(text).err().unwrap_or_default();
        e.split(':').next().unwrap_or_default().to_string()
    }

    #[test]
    fn errors_name_the_line_of_the_key_or_value() {
        // An unknown key starts its line; a bad value sits mid-line.
        assert_eq!(line_of("bogus = 3\n"), "line 1");
        assert_eq!(
            line_of("image = \"a.png\"\npixel_size = 1\nbogus = 3\n"),
            "line 3"
        );
        assert_eq!(line_of("image = \"a.png\"\n[mesh]\nbogus = 3\n"), "line 3");
        assert_eq!(
            line_of("image = \"a.png\"\npixel_size = \"big\"\n"),
            "line 2"
        );
    }

    #[test]
    fn a_value_of_the_wrong_type_names_its_key() {
        let e = parse_case("image = \"a.png\"\n[mesh]\nrefine_levels = \"two\"\n")
            .err()
            .unwrap_or_default();
        assert!(
            e.starts_with("line 3: key `mesh.refine_levels`: invalid type"),
            "{e}"
        );
        let e = parse_case("image = \"a.png\"\n[patches]\nleft = { name = \"inlet\", type = 5 }\n")
            .err()
            .unwrap_or_default();
        assert!(e.contains("key `patches.left.type`"), "{e}");
        let e = parse_case("bogus = 1\n").err().unwrap_or_default();
        assert!(e.starts_with("line 1: unknown field `bogus`"), "{e}");
    }

    /// An RGBA colour or a two-number one is refused, not cut to three.
    #[test]
    fn a_colour_has_three_components() {
        for (text, key) in [
            (
                "[field]\nfluid_color = [255, 255, 255, 0]\n",
                "field.fluid_color",
            ),
            ("[field]\nsolid_color = [0, 0]\n", "field.solid_color"),
            (
                "[[patches.by_color]]\ncolor = [1, 2, 3, 4]\nname = \"a\"\ntype = \"wall\"\n",
                "patches.by_color",
            ),
        ] {
            let e = parse_case(text).err().unwrap_or_default();
            assert!(e.contains(key) && e.contains("3 components"), "{text}: {e}");
        }
        let ok = parse_case("[field]\nfluid_color = [255, 255, 255]\n").expect("three");
        assert_eq!(ok.field.fluid_color, Some([255, 255, 255]));
        assert_eq!(parse_case("").expect("empty").field.fluid_color, None);
    }
}
