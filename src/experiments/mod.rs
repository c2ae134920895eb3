//! Numerical experiments on the simulator itself: integrators compared on
//! ensemble statistics ([`ensemble`]).

pub mod ensemble;
