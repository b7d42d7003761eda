//! Input files: case manifests and derivative tables ([`case`]), the matrices they name
//! ([`matrices`]), NASTRAN OP4 matrices ([`op4`]).

pub mod case;
pub mod matrices;
pub mod op4;
