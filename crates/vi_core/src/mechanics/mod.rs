//! Continuous mechanical systems for the variational integrator.
