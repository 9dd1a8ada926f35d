//! `Basis(dims, degree, q=1.0)`: the multi-indices of a total-degree or hyperbolic basis.
//!
//! ```text
//! total degree   {α ∈ ℕᵈ : α₁ + … + α_d ≤ p}                 M = (d + p)! / (d! p!)
//! hyperbolic     {α ∈ ℕᵈ : (α₁^q + … + α_d^q)^(1/q) ≤ p},  0 < q ≤ 1
//! ```
//!
//! ## Reference
//! G. Blatman, B. Sudret, *Adaptive sparse polynomial chaos expansion based on least angle
//! regression*, J. Comput. Phys. 230 (2011) 2345–2367 (hyperbolic truncation).

use gpcsim::basis::Basis;
use numpy::PyArray2;
use pyo3::prelude::*;
use std::sync::Arc;

use crate::arrays::shaped;
use crate::errors::{count, invalid};
use crate::guard::guarded;

/// A multi-index basis in graded order, the constant term first.
#[pyclass(name = "Basis", module = "gpcsim", frozen)]
pub(crate) struct PyBasis {
    pub(crate) basis: Arc<Basis>,
}

#[pymethods]
impl PyBasis {
    /// `Basis(dims, degree, q=1.0)`: total degree `degree` over `dims` inputs (q = 1), or the
    /// hyperbolic q-norm basis (0 < q < 1).
    #[new]
    #[pyo3(signature = (dims, degree, q=1.0))]
    fn new(py: Python<'_>, dims: i64, degree: i64, q: f64) -> PyResult<Self> {
        guarded(|| {
            let dims = count("dims", dims, 1)?;
            let degree = count("degree", degree, 0)?;
            let basis = py
                .detach(|| {
                    if q == 1.0 {
                        Basis::total_degree(dims, degree)
                    } else {
                        Basis::hyperbolic(dims, degree, q)
                    }
                })
                .map_err(invalid)?;
            Ok(Self {
                basis: Arc::new(basis),
            })
        })
    }
    /// The multi-indices, an (M, dims) array of uint16, in basis order.
    #[getter]
    fn multi_indices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u16>>> {
        let flat: Vec<u16> = self.basis.iter().flatten().copied().collect();
        shaped(py, flat, (self.basis.len(), self.basis.dims()))
    }
    /// Number of inputs (dimensions).
    #[getter]
    fn dims(&self) -> usize {
        self.basis.dims()
    }
    /// The largest total degree of a term.
    #[getter]
    fn degree(&self) -> usize {
        self.basis.degree()
    }
    /// The index of multi-index `alpha`, or None when the basis does not hold it.
    fn index_of(&self, alpha: Vec<u16>) -> Option<usize> {
        if alpha.len() != self.basis.dims() {
            return None;
        }
        self.basis.index_of(&alpha)
    }
    fn __len__(&self) -> usize {
        self.basis.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "Basis(dims={}, degree={}, {}: {} terms)",
            self.basis.dims(),
            self.basis.degree(),
            self.basis.truncation(),
            self.basis.len()
        )
    }
}
