//! Serialisation of the scenario's tagged tables (feature `serde`).
//!
//! A choice among kinds (a controller, an uncertainty term, a reference) is
//! a Rust enum with one newtype variant per kind. In a scenario file it is a
//! table whose tag key (`kind`, or `model` for the plant) names the variant
//! and whose other keys are the variant's. Deserialisation is derived, with the
//! container renamed to its tag key (`#[serde(rename = "kind")]`), which
//! `nnadapt-sim`'s deserializer reads; serialisation writes the tag first and
//! the variant's keys after it, through [`serialize_tagged!`]. (`kind!`: the
//! tag is required rather than defaulting to the first variant.)
//!
//! These derives read the scenario format only through `nnadapt-sim`'s
//! deserializer: another serde deserializer sees externally tagged enums,
//! and so does not read what `serialize_tagged!` writes.

/// `kind = "…"` followed by the variant's own keys.
#[derive(serde::Serialize)]
pub struct KindTagged<'a, T: serde::Serialize> {
    pub kind: &'static str,
    #[serde(flatten)]
    pub inner: &'a T,
}

/// `model = "…"` followed by the variant's own keys.
#[derive(serde::Serialize)]
pub struct ModelTagged<'a, T: serde::Serialize> {
    pub model: &'static str,
    #[serde(flatten)]
    pub inner: &'a T,
}

/// `serialize_tagged!(Enum, kind|model, { Variant => "name", … })` implements
/// `Serialize` for an enum of newtype variants as a tagged table.
#[macro_export]
macro_rules! serialize_tagged {
    ($ty:ident, kind, { $($var:ident => $name:literal),* $(,)? }) => {
        $crate::serialize_tagged!(@impl $ty, KindTagged, kind, { $($var => $name),* });
    };
    ($ty:ident, model, { $($var:ident => $name:literal),* $(,)? }) => {
        $crate::serialize_tagged!(@impl $ty, ModelTagged, model, { $($var => $name),* });
    };
    (@impl $ty:ident, $wrap:ident, $tag:ident, { $($var:ident => $name:literal),* }) => {
        impl serde::Serialize for $ty {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                match self {
                    $($ty::$var(inner) => $crate::tagged::$wrap { $tag: $name, inner }.serialize(s),)*
                }
            }
        }
        impl $ty {
            /// The tag of this variant as written in a scenario file.
            pub fn tag(&self) -> &'static str {
                match self {
                    $($ty::$var(_) => $name,)*
                }
            }
        }
    };
}

