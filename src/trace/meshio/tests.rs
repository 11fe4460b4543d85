//! Tests of `src/trace/meshio.rs`.

use super::*;

const TETRA: [[f32; 3]; 4] = [
    [1.0, 1.0, 1.0],
    [1.0, -1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
];
const FACES: [[u32; 3]; 4] = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];

fn check(m: &Mesh) {
    assert_eq!(m.positions.len(), 4);
    assert_eq!(m.triangles.len(), 4);
    assert_eq!(m.open_edges(), 0);
    assert!(m.positions.iter().all(|p| (p.length() - 1.0).abs() < 1e-5));
    // Normals computed (none in the files) and pointing out.
    assert!(m
        .positions
        .iter()
        .zip(&m.normals)
        .all(|(p, n)| p.dot(*n) > 0.9));
}

#[test]
fn reads_obj_off_and_ply_in_every_encoding() {
    let dir = tempfile::tempdir().unwrap();
    let obj: String = TETRA
        .iter()
        .map(|v| format!("v {} {} {}\n", v[0], v[1], v[2]))
        .chain(
            FACES
                .iter()
                .map(|f| format!("f {}/1 {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1)),
        )
        .collect();
    std::fs::write(dir.path().join("t.obj"), obj).unwrap();
    check(&read_mesh(&dir.path().join("t.obj")).unwrap());
    let off: String = std::iter::once("OFF\n4 4 6\n".to_string())
        .chain(
            TETRA
                .iter()
                .map(|v| format!("{} {} {}\n", v[0], v[1], v[2])),
        )
        .chain(
            FACES
                .iter()
                .map(|f| format!("3 {} {} {}\n", f[0], f[1], f[2])),
        )
        .collect();
    std::fs::write(dir.path().join("t.off"), off).unwrap();
    check(&read_mesh(&dir.path().join("t.off")).unwrap());
    for format in ["ascii", "binary_little_endian", "binary_big_endian"] {
        let mut b = format!("ply\nformat {format} 1.0\ncomment test\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n").into_bytes();
        let big = format.ends_with("big_endian");
        for v in TETRA {
            if format == "ascii" {
                b.extend(format!("{} {} {}\n", v[0], v[1], v[2]).bytes());
            } else {
                for c in v {
                    b.extend(if big {
                        c.to_be_bytes()
                    } else {
                        c.to_le_bytes()
                    });
                }
            }
        }
        for f in FACES {
            if format == "ascii" {
                b.extend(format!("3 {} {} {}\n", f[0], f[1], f[2]).bytes());
            } else {
                b.push(3);
                for i in f {
                    b.extend(if big {
                        (i as i32).to_be_bytes()
                    } else {
                        (i as i32).to_le_bytes()
                    });
                }
            }
        }
        let p = dir.path().join(format!("t_{format}.ply"));
        std::fs::write(&p, b).unwrap();
        check(&read_mesh(&p).unwrap());
    }
}

#[test]
fn written_ply_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let m = crate::synth::families::family_mesh("torus", 3).unwrap();
    let p = dir.path().join("torus.ply");
    write_ply(&p, &m).unwrap();
    let back = read_mesh(&p).unwrap();
    assert_eq!(back.triangles, m.triangles);
    let worst = back
        .positions
        .iter()
        .zip(&m.positions)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f32::max);
    assert!(worst < 1e-5, "{worst}");
}

#[test]
fn bad_files_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad_index.obj");
    std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
    let e = format!("{:#}", read_mesh(&p).unwrap_err());
    assert!(
        e.contains("bad_index.obj") && e.contains("out of range"),
        "{e}"
    );
    let p = dir.path().join("truncated.ply");
    std::fs::write(
        &p,
        "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x00",
    )
    .unwrap();
    let e = format!("{:#}", read_mesh(&p).unwrap_err());
    assert!(
        e.contains("truncated.ply") && e.contains("ends early"),
        "{e}"
    );
    let e = format!("{:#}", read_mesh(&dir.path().join("x.stl")).unwrap_err());
    assert!(e.contains("x.stl"), "{e}");
}
