//! The case file's `[openfoam]` table (with `[boundary_layer]` supplying the
//! flow's velocity and fluid where it is silent) turned into the writers'
//! typed [`CaseSetup`]. Every value is checked here, with its key named.

use crate::case::{LayerTable, OpenfoamTable};
use crate::error::shown;
use crate::yplus::Fluid;
use crate::ArchmeshError;
use archmesh_writers::foam_case::{Buoyant, CaseSetup, Flow, Wind};

/// SIMPLE iterations when the case does not say.
pub const DEFAULT_ITERATIONS: u32 = 500;
/// The paper's inlet turbulence: intensity 20 %, length scale 1 m.
const DEFAULT_INTENSITY: f64 = 0.2;
const DEFAULT_LENGTH_SCALE: f64 = 1.0;
/// Air: Pr 0.71, Prt 0.85; standard gravity.
const PRANDTL: f64 = 0.71;
const PRANDTL_TURBULENT: f64 = 0.85;
const GRAVITY: f64 = 9.81;
/// More iterations than this is a typo, not a run.
const MAX_ITERATIONS: u32 = 1_000_000;

fn bad(key: &str, why: String) -> ArchmeshError {
    ArchmeshError::Option {
        key: format!("openfoam.{key}"),
        why,
    }
}

fn positive(key: &str, v: f64) -> Result<f64, ArchmeshError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(bad(
            key,
            format!("{} must be a finite number > 0", shown(v)),
        ))
    }
}

/// [`positive`], and at most `max` (in `unit`): past it the value is a
/// typo, and the case would be written with it all the same.
fn positive_up_to(key: &str, v: f64, max: f64, unit: &str) -> Result<f64, ArchmeshError> {
    let v = positive(key, v)?;
    if v > max {
        return Err(bad(
            key,
            format!(
                "{} {unit} is more than {max:e} {unit}; give the value in {unit}",
                shown(v)
            ),
        ));
    }
    Ok(v)
}

/// Upper bounds of the physical inputs, past any building flow: a wind of
/// 1 km/s, a fluid a thousand times more viscous than glycerine, 10,000 K.
const MAX_VELOCITY: f64 = 1e3;
const MAX_NU: f64 = 1.0;
const MAX_TEMPERATURE: f64 = 1e4;
const MAX_BETA: f64 = 1.0;

/// The setup for `--openfoam-case`.
pub fn case_setup(
    t: Option<&OpenfoamTable>,
    layers: Option<&LayerTable>,
) -> Result<CaseSetup, ArchmeshError> {
    let empty = OpenfoamTable::default();
    let t = t.unwrap_or(&empty);
    let iterations = t.iterations.unwrap_or(DEFAULT_ITERATIONS);
    if iterations == 0 || iterations > MAX_ITERATIONS {
        return Err(bad(
            "iterations",
            format!("{iterations} must be between 1 and {MAX_ITERATIONS}"),
        ));
    }
    let nu = kinematic_viscosity(t, layers)?;
    let velocity = t.inlet_velocity.or(layers.and_then(|l| l.velocity));
    let length_scale = positive(
        "length_scale",
        t.length_scale.unwrap_or(DEFAULT_LENGTH_SCALE),
    )?;
    let flow = match t.solver.as_deref().unwrap_or("simpleFoam") {
        "simpleFoam" => Flow::Wind(Wind {
            inlet_velocity: positive_up_to(
                "inlet_velocity",
                velocity.ok_or_else(|| {
                    bad(
                        "inlet_velocity",
                        "is required for simpleFoam (or give boundary_layer.velocity)".into(),
                    )
                })?,
                MAX_VELOCITY,
                "m/s",
            )?,
            turbulence_intensity: positive(
                "turbulence_intensity",
                t.turbulence_intensity.unwrap_or(DEFAULT_INTENSITY),
            )?,
            length_scale,
            nu,
        }),
        "buoyantBoussinesqSimpleFoam" => Flow::Buoyant(buoyant(t, nu, velocity, length_scale)?),
        other => {
            return Err(bad(
                "solver",
                format!("`{other}` is not offered; use simpleFoam or buoyantBoussinesqSimpleFoam"),
            ))
        }
    };
    Ok(CaseSetup { flow, iterations })
}

fn buoyant(
    t: &OpenfoamTable,
    nu: f64,
    velocity: Option<f64>,
    length_scale: f64,
) -> Result<Buoyant, ArchmeshError> {
    let walls = t.wall_temperatures.clone().unwrap_or_default();
    if walls.is_empty() {
        return Err(bad(
            "wall_temperatures",
            "is required for buoyantBoussinesqSimpleFoam, e.g. { body = 310, ceiling = 300 } (K)"
                .into(),
        ));
    }
    for (name, k) in &walls {
        positive_up_to(
            &format!("wall_temperatures.{name}"),
            *k,
            MAX_TEMPERATURE,
            "K",
        )?;
    }
    let mean = walls.values().sum::<f64>() / walls.len() as f64;
    let reference = positive_up_to(
        "reference_temperature",
        t.reference_temperature.unwrap_or(mean),
        MAX_TEMPERATURE,
        "K",
    )?;
    Ok(Buoyant {
        nu,
        beta: positive_up_to("beta", t.beta.unwrap_or(1.0 / reference), MAX_BETA, "1/K")?,
        reference_temperature: reference,
        wall_temperatures: walls.into_iter().collect(),
        prandtl: PRANDTL,
        prandtl_turbulent: PRANDTL_TURBULENT,
        gravity: GRAVITY,
        velocity_scale: positive_up_to(
            "inlet_velocity",
            velocity.unwrap_or(0.1),
            MAX_VELOCITY,
            "m/s",
        )?,
        length_scale,
    })
}

/// ν from the table, else μ/ρ of the boundary layer's fluid.
fn kinematic_viscosity(
    t: &OpenfoamTable,
    layers: Option<&LayerTable>,
) -> Result<f64, ArchmeshError> {
    if let Some(nu) = t.kinematic_viscosity {
        return positive_up_to("kinematic_viscosity", nu, MAX_NU, "m²/s");
    }
    let fluid = layers.and_then(|l| match (l.density, l.viscosity, l.fluid.as_deref()) {
        (Some(density), Some(viscosity), _) => Some(Fluid::Given { density, viscosity }),
        (_, _, Some("air")) => l.temperature.map(Fluid::air),
        _ => None,
    });
    let Some(fluid) = fluid else {
        return Err(bad(
            "kinematic_viscosity",
            "is required (m²/s), or give density and viscosity in [boundary_layer]".into(),
        ));
    };
    let (rho, mu) = fluid
        .properties()
        .map_err(|e| bad("kinematic_viscosity", e.to_string()))?;
    positive_up_to("kinematic_viscosity", mu / rho, MAX_NU, "m²/s")
}
