//! The registry: the one table of controller kinds and plant kinds.
//!
//! Everything that lists kinds comes from the two tables below:
//! [`ControllerConfig`] (the `[controller]` table, tagged by `kind`, its
//! serialisation, its defaults and its build), [`AnyController`] (the built
//! controller, one variant per kind, so the loop is monomorphised per kind),
//! [`with_controller!`](crate::with_controller), [`ControllerConfig::KINDS`]
//! (which the C ABI and the Python package read), and likewise
//! [`AnyPlant`] and [`with_plant!`](crate::with_plant).
//!
//! Adding a controller = its file in `nnadapt-core/src/control/` (a config
//! implementing [`ControllerKind`](nnadapt_core::control::ControllerKind)
//! and a [`Controller`](nnadapt_core::control::Controller)) + one line in
//! [`for_each_controller!`]; docs/contributing.md walks through it.

pub use nnadapt_core::control::{ComputedTorqueConfig, ControllerKind, LewisNnConfig, NnAdaptiveConfig, OperationalSpaceConfig, PdConfig, SlotineLiConfig};
pub use nnadapt_core::plant::{ChainParam, ChainPlant, TwoLinkParam, TwoLinkPlant};

/// The controller kinds: `Variant = "kind" built_in: Config,` — the first is the
/// default; `built_in` is false for kinds that need something from outside
/// (a Python object, a library) and so are not in [`ControllerConfig::BUILT_IN`].
/// Calls `$crate::$m! { (args) table }`.
#[doc(hidden)]
#[macro_export]
macro_rules! for_each_controller {
    ($m:ident $($args:tt)*) => {
        $crate::$m! { ($($args)*)
            NnAdaptive = "nn_adaptive" true: $crate::registry::NnAdaptiveConfig,
            Pd = "pd" true: $crate::registry::PdConfig,
            ComputedTorque = "computed_torque" true: $crate::registry::ComputedTorqueConfig,
            SlotineLi = "slotine_li" true: $crate::registry::SlotineLiConfig,
            LewisNn = "lewis_nn" true: $crate::registry::LewisNnConfig,
            OperationalSpace = "operational_space" true: $crate::registry::OperationalSpaceConfig,
            Python = "python" false: $crate::foreign::PythonConfig,
            Plugin = "plugin" false: $crate::plugin::PluginConfig,
        }
    };
}

/// The plant kinds: `Variant: Plant,` (events of `Plant::Param`).
#[doc(hidden)]
#[macro_export]
macro_rules! for_each_plant {
    ($m:ident $($args:tt)*) => {
        $crate::$m! { ($($args)*)
            TwoLink: $crate::registry::TwoLinkPlant,
            Chain: $crate::registry::ChainPlant,
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __controller_types {
    (() $first:ident = $first_name:literal $first_b:literal: $first_cfg:ty, $($var:ident = $name:literal $b:literal: $cfg:ty,)*) => {
        /// `[controller]`, tagged by `kind`; the first kind of the registry by default.
        #[derive(Debug, Clone, PartialEq, serde::Deserialize)]
        #[serde(rename = "kind")]
        pub enum ControllerConfig {
            #[serde(rename = $first_name)]
            $first($first_cfg),
            $(#[serde(rename = $name)] $var($cfg),)*
        }
        nnadapt_core::serialize_tagged!(ControllerConfig, kind, { $first => $first_name, $($var => $name,)* });

        impl Default for ControllerConfig {
            fn default() -> Self {
                ControllerConfig::$first(Default::default())
            }
        }

        impl ControllerConfig {
            /// Every kind, in the registry's order.
            pub const KINDS: &'static [&'static str] = &[$first_name, $($name,)*];
            /// The kinds that build from their table alone (what `compare` runs by default).
            pub const BUILT_IN: &'static [&'static str] = &{
                const ALL: [(&str, bool); 1 + [$($name,)*].len()] = [($first_name, $first_b), $(($name, $b),)*];
                const N: usize = { let mut n = 0; let mut i = 0; while i < ALL.len() { if ALL[i].1 { n += 1; } i += 1; } n };
                let mut out = [""; N];
                let (mut i, mut k) = (0, 0);
                while i < ALL.len() {
                    if ALL[i].1 {
                        out[k] = ALL[i].0;
                        k += 1;
                    }
                    i += 1;
                }
                out
            };

            /// Fills every default that depends on the joints or on the plant (`scale`: a chain's inertia, for the derived defaults).
            pub fn resolve(&mut self, nq: usize, plant: &nnadapt_core::plant::RigidModel, scale: Option<&nnadapt_core::control::derived::ArmScale>) {
                match self {
                    ControllerConfig::$first(c) => $crate::registry::ControllerKind::resolve(c, nq, plant, scale),
                    $(ControllerConfig::$var(c) => $crate::registry::ControllerKind::resolve(c, nq, plant, scale),)*
                }
            }

            /// Checks every setting and builds the controller.
            pub fn build(&self, nq: usize, plant: &nnadapt_core::plant::RigidModel) -> Result<AnyController, nnadapt_core::ConfigError> {
                Ok(match self {
                    ControllerConfig::$first(c) => AnyController::$first($crate::registry::ControllerKind::build(c, nq, plant)?),
                    $(ControllerConfig::$var(c) => AnyController::$var($crate::registry::ControllerKind::build(c, nq, plant)?),)*
                })
            }
        }

        /// Every controller kind, built. The loop is monomorphised per kind
        /// ([`with_controller!`](crate::with_controller)).
        #[derive(Debug, Clone)]
        pub enum AnyController {
            $first(<$first_cfg as $crate::registry::ControllerKind>::Controller),
            $($var(<$cfg as $crate::registry::ControllerKind>::Controller),)*
        }

        impl AnyController {
            /// The kind's name as in a scenario file (`kind = "…"`).
            pub fn kind(&self) -> &'static str {
                match self {
                    AnyController::$first(_) => $first_name,
                    $(AnyController::$var(_) => $name,)*
                }
            }
            /// The kind's name as a C string (static storage, for the C ABI).
            pub fn kind_c(&self) -> &'static core::ffi::CStr {
                let bytes: &'static [u8] = match self {
                    AnyController::$first(_) => concat!($first_name, "\0").as_bytes(),
                    $(AnyController::$var(_) => concat!($name, "\0").as_bytes(),)*
                };
                core::ffi::CStr::from_bytes_with_nul(bytes).expect("a kind's name has no NUL")
            }
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __plant_types {
    (() $($var:ident: $plant:ty,)*) => {
        /// Every plant kind, built, with its events (sorted by time). The loop is
        /// monomorphised per kind ([`with_plant!`](crate::with_plant)).
        #[derive(Debug, Clone)]
        pub enum AnyPlant {
            $($var($plant, Vec<$crate::event::Event<<$plant as nnadapt_core::plant::Plant>::Param>>),)*
        }
    };
}

crate::for_each_controller!(__controller_types);
crate::for_each_plant!(__plant_types);

/// `with_controller!(any, |c| body)`: `body` with `c` bound to the concrete controller.
#[macro_export]
macro_rules! with_controller {
    ($any:expr, |$c:ident| $body:expr) => {
        $crate::for_each_controller!(__with_controller_match ($any) $c ($body))
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __with_controller_match {
    ((($any:expr) $c:ident ($body:expr)) $($var:ident = $name:literal $b:literal: $cfg:ty,)*) => {
        match $any {
            $($crate::AnyController::$var($c) => $body,)*
        }
    };
}

/// `with_plant!(any, |p, events| body)`: `body` with `p` bound to the concrete plant and `events` to its events.
#[macro_export]
macro_rules! with_plant {
    ($any:expr, |$p:ident, $ev:ident| $body:expr) => {
        $crate::for_each_plant!(__with_plant_match ($any) $p $ev ($body))
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __with_plant_match {
    ((($any:expr) $p:ident $ev:ident ($body:expr)) $($var:ident: $plant:ty,)*) => {
        match $any {
            $($crate::registry::AnyPlant::$var($p, $ev) => $body,)*
        }
    };
}
