//! Structure of the binary Fluent file: every binary section has the right
//! header, byte count and trailer, and decodes to the same data as ASCII.
mod common;

use archmesh_writers::fluent::{write_fluent, FluentEncoding, FluentOptions};

/// One parsed binary section: (section id, header fields, payload bytes).
type Section = (u32, Vec<u64>, Vec<u8>);

fn find(hay: &[u8], needle: &[u8], from: usize) -> Option<usize> {
    hay[from..]
        .windows(needle.len())
        .position(|w| w == needle)
        .map(|p| p + from)
}

/// Parses `(ID (h0 h1 ...)\n(` DATA `)\nEnd of Binary Section   ID)\n`, where
/// DATA has `(last - first + 1) · per_item` bytes.
fn binary_sections(bytes: &[u8]) -> Vec<Section> {
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(start) = find(bytes, b"\n(", at) {
        let head_end = match find(bytes, b")", start) {
            Some(e) => e,
            None => break,
        };
        let head = std::str::from_utf8(&bytes[start + 2..head_end]).unwrap_or("");
        let (id, rest) = head.split_once(" (").unwrap_or(("", ""));
        let id: u32 = id.parse().unwrap_or(0);
        if id != 3010 && id != 2013 {
            at = start + 1;
            continue;
        }
        let fields: Vec<u64> = rest
            .split(' ')
            .map(|h| u64::from_str_radix(h, 16).expect("hex header"))
            .collect();
        let count = (fields[2] - fields[1] + 1) as usize;
        // Both happen to be 16 bytes: a node is 2 f64, a face 4 i32.
        let per_item = 16;
        assert_eq!(
            &bytes[head_end..head_end + 3],
            b")\n(",
            "section {id} opening"
        );
        let data_start = head_end + 3;
        let data_end = data_start + count * per_item;
        let trailer = format!(")\nEnd of Binary Section   {id})\n");
        assert_eq!(
            &bytes[data_end..data_end + trailer.len()],
            trailer.as_bytes(),
            "section {id} trailer after {} bytes",
            count * per_item
        );
        out.push((id, fields, bytes[data_start..data_end].to_vec()));
        at = data_end + trailer.len() - 1;
    }
    out
}

#[test]
fn binary_sections_round_trip() {
    let m = common::jittered_grid();
    let fm = m.validate().expect("valid");
    let mut bin = Vec::new();
    let opts = FluentOptions {
        encoding: FluentEncoding::Binary,
        comment: String::new(),
    };
    write_fluent(&fm, &opts, &mut bin).expect("write");
    let sections = binary_sections(&bin);
    let nodes: Vec<_> = sections.iter().filter(|s| s.0 == 3010).collect();
    assert_eq!(nodes.len(), 1);
    let (_, h, data) = nodes[0];
    assert_eq!(h, &vec![1, 1, m.points.len() as u64, 1, 2]);
    for (k, p) in m.points.iter().enumerate() {
        let x = f64::from_le_bytes(data[16 * k..16 * k + 8].try_into().unwrap());
        let y = f64::from_le_bytes(data[16 * k + 8..16 * k + 16].try_into().unwrap());
        assert_eq!([x, y], *p);
    }
    // Face zones: interior + 4 patches, contiguous ids 1..=F covering every face.
    let faces: Vec<_> = sections.iter().filter(|s| s.0 == 2013).collect();
    assert_eq!(faces.len(), 5);
    let mut next = 1;
    let mut decoded = Vec::new();
    for (_, h, data) in &faces {
        assert_eq!(h[1], next);
        next = h[2] + 1;
        assert_eq!(h[4], 2, "linear faces");
        for q in data.chunks_exact(16) {
            let v: Vec<u32> = q
                .chunks_exact(4)
                .map(|b| u32::from_le_bytes(b.try_into().unwrap()))
                .collect();
            decoded.push(v);
        }
    }
    assert_eq!(next as usize - 1, fm.faces().len());
    for (f, v) in fm.faces().iter().zip(&decoded) {
        let want = [
            f.nodes[0] + 1,
            f.nodes[1] + 1,
            f.owner + 1,
            f.neighbour_cell().map_or(0, |n| n + 1),
        ];
        assert_eq!(v.as_slice(), &want);
    }
    // The ASCII headers outside the binary sections match the ASCII file's.
    let text = String::from_utf8_lossy(&bin);
    assert!(text.starts_with("(0 \"\")\n(2 2)\n(10 (0 1 "));
    assert!(text.contains("(45 (3 fluid upstream)())"));
}
