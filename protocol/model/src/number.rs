//! Numbers as messages show them: Rust's `{}` writes an `f64` in full (1e300 as 301
//! digits, 1e-300 as 300 zeros), which drowns a refusal; [`Number`] keeps ordinary
//! magnitudes as `{}` does and writes the others in exponent form.
//!
//! ```
//! use model::number::Number;
//! assert_eq!(Number(190.0).to_string(), "190");
//! assert_eq!(Number(0.001).to_string(), "0.001");
//! assert_eq!(Number(1e300).to_string(), "1e300");
//! assert_eq!(Number(-2e-9).to_string(), "-2e-9");
//! assert_eq!(Number(f64::NAN).to_string(), "NaN");
//! ```

use core::fmt;

/// An `f64` shown plainly in [1e-4, 1e6) (and 0, ±inf, NaN), in exponent form otherwise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Number(pub f64);

impl fmt::Display for Number {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        let a = v.abs();
        if !v.is_finite() || v == 0.0 || (1e-4..1e6).contains(&a) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

/// Three numbers as `[x, y, z]`, each a [`Number`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Numbers3(pub [f64; 3]);

impl fmt::Display for Numbers3 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [x, y, z] = self.0;
        write!(f, "[{}, {}, {}]", Number(x), Number(y), Number(z))
    }
}
