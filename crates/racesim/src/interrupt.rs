//! Cooperative interruption of long builds (sensor structures over big maps, many
//! environments), so that Ctrl-C in Python stops them.
//!
//! A caller that can be interrupted (the Python binding) installs a check on its thread with
//! [`with_check`]; long builds call [`poll`] between pieces of work. [`poll`] runs the check at
//! its first call and then at most every [`POLL_INTERVAL`]; once it reports an interrupt it returns
//! [`SimError::Interrupted`] (and keeps returning it, so the build unwinds at once). Without a
//! check on the thread [`poll`] is a thread-local lookup. Parallel loops poll from the thread
//! that drives them, between chunks of work.

use crate::error::SimError;
use std::cell::RefCell;
use std::time::{Duration, Instant};

/// Longest time between two runs of the installed check while a build polls.
pub const POLL_INTERVAL: Duration = Duration::from_millis(20);

struct Hook {
    check: Box<dyn FnMut() -> bool>,
    last: Option<Instant>,
    raised: bool,
}

thread_local! {
    static HOOK: RefCell<Option<Hook>> = const { RefCell::new(None) };
}

/// Runs `f` with `check` installed on this thread: [`poll`] calls `check` (true = stop).
/// The previous check, if any, is restored afterwards, also when `f` panics.
pub fn with_check<T>(check: impl FnMut() -> bool + 'static, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<Hook>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let prev = self.0.take();
            HOOK.with(|h| *h.borrow_mut() = prev);
        }
    }
    let hook = Hook {
        check: Box::new(check),
        last: None,
        raised: false,
    };
    let _restore = Restore(HOOK.with(|h| h.borrow_mut().replace(hook)));
    f()
}

/// `Err(SimError::Interrupted)` once this thread's check reports an interrupt, else `Ok`.
///
/// # Errors
/// [`SimError::Interrupted`] once an interrupt was reported.
pub fn poll() -> Result<(), SimError> {
    // Taken out while the check runs: the check may run code that builds (and polls) again.
    let Some(mut hook) = HOOK.with(|h| h.borrow_mut().take()) else {
        return Ok(());
    };
    if !hook.raised && hook.last.is_none_or(|t| t.elapsed() >= POLL_INTERVAL) {
        hook.raised = (hook.check)();
        hook.last = Some(Instant::now());
    }
    let raised = hook.raised;
    HOOK.with(|h| {
        let mut slot = h.borrow_mut();
        if slot.is_none() {
            *slot = Some(hook);
        }
    });
    if raised {
        Err(SimError::Interrupted)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;
    use std::rc::Rc;

    #[test]
    fn poll_without_a_check_is_ok() {
        assert!(poll().is_ok());
    }

    #[test]
    fn a_raised_check_interrupts_and_stays_raised_until_the_scope_ends() {
        let calls = Rc::new(Cell::new(0));
        let c = calls.clone();
        let r = with_check(
            move || {
                c.set(c.get() + 1);
                true
            },
            || (poll(), poll()),
        );
        assert!(matches!(r.0, Err(SimError::Interrupted)));
        assert!(matches!(r.1, Err(SimError::Interrupted)));
        assert_eq!(
            calls.get(),
            1,
            "the check runs once, then the interrupt sticks"
        );
        assert!(poll().is_ok(), "the check is gone after the scope");
    }

    #[test]
    fn the_check_runs_at_most_every_poll_interval() {
        let calls = Rc::new(Cell::new(0));
        let c = calls.clone();
        with_check(
            move || {
                c.set(c.get() + 1);
                false
            },
            || {
                let start = Instant::now();
                let mut polls = 0;
                while start.elapsed() < 3 * POLL_INTERVAL {
                    poll().unwrap();
                    polls += 1;
                }
                assert!(polls > 10);
            },
        );
        assert!((1..=4).contains(&calls.get()), "{} checks", calls.get());
    }

    #[test]
    fn nested_checks_restore_the_outer_one() {
        let r = with_check(
            || true,
            || {
                with_check(|| false, || poll().unwrap());
                poll()
            },
        );
        assert!(matches!(r, Err(SimError::Interrupted)));
    }
}
