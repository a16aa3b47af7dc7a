//! `kind = "plugin"`: a controller in a shared library with the C interface
//! of `include/nnadapt_plugin.h`, loaded with `libloading`.

use std::ffi::{c_char, CString};
use std::sync::Arc;

use libloading::Library;
use nnadapt_core::control::RefSample;
use nnadapt_core::{ConfigError, StepStatus};

use nnadapt_core::control::ControllerKind;
use nnadapt_core::plant::RigidModel;
use serde::{Deserialize, Serialize};

use crate::foreign::{Foreign, ForeignInstance, ForeignLaw};

/// The version of `include/nnadapt_plugin.h` this loader speaks.
pub const PLUGIN_ABI: u32 = 1;

type Create = unsafe extern "C" fn(*const c_char, usize, *mut c_char, usize) -> *mut Handle;
type StateLen = unsafe extern "C" fn(*const Handle) -> usize;
type InitialState = unsafe extern "C" fn(*const Handle, *mut f64);
type Compute = unsafe extern "C" fn(*mut Handle, f64, *const f64, *const f64, *const f64, *const f64, *const f64, *const f64, *mut f64, *mut f64) -> i32;
type Free = unsafe extern "C" fn(*mut Handle);

/// The plugin's opaque `nnadapt_plugin`.
#[repr(C)]
pub struct Handle {
    _private: [u8; 0],
}

/// The library's entry points (valid while `_lib` lives).
struct Api {
    create: Create,
    state_len: StateLen,
    initial_state: InitialState,
    compute: Compute,
    free: Free,
    _lib: Library,
}

/// A loaded plugin and its options; each loop gets its own handle.
pub struct Plugin {
    api: Arc<Api>,
    options: CString,
    nq: usize,
    state_len: usize,
    /// A handle for `initial_state` (made at load, so that errors show at build).
    probe: Instance,
    path: String,
}

impl std::fmt::Debug for Plugin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Plugin({:?}, nq = {})", self.path, self.nq)
    }
}

/// One handle.
struct Instance {
    api: Arc<Api>,
    h: *mut Handle,
}

// SAFETY: the header makes a handle usable from any thread, by one loop at a time;
// an Instance is owned by one loop.
unsafe impl Send for Instance {}
// SAFETY: the probe handle is only read (initial_state takes a const handle).
unsafe impl Sync for Instance {}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: h came from create and is freed once.
        unsafe { (self.api.free)(self.h) }
    }
}

impl Plugin {
    /// Loads `path`, checks its ABI version and creates a first handle for `nq` joints.
    pub fn load(path: &str, options: &str, nq: usize) -> Result<Self, ConfigError> {
        let bad = |m: String| ConfigError::new("library", format!("{path}: {m}"));
        if path.is_empty() {
            return Err(ConfigError::new("library", "expected the path of the plugin's shared library"));
        }
        let options = CString::new(options).map_err(|_| ConfigError::new("options", "expected text without NUL characters"))?;
        // SAFETY: loading runs the library's initialisers: the user asked for this library.
        let lib = unsafe { Library::new(path) }.map_err(|e| bad(format!("could not be loaded: {e}")))?;
        // SAFETY: the symbols' types are those of include/nnadapt_plugin.h; the ABI version is checked first.
        let api = unsafe {
            let sym = |name: &str| format!("has no function {name} (see include/nnadapt_plugin.h)");
            let abi: libloading::Symbol<unsafe extern "C" fn() -> u32> = lib.get(b"nnadapt_plugin_abi").map_err(|_| bad(sym("nnadapt_plugin_abi")))?;
            let v = abi();
            if v != PLUGIN_ABI {
                return Err(bad(format!("was built for plugin ABI {v}; this nnadapt loads ABI {PLUGIN_ABI}")));
            }
            Api {
                create: *lib.get::<Create>(b"nnadapt_plugin_create").map_err(|_| bad(sym("nnadapt_plugin_create")))?,
                state_len: *lib.get::<StateLen>(b"nnadapt_plugin_state_len").map_err(|_| bad(sym("nnadapt_plugin_state_len")))?,
                initial_state: *lib.get::<InitialState>(b"nnadapt_plugin_initial_state").map_err(|_| bad(sym("nnadapt_plugin_initial_state")))?,
                compute: *lib.get::<Compute>(b"nnadapt_plugin_compute").map_err(|_| bad(sym("nnadapt_plugin_compute")))?,
                free: *lib.get::<Free>(b"nnadapt_plugin_free").map_err(|_| bad(sym("nnadapt_plugin_free")))?,
                _lib: lib,
            }
        };
        let api = Arc::new(api);
        let probe = create(&api, &options, nq).map_err(|m| ConfigError::new("options", format!("{path} refused them: {m}")))?;
        // SAFETY: a valid handle.
        let state_len = unsafe { (api.state_len)(probe.h) };
        Ok(Self { api, options, nq, state_len, probe, path: path.to_string() })
    }
}

fn create(api: &Arc<Api>, options: &CString, nq: usize) -> Result<Instance, String> {
    let mut err = vec![0 as c_char; 512];
    // SAFETY: options is NUL-terminated; err has err.len() bytes.
    let h = unsafe { (api.create)(options.as_ptr(), nq, err.as_mut_ptr(), err.len()) };
    if h.is_null() {
        err[511] = 0;
        // SAFETY: NUL-terminated above.
        let msg = unsafe { std::ffi::CStr::from_ptr(err.as_ptr()) }.to_string_lossy().into_owned();
        return Err(if msg.is_empty() { "nnadapt_plugin_create returned NULL".into() } else { msg });
    }
    Ok(Instance { api: api.clone(), h })
}

impl ForeignLaw for Plugin {
    fn nq(&self) -> usize {
        self.nq
    }
    fn state_len(&self) -> usize {
        self.state_len
    }
    fn initial_state(&self, state: &mut [f64]) {
        // SAFETY: state has state_len values.
        unsafe { (self.api.initial_state)(self.probe.h, state.as_mut_ptr()) }
    }
    fn instance(&self) -> Box<dyn ForeignInstance> {
        // The options were accepted at load; a plugin that refuses them now fails each compute.
        match create(&self.api, &self.options, self.nq) {
            Ok(i) => Box::new(PluginInstance(Some(i))),
            Err(_) => Box::new(PluginInstance(None)),
        }
    }
}

struct PluginInstance(Option<Instance>);

impl ForeignInstance for PluginInstance {
    fn compute(&mut self, t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, state: &[f64], u: &mut [f64], rate: &mut [f64]) -> StepStatus {
        let Some(i) = &self.0 else { return StepStatus::External };
        // SAFETY: every slice has the lengths of the header (nq, state_len), checked by the loop.
        let s = unsafe { (i.api.compute)(i.h, t, q.as_ptr(), qd.as_ptr(), r.q.as_ptr(), r.qd.as_ptr(), r.qdd.as_ptr(), state.as_ptr(), u.as_mut_ptr(), rate.as_mut_ptr()) };
        if s == 0 {
            StepStatus::Ok
        } else {
            StepStatus::External
        }
    }
    fn message(&self) -> Option<String> {
        Some(if self.0.is_some() { "nnadapt_plugin_compute returned an error".into() } else { "nnadapt_plugin_create failed for this run".into() })
    }
}

/// `[controller]` with `kind = "plugin"`: a shared library with the C
/// interface of `include/nnadapt_plugin.h`, given `options` (any text) and nq.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PluginConfig {
    /// The library's path (relative to the scenario file when loaded from one).
    pub library: String,
    pub options: String,
}

impl ControllerKind for PluginConfig {
    type Controller = Foreign;
    fn resolve(&mut self, _nq: usize, _plant: &RigidModel, _scale: Option<&nnadapt_core::control::derived::ArmScale>) {}
    fn build(&self, nq: usize, _plant: &RigidModel) -> Result<Foreign, ConfigError> {
        let law = Plugin::load(&self.library, &self.options, nq)?;
        Foreign::new(Arc::new(law), nq)
    }
}
