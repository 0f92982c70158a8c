//! Cooperative interruption of long calls (Ctrl-C). The core cannot see signals: a caller that
//! can (the Python glue, polling Python's signal flag) runs the call under a flag with
//! [`run_under`] and raises it; the long loops take [`Interrupt::current`] once, on the calling
//! thread before they go parallel, and [`Interrupt::check`] it between chunks, returning
//! [`Error::Interrupted`]. A loop that runs under no flag (inside another parallel loop, or
//! called from Rust) checks nothing and costs one branch a chunk.

use crate::{Error, Result};
use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

thread_local! {
    // A thread-local, not an argument: every long entry point would otherwise take a flag that
    // only the glue ever sets.
    static FLAG: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// The flag a call runs under, if any; cheap to clone and shared by the call's parallel tasks.
#[derive(Debug, Clone, Default)]
pub struct Interrupt(Option<Arc<AtomicBool>>);

impl Interrupt {
    /// The flag the calling thread runs under (see [`run_under`]), or none.
    pub fn current() -> Self {
        Interrupt(FLAG.with(|f| f.borrow().clone()))
    }

    /// `Err(Error::Interrupted)` once the flag is raised.
    pub fn check(&self) -> Result<()> {
        match &self.0 {
            Some(flag) if flag.load(Ordering::Relaxed) => Err(Error::Interrupted),
            _ => Ok(()),
        }
    }
}

/// Runs `f` on this thread with `flag` as its [`Interrupt::current`]; the previous flag is put
/// back afterwards, also when `f` panics.
pub fn run_under<T>(flag: Arc<AtomicBool>, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<Arc<AtomicBool>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            FLAG.with(|f| *f.borrow_mut() = self.0.take());
        }
    }
    let _restore = Restore(FLAG.with(|f| f.borrow_mut().replace(flag)));
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_raised_flag_interrupts_only_the_calls_under_it() {
        let flag = Arc::new(AtomicBool::new(false));
        assert_eq!(Interrupt::current().check(), Ok(()));
        run_under(flag.clone(), || {
            let stop = Interrupt::current();
            assert_eq!(stop.check(), Ok(()));
            flag.store(true, Ordering::Relaxed);
            assert_eq!(stop.check(), Err(Error::Interrupted));
            assert_eq!(Interrupt::current().check(), Err(Error::Interrupted));
        });
        assert_eq!(
            Interrupt::current().check(),
            Ok(()),
            "the flag is dropped after the call"
        );
    }

    #[test]
    fn the_previous_flag_comes_back_after_a_panic() {
        let outer = Arc::new(AtomicBool::new(true));
        run_under(outer, || {
            let inner = Arc::new(AtomicBool::new(false));
            let result = std::panic::catch_unwind(|| run_under(inner, || panic!("boom")));
            assert!(result.is_err());
            assert_eq!(Interrupt::current().check(), Err(Error::Interrupted));
        });
    }
}
