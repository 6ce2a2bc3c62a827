//! Writes the test meshes in every format to `$ARCHMESH_OUT_DIR/{two_quads,
//! grid}` for inspection with external tools (`scripts/check_formats.py`,
//! checkMesh, ParaView). Does nothing when the variable is unset.
mod common;

#[test]
fn write_sample_dirs() {
    let Some(out) = std::env::var_os("ARCHMESH_OUT_DIR") else {
        println!("ARCHMESH_OUT_DIR not set; nothing written");
        return;
    };
    let out = std::path::PathBuf::from(out);
    common::write_all(&common::two_quads(), &out.join("two_quads"), 0.1);
    common::write_all(&common::jittered_grid(), &out.join("grid"), 0.05);
}
