//! `UDQ`: unit dual quaternions x = r + ε·d, d = ½·t·r, the poses and displacements of the
//! `model` crate (`model::udq`), one or a batch of N, with their algebra: product,
//! conjugate, screw log and exp (eq 13-15, 37), ScLERP. Components in the order
//! (r_w, r_x, r_y, r_z, d_w, d_x, d_y, d_z); positions in m, motion vectors [angular;
//! linear] in the reference frame.

use crate::array::{Input, ndarray, output, states};
use model::screw::Motion;
use model::udq::{self, Pose};
use nalgebra::{DualQuaternion, Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};
use numpy::{PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyIndexError, PyTypeError, PyValueError};
use pyo3::prelude::*;

/// Largest departure from unit norm (|r| − 1, r·d) a given dual quaternion may have.
const UNIT_TOLERANCE: f64 = 1e-9;

/// The eight components of `x`.
#[must_use]
pub fn components(x: &Pose) -> [f64; 8] {
    let (r, d) = (&x.as_ref().real, &x.as_ref().dual);
    [r.w, r.i, r.j, r.k, d.w, d.i, d.j, d.k]
}

fn from_components(c: &[f64]) -> Result<Pose, String> {
    let r = Quaternion::new(c[0], c[1], c[2], c[3]);
    let d = Quaternion::new(c[4], c[5], c[6], c[7]);
    let norm = r.norm();
    let cross = r.coords.dot(&d.coords);
    if (norm - 1.0).abs() > UNIT_TOLERANCE || cross.abs() > UNIT_TOLERANCE * d.norm().max(1.0) {
        return Err(format!(
            "not a unit dual quaternion: |r| = {norm}, r·d = {cross:e} (expected 1 and 0 within {UNIT_TOLERANCE:e})"
        ));
    }
    Ok(Pose::new_unchecked(DualQuaternion::from_real_and_dual(
        r, d,
    )))
}

/// One unit dual quaternion, or a batch of N.
#[pyclass(module = "udq_rac", name = "UDQ", frozen)]
#[derive(Clone)]
pub struct Udq {
    poses: Vec<Pose>,
    batch: bool,
}

impl Udq {
    fn one(x: Pose) -> Self {
        Self {
            poses: vec![x],
            batch: false,
        }
    }

    /// From an array of shape (8,) or (N, 8).
    pub fn from_numpy(array: &Bound<'_, PyAny>) -> PyResult<Self> {
        Self::from_input(array)
    }

    fn from_input(input: &Input<'_>) -> PyResult<Self> {
        let a = ndarray("components", input)?;
        let s = states("components", &a, 8)?;
        let poses = s
            .data
            .chunks_exact(8)
            .enumerate()
            .map(|(i, c)| {
                from_components(c).map_err(|e| {
                    PyValueError::new_err(match s.batch {
                        Some(_) => format!("components[{i}]: {e}"),
                        None => format!("components: {e}"),
                    })
                })
            })
            .collect::<PyResult<_>>()?;
        Ok(Self {
            poses,
            batch: s.batch.is_some(),
        })
    }

    fn batch_len(&self) -> Option<usize> {
        self.batch.then_some(self.poses.len())
    }

    /// Each element's `f`, `item` values apiece, as an array.
    fn each<'py>(
        &self,
        py: Python<'py>,
        item: &[usize],
        f: impl Fn(&Pose, &mut [f64]),
    ) -> Bound<'py, PyAny> {
        let width: usize = item.iter().product();
        let mut out = vec![0.0; width * self.poses.len()];
        for (x, o) in self.poses.iter().zip(out.chunks_exact_mut(width)) {
            f(x, o);
        }
        output(py, self.batch_len(), item, out)
    }

    fn map(&self, f: impl Fn(&Pose) -> Pose) -> Self {
        Self {
            poses: self.poses.iter().map(f).collect(),
            batch: self.batch,
        }
    }
}

/// The common length of batches of lengths `lens` (1 broadcasts), or an error.
fn broadcast(lens: &[(&str, Option<usize>)]) -> PyResult<Option<usize>> {
    let mut n = None;
    for (name, len) in lens {
        match (n, len) {
            (_, None) => {}
            (None, Some(l)) => n = Some(*l),
            (Some(m), Some(l)) if m == *l => {}
            (Some(m), Some(l)) => {
                return Err(PyValueError::new_err(format!(
                    "{name}: a batch of {l} with a batch of {m}; expected the same length, or one"
                )));
            }
        }
    }
    Ok(n)
}

fn at(poses: &[Pose], i: usize) -> &Pose {
    &poses[if poses.len() == 1 { 0 } else { i }]
}

fn rotation_from_wxyz(q: &[f64]) -> Result<UnitQuaternion<f64>, String> {
    let q = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = q.norm();
    if (n - 1.0).abs() > UNIT_TOLERANCE {
        return Err(format!(
            "rotation: expected a unit quaternion (w, x, y, z), |q| = {n}"
        ));
    }
    Ok(UnitQuaternion::new_unchecked(q))
}

#[pymethods]
impl Udq {
    /// From components (r_w, r_x, r_y, r_z, d_w, d_x, d_y, d_z), shape (8,) or (N, 8);
    /// each must be a unit dual quaternion within 1e-9.
    #[new]
    fn new(components: Input<'_>) -> PyResult<Self> {
        Self::from_input(&components)
    }

    /// The identity (no displacement).
    #[staticmethod]
    fn identity() -> Self {
        Self::one(Pose::identity())
    }

    /// The pose with position `p` [m], shape (3,) or (N, 3), and orientation `rotation`,
    /// a unit quaternion (w, x, y, z), shape (4,) or (N, 4), both in the reference frame.
    #[staticmethod]
    fn from_position_rotation(p: Input<'_>, rotation: Input<'_>) -> PyResult<Self> {
        let (pa, ra) = (ndarray("p", &p)?, ndarray("rotation", &rotation)?);
        let (ps, rs) = (states("p", &pa, 3)?, states("rotation", &ra, 4)?);
        let n = broadcast(&[("p", ps.batch), ("rotation", rs.batch)])?;
        let get = |d: &[f64], w: usize, i: usize| {
            let k = if d.len() == w { 0 } else { i };
            d[k * w..(k + 1) * w].to_vec()
        };
        let poses = (0..n.unwrap_or(1))
            .map(|i| {
                let r = rotation_from_wxyz(&get(&rs.data, 4, i)).map_err(PyValueError::new_err)?;
                Ok(udq::from_position_rotation(
                    Vector3::from_column_slice(&get(&ps.data, 3, i)),
                    r,
                ))
            })
            .collect::<PyResult<_>>()?;
        Ok(Self {
            poses,
            batch: n.is_some(),
        })
    }

    /// The pose of a 4×4 homogeneous matrix, shape (4, 4) or (N, 4, 4) (its rotation
    /// block orthonormal within 1e-9).
    #[staticmethod]
    fn from_matrix(matrix: Input<'_>) -> PyResult<Self> {
        let matrix = ndarray("matrix", &matrix)?;
        let shape = matrix.shape().to_vec();
        let batch = match shape[..] {
            [4, 4] => None,
            [n, 4, 4] => Some(n),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "matrix: expected shape (4, 4) or (N, 4, 4), got {}",
                    crate::array::tuple(&shape)
                )));
            }
        };
        // SAFETY: read with the GIL held.
        let data: Vec<f64> = unsafe { matrix.as_array() }.iter().copied().collect();
        let poses = data
            .chunks_exact(16)
            .enumerate()
            .map(|(i, m)| {
                let r = Matrix3::from_fn(|a, b| m[a * 4 + b]);
                let off = (r.transpose() * r - Matrix3::identity()).amax();
                let rigid = off.is_finite()
                    && off <= UNIT_TOLERANCE
                    && r.determinant() > 0.0
                    && m[12..] == [0.0, 0.0, 0.0, 1.0];
                if !rigid {
                    return Err(PyValueError::new_err(format!(
                        "matrix{}: expected a rigid transform (orthonormal rotation block, last row 0 0 0 1)",
                        batch.map_or(String::new(), |_| format!("[{i}]"))
                    )));
                }
                let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
                Ok(udq::from_position_rotation(Vector3::new(m[3], m[7], m[11]), rotation))
            })
            .collect::<PyResult<_>>()?;
        Ok(Self {
            poses,
            batch: batch.is_some(),
        })
    }

    /// Screw exponential exp(ξ/2) (eq 13-15) of ξ = [θ·l; θ·m + d·l], shape (6,) or (N, 6):
    /// the displacement by θ [rad] about and d [m] along the line l + ε·m. The same as
    /// pinocchio's exp6 of the motion (v = ξ[3:], ω = ξ[:3]).
    #[staticmethod]
    fn exp(xi: Input<'_>) -> PyResult<Self> {
        let a = ndarray("xi", &xi)?;
        let s = states("xi", &a, 6)?;
        Ok(Self {
            poses: s
                .data
                .chunks_exact(6)
                .map(|x| {
                    udq::exp(&Motion::new(
                        Vector3::new(x[0], x[1], x[2]),
                        Vector3::new(x[3], x[4], x[5]),
                    ))
                })
                .collect(),
            batch: s.batch.is_some(),
        })
    }

    /// Screw logarithm 2·ln x = [θ·l; θ·m + d·l] (eq 37), θ ∈ [0, π], shape (6,) or (N, 6):
    /// the inverse of `exp` (x and −x give the same).
    fn log<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.each(py, &[6], |x, o| {
            o.copy_from_slice(udq::log(x).to_vector().as_slice())
        })
    }

    /// The conjugate x* (the inverse displacement).
    fn conjugate(&self) -> Self {
        self.map(Pose::conjugate)
    }

    /// The product self·other (self's displacement, then other's in the moved frame); a
    /// single one multiplies every element of a batch.
    fn __mul__(&self, other: PyRef<'_, Udq>) -> PyResult<Self> {
        let n = broadcast(&[("self", self.batch_len()), ("other", other.batch_len())])?;
        Ok(Self {
            poses: (0..n.unwrap_or(1))
                .map(|i| at(&self.poses, i) * at(&other.poses, i))
                .collect(),
            batch: n.is_some(),
        })
    }

    /// Screw linear interpolation self·exp(t·log(self*·other)): the constant-screw motion
    /// from self (t = 0) to other (t = 1), by the shorter way. `t` a number or an array of
    /// shape (M,) (then a batch of M, or of N elementwise).
    fn sclerp(&self, other: PyRef<'_, Udq>, t: Input<'_>) -> PyResult<Self> {
        let t = ndarray("t", &t)?;
        let shape = t.shape().to_vec();
        // SAFETY: read with the GIL held.
        let ts: Vec<f64> = unsafe { t.as_array() }.iter().copied().collect();
        let t_batch = match shape[..] {
            [] => None,
            [m] => Some(m),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "t: expected a number or shape (M,), got {shape:?}"
                )));
            }
        };
        if let Some(k) = ts.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "t[{k}]: expected a finite number, got {}",
                ts[k]
            )));
        }
        let n = broadcast(&[
            ("self", self.batch_len()),
            ("other", other.batch_len()),
            ("t", t_batch),
        ])?;
        Ok(Self {
            poses: (0..n.unwrap_or(1))
                .map(|i| {
                    let (a, b) = (at(&self.poses, i), at(&other.poses, i));
                    let ti = ts[if ts.len() == 1 { 0 } else { i }];
                    a * udq::exp(&(udq::log(&(a.conjugate() * b)) * ti))
                })
                .collect(),
            batch: n.is_some(),
        })
    }

    /// Position t = 2·d·r* [m], shape (3,) or (N, 3).
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.each(py, &[3], |x, o| {
            o.copy_from_slice(udq::position(x).as_slice())
        })
    }

    /// Orientation r as (w, x, y, z), shape (4,) or (N, 4).
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.each(py, &[4], |x, o| o.copy_from_slice(&components(x)[..4]))
    }

    /// The 4×4 homogeneous matrix, shape (4, 4) or (N, 4, 4).
    fn matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.each(py, &[4, 4], |x, o| {
            let m = x.to_isometry().to_homogeneous();
            for r in 0..4 {
                for c in 0..4 {
                    o[r * 4 + c] = m[(r, c)];
                }
            }
        })
    }

    /// The components, shape (8,) or (N, 8).
    fn to_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.each(py, &[8], |x, o| o.copy_from_slice(&components(x)))
    }

    /// numpy's conversion: the components.
    #[pyo3(signature = (dtype = None, copy = None))]
    fn __array__<'py>(
        &self,
        py: Python<'py>,
        dtype: Option<Bound<'py, PyAny>>,
        copy: Option<bool>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let _ = copy;
        let a = self.to_array(py);
        match dtype {
            Some(d) => a.call_method1("astype", (d,)),
            None => Ok(a),
        }
    }

    /// True for a batch.
    #[getter]
    fn is_batch(&self) -> bool {
        self.batch
    }

    fn __len__(&self) -> PyResult<usize> {
        self.batch_len()
            .ok_or_else(|| PyTypeError::new_err("a single UDQ has no len(); is_batch is False"))
    }

    fn __getitem__(&self, index: isize) -> PyResult<Self> {
        let n = self.__len__()? as isize;
        let i = if index < 0 { index + n } else { index };
        if !(0..n).contains(&i) {
            return Err(PyIndexError::new_err(format!(
                "index {index} out of range for a batch of {n}"
            )));
        }
        Ok(Self::one(self.poses[i as usize]))
    }

    fn __repr__(&self) -> String {
        let show = |x: &Pose| {
            let c = components(x);
            format!(
                "({:.6}, {:.6}, {:.6}, {:.6}) + ε({:.6}, {:.6}, {:.6}, {:.6})",
                c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]
            )
        };
        match self.batch_len() {
            None => format!("UDQ{}", show(&self.poses[0])),
            Some(n) => format!(
                "UDQ(batch of {n}{})",
                self.poses
                    .first()
                    .map_or(String::new(), |x| format!(": {}, …", show(x)))
            ),
        }
    }
}
