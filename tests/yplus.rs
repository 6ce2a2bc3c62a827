//! Tests of `archmesh::yplus` against hand-computed numbers.
use archmesh::yplus::{
    air_density, beta_from_densities, describe, film_temperature, ideal_gas_beta,
    natural_convection_velocity, size_first_cell, sutherland_viscosity, yplus_of, Correlation,
    Fluid, YplusError, YplusInput,
};

/// Relative agreement to 3 significant figures (half a unit in the third digit).
fn sig3(actual: f64, expected: f64) {
    let rel = (actual - expected).abs() / expected.abs();
    assert!(
        rel <= 5e-3,
        "{actual} does not match {expected} to 3 significant figures"
    );
}

fn given(density: f64, viscosity: f64) -> Fluid {
    Fluid::Given { density, viscosity }
}

fn input(velocity: f64, length: f64, yplus: f64, fluid: Fluid) -> YplusInput {
    YplusInput {
        velocity,
        length,
        yplus,
        fluid,
        correlation: Correlation::Schlichting,
    }
}

#[test]
fn worked_example() {
    // U = 10 m/s, ρ = 1.205 kg/m³, μ = 1.805e-5 Pa·s, L = 1 m, y+ = 1.
    // Re = 1.205·10·1/1.805e-5 = 667 590.03
    // log10 Re = 5.824512; 2·5.824512 − 0.65 = 10.999024; Cf = 10.999024^−2.3 = 0.0040261
    // τw = ½·0.0040261·1.205·100 = 0.24257 Pa
    // uτ = √(0.24257/1.205) = √0.201306 = 0.44867 m/s
    // y = 1·1.805e-5/(1.205·0.44867) = 1.805e-5/0.540650 = 3.3386e-5 m
    let r = size_first_cell(&input(10.0, 1.0, 1.0, given(1.205, 1.805e-5))).unwrap();
    assert!((r.reynolds - 667_590.0).abs() <= 1.0, "Re {}", r.reynolds);
    assert!((r.cf - 0.004026).abs() <= 1e-6, "Cf {}", r.cf);
    sig3(r.tau_w, 0.2426);
    sig3(r.u_tau, 0.449);
    sig3(r.wall_distance, 3.34e-5);
    assert_eq!(r.first_cell_height, 2.0 * r.wall_distance);
    // The inverse gives the target back.
    let yp = yplus_of(&r, r.wall_distance).unwrap();
    assert!((yp - 1.0).abs() < 1e-12);
    // The JSON field names.
    let j = serde_json::to_value(r).unwrap();
    for k in [
        "reynolds",
        "cf",
        "tau_w",
        "u_tau",
        "wall_distance",
        "first_cell_height",
        "density",
        "viscosity",
        "velocity",
        "length",
        "correlation",
    ] {
        assert!(j.get(k).is_some(), "missing {k}");
    }
    assert_eq!(j["correlation"], "schlichting");
}

#[test]
fn sutherland_air_at_20_celsius() {
    // μ = 1.716e-5·(293.15/273.15)^1.5·(273.15+110.4)/(293.15+110.4)
    //   = 1.716e-5·1.111781·0.950440 = 1.8133e-5 Pa·s
    // ρ = 101325/(287.05·293.15) = 101325/84148.7 = 1.2041 kg/m³
    sig3(sutherland_viscosity(293.15).unwrap(), 1.81e-5);
    sig3(air_density(293.15, 101_325.0).unwrap(), 1.204);
    let (rho, mu) = Fluid::air(293.15).properties().unwrap();
    sig3(rho, 1.204);
    sig3(mu, 1.81e-5);
    // Pressure defaults to 101325 Pa when deserialised.
    let f: Fluid = serde_json::from_str(r#"{"air":{"temperature_k":293.15}}"#).unwrap();
    assert_eq!(f, Fluid::air(293.15));
}

#[test]
fn reichstag_first_layer() {
    // The paper: U = 4 m/s, μ = 1.79e-5, ρ = 1.138 (air at 310 K), y+ ≈ 30
    // → "the thickness of the first layer needs to be 4.72e-4 m".
    // That is exactly 30·μ/ρ divided by 1 m/s, i.e. it assumes uτ = 1 m/s:
    // 30·1.79e-5/1.138 = 4.7188e-4 m.
    let mu = 1.79e-5;
    let rho = 1.138;
    sig3(30.0 * mu / rho / 1.0, 4.72e-4);
    // The flat-plate chain with L = 137 m (Schlichting):
    // Re = 1.138·4·137/1.79e-5 = 3.48393e7; log10 Re = 7.542070;
    // 2·7.542070 − 0.65 = 14.434140; Cf = 14.434140^−2.3 = 2.15477e-3;
    // τw = ½·2.15477e-3·1.138·16 = 1.96170e-2 Pa; uτ = √(1.96170e-2/1.138) = 0.131294 m/s;
    // y = 30·1.79e-5/(1.138·0.131294) = 3.5941e-3 m (≈ 3.6e-3 m, first cell height 7.19e-3 m),
    // 7.6× the paper's 4.72e-4 m.
    let r = size_first_cell(&input(4.0, 137.0, 30.0, given(rho, mu))).unwrap();
    sig3(r.reynolds, 3.48e7);
    sig3(r.cf, 2.15e-3);
    sig3(r.u_tau, 0.131);
    sig3(r.wall_distance, 3.59e-3);
    sig3(r.first_cell_height, 7.19e-3);
    // The paper's 4.72e-4 m gives y+ = 30·0.131294 ≈ 3.94 with this uτ.
    sig3(yplus_of(&r, 4.72e-4).unwrap(), 3.94);
}

#[test]
fn occupant_natural_convection() {
    // u = √(2 g β ΔT x) with g = 9.8, ΔT = 310 − 300 = 10 K, x = 1 m.
    // β = 3.37e-3: √(2·9.8·3.37e-3·10) = √0.66052 = 0.8127 m/s (the paper's 0.81 m/s);
    // β = 3.37e-5 (as printed in the paper): √0.0066052 = 0.08127 m/s — a typo.
    sig3(
        natural_convection_velocity(9.8, 3.37e-3, 10.0, 1.0).unwrap(),
        0.813,
    );
    sig3(
        natural_convection_velocity(9.8, 3.37e-5, 10.0, 1.0).unwrap(),
        0.0813,
    );
    // The sign of ΔT does not matter; ΔT = 0 gives 0.
    assert_eq!(
        natural_convection_velocity(9.8, 3.37e-3, -10.0, 1.0).unwrap(),
        natural_convection_velocity(9.8, 3.37e-3, 10.0, 1.0).unwrap()
    );
    assert_eq!(
        natural_convection_velocity(9.8, 3.37e-3, 0.0, 1.0).unwrap(),
        0.0
    );
    // β from the paper's densities: (1.184 − 1.138)/(1.161·15) = 2.64e-3 /K;
    // ideal gas at the film temperature 305 K: 1/305 = 3.28e-3 /K.
    sig3(
        beta_from_densities(1.138, 313.0, 1.184, 298.0).unwrap(),
        2.64e-3,
    );
    let tf = film_temperature(310.0, 300.0).unwrap();
    assert_eq!(tf, 305.0);
    sig3(ideal_gas_beta(tf).unwrap(), 3.28e-3);

    // y+ = 3 at u = 0.81 m/s, L = 1 m, ρ = 1.138, μ = 1.79e-5 (Schlichting):
    // Re = 1.138·0.81/1.79e-5 = 51 496; log10 Re = 4.711773;
    // 2·4.711773 − 0.65 = 8.773546; Cf = 8.773546^−2.3 = 6.7717e-3;
    // τw = ½·6.7717e-3·1.138·0.6561 = 2.5280e-3 Pa; uτ = √(2.5280e-3/1.138) = 0.047132 m/s;
    // y = 3·1.79e-5/(1.138·0.047132) = 1.0012e-3 m, first cell height 2.0024e-3 m.
    // The paper's 3.83e-5 m is 26.1× smaller than y (52.3× smaller than 2y);
    // it would need uτ = 3·1.79e-5/(1.138·3.83e-5) = 1.23 m/s, more than U itself.
    let r = size_first_cell(&input(0.81, 1.0, 3.0, given(1.138, 1.79e-5))).unwrap();
    sig3(r.reynolds, 5.15e4);
    sig3(r.cf, 6.77e-3);
    sig3(r.u_tau, 0.0471);
    sig3(r.wall_distance, 1.00e-3);
    sig3(r.first_cell_height, 2.00e-3);
    sig3(r.wall_distance / 3.83e-5, 26.1);
}

#[test]
fn other_correlations() {
    // Re = 667 590 (worked example):
    // White 0.026·Re^(−1/7) = 0.026/6.7980 = 3.8247e-3; power law 0.058·Re^(−0.2) = 0.058/14.621 = 3.9669e-3.
    let mut i = input(10.0, 1.0, 1.0, given(1.205, 1.805e-5));
    i.correlation = Correlation::White;
    sig3(size_first_cell(&i).unwrap().cf, 3.82e-3);
    i.correlation = Correlation::PowerLaw;
    sig3(size_first_cell(&i).unwrap().cf, 3.97e-3);
    // Blasius is laminar: Re = 667 590 > 5e5 is rejected …
    i.correlation = Correlation::Blasius;
    let e = size_first_cell(&i).unwrap_err();
    assert!(matches!(e, YplusError::ReynoldsOutOfRange { .. }), "{e}");
    // … and at L = 0.5 m (Re = 333 795): 0.664/√333795 = 0.664/577.75 = 1.1493e-3.
    i.length = 0.5;
    sig3(size_first_cell(&i).unwrap().cf, 1.15e-3);
}

#[test]
fn correlation_names() {
    for (s, c) in [
        ("schlichting", Correlation::Schlichting),
        ("white", Correlation::White),
        ("power-law", Correlation::PowerLaw),
        ("blasius", Correlation::Blasius),
    ] {
        assert_eq!(s.parse::<Correlation>().unwrap(), c);
        assert_eq!(c.to_string(), s);
        assert_eq!(serde_json::to_value(c).unwrap(), s);
        let back: Correlation = serde_json::from_value(serde_json::json!(s)).unwrap();
        assert_eq!(back, c);
    }
    assert_eq!(Correlation::default(), Correlation::Schlichting);
    let e = "moody".parse::<Correlation>().unwrap_err();
    assert!(e.to_string().contains("moody"));
}

#[test]
fn invalid_inputs_are_errors_naming_the_input() {
    let ok = input(10.0, 1.0, 1.0, given(1.205, 1.805e-5));
    let cases: Vec<(YplusInput, &str)> = vec![
        (
            YplusInput {
                velocity: -1.0,
                ..ok
            },
            "velocity",
        ),
        (
            YplusInput {
                velocity: 0.0,
                ..ok
            },
            "velocity",
        ),
        (
            YplusInput {
                velocity: f64::NAN,
                ..ok
            },
            "velocity",
        ),
        (
            YplusInput {
                length: f64::INFINITY,
                ..ok
            },
            "length",
        ),
        (YplusInput { yplus: -3.0, ..ok }, "yplus"),
        (
            YplusInput {
                fluid: given(f64::NAN, 1.8e-5),
                ..ok
            },
            "density",
        ),
        (
            YplusInput {
                fluid: given(1.2, -1.8e-5),
                ..ok
            },
            "viscosity",
        ),
        (
            YplusInput {
                fluid: Fluid::air(-5.0),
                ..ok
            },
            "temperature",
        ),
        (
            YplusInput {
                fluid: Fluid::Air {
                    temperature_k: 300.0,
                    pressure_pa: 0.0,
                },
                ..ok
            },
            "pressure_pa",
        ),
    ];
    for (i, name) in cases {
        let e = size_first_cell(&i).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with(name), "{msg:?} should name {name}");
    }
    // Schlichting's upper limit Re < 1e9: U = 1000 m/s, L = 1000 m → Re 6.7e10.
    let e = size_first_cell(&YplusInput {
        velocity: 1000.0,
        length: 1000.0,
        ..ok
    })
    .unwrap_err();
    assert!(matches!(
        e,
        YplusError::ReynoldsOutOfRange {
            correlation: Correlation::Schlichting,
            ..
        }
    ));
    assert!(e.to_string().contains("schlichting"));
    // Its lower limit: 2 log10 Re − 0.65 must be positive (Re > 2.11).
    assert!(Correlation::Schlichting.cf(2.0).is_err());
    assert!(Correlation::Schlichting.cf(2.2).is_ok());
    assert!(Correlation::White.cf(f64::NAN).is_err());
    // Natural-convection inputs.
    assert!(natural_convection_velocity(9.8, -1e-3, 10.0, 1.0).is_err());
    assert!(natural_convection_velocity(9.8, 3e-3, f64::NAN, 1.0).is_err());
    assert!(natural_convection_velocity(0.0, 3e-3, 10.0, 1.0).is_err());
    assert!(ideal_gas_beta(0.0).is_err());
    assert!(beta_from_densities(1.2, 300.0, 1.1, 290.0).is_err()); // hot denser than cold
                                                                   // A first cell as tall as the body: with U = 10 m/s, L = 1 m in air,
                                                                   // 2y = 6.677e-5 m per unit y+, so y+ = 2e4 asks for 1.34 m > L.
    let e = size_first_cell(&YplusInput { yplus: 2e4, ..ok }).unwrap_err();
    assert!(
        matches!(e, YplusError::FirstCellTallerThanLength { .. }),
        "{e}"
    );
    assert!(e.to_string().contains("lower yplus"), "{e}");
    let e = size_first_cell(&YplusInput { yplus: 1e308, ..ok }).unwrap_err();
    assert!(
        e.to_string().contains("6.677167e303 m for y+ = 1.0000e308"),
        "{e}"
    );
    assert!(size_first_cell(&YplusInput { yplus: 1e4, ..ok }).is_ok());
    // Finite inputs whose Reynolds number overflows or vanishes: the four
    // values are shown (it came to `inf` from "density, velocity, length
    // and viscosity" before, naming none of them).
    for (velocity, length, came_to) in [
        (1e308, 137.0, "comes to inf"),
        (1e-300, 1e-300, "comes to 0"),
    ] {
        let out_of_range = YplusInput {
            velocity,
            length,
            ..ok
        };
        let e = size_first_cell(&out_of_range).unwrap_err();
        assert!(matches!(e, YplusError::ReynoldsNotFinite { .. }), "{e}");
        let text = e.to_string();
        assert!(text.contains(came_to), "{text}");
        assert!(text.contains(&format!(" · {velocity:e} · ")), "{text}");
    }
    // Air outside the range of Sutherland's law: 20 (°C typed for K) and
    // 1e308 K (its Reynolds number came to 0).
    for t in [20.0, 1e308, 1901.0] {
        let e = Fluid::air(t).properties().unwrap_err();
        assert!(
            matches!(e, YplusError::AirTemperatureOutOfRange(_)),
            "{t}: {e}"
        );
        assert!(e.to_string().contains("outside 170-1900 K"), "{e}");
    }
    assert!(Fluid::air(170.0).properties().is_ok() && Fluid::air(1900.0).properties().is_ok());
    let r = size_first_cell(&ok).unwrap();
    assert!(yplus_of(&r, -1.0).is_err());
    assert!(yplus_of(&r, f64::NAN).is_err());
}

#[test]
fn description_lists_every_quantity() {
    let r = size_first_cell(&input(10.0, 1.0, 1.0, given(1.205, 1.805e-5))).unwrap();
    let d = describe(&r);
    for needle in [
        "m/s",
        "kg/m^3",
        "Pa s",
        "Reynolds",
        "Cf",
        "tau_w",
        "u_tau",
        "first cell height",
        "3.338583e-5",
        "6.677167e-5",
        "first cell centre",
        "2y",
    ] {
        assert!(d.contains(needle), "missing {needle:?} in\n{d}");
    }
    assert!(d.lines().count() >= 12);
    // Values far from typed ones are printed with an exponent.
    let thin = size_first_cell(&input(10.0, 1.0, 1.0, given(1e-4, 1.805e-5))).unwrap();
    assert!(
        describe(&thin).contains("1.000000e-4 kg/m^3"),
        "{}",
        describe(&thin)
    );
}
