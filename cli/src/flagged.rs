//! The library's typed failures named by the flag a value came from: the library says what a
//! value should be ([`tnvs::Error::Invalid`], naming its [`Quantity`]) and knows no flags, so
//! the CLI puts the flag in front (`--ior: expected a refractive index in [1, 5] …`). Every
//! value a flag gives is checked through [`Flagged::flagged`] where its job is built.

use tnvs::error::Quantity;

/// The flag of the command line that gives a quantity; `None` for one no flag gives.
pub fn flag_of(q: Quantity) -> Option<&'static str> {
    Some(match q {
        Quantity::Ior => "--ior",
        Quantity::Exposure => "--exposure",
        Quantity::FieldOfView => "--fov",
        Quantity::SamplesPerPixel => "--spp",
        Quantity::Elevation => "--elevation",
        _ => return None,
    })
}

/// A library result turned into the CLI's, with the flag named.
pub trait Flagged<T> {
    fn flagged(self) -> anyhow::Result<T>;
}

impl<T> Flagged<T> for tnvs::Result<T> {
    fn flagged(self) -> anyhow::Result<T> {
        self.map_err(|e| {
            let flag = match &e {
                tnvs::Error::Invalid { what, .. } => flag_of(*what),
                _ => None,
            };
            match flag {
                Some(flag) => anyhow::Error::new(e).context(flag),
                None => e.into(),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tnvs::quantity::{Exposure, Ior};

    #[test]
    fn an_invalid_value_is_named_by_its_flag() {
        let e = Ior::new(9.0).flagged().unwrap_err();
        assert_eq!(
            tnvs::error::chain_text(&e),
            "--ior: expected a refractive index in [1, 5] (glass ≈ 1.5), got 9"
        );
        let e = Exposure::new(-1.0).flagged().unwrap_err();
        assert!(format!("{e:#}").starts_with("--exposure: expected a positive factor"));
        assert_eq!(Ior::new(1.5).flagged().unwrap().get(), 1.5);
    }
}
