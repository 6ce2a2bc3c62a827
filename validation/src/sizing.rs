//! The first-layer sizing rerun from the paper's physical inputs with
//! archmesh's y+ module, side by side with the paper's figures, and the
//! discrepancies stated: the friction velocity the paper's thickness
//! implies, and (natural convection) the velocity scale its β gives.

use crate::reference::PaperSizing;
use archmesh::yplus::{
    natural_convection_velocity, size_first_cell, Correlation, Fluid, YplusInput,
};
use serde::Serialize;

/// Standard gravity, m/s².
const G: f64 = 9.81;

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub quantity: String,
    pub unit: &'static str,
    pub paper: Option<f64>,
    pub ours: f64,
    /// ours / paper.
    pub ratio: Option<f64>,
    pub note: String,
}

fn row(quantity: &str, unit: &'static str, paper: Option<f64>, ours: f64, note: &str) -> Row {
    Row {
        quantity: quantity.into(),
        unit,
        paper,
        ours,
        ratio: paper.map(|p| ours / p),
        note: note.into(),
    }
}

/// The rerun; an error names the input at fault.
pub fn rerun(p: &PaperSizing) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    if let Some(b) = &p.buoyancy {
        let paper_beta = natural_convection_velocity(G, b.beta_paper, b.delta_t, b.height)
            .map_err(|e| e.to_string())?;
        rows.push(row(
            "u = √(2 g β ΔT x) with the paper's β",
            "m/s",
            Some(p.velocity),
            paper_beta,
            &format!(
                "β = {:e} /K as printed gives a tenth of the paper's u",
                b.beta_paper
            ),
        ));
        let beta_needed = p.velocity * p.velocity / (2.0 * G * b.delta_t * b.height);
        rows.push(row(
            "β that gives the paper's u",
            "1/K",
            Some(b.beta_paper),
            beta_needed,
            "≈ 1/T of air near 300 K: the printed β is a typo by 100",
        ));
    }
    let input = YplusInput {
        velocity: p.velocity,
        length: p.length,
        yplus: p.yplus,
        fluid: Fluid::Given {
            density: p.density,
            viscosity: p.viscosity,
        },
        correlation: Correlation::default(),
    };
    let r = size_first_cell(&input).map_err(|e| e.to_string())?;
    rows.push(row(
        "Re = ρUL/μ",
        "",
        None,
        r.reynolds,
        &format!("L = {} m", p.length),
    ));
    rows.push(row("Cf (Schlichting)", "", None, r.cf, ""));
    rows.push(row("τw = ½ Cf ρ U²", "Pa", None, r.tau_w, ""));
    let implied = p.yplus * p.viscosity / (p.density * p.first_layer_height);
    let note = if implied > p.velocity {
        "paper column: the uτ its first layer implies, y+ μ/(ρ h) — more than the velocity itself, so no friction law gives it"
    } else {
        "paper column: the uτ its first layer implies, y+ μ/(ρ h)"
    };
    rows.push(row("uτ", "m/s", Some(implied), r.u_tau, note));
    rows.push(row(
        "y, wall to first cell centre",
        "m",
        Some(p.first_layer_height),
        r.wall_distance,
        "",
    ));
    rows.push(row(
        "first-layer height 2y (cell-centred solver)",
        "m",
        Some(p.first_layer_height),
        r.first_cell_height,
        "what archmesh meshes",
    ));
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::reference::reichstag_sizing as reichstag;

    #[test]
    fn the_paper_thickness_implies_a_friction_velocity_of_one() {
        // 30 · 1.79e-5 / (1.138 · 4.72e-4) = 5.37e-4 / 5.37136e-4 = 0.99975 m/s.
        let rows = rerun(&reichstag()).unwrap();
        let u = rows.iter().find(|r| r.quantity == "uτ").unwrap();
        approx::assert_relative_eq!(u.paper.unwrap(), 0.99975, max_relative = 1e-4);
        // Our chain: Re = 1.138·4·137/1.79e-5 = 3.484e7.
        let re = rows.iter().find(|r| r.quantity.starts_with("Re")).unwrap();
        approx::assert_relative_eq!(re.ours, 3.4839e7, max_relative = 1e-4);
    }

    #[test]
    fn the_printed_beta_gives_a_tenth_of_the_velocity() {
        let mut p = reichstag();
        p.velocity = 0.81;
        p.length = 1.0;
        p.yplus = 3.0;
        p.first_layer_height = 3.83e-5;
        p.buoyancy = Some(crate::reference::Buoyancy {
            beta_paper: 3.37e-5,
            delta_t: 10.0,
            height: 1.0,
        });
        let rows = rerun(&p).unwrap();
        // √(2 · 9.81 · 3.37e-5 · 10 · 1) = √6.612e-3 = 0.08131 m/s.
        approx::assert_relative_eq!(rows[0].ours, 0.081315, max_relative = 1e-4);
        // β = 0.81² / (2 · 9.81 · 10 · 1) = 0.6561 / 196.2 = 3.344e-3 /K.
        approx::assert_relative_eq!(rows[1].ours, 3.3440e-3, max_relative = 1e-3);
    }
}
