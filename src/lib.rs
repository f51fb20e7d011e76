pub mod contact;
pub mod dynamics;
pub mod ensemble;
pub mod eval;
pub mod linalg;
pub mod model;
pub mod problem;
pub mod solver;
