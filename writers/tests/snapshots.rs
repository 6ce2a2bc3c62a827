//! Snapshots of every text format for the two-quad mesh.
mod common;

use archmesh_writers::fluent::{write_fluent, FluentOptions};
use archmesh_writers::foam;

fn text(f: impl FnOnce(&mut Vec<u8>) -> std::io::Result<()>) -> String {
    let mut buf = Vec::new();
    f(&mut buf).expect("write to Vec");
    String::from_utf8(buf).expect("utf-8")
}

#[test]
fn fluent_ascii_two_quads() {
    let m = common::two_quads();
    let fm = m.validate().expect("valid");
    let opts = FluentOptions {
        comment: "two unit quads side by side".into(),
        ..Default::default()
    };
    insta::assert_snapshot!(text(|w| write_fluent(&fm, &opts, w)));
}

#[test]
fn polymesh_two_quads() {
    let m = common::two_quads();
    let fm = m.validate().expect("valid");
    for name in foam::POLYMESH_FILES {
        let s = text(|w| foam::write_polymesh_file(&fm, name, 0.1, w));
        insta::assert_snapshot!(format!("polymesh_{name}"), s);
    }
}

/// The comment cannot escape a quote or hold a control character: the
/// section would end early, or a reader meet a NUL or a line break in it.
#[test]
fn fluent_comment_is_one_clean_line() {
    let m = common::two_quads();
    let fm = m.validate().expect("valid");
    let opts = FluentOptions {
        comment: "a \"tower\"\nwith\0a\ttab\r".into(),
        ..Default::default()
    };
    let out = text(|w| write_fluent(&fm, &opts, w));
    let first = out.lines().next().expect("a first line");
    assert_eq!(first, "(0 \"a 'tower' with a tab \")");
}
