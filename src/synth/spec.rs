//! The `--shape` argument: `sphere` (the analytic unit sphere), `<family>:<seed>` (a
//! procedural shape, see [`super::families`]) or the path of a mesh file (OBJ, PLY, OFF).

use super::families::{family_mesh, FAMILIES};
use crate::trace::bvh::MeshShape;
use crate::trace::meshio::read_mesh;
use crate::trace::shape::{Shape, UnitSphere};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// A parsed `--shape`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ShapeSpec {
    Sphere,
    Family { name: String, seed: u64 },
    File(PathBuf),
}

impl ShapeSpec {
    /// Parses `s`; anything that is not `sphere` or `<family>:<seed>` is a file path.
    pub fn parse(s: &str) -> Result<Self> {
        if s == "sphere" {
            return Ok(ShapeSpec::Sphere);
        }
        if let Some((name, seed)) = s.split_once(':') {
            if FAMILIES.contains(&name) {
                let seed = seed
                    .parse()
                    .with_context(|| format!("{s}: expected {name}:<seed> with an integer seed"))?;
                return Ok(ShapeSpec::Family {
                    name: name.to_string(),
                    seed,
                });
            }
        }
        Ok(ShapeSpec::File(PathBuf::from(s)))
    }

    /// Builds the shape (meshing or reading it, and its BVH).
    pub fn build(&self) -> Result<Box<dyn Shape>> {
        Ok(match self {
            ShapeSpec::Sphere => Box::new(UnitSphere),
            ShapeSpec::Family { name, seed } => Box::new(MeshShape::new(family_mesh(name, *seed)?)),
            ShapeSpec::File(p) => Box::new(MeshShape::new(read_mesh(p).with_context(|| {
                format!(
                    "expected sphere, <family>:<seed> with family one of {}, or a mesh file",
                    FAMILIES.join(", ")
                )
            })?)),
        })
    }
}

impl std::fmt::Display for ShapeSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ShapeSpec::Sphere => write!(f, "sphere"),
            ShapeSpec::Family { name, seed } => write!(f, "{name}:{seed}"),
            ShapeSpec::File(p) => write!(f, "{}", p.display()),
        }
    }
}
