//! Terminal progress: one spinner line naming the running stage, shown only
//! on a terminal and never with --quiet.

use crate::pipeline::Progress;

pub struct Spinner {
    bar: Option<indicatif::ProgressBar>,
}

impl Spinner {
    pub fn new(show: bool) -> Self {
        let bar = show.then(|| {
            let b = indicatif::ProgressBar::new_spinner();
            b.enable_steady_tick(std::time::Duration::from_millis(120));
            b
        });
        Spinner { bar }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Progress for Spinner {
    fn stage(&mut self, name: &'static str) {
        if let Some(b) = &self.bar {
            b.set_message(format!("stage: {name}"));
        }
    }
}
