//! One module per subcommand.

pub mod basis;
pub mod quad;
pub mod tensor;
