//! DRCC-MPC on the host: datasets, forecasters, closed-loop simulation and evaluation.
