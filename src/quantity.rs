//! The scalar quantities checked once where they enter, each a type with a private field:
//! a refractive index ([`Ior`]), a linear exposure factor ([`Exposure`]), a horizontal field
//! of view ([`FieldOfView`]) and samples per pixel of a traced frame ([`SamplesPerPixel`]).
//! Only `new` builds one, so a value held in one of these has been checked, and nothing
//! downstream checks it again. An out-of-range value is an [`Error::Invalid`] naming its
//! [`Quantity`]; the message says what is expected and leaves it to the caller to say where
//! the value came from (the CLI names its flag).

use crate::error::{Error, Quantity, Result};
use std::fmt;

/// A refractive index in [1, 5].
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct Ior(f32);

impl Ior {
    /// The index of the paper's dataset (and the default): 1.4723, borosilicate glass.
    pub const DEFAULT: Ior = Ior(1.4723);

    pub fn new(ior: f32) -> Result<Ior> {
        if ior.is_finite() && (1.0..=5.0).contains(&ior) {
            Ok(Ior(ior))
        } else {
            Err(Error::invalid(
                Quantity::Ior,
                "a refractive index in [1, 5] (glass ≈ 1.5)",
                ior,
            ))
        }
    }

    pub const fn get(self) -> f32 {
        self.0
    }
}

impl Default for Ior {
    fn default() -> Ior {
        Ior::DEFAULT
    }
}

/// A linear exposure factor in (0, `Exposure::MAX`].
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct Exposure(f32);

impl Exposure {
    /// The largest factor accepted (given, or computed from a photo).
    pub(crate) const MAX: f32 = 1e6;
    /// No change.
    pub const ONE: Exposure = Exposure(1.0);

    pub fn new(exposure: f32) -> Result<Exposure> {
        if exposure.is_finite() && exposure > 0.0 && exposure <= Exposure::MAX {
            Ok(Exposure(exposure))
        } else {
            Err(Error::invalid(
                Quantity::Exposure,
                format!(
                    "a positive factor up to {:e} (a linear exposure)",
                    Exposure::MAX
                ),
                exposure,
            ))
        }
    }

    pub const fn get(self) -> f32 {
        self.0
    }
}

impl Default for Exposure {
    fn default() -> Exposure {
        Exposure::ONE
    }
}

/// A horizontal field of view in (0, 179) degrees.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct FieldOfView(f32);

impl FieldOfView {
    /// The paper's dataset camera (and the default): 63.4149°.
    pub const DEFAULT: FieldOfView = FieldOfView(63.4149);

    pub fn new(degrees: f32) -> Result<FieldOfView> {
        if degrees.is_finite() && degrees > 0.0 && degrees < 179.0 {
            Ok(FieldOfView(degrees))
        } else {
            Err(Error::invalid(
                Quantity::FieldOfView,
                "a horizontal field of view in (0, 179) degrees",
                degrees,
            ))
        }
    }

    pub const fn degrees(self) -> f32 {
        self.0
    }
}

impl Default for FieldOfView {
    fn default() -> FieldOfView {
        FieldOfView::DEFAULT
    }
}

/// Samples per pixel of a traced frame, 1 to `SamplesPerPixel::MAX`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct SamplesPerPixel(usize);

impl SamplesPerPixel {
    /// The most accepted (ground truth's): past it a frame costs minutes and the noise is long
    /// gone. Each command may allow fewer.
    pub(crate) const MAX: usize = 4096;

    pub fn new(n: usize) -> Result<SamplesPerPixel> {
        if (1..=SamplesPerPixel::MAX).contains(&n) {
            Ok(SamplesPerPixel(n))
        } else {
            Err(Error::invalid(
                Quantity::SamplesPerPixel,
                format!("1 to {} samples per pixel", SamplesPerPixel::MAX),
                n,
            ))
        }
    }

    pub const fn get(self) -> usize {
        self.0
    }
}

macro_rules! display_as_number {
    ($($t:ty),*) => {$(
        /// The number alone, as the bare value prints (file names and `--json` carry it).
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                fmt::Display::fmt(&self.0, f)
            }
        }
    )*};
}
display_as_number!(Ior, Exposure, FieldOfView, SamplesPerPixel);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_quantity_takes_its_range_and_refuses_the_rest() {
        assert_eq!(Ior::new(1.5).unwrap().get(), 1.5);
        assert!(Ior::new(1.0).is_ok() && Ior::new(5.0).is_ok());
        for bad in [0.99, 5.01, f32::NAN, f32::INFINITY] {
            let e = Ior::new(bad).unwrap_err();
            assert!(
                matches!(
                    e,
                    Error::Invalid {
                        what: Quantity::Ior,
                        ..
                    }
                ),
                "{e:?}"
            );
        }
        assert!(Exposure::new(Exposure::MAX).is_ok());
        for bad in [0.0, -1.0, 2e6, f32::NAN] {
            assert!(Exposure::new(bad).is_err(), "{bad}");
        }
        assert!(FieldOfView::new(178.9).is_ok());
        for bad in [0.0, 179.0, -5.0, f32::INFINITY] {
            assert!(FieldOfView::new(bad).is_err(), "{bad}");
        }
        assert!(SamplesPerPixel::new(1).is_ok() && SamplesPerPixel::new(4096).is_ok());
        assert!(SamplesPerPixel::new(0).is_err() && SamplesPerPixel::new(4097).is_err());
    }

    #[test]
    fn a_message_says_what_is_expected_and_what_came() {
        assert_eq!(
            Ior::new(7.0).unwrap_err().to_string(),
            "expected a refractive index in [1, 5] (glass ≈ 1.5), got 7"
        );
        assert_eq!(
            Exposure::new(0.0).unwrap_err().to_string(),
            "expected a positive factor up to 1e6 (a linear exposure), got 0"
        );
        assert_eq!(Ior::new(1.25).unwrap().to_string(), "1.25");
    }
}
