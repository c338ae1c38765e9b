//! The command line's progress bar for a study run (drawn on a terminal only), with a line per
//! finished job above it, so that a log file (or CI) keeps every job.

use std::time::Instant;

use studies::runner::Progress;

/// A study run's bar, as `studies` takes it.
pub fn bar() -> Box<dyn Progress> {
    let bar = indicatif::ProgressBar::hidden().with_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs, {elapsed} elapsed, about {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Box::new(Bar {
        bar,
        start: Instant::now(),
        done: 0,
        total: 0,
    })
}

struct Bar {
    bar: indicatif::ProgressBar,
    start: Instant,
    done: usize,
    total: usize,
}

impl Progress for Bar {
    fn started(&mut self, study: &str, done_before: usize, to_go: usize) {
        eprintln!("{study}: {done_before} runs done before, {to_go} to go");
        self.total = to_go;
        self.bar
            .set_draw_target(indicatif::ProgressDrawTarget::stderr());
        self.bar.set_length(to_go as u64);
        self.start = Instant::now();
    }

    fn finished(&mut self, description: &str) {
        self.done += 1;
        self.bar.inc(1);
        let (done, total, seconds) = (self.done, self.total, self.start.elapsed().as_secs_f64());
        self.bar
            .suspend(|| eprintln!("[{done:>4}/{total}] {seconds:>5.0} s  {description}"));
    }

    fn stopped(&mut self) {
        self.bar.finish_and_clear();
    }
}
