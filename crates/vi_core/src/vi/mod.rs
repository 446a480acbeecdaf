//! Variational integrators.
