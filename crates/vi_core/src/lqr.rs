//! Discrete LQR: time-varying Riccati recursions, the LQ subproblem and the DARE.
