//! A guard that turns panics of third-party decoders into errors.
//!
//! The `laz` crate panics on some broken files instead of returning an error.
//! [`guarded`] runs a closure under [`std::panic::catch_unwind`] and, while
//! any guarded call is running, keeps the default panic message off stderr:
//! a process-wide panic hook stays silent while a global counter of running
//! guarded calls is above zero and otherwise delegates to the hook that was
//! installed before it. A global counter (not a thread-local flag) is needed
//! because `laz` decodes on rayon worker threads, where the panic hook runs.
//!
//! The price of a global counter is that an unrelated panic on another thread
//! during a guarded decode is not printed either; it still unwinds normally.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Once;

/// Number of guarded calls running right now, over all threads.
static GUARDED: AtomicUsize = AtomicUsize::new(0);
static HOOK: Once = Once::new();

fn install_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if GUARDED.load(Ordering::SeqCst) == 0 {
                previous(info);
            }
        }));
    });
}

/// Decrements the counter even when the closure unwinds.
struct Running;

impl Running {
    fn start() -> Self {
        GUARDED.fetch_add(1, Ordering::SeqCst);
        Running
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        GUARDED.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Runs `f`, returning its value, or the panic message if it panicked.
///
/// The panic message is not printed.
pub(crate) fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    install_hook();
    let running = Running::start();
    let result = catch_unwind(AssertUnwindSafe(f));
    drop(running);
    result.map_err(|payload| {
        if let Some(s) = payload.downcast_ref::<&str>() {
            (*s).to_string()
        } else if let Some(s) = payload.downcast_ref::<String>() {
            s.clone()
        } else {
            "unknown panic".to_string()
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_passes_through() {
        assert_eq!(guarded(|| 41 + 1), Ok(42));
    }

    #[test]
    fn panic_becomes_message() {
        let r: Result<(), String> = guarded(|| panic!("Variable-size chunks, but no chunk table"));
        assert_eq!(
            r,
            Err("Variable-size chunks, but no chunk table".to_string())
        );
        let r: Result<(), String> = guarded(|| panic!("at {}", 7));
        assert_eq!(r, Err("at 7".to_string()));
    }

    /// Runs this test binary again on the test `test` only and returns its
    /// stdout and stderr (where the child's panic messages, if any, go).
    fn run_child(test: &str) -> (String, String) {
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", test, "--nocapture", "--test-threads=1"])
            .env("UMBRAL_GUARD_CHILD", "1")
            .output()
            .unwrap();
        assert!(out.status.success());
        (
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }

    #[test]
    fn guarded_panics_are_silent_others_are_not() {
        if std::env::var_os("UMBRAL_GUARD_CHILD").is_some() {
            let r = guarded(|| rayon::join(|| (), || panic!("guarded-on-worker")));
            assert!(r.is_err());
            let r: Result<(), String> = guarded(|| panic!("guarded-on-caller"));
            assert!(r.is_err());
            let t = std::thread::spawn(|| panic!("unguarded-elsewhere")).join();
            assert!(t.is_err());
            println!("CHILD_DONE");
            return;
        }
        let (stdout, stderr) =
            run_child("io::guard::tests::guarded_panics_are_silent_others_are_not");
        assert!(stdout.contains("CHILD_DONE"), "{stdout}");
        assert!(!stderr.contains("guarded-on"), "{stderr}");
        assert!(stderr.contains("unguarded-elsewhere"), "{stderr}");
    }

    #[test]
    fn panic_on_rayon_thread_is_caught() {
        let r: Result<(), String> = guarded(|| {
            rayon::join(|| (), || panic!("worker"));
        });
        assert_eq!(r, Err("worker".to_string()));
    }
}
