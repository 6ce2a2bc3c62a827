//! Benchmark: time of validate and of each writer on a large grid.
//! `cargo bench -p archmesh-writers --bench throughput` (ARCHMESH_BENCH_N
//! sets the grid side, default 1414, about 2 million quads).
#[path = "../tests/common/mod.rs"]
mod common;

use archmesh_writers::fluent::{write_fluent, FluentEncoding, FluentOptions};
use archmesh_writers::{foam, vtk};
use std::io::{self, Write};
use std::time::Instant;

/// Counts bytes, discards them: measures formatting, not the disk.
struct Sink(usize);

impl Write for Sink {
    fn write(&mut self, b: &[u8]) -> io::Result<usize> {
        self.0 += b.len();
        Ok(b.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

fn timed(label: &str, f: impl FnOnce(&mut Sink) -> io::Result<()>) {
    let mut s = Sink(0);
    let t = Instant::now();
    f(&mut s).expect("write");
    let dt = t.elapsed().as_secs_f64();
    println!(
        "{label:24} {:8.3} s {:8.1} MB {:7.1} MB/s",
        dt,
        s.0 as f64 / 1e6,
        s.0 as f64 / 1e6 / dt
    );
}

fn main() {
    let n: usize = std::env::var("ARCHMESH_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1414);
    let mut rng = common::Rng(1);
    let mut m = common::grid(
        n,
        n,
        1e-3,
        0.2,
        &mut rng,
        &|_, _| true,
        &mut |side, _, _| side as u32,
        &mut |_, _| 0,
    );
    m.patches = ["a", "b", "c", "d"]
        .iter()
        .map(|name| archmesh_writers::Patch {
            name: name.to_string(),
            kind: archmesh_writers::PatchKind::Wall,
        })
        .collect();
    m.zones = vec![archmesh_writers::CellZone {
        name: "fluid".into(),
    }];
    m.cell_fields = vec![archmesh_writers::CellField {
        name: "q".into(),
        values: vec![0.5; m.cells.len()],
    }];
    println!("{} cells, {} points", m.cells.len(), m.points.len());
    let t = Instant::now();
    let fm = m.validate().expect("valid");
    println!(
        "validate                 {:8.3} s",
        t.elapsed().as_secs_f64()
    );
    let ascii = FluentOptions::default();
    let binary = FluentOptions {
        encoding: FluentEncoding::Binary,
        ..Default::default()
    };
    timed("fluent ascii", |w| write_fluent(&fm, &ascii, w));
    timed("fluent binary", |w| write_fluent(&fm, &binary, w));
    for name in foam::POLYMESH_FILES {
        timed(&format!("foam {name}"), |w| {
            foam::write_polymesh_file(&fm, name, 1e-3, w)
        });
    }
    timed("vtu", |w| vtk::write_vtu(&fm, w));
    timed("legacy vtk", |w| vtk::write_legacy_vtk(&fm, w));
    timed("boundary vtu", |w| vtk::write_boundary_vtu(&fm, w));
}
