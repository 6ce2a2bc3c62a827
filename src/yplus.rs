//! First-cell sizing for a target y+ (flat-plate estimate).
//!
//! The chain (as on CFD-Online's "Y plus wall distance estimation" page):
//!
//! 1. `Re = ρ U L / μ`
//! 2. skin friction `Cf` from a flat-plate [`Correlation`]
//! 3. wall shear stress `τw = ½ Cf ρ U²`
//! 4. friction velocity `uτ = √(τw / ρ)`
//! 5. wall distance `y = y⁺ μ / (ρ uτ)`
//!
//! `y` is the distance from the wall to the **centre** of the first cell, where
//! a cell-centred solver evaluates y+; the first cell's height is therefore `2y`.
//!
//! Fluid properties are given directly or computed for dry air from the
//! temperature (Sutherland's law for μ, ideal gas for ρ).  For buoyancy-driven
//! flow, [`natural_convection_velocity`] gives the velocity scale
//! `u = √(2 g β ΔT x)` used as `U`.
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::str::FromStr;

/// Sutherland reference viscosity of air, μ0 = 1.716e-5 Pa·s.
pub const SUTHERLAND_MU0: f64 = 1.716e-5;
/// Sutherland reference temperature of air, T0 = 273.15 K.
pub const SUTHERLAND_T0: f64 = 273.15;
/// Sutherland constant of air, S = 110.4 K.
pub const SUTHERLAND_S: f64 = 110.4;
/// Specific gas constant of dry air, R = 287.05 J/(kg·K).
pub const R_AIR: f64 = 287.05;
/// Standard atmospheric pressure, 101325 Pa.
pub const P_ATM: f64 = 101_325.0;
/// Standard gravity used by the paper, 9.8 m/s².
pub const G_PAPER: f64 = 9.8;

/// Flat-plate skin-friction correlation `Cf(Re)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Correlation {
    /// Schlichting: `Cf = (2 log10 Re − 0.65)^−2.3`, turbulent, `Re < 1e9`
    /// (and `2 log10 Re > 0.65`, i.e. `Re > 2.11`).  The default.
    #[default]
    Schlichting,
    /// White: `Cf = 0.026 Re^−1/7`, turbulent, accepted for `Re < 1e9`.
    White,
    /// Power law: `Cf = 0.058 Re^−0.2`, turbulent, accepted for `Re ≤ 1e7`.
    PowerLaw,
    /// Blasius (laminar): `Cf = 0.664 Re^−1/2`, accepted for `Re ≤ 5e5`.
    Blasius,
}

impl Correlation {
    /// All correlations.
    pub const ALL: [Correlation; 4] = [
        Correlation::Schlichting,
        Correlation::White,
        Correlation::PowerLaw,
        Correlation::Blasius,
    ];

    /// The kebab-case name (`"schlichting"`, `"white"`, `"power-law"`, `"blasius"`).
    pub fn name(self) -> &'static str {
        match self {
            Correlation::Schlichting => "schlichting",
            Correlation::White => "white",
            Correlation::PowerLaw => "power-law",
            Correlation::Blasius => "blasius",
        }
    }

    /// The formula, for messages and [`describe`].
    pub fn formula(self) -> &'static str {
        match self {
            Correlation::Schlichting => "Cf = (2 log10 Re - 0.65)^-2.3",
            Correlation::White => "Cf = 0.026 Re^-1/7",
            Correlation::PowerLaw => "Cf = 0.058 Re^-0.2",
            Correlation::Blasius => "Cf = 0.664 Re^-1/2 (laminar)",
        }
    }

    /// The accepted Reynolds range `(lower, upper)`: `lower < Re` and
    /// `Re < upper` (Schlichting, White) or `Re ≤ upper` (power law, Blasius).
    pub fn validity(self) -> (f64, f64) {
        match self {
            // 2 log10 Re − 0.65 > 0  ⇔  Re > 10^0.325
            Correlation::Schlichting => (10f64.powf(0.325), 1e9),
            Correlation::White => (0.0, 1e9),
            Correlation::PowerLaw => (0.0, 1e7),
            Correlation::Blasius => (0.0, 5e5),
        }
    }

    fn in_range(self, re: f64) -> bool {
        let (lo, hi) = self.validity();
        match self {
            Correlation::Schlichting | Correlation::White => re > lo && re < hi,
            Correlation::PowerLaw | Correlation::Blasius => re > lo && re <= hi,
        }
    }

    /// Skin-friction coefficient `Cf` (dimensionless) at Reynolds number `re`;
    /// an error if `re` is not finite or outside [`Correlation::validity`].
    pub fn cf(self, re: f64) -> Result<f64, YplusError> {
        check_positive(REYNOLDS, re)?;
        if !self.in_range(re) {
            let (min, max) = self.validity();
            return Err(YplusError::ReynoldsOutOfRange {
                correlation: self,
                reynolds: re,
                min,
                max,
            });
        }
        let cf = match self {
            Correlation::Schlichting => (2.0 * re.log10() - 0.65).powf(-2.3),
            Correlation::White => 0.026 * re.powf(-1.0 / 7.0),
            Correlation::PowerLaw => 0.058 * re.powf(-0.2),
            Correlation::Blasius => 0.664 * re.powf(-0.5),
        };
        check_positive("cf", cf)?;
        Ok(cf)
    }
}

impl std::fmt::Display for Correlation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Correlation {
    type Err = YplusError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim().to_ascii_lowercase();
        Correlation::ALL
            .into_iter()
            .find(|c| c.name() == t)
            .ok_or_else(|| YplusError::UnknownCorrelation(s.to_string()))
    }
}

fn default_pressure() -> f64 {
    P_ATM
}

/// The fluid's density and dynamic viscosity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fluid {
    /// Properties given directly.
    Given {
        /// Density ρ, kg/m³.
        density: f64,
        /// Dynamic viscosity μ, Pa·s.
        viscosity: f64,
    },
    /// Dry air: μ from Sutherland's law (μ0 = 1.716e-5 Pa·s, T0 = 273.15 K,
    /// S = 110.4 K), ρ from the ideal gas law with R = 287.05 J/(kg·K).
    Air {
        /// Temperature T, K.
        temperature_k: f64,
        /// Absolute pressure p, Pa; default 101325.
        #[serde(default = "default_pressure")]
        pressure_pa: f64,
    },
}

impl Fluid {
    /// Air at `temperature_k` and standard pressure (101325 Pa).
    pub fn air(temperature_k: f64) -> Fluid {
        Fluid::Air {
            temperature_k,
            pressure_pa: P_ATM,
        }
    }

    /// `(density kg/m³, viscosity Pa·s)`, checked finite and positive.
    pub fn properties(&self) -> Result<(f64, f64), YplusError> {
        match *self {
            Fluid::Given { density, viscosity } => {
                check_positive("density", density)?;
                check_positive("viscosity", viscosity)?;
                Ok((density, viscosity))
            }
            Fluid::Air {
                temperature_k,
                pressure_pa,
            } => {
                check_finite("temperature", temperature_k)?;
                if !AIR_TEMPERATURE_K.contains(&temperature_k) {
                    return Err(YplusError::AirTemperatureOutOfRange(temperature_k));
                }
                Ok((
                    air_density(temperature_k, pressure_pa)?,
                    sutherland_viscosity(temperature_k)?,
                ))
            }
        }
    }
}

/// Temperatures (K) at which `Fluid::Air` is taken: Sutherland's law for
/// air holds within about 2 % from 170 to 1900 K (White, Viscous Fluid
/// Flow, Table 1-2); past that range the viscosity, and the y+ sizing built
/// on it, is a guess.
pub const AIR_TEMPERATURE_K: std::ops::RangeInclusive<f64> = 170.0..=1900.0;

/// Dynamic viscosity of air by Sutherland's law, Pa·s:
/// `μ = μ0 (T/T0)^{3/2} (T0 + S)/(T + S)`.
pub fn sutherland_viscosity(temperature_k: f64) -> Result<f64, YplusError> {
    check_positive("temperature", temperature_k)?;
    let t = temperature_k;
    Ok(
        SUTHERLAND_MU0 * (t / SUTHERLAND_T0).powf(1.5) * (SUTHERLAND_T0 + SUTHERLAND_S)
            / (t + SUTHERLAND_S),
    )
}

/// Density of dry air by the ideal gas law, kg/m³: `ρ = p / (R T)`.
pub fn air_density(temperature_k: f64, pressure_pa: f64) -> Result<f64, YplusError> {
    check_positive("temperature", temperature_k)?;
    check_positive("pressure_pa", pressure_pa)?;
    Ok(pressure_pa / (R_AIR * temperature_k))
}

/// Input of [`size_first_cell`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct YplusInput {
    /// Reference (free-stream) velocity U, m/s.
    pub velocity: f64,
    /// Reference length L for the Reynolds number (e.g. building or body
    /// length along the flow), m.
    pub length: f64,
    /// Target y+ at the first cell centre (dimensionless), e.g. 1 for
    /// low-Re models, 30–300 for standard wall functions.
    pub yplus: f64,
    /// Fluid properties.
    pub fluid: Fluid,
    /// Skin-friction correlation; default Schlichting.
    #[serde(default)]
    pub correlation: Correlation,
}

/// Every number of the sizing chain (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct YplusResult {
    /// Reynolds number `ρ U L / μ` (dimensionless).
    pub reynolds: f64,
    /// Skin-friction coefficient (dimensionless).
    pub cf: f64,
    /// Wall shear stress `½ Cf ρ U²`, Pa.
    pub tau_w: f64,
    /// Friction velocity `√(τw/ρ)`, m/s.
    pub u_tau: f64,
    /// Distance from the wall to the first cell centre, `y⁺ μ / (ρ uτ)`, m.
    pub wall_distance: f64,
    /// First cell height of a cell-centred solver, `2 × wall_distance`, m.
    pub first_cell_height: f64,
    /// Density ρ used, kg/m³.
    pub density: f64,
    /// Dynamic viscosity μ used, Pa·s.
    pub viscosity: f64,
    /// Reference velocity U, m/s.
    pub velocity: f64,
    /// Reference length L, m.
    pub length: f64,
    /// Target y+ (dimensionless).
    pub yplus: f64,
    /// Correlation used.
    pub correlation: Correlation,
}

/// Why a sizing input was rejected; names the input and its value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum YplusError {
    /// An input (or an intermediate) is NaN or infinite.
    #[error("{name} must be a finite number, got {value}")]
    NotFinite {
        /// Name of the input, e.g. `"velocity"`.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// An input (or an intermediate) is zero or negative.
    #[error("{name} must be greater than zero, got {value}")]
    NotPositive {
        /// Name of the input, e.g. `"viscosity"`.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The Reynolds number is outside the correlation's range.
    #[error(
        "Reynolds number {reynolds:.6e} is outside the range of the {correlation} correlation \
         (accepted: {min:.4e} < Re, up to {max:.1e}); choose another correlation or check U, L, rho, mu"
    )]
    ReynoldsOutOfRange {
        /// The correlation.
        correlation: Correlation,
        /// The Reynolds number.
        reynolds: f64,
        /// Lower limit (exclusive).
        min: f64,
        /// Upper limit.
        max: f64,
    },
    /// The Reynolds number from finite, positive inputs is not a finite
    /// positive number: their product overflows (a velocity of 1e308 m/s)
    /// or vanishes. The message shows the four values, since no one of
    /// them is wrong by itself.
    #[error(
        "the Reynolds number ρUL/μ = {} · {} · {} / {} (density, velocity, length, viscosity) comes to {reynolds}, which no correlation takes; check those values and their units (kg/m³, m/s, m, Pa·s)",
        crate::error::shown(*.density),
        crate::error::shown(*.velocity),
        crate::error::shown(*.length),
        crate::error::shown(*.viscosity)
    )]
    ReynoldsNotFinite {
        /// ρ, kg/m³.
        density: f64,
        /// U, m/s.
        velocity: f64,
        /// L, m.
        length: f64,
        /// μ, Pa·s.
        viscosity: f64,
        /// What ρUL/μ came to: infinite or 0.
        reynolds: f64,
    },
    /// An air temperature outside [`AIR_TEMPERATURE_K`].
    #[error(
        "temperature {} K is outside 170-1900 K, where Sutherland's law gives air's viscosity; give the temperature in kelvin (310 for 37 °C), or density and viscosity directly",
        crate::error::shown(*.0)
    )]
    AirTemperatureOutOfRange(f64),
    /// A correlation name that is not one of schlichting, white, power-law, blasius.
    #[error("unknown correlation {0:?}; expected one of schlichting, white, power-law, blasius")]
    UnknownCorrelation(String),
    /// The first cell is not thinner than the body it lines: the flat-plate
    /// chain has no boundary layer left to resolve.
    #[error(
        "the first cell height 2y = {height:.6e} m for y+ = {yplus:.4e} is not below the length L = {length:.6e} m, so no boundary layer fits on the body; lower yplus, or check velocity, length and the fluid"
    )]
    FirstCellTallerThanLength {
        /// The target y+.
        yplus: f64,
        /// The first cell height 2y (m).
        height: f64,
        /// The length L (m).
        length: f64,
    },
}

/// The Reynolds number's name in errors: it is derived, so the message
/// says from what.
const REYNOLDS: &str = "the Reynolds number ρUL/μ (from density, velocity, length and viscosity)";

fn check_finite(name: &'static str, value: f64) -> Result<f64, YplusError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(YplusError::NotFinite { name, value })
    }
}

fn check_positive(name: &'static str, value: f64) -> Result<f64, YplusError> {
    check_finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(YplusError::NotPositive { name, value })
    }
}

/// Runs the sizing chain for a target y+.
pub fn size_first_cell(input: &YplusInput) -> Result<YplusResult, YplusError> {
    let velocity = check_positive("velocity", input.velocity)?;
    let length = check_positive("length", input.length)?;
    let yplus = check_positive("yplus", input.yplus)?;
    let (density, viscosity) = input.fluid.properties()?;
    let reynolds = density * velocity * length / viscosity;
    if !(reynolds.is_finite() && reynolds > 0.0) {
        return Err(YplusError::ReynoldsNotFinite {
            density,
            velocity,
            length,
            viscosity,
            reynolds,
        });
    }
    let cf = input.correlation.cf(reynolds)?;
    let tau_w = check_positive(
        "the wall shear stress τw",
        0.5 * cf * density * velocity * velocity,
    )?;
    let u_tau = check_positive("the friction velocity uτ", (tau_w / density).sqrt())?;
    let wall_distance = check_positive(
        "the first cell centre's wall distance",
        yplus * viscosity / (density * u_tau),
    )?;
    let first_cell_height = check_positive("the first cell height", 2.0 * wall_distance)?;
    if first_cell_height >= length {
        return Err(YplusError::FirstCellTallerThanLength {
            yplus,
            height: first_cell_height,
            length,
        });
    }
    Ok(YplusResult {
        reynolds,
        cf,
        tau_w,
        u_tau,
        wall_distance,
        first_cell_height,
        density,
        viscosity,
        velocity,
        length,
        yplus,
        correlation: input.correlation,
    })
}

/// y+ of a cell centre at `wall_distance` (m) from the wall, with the friction
/// velocity, density and viscosity of `result`: `ρ uτ y / μ`.
/// For the first layer of a cell-centred solver pass half the cell height.
pub fn yplus_of(result: &YplusResult, wall_distance: f64) -> Result<f64, YplusError> {
    check_finite("wall_distance", wall_distance)?;
    if wall_distance < 0.0 {
        return Err(YplusError::NotPositive {
            name: "wall_distance",
            value: wall_distance,
        });
    }
    Ok(result.density * result.u_tau * wall_distance / result.viscosity)
}

/// Velocity scale of natural convection along a heated vertical plate, m/s:
/// `u = √(2 g β |ΔT| x)` (the x-momentum balance without viscosity, as in the
/// paper).  `g` in m/s², `beta` in 1/K, `delta_t` in K (its sign is ignored),
/// `height` x in m.  `delta_t = 0` gives 0.
pub fn natural_convection_velocity(
    g: f64,
    beta: f64,
    delta_t: f64,
    height: f64,
) -> Result<f64, YplusError> {
    check_positive("g", g)?;
    check_positive("beta", beta)?;
    check_finite("delta_t", delta_t)?;
    check_positive("height", height)?;
    let u = (2.0 * g * beta * delta_t.abs() * height).sqrt();
    check_finite("velocity", u)
}

/// Thermal expansion coefficient of an ideal gas, 1/K: `β = 1 / T_film`.
pub fn ideal_gas_beta(film_temperature_k: f64) -> Result<f64, YplusError> {
    check_positive("the film temperature", film_temperature_k)?;
    Ok(1.0 / film_temperature_k)
}

/// Film temperature `(T_wall + T_ambient) / 2`, K.
pub fn film_temperature(wall_k: f64, ambient_k: f64) -> Result<f64, YplusError> {
    check_positive("wall_k", wall_k)?;
    check_positive("ambient_k", ambient_k)?;
    Ok(0.5 * (wall_k + ambient_k))
}

/// Thermal expansion coefficient from two densities, 1/K:
/// `β = −(1/ρ̄) Δρ/ΔT = (ρ_cold − ρ_hot) / (ρ̄ (T_hot − T_cold))` with
/// `ρ̄ = (ρ_hot + ρ_cold)/2` (the paper's approach; its 1.138 kg/m³ at 313 K
/// and 1.184 kg/m³ at 298 K give 2.64e-3 /K).
pub fn beta_from_densities(
    rho_hot: f64,
    t_hot_k: f64,
    rho_cold: f64,
    t_cold_k: f64,
) -> Result<f64, YplusError> {
    check_positive("rho_hot", rho_hot)?;
    check_positive("t_hot_k", t_hot_k)?;
    check_positive("rho_cold", rho_cold)?;
    check_positive("t_cold_k", t_cold_k)?;
    let dt = t_hot_k - t_cold_k;
    if dt == 0.0 {
        return Err(YplusError::NotPositive {
            name: "t_hot_k - t_cold_k",
            value: dt,
        });
    }
    let beta = (rho_cold - rho_hot) / (0.5 * (rho_hot + rho_cold) * dt);
    check_positive("beta", beta)
}

/// A human-readable table of the whole chain, one quantity per line with its unit.
/// `decimals` places for values a person types (0.001 to a million),
/// else the exponent form: 1e200 m/s is not printed as 201 digits.
fn fixed_or_exponent(v: f64, decimals: usize) -> String {
    if (1e-3..1e6).contains(&v.abs()) {
        format!("{v:.decimals$}")
    } else {
        format!("{v:.6e}")
    }
}

pub fn describe(r: &YplusResult) -> String {
    let mut s = String::new();
    let mut line = |name: &str, value: String, unit: &str| {
        let _ = writeln!(s, "  {name:<28} {value:>14} {unit}");
    };
    line("velocity U", fixed_or_exponent(r.velocity, 6), "m/s");
    line("length L", fixed_or_exponent(r.length, 6), "m");
    line("density rho", fixed_or_exponent(r.density, 6), "kg/m^3");
    line("viscosity mu", format!("{:.6e}", r.viscosity), "Pa s");
    line(
        "Reynolds Re = rho U L / mu",
        format!("{:.6e}", r.reynolds),
        "-",
    );
    line(
        &format!("Cf ({})", r.correlation),
        format!("{:.6e}", r.cf),
        "-",
    );
    line("tau_w = Cf rho U^2 / 2", format!("{:.6e}", r.tau_w), "Pa");
    line(
        "u_tau = sqrt(tau_w / rho)",
        format!("{:.6e}", r.u_tau),
        "m/s",
    );
    line("target y+", fixed_or_exponent(r.yplus, 4), "-");
    line(
        "y = y+ mu / (rho u_tau)",
        format!("{:.6e}", r.wall_distance),
        "m",
    );
    line(
        "first cell height 2y",
        format!("{:.6e}", r.first_cell_height),
        "m",
    );
    let _ = writeln!(s, "  correlation: {}", r.correlation.formula());
    let _ = writeln!(
        s,
        "  y is the distance from the wall to the first cell centre; a cell-centred \
         solver's first cell height is 2y."
    );
    s
}
