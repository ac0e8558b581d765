//! Work on a thread of its own while Python keeps its interpreter: the GIL is released (other
//! Python threads run), Ctrl-C is seen within a tenth of a second (KeyboardInterrupt), and a
//! progress callback is called from the waiting thread with the work's counter.

use pyo3::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

/// How often the waiting thread looks at the signals and the progress.
const POLL: Duration = Duration::from_millis(100);

/// What the waiting thread watches.
#[derive(Default)]
pub struct Watch<'py> {
    /// Set on Ctrl-C, for work that stops early when asked (a sweep, an optimisation); the
    /// waiting thread then waits for it to stop. None: the work cannot be stopped, and Ctrl-C
    /// returns at once while it finishes on its own, its result dropped unseen.
    pub cancel: Option<Arc<AtomicBool>>,
    /// `callback(done, total)` with the work's counter, after each poll in which it moved.
    pub progress: Option<(Bound<'py, PyAny>, Arc<AtomicUsize>, usize)>,
}

impl<'py> Watch<'py> {
    /// The watch of work that stops when asked and counts its progress to `total`, with the
    /// counter the work advances and the flag it stops at.
    pub fn stoppable(
        progress: Option<Bound<'py, PyAny>>,
        total: usize,
    ) -> (Watch<'py>, Arc<AtomicUsize>, Arc<AtomicBool>) {
        let (counter, cancel) = (Arc::<AtomicUsize>::default(), Arc::<AtomicBool>::default());
        let watch = Watch {
            cancel: Some(cancel.clone()),
            progress: progress.map(|cb| (cb, counter.clone(), total)),
        };
        (watch, counter, cancel)
    }
}

/// Run `work` on its own thread and wait for it under `watch`.
pub fn wait<T: Send + 'static>(
    py: Python<'_>,
    watch: Watch<'_>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = mpsc::channel();
    // The waiting thread lends the receiver to each released-GIL wait: behind a lock, which
    // makes it shareable.
    let rx = Mutex::new(rx);
    std::thread::Builder::new()
        .name("cuffsim".into())
        .spawn(move || {
            // The receiver may be gone (Ctrl-C on work that cannot stop): nothing to tell.
            let _ = tx.send(work());
        })
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("cannot start: {e}")))?;
    let mut shown = usize::MAX;
    loop {
        match py.detach(|| lock(&rx).recv_timeout(POLL)) {
            Ok(value) => {
                report(&watch, &mut shown)?;
                return Ok(value);
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(pyo3::exceptions::PyRuntimeError::new_err(
                    "the computation panicked; this is a bug in cuffsim",
                ));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        // Ctrl-C, or a progress callback that raised (KeyboardInterrupt in a notebook's
        // callback, say): stop the work if it can be stopped, and raise.
        if let Err(e) = py.check_signals().and_then(|()| report(&watch, &mut shown)) {
            if let Some(cancel) = &watch.cancel {
                cancel.store(true, Ordering::Relaxed);
                // Stopping takes the work under way (a sweep's cases, an evaluation).
                let _ = py.detach(|| lock(&rx).recv());
            }
            return Err(e);
        }
    }
}

/// Call the progress callback if the counter moved since `shown`.
fn report(watch: &Watch<'_>, shown: &mut usize) -> PyResult<()> {
    if let Some((callback, counter, total)) = &watch.progress {
        let done = counter.load(Ordering::Relaxed);
        if done != *shown {
            *shown = done;
            callback.call1((done, *total))?;
        }
    }
    Ok(())
}

/// The receiver, whose lock only the waiting thread takes (never poisoned by another).
fn lock<T>(rx: &Mutex<mpsc::Receiver<T>>) -> MutexGuard<'_, mpsc::Receiver<T>> {
    rx.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}
