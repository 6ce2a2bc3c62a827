//! A runnable OpenFOAM case around the polyMesh: `0/` fields with boundary
//! conditions chosen per patch type, `constant/` physical properties, and
//! `system/` schemes and solvers, for the two flows archmesh is validated
//! on:
//!
//! - [`Flow::Wind`]: `simpleFoam`, standard k–ε with standard wall
//!   functions (`nutkWallFunction`, `epsilonWallFunction`,
//!   `kqRWallFunction`) — the paper's high-Re Reichstag run;
//! - [`Flow::Buoyant`]: `buoyantBoussinesqSimpleFoam`, k–ω resolved to the
//!   wall (k = 0 and `nutLowReWallFunction` on walls), fixed temperatures
//!   on the named wall patches and adiabatic elsewhere — the paper's low-Re
//!   natural convection around an occupant.
//!
//! Boundary conditions by patch kind (the polyMesh `boundary` types come
//! from [`crate::foam::patch_type`]):
//!
//! | kind | U | p (p_rgh) | k, ε/ω |
//! |---|---|---|---|
//! | velocity inlet | fixedValue (U 0 0) | zeroGradient | fixedValue from I and ℓ |
//! | pressure inlet, far field | freestreamVelocity | freestreamPressure | inletOutlet |
//! | pressure outlet, outflow | inletOutlet | fixedValue 0 | inletOutlet |
//! | wall | noSlip | zeroGradient (fixedFluxPressure) | wall functions |
//! | symmetry | symmetryPlane | symmetryPlane | symmetryPlane |
//!
//! The `yPlus` function object is on in `controlDict`, so a run leaves the
//! wall y+ per patch in `postProcessing/yPlus/` and a `yPlus` field at the
//! last time. Every file is returned as text; the caller writes them.

use crate::foam::FRONT_AND_BACK;
use crate::model::{Patch, PatchKind};
use std::fmt::Write as _;

/// Cμ of the standard k–ε model (also used to derive ω from k and ℓ).
const C_MU: f64 = 0.09;

/// High-Re wind: simpleFoam with k–ε and wall functions.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Wind {
    /// Inlet velocity along +x, m/s.
    pub inlet_velocity: f64,
    /// Turbulence intensity at the inlet, 0–1 (the paper: 0.2).
    pub turbulence_intensity: f64,
    /// Turbulent length scale at the inlet, m (the paper: 1 m).
    pub length_scale: f64,
    /// Kinematic viscosity, m²/s.
    pub nu: f64,
}

/// Low-Re natural convection: buoyantBoussinesqSimpleFoam with k–ω.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Buoyant {
    /// Kinematic viscosity, m²/s.
    pub nu: f64,
    /// Thermal expansion coefficient, 1/K.
    pub beta: f64,
    /// Reference and initial temperature, K (also any inlet's).
    pub reference_temperature: f64,
    /// Wall patches held at a temperature (name, K); other walls are adiabatic.
    pub wall_temperatures: Vec<(String, f64)>,
    /// Laminar Prandtl number (air: 0.71).
    pub prandtl: f64,
    /// Turbulent Prandtl number (0.85).
    pub prandtl_turbulent: f64,
    /// Gravity along −y, m/s².
    pub gravity: f64,
    /// Velocity scale for the initial turbulence, m/s.
    pub velocity_scale: f64,
    /// Length scale for the initial turbulence, m.
    pub length_scale: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum Flow {
    Wind(Wind),
    Buoyant(Buoyant),
}

/// What the case runs.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CaseSetup {
    pub flow: Flow,
    /// SIMPLE iterations (endTime with deltaT 1).
    pub iterations: u32,
}

/// Why a case cannot be written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CaseError {
    #[error("{what} = {value} must be finite and > 0")]
    NotPositive { what: &'static str, value: f64 },
    #[error("wall_temperatures names {name:?}, which is not a wall patch of this mesh (walls: {walls:?})")]
    NotAWall { name: String, walls: Vec<String> },
    #[error("iterations must be at least 1")]
    NoIterations,
    #[error("turbulence_intensity = {0} is a fraction, 0–1 (0.2 for 20 %)")]
    NotAFraction(f64),
    #[error("the inlet's {what} comes to {value}, not a number OpenFOAM can start from; bring the velocity, intensity and length scale to physical values")]
    Derived { what: &'static str, value: f64 },
}

impl Flow {
    pub fn solver(&self) -> &'static str {
        match self {
            Flow::Wind(_) => "simpleFoam",
            Flow::Buoyant(_) => "buoyantBoussinesqSimpleFoam",
        }
    }
}

/// All case files except the polyMesh: `(path relative to the case, text)`,
/// sorted by path.
pub fn case_files(
    patches: &[Patch],
    setup: &CaseSetup,
) -> Result<Vec<(String, String)>, CaseError> {
    check(patches, setup)?;
    let mut files = vec![
        ("system/controlDict".to_string(), control_dict(setup)),
        ("system/fvSchemes".to_string(), fv_schemes(&setup.flow)),
        ("system/fvSolution".to_string(), fv_solution(&setup.flow)),
        (
            "constant/turbulenceProperties".to_string(),
            turbulence_properties(&setup.flow),
        ),
        (
            "constant/transportProperties".to_string(),
            transport_properties(&setup.flow),
        ),
    ];
    if let Flow::Buoyant(b) = &setup.flow {
        files.push(("constant/g".to_string(), gravity(b.gravity)));
    }
    for field in fields(&setup.flow) {
        files.push((format!("0/{}", field.name), field_file(&field, patches)));
    }
    files.sort();
    Ok(files)
}

/// A derived start value must be a normal number: an overflow (inf), an
/// underflow (0 or subnormal) or NaN would be written as it is.
fn normal(what: &'static str, value: f64) -> Result<(), CaseError> {
    if value.is_normal() && value > 0.0 {
        Ok(())
    } else {
        Err(CaseError::Derived { what, value })
    }
}

/// The buoyant case's turbulence intensity for its start values of k and ω.
const BUOYANT_INTENSITY: f64 = 0.05;

fn check(patches: &[Patch], setup: &CaseSetup) -> Result<(), CaseError> {
    let positive = |what: &'static str, value: f64| {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(CaseError::NotPositive { what, value })
        }
    };
    if setup.iterations == 0 {
        return Err(CaseError::NoIterations);
    }
    match &setup.flow {
        Flow::Wind(w) => {
            positive("inlet_velocity", w.inlet_velocity)?;
            positive("turbulence_intensity", w.turbulence_intensity)?;
            if w.turbulence_intensity > 1.0 {
                return Err(CaseError::NotAFraction(w.turbulence_intensity));
            }
            positive("length_scale", w.length_scale)?;
            positive("kinematic viscosity", w.nu)?;
            let (k, epsilon, _) =
                inlet_turbulence(w.inlet_velocity, w.turbulence_intensity, w.length_scale);
            normal("k", k)?;
            normal("epsilon", epsilon)?;
        }
        Flow::Buoyant(b) => {
            positive("kinematic viscosity", b.nu)?;
            positive("beta", b.beta)?;
            positive("reference_temperature", b.reference_temperature)?;
            positive("prandtl", b.prandtl)?;
            positive("prandtl_turbulent", b.prandtl_turbulent)?;
            positive("gravity", b.gravity)?;
            positive("velocity_scale", b.velocity_scale)?;
            positive("length_scale", b.length_scale)?;
            let (k, _, omega) =
                inlet_turbulence(b.velocity_scale, BUOYANT_INTENSITY, b.length_scale);
            normal("k", k)?;
            normal("omega", omega)?;
            let walls: Vec<String> = patches
                .iter()
                .filter(|p| p.kind == PatchKind::Wall)
                .map(|p| p.name.clone())
                .collect();
            for (name, t) in &b.wall_temperatures {
                if !walls.contains(name) {
                    return Err(CaseError::NotAWall {
                        name: name.clone(),
                        walls,
                    });
                }
                positive("wall temperature", *t)?;
            }
        }
    }
    Ok(())
}

fn header(class: &str, location: &str, object: &str) -> String {
    format!(
        "FoamFile\n{{\n    version     2.0;\n    format      ascii;\n    class       {class};\n    location    \"{location}\";\n    object      {object};\n}}\n\n"
    )
}

/// A number as OpenFOAM reads it: the shortest decimal that round-trips.
fn num(x: f64) -> String {
    format!("{x}")
}

/// The note a buoyant case's controlDict carries above its `application`.
const BUOYANT_SOLVER_NOTE: &str = "// OpenFOAM v1912's buoyantBoussinesqSimpleFoam diverges on distorted\n// cells (it reconstructs U from face fluxes); buoyantCellSimpleFoam,\n// built by archmesh's scripts/build_buoyant_solver.sh, runs this case\n// as it is, with U corrected by cell gradients.\n";

fn control_dict(setup: &CaseSetup) -> String {
    let n = setup.iterations;
    let mut s = header("dictionary", "system", "controlDict");
    if let Flow::Buoyant(_) = setup.flow {
        s.push_str(BUOYANT_SOLVER_NOTE);
    }
    let _ = write!(
        s,
        "application     {};\nstartFrom       startTime;\nstartTime       0;\nstopAt          endTime;\nendTime         {n};\ndeltaT          1;\nwriteControl    timeStep;\nwriteInterval   {n};\npurgeWrite      0;\nwriteFormat     ascii;\nwritePrecision  8;\nwriteCompression off;\ntimeFormat      general;\ntimePrecision   6;\nrunTimeModifiable false;\n\nfunctions\n{{\n    yPlus\n    {{\n        type            yPlus;\n        libs            (\"libfieldFunctionObjects.so\");\n        writeControl    writeTime;\n    }}\n}}\n",
        setup.flow.solver()
    );
    s
}

fn fv_schemes(flow: &Flow) -> String {
    let turbulence = match flow {
        Flow::Wind(_) => "    div(phi,k)      bounded Gauss upwind;\n    div(phi,epsilon) bounded Gauss upwind;\n",
        Flow::Buoyant(_) => "    div(phi,k)      bounded Gauss upwind;\n    div(phi,omega)  bounded Gauss upwind;\n    div(phi,T)      bounded Gauss upwind;\n",
    };
    // A closed, buoyancy-driven room diverges under SIMPLE with
    // linearUpwind for U (a plain heated room: continuity error ×1.4 per
    // iteration); first-order upwind keeps it converging.
    let momentum = match flow {
        Flow::Wind(_) => "    div(phi,U)      bounded Gauss linearUpwind grad(U);\n",
        Flow::Buoyant(_) => "    div(phi,U)      bounded Gauss upwind;\n",
    };
    // Limited non-orthogonal correction: the walls' corner cells reach
    // 60–75° in checkMesh, where full correction can destabilise SIMPLE.
    header("dictionary", "system", "fvSchemes")
        + "ddtSchemes\n{\n    default         steadyState;\n}\n\ngradSchemes\n{\n    default         Gauss linear;\n    grad(U)         cellLimited Gauss linear 1;\n}\n\ndivSchemes\n{\n    default         none;\n"
        + momentum
        + turbulence
        + "    div((nuEff*dev2(T(grad(U))))) Gauss linear;\n}\n\nlaplacianSchemes\n{\n    default         Gauss linear limited corrected 0.33;\n}\n\ninterpolationSchemes\n{\n    default         linear;\n}\n\nsnGradSchemes\n{\n    default         limited corrected 0.33;\n}\n\nwallDist\n{\n    method          meshWave;\n}\n"
}

fn fv_solution(flow: &Flow) -> String {
    // The buoyant room: p_rgh 0.7 / U 0.3 with a momentum predictor makes
    // a seeded closed room diverge even at g = 0; p_rgh 0.3 / U 0.5 without
    // the predictor converges (k–ω, heated floor, 500 iterations).
    let predictor = match flow {
        Flow::Wind(_) => "yes",
        Flow::Buoyant(_) => "no",
    };
    let (pressure, others, relax) = match flow {
        Flow::Wind(_) => (
            "p",
            "(U|k|epsilon)",
            "relaxationFactors\n{\n    fields\n    {\n        p               0.3;\n    }\n    equations\n    {\n        U               0.7;\n        \"(k|epsilon)\"     0.7;\n    }\n}\n",
        ),
        Flow::Buoyant(_) => (
            "p_rgh",
            "(U|T|k|omega)",
            "relaxationFactors\n{\n    fields\n    {\n        p_rgh           0.3;\n    }\n    equations\n    {\n        U               0.5;\n        T               0.5;\n        \"(k|omega)\"       0.5;\n    }\n}\n",
        ),
    };
    let mut s = header("dictionary", "system", "fvSolution");
    let _ = write!(
        s,
        "solvers\n{{\n    {pressure}\n    {{\n        solver          GAMG;\n        smoother        GaussSeidel;\n        tolerance       1e-7;\n        relTol          0.05;\n    }}\n\n    \"{others}\"\n    {{\n        solver          smoothSolver;\n        smoother        symGaussSeidel;\n        tolerance       1e-8;\n        relTol          0.1;\n    }}\n}}\n\nSIMPLE\n{{\n    momentumPredictor {predictor};\n    nNonOrthogonalCorrectors 1;\n    consistent      no;\n    pRefCell        0;\n    pRefValue       0;\n}}\n\n{relax}"
    );
    s
}

fn turbulence_properties(flow: &Flow) -> String {
    let model = match flow {
        Flow::Wind(_) => "kEpsilon",
        Flow::Buoyant(_) => "kOmega",
    };
    header("dictionary", "constant", "turbulenceProperties")
        + &format!("simulationType  RAS;\n\nRAS\n{{\n    RASModel        {model};\n    turbulence      on;\n    printCoeffs     on;\n}}\n")
}

fn transport_properties(flow: &Flow) -> String {
    let mut s = header("dictionary", "constant", "transportProperties");
    s.push_str("transportModel  Newtonian;\n\n");
    match flow {
        Flow::Wind(w) => {
            let _ = writeln!(s, "nu              {};", num(w.nu));
        }
        Flow::Buoyant(b) => {
            let _ = write!(
                s,
                "nu              {};\nbeta            {};\nTRef            {};\nPr              {};\nPrt             {};\n",
                num(b.nu),
                num(b.beta),
                num(b.reference_temperature),
                num(b.prandtl),
                num(b.prandtl_turbulent)
            );
        }
    }
    s
}

fn gravity(g: f64) -> String {
    header("uniformDimensionedVectorField", "constant", "g")
        + &format!(
            "dimensions      [0 1 -2 0 0 0 0];\nvalue           (0 {} 0);\n",
            num(-g)
        )
}

/// The boundary condition for a patch (kind, name), as dictionary entries.
type PatchCondition = Box<dyn Fn(PatchKind, &str) -> String>;

/// One `0/` field: its class, dimensions, internal value and the boundary
/// condition for each patch.
struct FieldSpec {
    name: &'static str,
    vector: bool,
    dimensions: &'static str,
    internal: String,
    /// Condition for a patch (kind, name); symmetry and the empty patch are
    /// handled for every field alike.
    bc: PatchCondition,
}

/// Inlet turbulence from intensity and length scale: k = 1.5 (U I)²,
/// ε = Cμ^¾ k^{3/2} / ℓ, ω = √k / (Cμ^¼ ℓ).
fn inlet_turbulence(u: f64, intensity: f64, length: f64) -> (f64, f64, f64) {
    let k = 1.5 * (u * intensity).powi(2);
    let epsilon = C_MU.powf(0.75) * k.powf(1.5) / length;
    let omega = k.sqrt() / (C_MU.powf(0.25) * length);
    (k, epsilon, omega)
}

fn uniform(v: f64) -> String {
    format!("uniform {}", num(v))
}

fn fields(flow: &Flow) -> Vec<FieldSpec> {
    match flow {
        Flow::Wind(w) => wind_fields(w),
        Flow::Buoyant(b) => buoyant_fields(b),
    }
}

fn wind_fields(w: &Wind) -> Vec<FieldSpec> {
    let u = w.inlet_velocity;
    let (k, eps, _) = inlet_turbulence(u, w.turbulence_intensity, w.length_scale);
    let inlet_u = format!("uniform ({} 0 0)", num(u));
    let (ku, ke) = (uniform(k), uniform(eps));
    let iu = inlet_u;
    vec![
        FieldSpec {
            name: "U",
            vector: true,
            dimensions: "[0 1 -1 0 0 0 0]",
            // At rest, not the inlet velocity: a uniform inflow pushed
            // through the thin wall cells of the windward and leeward
            // faces blew up the first pressure corrections (simpleFoam
            // diverged within 20 iterations on both Reichstag meshes;
            // from rest it converges).
            internal: "uniform (0 0 0)".into(),
            bc: Box::new(move |kind, _| match kind {
                PatchKind::VelocityInlet => format!("type fixedValue; value {iu};"),
                PatchKind::PressureInlet | PatchKind::PressureFarField => {
                    format!("type freestreamVelocity; freestreamValue {iu}; value {iu};")
                }
                PatchKind::PressureOutlet | PatchKind::Outflow => {
                    "type inletOutlet; inletValue uniform (0 0 0); value uniform (0 0 0);".into()
                }
                PatchKind::Wall => "type noSlip;".into(),
                PatchKind::Symmetry => "type symmetryPlane;".into(),
            }),
        },
        FieldSpec {
            name: "p",
            vector: false,
            dimensions: "[0 2 -2 0 0 0 0]",
            internal: uniform(0.0),
            bc: Box::new(|kind, _| match kind {
                PatchKind::PressureOutlet | PatchKind::Outflow => {
                    "type fixedValue; value uniform 0;".into()
                }
                PatchKind::PressureInlet | PatchKind::PressureFarField => {
                    "type freestreamPressure; freestreamValue uniform 0; value uniform 0;".into()
                }
                _ => "type zeroGradient;".into(),
            }),
        },
        turbulence_field("k", "[0 2 -2 0 0 0 0]", ku, |v| {
            format!("type kqRWallFunction; value {v};")
        }),
        turbulence_field("epsilon", "[0 2 -3 0 0 0 0]", ke, |v| {
            format!("type epsilonWallFunction; value {v};")
        }),
        FieldSpec {
            name: "nut",
            vector: false,
            dimensions: "[0 2 -1 0 0 0 0]",
            internal: uniform(0.0),
            bc: Box::new(|kind, _| match kind {
                PatchKind::Wall => "type nutkWallFunction; value uniform 0;".into(),
                _ => "type calculated; value uniform 0;".into(),
            }),
        },
    ]
}

/// k, ε or ω: fixed at inlets, inletOutlet at outlets and far fields,
/// `wall(value)` on walls.
fn turbulence_field(
    name: &'static str,
    dimensions: &'static str,
    value: String,
    wall: fn(&str) -> String,
) -> FieldSpec {
    let v = value.clone();
    FieldSpec {
        name,
        vector: false,
        dimensions,
        internal: value,
        bc: Box::new(move |kind, _| match kind {
            PatchKind::VelocityInlet => format!("type fixedValue; value {v};"),
            PatchKind::Wall => wall(&v),
            _ => format!("type inletOutlet; inletValue {v}; value {v};"),
        }),
    }
}

fn buoyant_fields(b: &Buoyant) -> Vec<FieldSpec> {
    let (k, _, omega) = inlet_turbulence(b.velocity_scale, BUOYANT_INTENSITY, b.length_scale);
    let t_ref = uniform(b.reference_temperature);
    let walls: Vec<(String, String)> = b
        .wall_temperatures
        .iter()
        .map(|(n, t)| (n.clone(), uniform(*t)))
        .collect();
    let tr = t_ref.clone();
    let mut out = vec![
        FieldSpec {
            name: "U",
            vector: true,
            dimensions: "[0 1 -1 0 0 0 0]",
            internal: "uniform (0 0 0)".into(),
            bc: Box::new(|kind, _| match kind {
                PatchKind::Wall => "type noSlip;".into(),
                PatchKind::VelocityInlet => "type fixedValue; value uniform (0 0 0);".into(),
                _ => "type inletOutlet; inletValue uniform (0 0 0); value uniform (0 0 0);".into(),
            }),
        },
        FieldSpec {
            name: "p_rgh",
            vector: false,
            dimensions: "[0 2 -2 0 0 0 0]",
            internal: uniform(0.0),
            bc: Box::new(|kind, _| match kind {
                PatchKind::Wall | PatchKind::VelocityInlet => {
                    "type fixedFluxPressure; value uniform 0;".into()
                }
                _ => "type fixedValue; value uniform 0;".into(),
            }),
        },
        FieldSpec {
            name: "p",
            vector: false,
            dimensions: "[0 2 -2 0 0 0 0]",
            internal: uniform(0.0),
            bc: Box::new(|_, _| "type calculated; value uniform 0;".into()),
        },
        FieldSpec {
            name: "T",
            vector: false,
            dimensions: "[0 0 0 1 0 0 0]",
            internal: t_ref,
            bc: Box::new(move |kind, name| match kind {
                PatchKind::Wall => match walls.iter().find(|(n, _)| n == name) {
                    Some((_, t)) => format!("type fixedValue; value {t};"),
                    None => "type zeroGradient;".into(),
                },
                PatchKind::VelocityInlet => format!("type fixedValue; value {tr};"),
                _ => format!("type inletOutlet; inletValue {tr}; value {tr};"),
            }),
        },
        FieldSpec {
            name: "nut",
            vector: false,
            dimensions: "[0 2 -1 0 0 0 0]",
            internal: uniform(0.0),
            bc: Box::new(|kind, _| match kind {
                PatchKind::Wall => "type nutLowReWallFunction; value uniform 0;".into(),
                _ => "type calculated; value uniform 0;".into(),
            }),
        },
        FieldSpec {
            name: "alphat",
            vector: false,
            dimensions: "[0 2 -1 0 0 0 0]",
            internal: uniform(0.0),
            // Resolved to the wall (y+ < 3): no turbulent heat flux there.
            bc: Box::new(|kind, _| match kind {
                PatchKind::Wall => "type fixedValue; value uniform 0;".into(),
                _ => "type calculated; value uniform 0;".into(),
            }),
        },
    ];
    // Low-Re: k vanishes at the wall; ω's wall function blends to the
    // viscous-sublayer value 6ν/(β₁y²) at y+ < 3.
    out.push(turbulence_field(
        "k",
        "[0 2 -2 0 0 0 0]",
        uniform(k),
        |_| "type fixedValue; value uniform 1e-10;".into(),
    ));
    out.push(turbulence_field(
        "omega",
        "[0 0 -1 0 0 0 0]",
        uniform(omega),
        |v| format!("type omegaWallFunction; value {v};"),
    ));
    out
}

fn field_file(f: &FieldSpec, patches: &[Patch]) -> String {
    let class = if f.vector {
        "volVectorField"
    } else {
        "volScalarField"
    };
    let mut s = header(class, "0", f.name);
    let _ = write!(
        s,
        "dimensions      {};\n\ninternalField   {};\n\nboundaryField\n{{\n",
        f.dimensions, f.internal
    );
    for p in patches {
        let bc = match p.kind {
            PatchKind::Symmetry => "type symmetryPlane;".to_string(),
            kind => (f.bc)(kind, &p.name),
        };
        let _ = writeln!(s, "    {}\n    {{\n        {bc}\n    }}", p.name);
    }
    let _ = write!(
        s,
        "    {FRONT_AND_BACK}\n    {{\n        type empty;\n    }}\n}}\n"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inlet_turbulence_matches_hand_values() {
        // U = 4 m/s, I = 0.2, ℓ = 1 m: k = 1.5·0.8² = 0.96;
        // ε = 0.09^0.75 · 0.96^1.5 / 1 = 0.164317 · 0.940604 = 0.154557;
        // ω = √0.96 / (0.09^0.25 · 1) = 0.979796 / 0.547723 = 1.788854.
        let (k, e, w) = inlet_turbulence(4.0, 0.2, 1.0);
        approx::assert_relative_eq!(k, 0.96, max_relative = 1e-12);
        approx::assert_relative_eq!(e, 0.154557, max_relative = 1e-5);
        approx::assert_relative_eq!(w, 1.788854, max_relative = 1e-6);
    }

    #[test]
    fn only_a_buoyant_control_dict_names_the_cell_gradient_solver() {
        let buoyant = Flow::Buoyant(Buoyant {
            nu: 1.5e-5,
            beta: 3.37e-3,
            reference_temperature: 305.0,
            wall_temperatures: vec![("body".into(), 310.0)],
            prandtl: 0.71,
            prandtl_turbulent: 0.85,
            gravity: 9.81,
            velocity_scale: 0.1,
            length_scale: 0.1,
        });
        let wind = Flow::Wind(Wind {
            inlet_velocity: 4.0,
            turbulence_intensity: 0.2,
            length_scale: 1.0,
            nu: 1.5e-5,
        });
        for (flow, noted) in [(buoyant, true), (wind, false)] {
            let text = control_dict(&CaseSetup {
                flow,
                iterations: 10,
            });
            assert_eq!(text.contains("buoyantCellSimpleFoam"), noted, "{text}");
            let application = format!(
                "application     {};",
                match noted {
                    true => "buoyantBoussinesqSimpleFoam",
                    false => "simpleFoam",
                }
            );
            assert!(text.contains(&application), "{text}");
        }
    }
}
