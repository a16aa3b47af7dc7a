//! Errors across the boundary: the exception classes of `nnadapt.exceptions`,
//! the panic guard, Ctrl-C while the GIL is released.

use pyo3::prelude::*;

use nnadapt_sim::{ConfigError, SimError};

pub mod exc {
    pyo3::import_exception!(nnadapt.exceptions, ScenarioError);
    pyo3::import_exception!(nnadapt.exceptions, ConfigError);
    pyo3::import_exception!(nnadapt.exceptions, SimulationDiverged);
    pyo3::import_exception!(nnadapt.exceptions, StepError);
    pyo3::import_exception!(nnadapt.exceptions, InternalError);
}
pub use exc::{ConfigError as PyConfigError, InternalError, ScenarioError, SimulationDiverged, StepError};

/// A panic (a bug) becomes `nnadapt.InternalError`, never pyo3's
/// `PanicException` (which `except Exception` does not catch).
pub fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let what = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_default();
            Err(InternalError::new_err(format!("internal error (a bug; please report it): {what}")))
        }
    }
}

pub fn scenario_err(e: ConfigError) -> PyErr {
    ScenarioError::new_err((e.to_string(), e.path, e.message))
}

pub fn config_err(e: ConfigError) -> PyErr {
    PyConfigError::new_err((e.to_string(), e.path, e.message))
}

/// Ctrl-C and SIGTERM request that the core's runs stop (the core polls once
/// per control period while the GIL is released); Python's own handlers
/// still run after ours, so KeyboardInterrupt (or the CLI's SIGTERM handler)
/// follows once the call returns. Registered on the first run.
pub fn watch_signals() {
    #[cfg(unix)]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            for sig in [libc::SIGINT, libc::SIGTERM] {
                // A signal this process ignores (inherited, e.g. Dask workers started with SIGINT
                // ignored so that Ctrl-C reaches only the driver) stays ignored.
                // SAFETY: sigaction with a null new action only reads the current one.
                let mut old: libc::sigaction = unsafe { std::mem::zeroed() };
                if unsafe { libc::sigaction(sig, std::ptr::null(), &mut old) } == 0 && old.sa_sigaction == libc::SIG_IGN {
                    continue;
                }
                // SAFETY: the action is one atomic store, which is async-signal-safe.
                let _ = unsafe { signal_hook_registry::register(sig, nnadapt_sim::cancel::request) };
            }
        });
    }
    nnadapt_sim::cancel::clear();
}

/// After a run returns: a signal that arrived meanwhile is raised now
/// (Python's handler: KeyboardInterrupt; else KeyboardInterrupt ourselves).
pub fn raise_if_cancelled(py: Python<'_>) -> PyResult<()> {
    if nnadapt_sim::cancel::requested() {
        nnadapt_sim::cancel::clear();
        py.check_signals()?;
        return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted by a signal"));
    }
    Ok(())
}

pub fn sim_err(e: SimError, index: Option<usize>) -> PyErr {
    SimulationDiverged::new_err((e.to_string(), e.time, e.signal, e.reason, index))
}
