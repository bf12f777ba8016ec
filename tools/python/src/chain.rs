//! `Chain`: the serial chain of a URDF between two links (or a scenario's robot), with
//! every quantity of the `model` crate and the plant's ABA on it, for one state or a batch.
//! Everything is in the chain's base frame B: poses of the tip frame E in B, Jacobians
//! with B's axes, SI units (q in rad or m).

use crate::array::{Input, map_states, map_states_into};
use crate::errors;
use crate::udq::Udq;
use model::Chain as ModelChain;
use model::kinematics::Kinematics;
use model::udq;
use model::urdf::ChainDescription;
use nalgebra::{SMatrix, SVector, Vector3};
use plant::sim::aba::ArticulatedBodies;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use scenario::Scenario;
use std::path::PathBuf;

/// How a Jacobian (and its J̇q̇) is laid out.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// The screw Jacobian of eq 19-20: rows [ω; v₀], v₀ the velocity of the body point at
    /// B's origin (pinocchio's WORLD Jacobian with B as the world, rows swapped).
    Screw,
    /// pinocchio's LOCAL_WORLD_ALIGNED: rows [ṗ; ω], ṗ the velocity of the tip frame's
    /// origin, B's axes (B as pinocchio's world).
    LocalWorldAligned,
}

impl Frame {
    fn parse(s: &str) -> PyResult<Self> {
        match s {
            "screw" => Ok(Self::Screw),
            "local_world_aligned" => Ok(Self::LocalWorldAligned),
            _ => Err(PyValueError::new_err(format!(
                "frame: expected 'screw' or 'local_world_aligned', got '{s}'"
            ))),
        }
    }
}

/// The model's quantities on slices, for any joint count (one implementation per N).
pub trait Model: Send + Sync {
    /// The 4×4 pose of E in B, row-major.
    fn fk(&self, q: &[f64], matrix: &mut [f64]);
    /// The pose of E in B as a unit dual quaternion (real w x y z, dual w x y z,
    /// canonical: real w ≥ 0).
    fn fk_udq(&self, q: &[f64], dq: &mut [f64]);
    /// [`Model::fk`] and [`Model::jacobian`] from one evaluation of the kinematics.
    fn fk_jacobian(&self, q: &[f64], frame: Frame, matrix: &mut [f64], jacobian: &mut [f64]);
    /// 6×n, row-major.
    fn jacobian(&self, q: &[f64], frame: Frame, out: &mut [f64]);
    /// J̇·q̇ at q̈ = 0, laid out as `frame`'s rows.
    fn jdot_qd(&self, q: &[f64], qd: &[f64], frame: Frame, out: &mut [f64]);
    /// H(q), n×n row-major.
    fn mass_matrix(&self, q: &[f64], out: &mut [f64]);
    /// C(q, q̇)·q̇.
    fn coriolis(&self, q: &[f64], qd: &[f64], out: &mut [f64]);
    /// G(q).
    fn gravity(&self, q: &[f64], out: &mut [f64]);
    /// τ = H·q̈ + C·q̇ + G.
    fn rnea(&self, q: &[f64], qd: &[f64], qdd: &[f64], out: &mut [f64]);
    /// q̈ of τ by the articulated-body algorithm.
    fn aba(&self, q: &[f64], qd: &[f64], tau: &[f64], out: &mut [f64]) -> Result<(), String>;
}

struct Fixed<const N: usize> {
    chain: ModelChain<N>,
    aba: ArticulatedBodies<N>,
}

fn v<const N: usize>(s: &[f64]) -> SVector<f64, N> {
    SVector::from_column_slice(s)
}

fn put_rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>, out: &mut [f64]) {
    for (r, row) in m.row_iter().enumerate() {
        for (c, x) in row.iter().enumerate() {
            out[r * C + c] = *x;
        }
    }
}

/// [a; b] of a 6-vector as [b; a].
fn swap_halves(x: &mut [f64]) {
    let (a, b) = x.split_at_mut(3);
    a.swap_with_slice(b);
}

/// The Jacobian of `k` laid out as `frame`, 6×N row-major, written from the joint screws
/// straight into `out` (no 6×N matrix between).
fn jacobian_of<const N: usize>(k: &Kinematics<N>, frame: Frame, out: &mut [f64]) {
    let p = k.position();
    let (top, bottom) = out.split_at_mut(3 * N);
    for (c, s) in k.screws.iter().enumerate() {
        let (t, b) = match frame {
            Frame::Screw => (s.ang, s.lin),
            // [ṗ; ω], ṗ = v₀ + ω × p as `Kinematics::point_jacobian`'s rows.
            Frame::LocalWorldAligned => (s.at_point(&p), s.ang),
        };
        for r in 0..3 {
            top[r * N + c] = t[r];
            bottom[r * N + c] = b[r];
        }
    }
}

impl<const N: usize> Model for Fixed<N> {
    fn fk(&self, q: &[f64], matrix: &mut [f64]) {
        put_rows(&self.chain.kinematics(&v(q)).tip.to_homogeneous(), matrix);
    }

    fn fk_udq(&self, q: &[f64], dq: &mut [f64]) {
        let k = self.chain.kinematics(&v(q));
        dq.copy_from_slice(&crate::udq::components(&udq::canonical(&k.pose())));
    }

    fn fk_jacobian(&self, q: &[f64], frame: Frame, matrix: &mut [f64], jacobian: &mut [f64]) {
        let k = self.chain.kinematics(&v(q));
        put_rows(&k.tip.to_homogeneous(), matrix);
        jacobian_of(&k, frame, jacobian);
    }

    fn jacobian(&self, q: &[f64], frame: Frame, out: &mut [f64]) {
        jacobian_of(&self.chain.kinematics(&v(q)), frame, out);
    }

    fn jdot_qd(&self, q: &[f64], qd: &[f64], frame: Frame, out: &mut [f64]) {
        let k = self.chain.kinematics(&v(q));
        let qd = v(qd);
        match frame {
            Frame::Screw => out.copy_from_slice(k.jdot_qd(&qd).to_vector().as_slice()),
            Frame::LocalWorldAligned => {
                out.copy_from_slice(k.point_jdot_qd(&qd).to_vector().as_slice());
                swap_halves(out);
            }
        }
    }

    fn mass_matrix(&self, q: &[f64], out: &mut [f64]) {
        let k = self.chain.kinematics(&v(q));
        put_rows(&self.chain.dynamics(&k).mass_matrix(), out);
    }

    fn coriolis(&self, q: &[f64], qd: &[f64], out: &mut [f64]) {
        let k = self.chain.kinematics(&v(q));
        let b = self.chain.dynamics(&k).bias_forces(&v(qd));
        out.copy_from_slice(b.coriolis.as_slice());
    }

    fn gravity(&self, q: &[f64], out: &mut [f64]) {
        let k = self.chain.kinematics(&v(q));
        out.copy_from_slice(self.chain.gravity_torques(&k).as_slice());
    }

    fn rnea(&self, q: &[f64], qd: &[f64], qdd: &[f64], out: &mut [f64]) {
        let k = self.chain.kinematics(&v(q));
        let tau = self.chain.dynamics(&k).inverse_dynamics(&v(qd), &v(qdd));
        out.copy_from_slice(tau.as_slice());
    }

    fn aba(&self, q: &[f64], qd: &[f64], tau: &[f64], out: &mut [f64]) -> Result<(), String> {
        let qdd = self
            .aba
            .forward_dynamics(&v(q), &v(qd), &v(tau))
            .map_err(|e| e.to_string())?;
        out.copy_from_slice(qdd.as_slice());
        Ok(())
    }
}

fn fixed<const N: usize>(
    desc: &ChainDescription,
    gravity: Vector3<f64>,
) -> Result<Box<dyn Model>, String> {
    let chain = desc
        .chain::<N>()
        .map_err(|e| e.to_string())?
        .with_gravity(gravity);
    Ok(Box::new(Fixed {
        aba: ArticulatedBodies::new(&chain),
        chain,
    }))
}

/// A serial chain of n joints: FK, Jacobians, J̇q̇, H, C·q̇, G, RNEA and ABA in its base
/// frame B, SI units. Every method takes one state (arrays of shape (n,)) or a batch
/// ((N, n)) and returns the same number of results.
#[pyclass(module = "udq_rac", frozen)]
pub struct Chain {
    model: Box<dyn Model>,
    joints: Vec<String>,
    limits: Vec<model::Limits>,
    gravity: [f64; 3],
    file: PathBuf,
}

fn build(desc: &ChainDescription, gravity: Vector3<f64>) -> PyResult<Chain> {
    let n = desc.dof();
    let model = model::with_dof!(n, fixed(desc, gravity), otherwise Err(format!(
        "{}: the chain has {n} joints; udq_rac handles 1 to {}", desc.file.display(), protocol::MAX_JOINTS
    )))
    .map_err(errors::config)?;
    let limits = desc.joints.iter().map(|j| j.limits).collect();
    Ok(Chain {
        model,
        joints: desc.joint_names.clone(),
        limits,
        gravity: [gravity.x, gravity.y, gravity.z],
        file: desc.file.clone(),
    })
}

impl Chain {
    fn n(&self) -> usize {
        self.joints.len()
    }
}

#[pymethods]
impl Chain {
    /// The chain of `urdf` from link `base` (frame B) to link `tip` (frame E); joints off
    /// that path are locked at 0 and what hangs rigidly from a chain link is merged into
    /// it. `gravity` in B [m/s²].
    ///
    /// Raises ConfigError naming the file and the link or joint at fault.
    #[staticmethod]
    #[pyo3(signature = (urdf, base, tip, gravity = (0.0, 0.0, -9.81)))]
    fn from_urdf(urdf: PathBuf, base: &str, tip: &str, gravity: (f64, f64, f64)) -> PyResult<Self> {
        let g = Vector3::new(gravity.0, gravity.1, gravity.2);
        if !(g.iter().all(|x| x.is_finite()) && g.norm() <= tools::cmd::model::GRAVITY_MAX) {
            return Err(errors::config(format!(
                "gravity: expected a finite vector of length ≤ {} m/s², got {gravity:?}",
                tools::cmd::model::GRAVITY_MAX
            )));
        }
        let desc = ChainDescription::from_file(&urdf, base, tip).map_err(errors::config)?;
        build(&desc, g)
    }

    /// The robot of a scenario file (its `[robot]`: URDF, base, tip, gravity).
    ///
    /// Raises ConfigError naming the file and the key.
    #[staticmethod]
    fn from_scenario(scenario: PathBuf) -> PyResult<Self> {
        let s = Scenario::load(&scenario).map_err(errors::config)?;
        let g = s
            .robot
            .gravity
            .map_or(model::chain::STANDARD_GRAVITY, Vector3::from);
        build(&s.chain, g)
    }

    /// Joint count n.
    #[getter]
    fn dof(&self) -> usize {
        self.n()
    }

    /// URDF joint names, base → tip.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.joints.clone()
    }

    /// Gravity in B [m/s²].
    #[getter]
    fn gravity_vector(&self) -> [f64; 3] {
        self.gravity
    }

    /// The URDF file.
    #[getter]
    fn urdf(&self) -> PathBuf {
        self.file.clone()
    }

    /// Joint limits from the URDF, each an array of n: lower, upper [rad or m], velocity
    /// [rad/s or m/s], effort [N·m or N] (0: none given; ±inf for continuous joints).
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        let col = |f: fn(&model::Limits) -> f64| {
            crate::array::shaped(py, &[self.n()], self.limits.iter().map(f).collect())
        };
        d.set_item("lower", col(|l| l.lower))?;
        d.set_item("upper", col(|l| l.upper))?;
        d.set_item("velocity", col(|l| l.velocity))?;
        d.set_item("effort", col(|l| l.effort))?;
        Ok(d)
    }

    /// Pose of the tip frame E in B at q: a 4×4 homogeneous matrix, shape (4, 4) or
    /// (N, 4, 4) [m].
    fn fk<'py>(&self, py: Python<'py>, q: Input<'py>) -> PyResult<Bound<'py, PyAny>> {
        let each = |a: &[&[f64]], out: &mut [f64]| {
            self.model.fk(a[0], out);
            Ok(())
        };
        map_states(py, self.n(), &[("q", &q)], &[4, 4], each, errors::run)
    }

    /// Pose of E in B at q as a unit dual quaternion x = r + ε·½·t·r (eq 18), canonical
    /// (real w ≥ 0): a UDQ of one pose, or of N.
    fn fk_udq(&self, py: Python<'_>, q: Input<'_>) -> PyResult<Udq> {
        let each = |a: &[&[f64]], out: &mut [f64]| {
            self.model.fk_udq(a[0], out);
            Ok(())
        };
        let out = map_states(py, self.n(), &[("q", &q)], &[8], each, errors::run)?;
        Udq::from_numpy(&out)
    }

    /// The Jacobian at q, 6×n per state. `frame="screw"`: the screw Jacobian of eq 19-20,
    /// rows [ω; v₀] (v₀ the velocity of the body point at B's origin; the tip's screw
    /// velocity is J·q̇). `frame="local_world_aligned"`: pinocchio's LOCAL_WORLD_ALIGNED
    /// frame Jacobian of E with B as pinocchio's world, rows [ṗ; ω] (ṗ the velocity of E's
    /// origin, B's axes). [rad/s, m/s per unit q̇]
    #[pyo3(signature = (q, frame = "screw"))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: Input<'py>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let frame = Frame::parse(frame)?;
        map_states(
            py,
            self.n(),
            &[("q", &q)],
            &[6, self.n()],
            |a, out| {
                self.model.jacobian(a[0], frame, out);
                Ok(())
            },
            errors::run,
        )
    }

    /// `fk(q)` and `jacobian(q, frame)` from one evaluation of the kinematics: a tuple of
    /// the 4×4 pose(s) of E in B and the 6×n Jacobian(s).
    #[pyo3(signature = (q, frame = "screw"))]
    fn fk_jacobian<'py>(
        &self,
        py: Python<'py>,
        q: Input<'py>,
        frame: &str,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let frame = Frame::parse(frame)?;
        let each = |a: &[&[f64]], [m, j]: [&mut [f64]; 2]| {
            self.model.fk_jacobian(a[0], frame, m, j);
            Ok(())
        };
        let items: [&[usize]; 2] = [&[4, 4], &[6, self.n()]];
        let [m, j] = map_states_into(py, self.n(), &[("q", &q)], items, each, errors::run)?;
        Ok((m, j))
    }

    /// J̇·q̇ at (q, q̇): the tip's acceleration at q̈ = 0, shape (6,) or (N, 6).
    /// `frame="screw"`: [ω̇; v̇₀] of eq 38 [rad/s²; m/s²]. `frame="local_world_aligned"`:
    /// [p̈; ω̇] of E's origin, pinocchio's classical acceleration in LOCAL_WORLD_ALIGNED.
    #[pyo3(signature = (q, qd, frame = "screw"))]
    fn jdot_qdot<'py>(
        &self,
        py: Python<'py>,
        q: Input<'py>,
        qd: Input<'py>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let frame = Frame::parse(frame)?;
        map_states(
            py,
            self.n(),
            &[("q", &q), ("qd", &qd)],
            &[6],
            |a, out| {
                self.model.jdot_qd(a[0], a[1], frame, out);
                Ok(())
            },
            errors::run,
        )
    }

    /// Joint-space inertia matrix H(q) (CRBA), shape (n, n) or (N, n, n) [kg·m², kg].
    fn mass_matrix<'py>(&self, py: Python<'py>, q: Input<'py>) -> PyResult<Bound<'py, PyAny>> {
        map_states(
            py,
            self.n(),
            &[("q", &q)],
            &[self.n(), self.n()],
            |a, out| {
                self.model.mass_matrix(a[0], out);
                Ok(())
            },
            errors::run,
        )
    }

    /// Coriolis and centrifugal torques C(q, q̇)·q̇ [N·m or N].
    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: Input<'py>,
        qd: Input<'py>,
    ) -> PyResult<Bound<'py, PyAny>> {
        map_states(
            py,
            self.n(),
            &[("q", &q), ("qd", &qd)],
            &[self.n()],
            |a, out| {
                self.model.coriolis(a[0], a[1], out);
                Ok(())
            },
            errors::run,
        )
    }

    /// Gravity torques G(q), the torques that hold the arm still [N·m or N].
    fn gravity<'py>(&self, py: Python<'py>, q: Input<'py>) -> PyResult<Bound<'py, PyAny>> {
        map_states(
            py,
            self.n(),
            &[("q", &q)],
            &[self.n()],
            |a, out| {
                self.model.gravity(a[0], out);
                Ok(())
            },
            errors::run,
        )
    }

    /// Inverse dynamics τ = H(q)·q̈ + C(q, q̇)·q̇ + G(q) by recursive Newton-Euler (no
    /// friction or damping) [N·m or N].
    fn rnea<'py>(
        &self,
        py: Python<'py>,
        q: Input<'py>,
        qd: Input<'py>,
        qdd: Input<'py>,
    ) -> PyResult<Bound<'py, PyAny>> {
        map_states(
            py,
            self.n(),
            &[("q", &q), ("qd", &qd), ("qdd", &qdd)],
            &[self.n()],
            |a, out| {
                self.model.rnea(a[0], a[1], a[2], out);
                Ok(())
            },
            errors::run,
        )
    }

    /// Forward dynamics q̈ under torques τ by the articulated-body algorithm (the
    /// simulator's, `plant/src/sim/aba.rs`; no friction) [rad/s² or m/s²].
    ///
    /// Raises RunError naming the state and joint where the bodies beyond are massless.
    fn aba<'py>(
        &self,
        py: Python<'py>,
        q: Input<'py>,
        qd: Input<'py>,
        tau: Input<'py>,
    ) -> PyResult<Bound<'py, PyAny>> {
        map_states(
            py,
            self.n(),
            &[("q", &q), ("qd", &qd), ("tau", &tau)],
            &[self.n()],
            |a, out| self.model.aba(a[0], a[1], a[2], out),
            errors::run,
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "Chain({} joints: {}; {})",
            self.n(),
            self.joints.join(", "),
            self.file.display()
        )
    }
}
