//! Mesh files: reading Wavefront OBJ, PLY (ASCII and binary, either byte order) and OFF;
//! writing PLY, OBJ and binary glTF (`.glb`, a clear-glass material), atomically. Polygons are split into triangle fans; vertex normals come from the file when it has
//! one per vertex, else they are computed (area-weighted). The mesh is then centred on its
//! bounding-box centre and scaled so the farthest vertex is at distance 1 (docs/design.md "Frames").

use super::mesh::Mesh;
use anyhow::{bail, ensure, Context, Result};
use glam::Vec3;
use std::path::Path;

/// Reads the mesh at `path`, by extension (`.obj`, `.ply`, `.off`), normalised.
pub fn read_mesh(path: &Path) -> Result<Mesh> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let mut mesh = match ext.as_str() {
        "obj" => parse_obj(&String::from_utf8_lossy(&bytes)),
        "ply" => parse_ply(&bytes),
        "off" => parse_off(&String::from_utf8_lossy(&bytes)),
        _ => bail!("expected a mesh file ending in .obj, .ply or .off"),
    }
    .with_context(|| format!("{}: not a readable mesh", path.display()))?;
    ensure!(
        !mesh.triangles.is_empty(),
        "{}: the mesh has no faces",
        path.display()
    );
    let n = mesh.positions.len() as u32;
    ensure!(
        mesh.triangles.iter().flatten().all(|&i| i < n),
        "{}: a face refers to a vertex that does not exist",
        path.display()
    );
    ensure!(
        mesh.positions.iter().all(|p| p.is_finite()),
        "{}: a vertex is not finite",
        path.display()
    );
    if mesh.normals.len() != mesh.positions.len()
        || mesh
            .normals
            .iter()
            .any(|n| !n.is_finite() || n.length_squared() < 1e-12)
    {
        mesh.compute_vertex_normals();
    } else {
        mesh.normals.iter_mut().for_each(|n| *n = n.normalize());
    }
    mesh.normalise_to_unit_sphere();
    Ok(mesh)
}

/// Writes `mesh` as a binary little-endian PLY with vertex normals (what `tnvs-synth mesh`
/// exports for other renderers), atomically.
pub fn write_ply(path: &Path, mesh: &Mesh) -> Result<()> {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by tnvs\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.positions.len(),
        mesh.triangles.len()
    )
    .into_bytes();
    for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
        for v in [p.x, p.y, p.z, n.x, n.y, n.z] {
            b.extend(v.to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        b.push(3);
        for i in t {
            b.extend((*i as i32).to_le_bytes());
        }
    }
    crate::atomic::write_atomically(path, |tmp| Ok(std::fs::write(tmp, &b)?))
}

/// Writes `mesh` as a Wavefront OBJ with vertex normals, atomically.
pub fn write_obj(path: &Path, mesh: &Mesh) -> Result<()> {
    use std::fmt::Write;
    let mut s =
        String::from("# written by tnvs: +Y up, world units (the orbit's centre at the origin)\n");
    for p in &mesh.positions {
        let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
    }
    for n in &mesh.normals {
        let _ = writeln!(s, "vn {} {} {}", n.x, n.y, n.z);
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| i + 1);
        let _ = writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}");
    }
    crate::atomic::write_atomically(path, |tmp| Ok(std::fs::write(tmp, s.as_bytes())?))
}

/// Writes `mesh` as binary glTF 2.0 (`.glb`): one mesh of positions, normals and indices,
/// with a clear-glass material (`KHR_materials_transmission` 1, `KHR_materials_ior` `ior`,
/// roughness 0), so a glTF viewer or Blender shows it as glass. Atomically.
pub fn write_glb(path: &Path, mesh: &Mesh, ior: f32) -> Result<()> {
    let (lo, hi) = mesh.bounds();
    let n = mesh.positions.len();
    let mut bin: Vec<u8> = Vec::with_capacity(n * 24 + mesh.triangles.len() * 12);
    for p in &mesh.positions {
        bin.extend([p.x, p.y, p.z].iter().flat_map(|v| v.to_le_bytes()));
    }
    for q in &mesh.normals {
        bin.extend([q.x, q.y, q.z].iter().flat_map(|v| v.to_le_bytes()));
    }
    let index_offset = bin.len();
    for t in &mesh.triangles {
        bin.extend(t.iter().flat_map(|i| i.to_le_bytes()));
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let json = serde_json::json!({
        "asset": { "version": "2.0", "generator": "tnvs" },
        "extensionsUsed": ["KHR_materials_transmission", "KHR_materials_ior"],
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "glass" }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0, "NORMAL": 1 }, "indices": 2, "material": 0, "mode": 4 }] }],
        "materials": [{
            "name": "clear glass",
            "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.0 },
            "extensions": { "KHR_materials_transmission": { "transmissionFactor": 1.0 }, "KHR_materials_ior": { "ior": ior } }
        }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": n * 12, "target": 34962 },
            { "buffer": 0, "byteOffset": n * 12, "byteLength": n * 12, "target": 34962 },
            { "buffer": 0, "byteOffset": index_offset, "byteLength": mesh.triangles.len() * 12, "target": 34963 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3", "min": [lo.x, lo.y, lo.z], "max": [hi.x, hi.y, hi.z] },
            { "bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3" },
            { "bufferView": 2, "componentType": 5125, "count": mesh.triangles.len() * 3, "type": "SCALAR" }
        ]
    });
    let mut text = serde_json::to_vec(&json)?;
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((text.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(&text);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(&bin);
    crate::atomic::write_atomically(path, |tmp| Ok(std::fs::write(tmp, &out)?))
}

fn fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..poly.len().saturating_sub(1) {
        out.push([poly[0], poly[k], poly[k + 1]]);
    }
}

fn parse_obj(text: &str) -> Result<Mesh> {
    let mut m = Mesh::default();
    let mut normals = Vec::new();
    for (line_no, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        let nums = |it: std::str::SplitWhitespace| -> Result<Vec<f32>> {
            it.take(3)
                .map(|s| {
                    s.parse::<f32>()
                        .with_context(|| format!("line {}: bad number {s:?}", line_no + 1))
                })
                .collect()
        };
        match it.next() {
            Some("v") => {
                let v = nums(it)?;
                ensure!(v.len() == 3, "line {}: a vertex needs x y z", line_no + 1);
                m.positions.push(Vec3::new(v[0], v[1], v[2]));
            }
            Some("vn") => {
                let v = nums(it)?;
                ensure!(v.len() == 3, "line {}: a normal needs x y z", line_no + 1);
                normals.push(Vec3::new(v[0], v[1], v[2]));
            }
            Some("f") => {
                let n = m.positions.len() as i64;
                let poly: Vec<u32> = it
                    .map(|tok| {
                        let i: i64 = tok
                            .split('/')
                            .next()
                            .unwrap_or("")
                            .parse()
                            .with_context(|| format!("line {}: bad index {tok:?}", line_no + 1))?;
                        // OBJ indices are 1-based; negative ones count back from the end.
                        let i = if i < 0 { n + i } else { i - 1 };
                        ensure!(
                            (0..n).contains(&i),
                            "line {}: index {tok} out of range",
                            line_no + 1
                        );
                        Ok(i as u32)
                    })
                    .collect::<Result<_>>()?;
                fan(&poly, &mut m.triangles);
            }
            _ => {}
        }
    }
    // Per-vertex normals only when the file has exactly one per vertex.
    if normals.len() == m.positions.len() {
        m.normals = normals;
    }
    Ok(m)
}

fn parse_off(text: &str) -> Result<Mesh> {
    let mut tokens = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .flat_map(str::split_whitespace);
    let head = tokens.next().context("empty file")?;
    ensure!(
        head.ends_with("OFF"),
        "expected the OFF header, got {head:?}"
    );
    let mut next = |what: &str| -> Result<f64> {
        tokens
            .next()
            .with_context(|| format!("file ends before {what}"))?
            .parse()
            .with_context(|| format!("bad {what}"))
    };
    let (nv, nf) = (
        next("the vertex count")? as usize,
        next("the face count")? as usize,
    );
    next("the edge count")?;
    ensure!(
        nv <= 50_000_000 && nf <= 50_000_000,
        "{nv} vertices, {nf} faces: larger than this reader accepts"
    );
    let mut m = Mesh::default();
    for _ in 0..nv {
        m.positions.push(Vec3::new(
            next("a vertex")? as f32,
            next("a vertex")? as f32,
            next("a vertex")? as f32,
        ));
    }
    for _ in 0..nf {
        let k = next("a face size")? as usize;
        let poly: Vec<u32> = (0..k)
            .map(|_| next("a face index").map(|i| i as u32))
            .collect::<Result<_>>()?;
        fan(&poly, &mut m.triangles);
    }
    Ok(m)
}

/// Scalar types of PLY properties and their sizes.
fn ply_size(t: &str) -> Result<usize> {
    Ok(match t {
        "char" | "uchar" | "int8" | "uint8" => 1,
        "short" | "ushort" | "int16" | "uint16" => 2,
        "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
        "double" | "float64" => 8,
        _ => bail!("unknown PLY property type {t:?}"),
    })
}

fn ply_read(t: &str, b: &[u8], big: bool) -> f64 {
    macro_rules! rd {
        ($ty:ty) => {{
            let a = b.try_into().unwrap();
            (if big {
                <$ty>::from_be_bytes(a)
            } else {
                <$ty>::from_le_bytes(a)
            }) as f64
        }};
    }
    match t {
        "char" | "int8" => b[0] as i8 as f64,
        "uchar" | "uint8" => b[0] as f64,
        "short" | "int16" => rd!(i16),
        "ushort" | "uint16" => rd!(u16),
        "int" | "int32" => rd!(i32),
        "uint" | "uint32" => rd!(u32),
        "float" | "float32" => rd!(f32),
        _ => rd!(f64),
    }
}

enum Prop {
    Scalar(String, String),
    List(String, String, String),
}

fn parse_ply(bytes: &[u8]) -> Result<Mesh> {
    let end = bytes
        .windows(10)
        .position(|w| w == b"end_header")
        .context("no end_header")?;
    let header = std::str::from_utf8(&bytes[..end]).context("the header is not text")?;
    // The body starts after the newline that ends the end_header line.
    let nl = bytes[end..]
        .iter()
        .position(|&b| b == b'\n')
        .context("no newline after end_header")?;
    let body = &bytes[end + nl + 1..];
    let mut format = "";
    let mut elements: Vec<(String, usize, Vec<Prop>)> = Vec::new();
    for line in header.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", f, ..] => format = f,
            ["element", name, n] => elements.push((
                name.to_string(),
                n.parse().context("bad element count")?,
                Vec::new(),
            )),
            ["property", "list", c, i, name] => elements
                .last_mut()
                .context("property before element")?
                .2
                .push(Prop::List(c.to_string(), i.to_string(), name.to_string())),
            ["property", t, name] => elements
                .last_mut()
                .context("property before element")?
                .2
                .push(Prop::Scalar(t.to_string(), name.to_string())),
            _ => {}
        }
    }
    ensure!(
        matches!(
            format,
            "ascii" | "binary_little_endian" | "binary_big_endian"
        ),
        "unknown PLY format {format:?}"
    );
    let big = format == "binary_big_endian";
    let mut m = Mesh::default();
    let mut normals = Vec::new();
    let mut text = if format == "ascii" {
        Some(
            std::str::from_utf8(body)
                .context("ASCII body is not text")?
                .split_whitespace(),
        )
    } else {
        None
    };
    let mut pos = 0usize;
    let mut scalar = |t: &str| -> Result<f64> {
        if let Some(it) = text.as_mut() {
            return it
                .next()
                .context("file ends early")?
                .parse::<f64>()
                .context("bad number");
        }
        let n = ply_size(t)?;
        ensure!(pos + n <= body.len(), "file ends early");
        let v = ply_read(t, &body[pos..pos + n], big);
        pos += n;
        Ok(v)
    };
    for (name, count, props) in &elements {
        ensure!(
            *count <= 50_000_000,
            "{count} {name}s: larger than this reader accepts"
        );
        for _ in 0..*count {
            let mut v = [0.0f64; 6];
            let mut poly = Vec::new();
            for p in props {
                match p {
                    Prop::Scalar(t, pname) => {
                        let x = scalar(t)?;
                        if let Some(k) = ["x", "y", "z", "nx", "ny", "nz"]
                            .iter()
                            .position(|n| n == pname)
                        {
                            v[k] = x;
                        }
                    }
                    Prop::List(ct, it, pname) => {
                        let k = scalar(ct)? as usize;
                        for _ in 0..k {
                            let i = scalar(it)?;
                            if pname == "vertex_indices" || pname == "vertex_index" {
                                poly.push(i as u32);
                            }
                        }
                    }
                }
            }
            if name == "vertex" {
                m.positions
                    .push(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32));
                if props
                    .iter()
                    .any(|p| matches!(p, Prop::Scalar(_, n) if n == "nx"))
                {
                    normals.push(Vec3::new(v[3] as f32, v[4] as f32, v[5] as f32));
                }
            } else if name == "face" {
                fan(&poly, &mut m.triangles);
            }
        }
    }
    if normals.len() == m.positions.len() {
        m.normals = normals;
    }
    Ok(m)
}

#[cfg(test)]
mod tests;
