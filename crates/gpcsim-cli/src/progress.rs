//! Progress bars on stderr, only when stderr is a terminal.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// A bar that draws only on a terminal; updating it is cheap and thread-safe.
pub struct Bar(Option<ProgressBar>);

pub fn bar(total: u64, what: &str) -> Bar {
    if total == 0 || !std::io::stderr().is_terminal() {
        return Bar(None);
    }
    let pb = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta})") {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(what.to_string());
    Bar(Some(pb))
}

impl Bar {
    pub fn set(&self, done: u64) {
        if let Some(pb) = &self.0 {
            pb.set_position(done);
        }
    }
    pub fn finish(&self) {
        if let Some(pb) = &self.0 {
            pb.finish_and_clear();
        }
    }
}
