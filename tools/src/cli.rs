//! Argument parsers shared by the command-line tools.

use nalgebra::Vector3;

/// Parses `GX,GY,GZ` (three comma-separated finite numbers) into a vector.
pub fn parse_vector3(s: &str) -> Result<Vector3<f64>, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let values: Result<Vec<f64>, _> = parts.iter().map(|p| p.parse::<f64>()).collect();
    match values {
        Ok(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => {
            Ok(Vector3::new(v[0], v[1], v[2]))
        }
        _ => Err(format!(
            "expected three finite comma-separated numbers like 0,0,-9.81, got '{s}'"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors_parse_and_bad_ones_are_refused() {
        assert_eq!(
            parse_vector3("0, 0,-9.81"),
            Ok(Vector3::new(0.0, 0.0, -9.81))
        );
        assert!(parse_vector3("0,0").is_err());
        assert!(parse_vector3("0,0,nan").is_err());
        assert!(parse_vector3("a,b,c").is_err());
    }
}
