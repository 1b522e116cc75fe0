//! GPU evaluation of DRCC-MPC candidate batches (wgpu compute).
//!
//! Not yet implemented: this crate is a placeholder in the workspace so that the layout of
//! DESIGN §2 is in place. The planned work is tracked in the project's GPU issue.
