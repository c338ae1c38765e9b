//! The command line's progress bar for a study run (drawn on a terminal only), with a line per
//! finished job above it, so that a log file (or CI) keeps every job.

use studies::runner::Progress;

/// A study run's bar, as `studies` takes it.
pub fn bar() -> Box<dyn Progress> {
    let bar = indicatif::ProgressBar::hidden().with_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs, {elapsed} elapsed, about {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Box::new(Bar(bar))
}

/// The bar counts the jobs and keeps the clock.
struct Bar(indicatif::ProgressBar);

impl Progress for Bar {
    fn started(&mut self, study: &str, done_before: usize, to_go: usize) {
        eprintln!("{study}: {done_before} runs done before, {to_go} to go");
        self.0
            .set_draw_target(indicatif::ProgressDrawTarget::stderr());
        self.0.set_length(to_go as u64);
        self.0.reset_elapsed();
    }

    fn finished(&mut self, description: &str) {
        self.0.inc(1);
        let (done, seconds) = (self.0.position(), self.0.elapsed().as_secs_f64());
        let total = self.0.length().unwrap_or(done);
        self.0
            .suspend(|| eprintln!("[{done:>4}/{total}] {seconds:>5.0} s  {description}"));
    }

    fn stopped(&mut self) {
        self.0.finish_and_clear();
    }
}
