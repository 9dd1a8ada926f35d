//! One module per subcommand.

pub mod basis;
pub mod bench;
pub mod convergence;
pub mod launch;
pub mod model;
pub mod quad;
pub mod run;
pub mod tensor;
