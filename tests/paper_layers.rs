//! The paper's layer mode: the fixed point of its smoothing by hand, the
//! Fig. 3 behaviour (thicker with more steps and a larger step size),
//! refusals, and random shapes staying valid.
mod common;

use archmesh::mesh::{PointTag, QuadMesh};
use archmesh::paper_layers::{add_paper_layers, check, PaperStep};
use archmesh::pipeline::{mesh_field, CoreOptions};
use glam::DVec2;
use proptest::prelude::*;

/// A `w` × `h` grid of unit squares whose bottom side is a wall; the other
/// sides are the frame (left 1, right 2, top 8).
fn walled_grid(w: usize, h: usize) -> QuadMesh {
    let id = |i: usize, j: usize| (j * (w + 1) + i) as u32;
    let mut points = Vec::new();
    let mut tags = Vec::new();
    for j in 0..=h {
        for i in 0..=w {
            points.push(DVec2::new(i as f64, j as f64));
            let mut frame = 0;
            if i == 0 {
                frame |= 1;
            }
            if i == w {
                frame |= 2;
            }
            if j == h {
                frame |= 8;
            }
            tags.push(PointTag {
                frame,
                wall: j == 0,
            });
        }
    }
    let mut quads = Vec::new();
    for j in 0..h {
        for i in 0..w {
            quads.push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    QuadMesh {
        points,
        tags,
        quads,
    }
}

#[test]
fn a_straight_wall_settles_at_equal_rows() {
    // On a straight wall under square cells the area-weighted mean of the
    // quads around a point is the midpoint of its neighbours above and
    // below: ((y₊ − y)(y₊ + y)/2 + (y − y₋)(y + y₋)/2) / (y₊ − y₋) =
    // (y₊ + y₋)/2. So the column relaxes to equal rows: the pillow's new
    // row and the 4 old ones share the height 4, 0.8 each.
    let grid = walled_grid(4, 4);
    let steps = [PaperStep {
        steps: 2000,
        step_size: 0.5,
    }];
    let l = add_paper_layers(&grid, &steps, None, 30.0).expect("layer");
    l.mesh.sanity_check().expect("valid");
    assert_eq!(l.first_layer.len(), 4);
    for t in &l.result.paper {
        approx::assert_relative_eq!(t.mean, 0.8, max_relative = 1e-6);
        approx::assert_relative_eq!(t.min, 0.8, max_relative = 1e-6);
        approx::assert_relative_eq!(t.max, 0.8, max_relative = 1e-6);
    }
    // The wall itself did not move.
    for v in 0..=4u32 {
        approx::assert_relative_eq!(l.mesh.points[v as usize].y, 0.0);
    }
}

#[test]
fn layers_thicken_with_steps_and_step_size() {
    // Paper Fig. 3: the thickness grows with the number of steps and with
    // the step size.
    let field = common::block_with_dome(200, 100);
    let (core, _, _) = mesh_field(field, &CoreOptions::default(), &mut ()).expect("core");
    let thickness = |steps: u32, step_size: f64| {
        let l =
            add_paper_layers(&core, &[PaperStep { steps, step_size }], None, 30.0).expect("layer");
        l.mesh.sanity_check().expect("valid");
        l.result.paper[0].mean
    };
    let (few, many, larger) = (
        thickness(40, 0.002),
        thickness(160, 0.002),
        thickness(160, 0.02),
    );
    assert!(few > 0.0, "{few}");
    assert!(many > 1.5 * few, "{few} -> {many}");
    assert!(larger > 1.5 * many, "{many} -> {larger}");
}

#[test]
fn entry_one_is_the_wall_layer() {
    // Like the occupant's settings (500 × 0.001, then 800 × 0.01), shorter:
    // a thin first layer, a thicker second one.
    let field = common::block_with_dome(200, 100);
    let (core, _, _) = mesh_field(field, &CoreOptions::default(), &mut ()).expect("core");
    let steps = [
        PaperStep {
            steps: 100,
            step_size: 0.002,
        },
        PaperStep {
            steps: 160,
            step_size: 0.02,
        },
    ];
    let l = add_paper_layers(&core, &steps, Some(0.01), 30.0).expect("layers");
    l.mesh.sanity_check().expect("valid");
    let [first, second] = [&l.result.paper[0], &l.result.paper[1]];
    assert!(first.mean < second.mean, "{first:?} {second:?}");
    assert_eq!(l.result.first_height, 0.01, "the target is the report's");
    // The quads on the wall are layer 1 and stand on a wall edge.
    for &(q, [a, b]) in &l.first_layer {
        assert_eq!(l.layer[q as usize], 1);
        assert!(l.mesh.tags[a as usize].wall || l.mesh.tags[a as usize].frame != 0);
        assert!(l.mesh.tags[b as usize].wall || l.mesh.tags[b as usize].frame != 0);
    }
    assert_eq!(l.result.cells, 2 * l.first_layer.len());
}

#[test]
fn bad_paper_steps_name_the_entry() {
    for (steps, step_size, why) in [
        (0, 0.01, "steps"),
        (10_000_000, 0.01, "steps"),
        (600, 0.0, "step size"),
        (600, 1.5, "step size"),
        (600, f64::NAN, "step size"),
    ] {
        let err = check(&[
            PaperStep {
                steps: 10,
                step_size: 0.1,
            },
            PaperStep { steps, step_size },
        ])
        .expect_err("refused");
        let text = err.to_string();
        assert!(
            text.contains("paper_steps[1]") && text.contains(why),
            "{text}"
        );
    }
}

/// Found by the property below: a disc sinking into the ground strip makes
/// a cusp on each side, and in the cusp a layer point's every step is
/// refused (it would fold a quad), so one layer cell keeps zero area. The
/// run is refused with that advice rather than writing the cell. (The
/// property now keeps the disc off the ground; 20 steps of 0.025 fail the
/// same way at such a cusp.)
#[test]
fn a_cusp_at_the_ground_is_refused_with_advice() {
    let (x, y, r) = (53.865486239746005, 28.584910205371592, 20.54728062204397);
    let field = common::field_from_shape(160, 120, |px, py| {
        (px - x).powi(2) + (py - y).powi(2) <= r * r || py < 10.0
    });
    let (core, _, _) = mesh_field(field, &CoreOptions::default(), &mut ()).expect("core");
    let plan = [PaperStep {
        steps: 20,
        step_size: 0.002,
    }];
    let Err(err) = add_paper_layers(&core, &plan, None, 30.0) else {
        panic!("20 steps of 0.002 opened every layer cell on this shape");
    };
    assert!(
        err.to_string()
            .contains("use more steps or a larger step size"),
        "{err}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]
    /// Discs clear of the ground strip by at least 2 px (no cusp, see
    /// above) keep every setting valid.
    #[test]
    fn paper_layers_keep_random_shapes_valid(
        x in 20.0..140.0f64,
        (r, y) in (8.0..25.0f64).prop_flat_map(|r| (Just(r), (r + 12.0)..(r + 80.0))),
        steps in 20u32..120, step_size in 0.002..0.05f64, layers in 1usize..3,
    ) {
        let field = common::field_from_shape(160, 120, |px, py| (px - x).powi(2) + (py - y).powi(2) <= r * r || py < 10.0);
        let (core, _, _) = mesh_field(field, &CoreOptions::default(), &mut ()).expect("core");
        let plan = vec![PaperStep { steps, step_size }; layers];
        let l = add_paper_layers(&core, &plan, None, 30.0).map_err(|e| TestCaseError::fail(e.to_string()))?;
        l.mesh.sanity_check().map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(l.result.cells, layers * l.first_layer.len());
        for t in &l.result.paper {
            prop_assert!(t.min > 0.0 && t.mean >= t.min && t.max >= t.mean);
        }
    }
}
