//! Image bytes → decode → field → the core pipeline → two boundary layers
//! → the far-field extension → sanity checks after each → quality,
//! patches and every writer into memory. Errors are expected (a stack that
//! does not fit, a solid on a side to extend); any panic, or a mesh that a
//! stage returns but that fails its invariants, is a finding.
#![no_main]

use archmesh::field::{field_from_image, FieldOptions};
use archmesh::pipeline::{mesh_field, CoreOptions};
use libfuzzer_sys::fuzz_target;
use std::io::Cursor;

/// Small images only: the fuzzer looks for crashes, not for big meshes.
const MAX_SIDE: u32 = 64;

fuzz_target!(|data: &[u8]| {
    let Ok(reader) = image::ImageReader::new(Cursor::new(data)).with_guessed_format() else {
        return;
    };
    let mut reader = reader;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(64 << 20);
    reader.limits(limits);
    let Ok(img) = reader.decode() else { return };
    let opts = FieldOptions {
        pixel_size: 0.1,
        ..Default::default()
    };
    let Ok(field) = field_from_image(&img, &opts, std::path::Path::new("fuzz.png")) else {
        return;
    };
    let core = CoreOptions {
        max_cells: 60_000,
        ..Default::default()
    };
    let Ok((mut mesh, _, _)) = mesh_field(field, &core, &mut ()) else {
        return;
    };
    if let Err(defect) = mesh.sanity_check() {
        panic!("mesh_field returned an invalid mesh: {defect}");
    }
    let layers = archmesh::layers::LayerOptions {
        first_height: Some(0.005),
        layers: 2,
        ..Default::default()
    };
    if let Ok(l) = archmesh::layers::add_layers(&mesh, 0.005, &layers) {
        if let Err(defect) = l.mesh.sanity_check() {
            panic!("add_layers returned an invalid mesh: {defect}");
        }
        mesh = l.mesh;
    }
    let ground = [archmesh::mesh::Side::Bottom];
    if let Ok((m, _)) = archmesh::extend::extend(&mesh, &Default::default(), &ground) {
        if let Err(defect) = m.sanity_check() {
            panic!("extend returned an invalid mesh: {defect}");
        }
        mesh = m;
    }
    let quality = archmesh::quality::mesh_quality_with(
        &mesh.points,
        &mesh.quads,
        &archmesh::quality::QualityOptions::default(),
    );
    let patches = archmesh::patches::assign(&mesh, &Default::default(), None);
    let model = archmesh::output::to_model(mesh, &patches, quality.per_cell, Vec::new());
    let faces = model.validate().expect("a valid mesh gives a valid writer model");
    let mut sink = Vec::new();
    let fluent = archmesh_writers::fluent::FluentOptions {
        encoding: archmesh_writers::fluent::FluentEncoding::Ascii,
        comment: "fuzz".into(),
    };
    archmesh_writers::fluent::write_fluent(&faces, &fluent, &mut sink).expect("fluent");
    for name in archmesh_writers::foam::POLYMESH_FILES {
        archmesh_writers::foam::write_polymesh_file(&faces, name, 0.01, &mut sink).expect("foam");
    }
    archmesh_writers::vtk::write_vtu(&faces, &mut sink).expect("vtu");
});
