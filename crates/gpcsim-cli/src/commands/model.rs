//! `gpcsim model`: print an embedded model file, to start a new model from.

use anyhow::bail;
use clap::Args;

/// Prints an embedded model file (e.g. `truck-launch`) to stdout; without a name, lists them.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Name of the embedded model.
    pub name: Option<String>,
}

pub fn run(args: ModelArgs) -> anyhow::Result<()> {
    match args.name {
        None => {
            for name in gpcsim_model::embedded_names() {
                crate::output::outln!("{name}");
            }
            Ok(())
        }
        Some(name) => match gpcsim_model::embedded(&name) {
            Some(text) => {
                crate::output::out!("{text}");
                Ok(())
            }
            None => bail!(
                "no embedded model named \"{name}\" (embedded: {})",
                gpcsim_model::embedded_names().join(", ")
            ),
        },
    }
}
