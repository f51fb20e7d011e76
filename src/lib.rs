pub mod dynamics;
pub mod ensemble;
pub mod eval;
pub mod linalg;
pub mod model;
pub mod policy;
pub mod problem;
pub mod solver;
