//! A serde deserializer over a parsed TOML value that keeps the key path and
//! answers in the project's words.
//!
//! Derived `Deserialize` impls report mistakes through serde's structured
//! calls (`unknown_field(name, expected)`, `unknown_variant`, `missing_field`);
//! this deserializer turns them into [`ConfigError`]s with the key path and
//! the nearest valid key, and reports wrong types itself (it knows what was
//! asked for), so no message of serde's is parsed or shown.
//!
//! A tagged table (an enum of newtype variants whose container is renamed to
//! its tag key, see `nnadapt_core::tagged` and [`tagged`]) reads the tag from
//! that key; a table without it takes the enum's first variant, its
//! documented default, unless the tag is required (`kind!`). Plain enums take
//! a string only.

use std::fmt;

use nnadapt_core::ConfigError;
use serde::de::{self, DeserializeSeed, IntoDeserializer, Visitor};
use toml::Value;

/// A deserialisation error: a key path (innermost segment last) and a message.
#[derive(Debug)]
pub struct DeError {
    /// Segments from the innermost outwards (pushed while unwinding).
    rev_path: Vec<Seg>,
    message: String,
    /// An unknown or missing key of the table being read (not of one below
    /// it), which a tagged table words with its kind.
    key: Option<KeyIssue>,
}

#[derive(Debug)]
enum KeyIssue {
    Unknown { field: String, valid: &'static [&'static str] },
    Missing,
}

impl KeyIssue {
    /// The message, with ` for kind = "pd"` where a tagged table adds it.
    fn message(&self, kind: Option<(&str, &str)>) -> String {
        let of = kind.map_or(String::new(), |(tag, v)| format!(" for {tag} = \"{v}\""));
        match self {
            KeyIssue::Unknown { field, valid } => {
                format!("unknown key `{field}`{} (valid keys{of}: {})", hint(field, valid), valid.join(", "))
            }
            KeyIssue::Missing if of.is_empty() => "required key is missing".to_string(),
            KeyIssue::Missing => format!("required{of}"),
        }
    }
}

#[derive(Debug)]
enum Seg {
    Key(String),
    Index(usize),
}

impl DeError {
    fn new(message: impl Into<String>) -> Self {
        Self { rev_path: Vec::new(), message: message.into(), key: None }
    }

    fn at(mut self, seg: Seg) -> Self {
        // A key's own issue is its table's only until it leaves that table.
        if self.rev_path.len() >= 1 {
            self.key = None;
        }
        self.rev_path.push(seg);
        self
    }

    fn key_issue(issue: KeyIssue, field: &str) -> Self {
        let mut e = DeError::new(issue.message(None)).at(Seg::Key(field.to_string()));
        e.key = Some(issue);
        e
    }

    /// `controller.gains[0]`.
    fn path(&self) -> String {
        let mut p = String::new();
        for seg in self.rev_path.iter().rev() {
            match seg {
                Seg::Key(k) if p.is_empty() => p.push_str(k),
                Seg::Key(k) => {
                    p.push('.');
                    p.push_str(k);
                }
                Seg::Index(i) => p.push_str(&format!("[{i}]")),
            }
        }
        p
    }

    pub fn into_config_error(self) -> ConfigError {
        ConfigError::new(self.path(), self.message)
    }
}

impl fmt::Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path(), self.message)
    }
}

impl std::error::Error for DeError {}

/// The valid name nearest to `name`, if it is near enough to be a likely typo.
pub fn nearest<'a>(name: &str, valid: &[&'a str]) -> Option<&'a str> {
    let best = valid.iter().min_by_key(|v| strsim::levenshtein(name, v))?;
    let d = strsim::levenshtein(name, best);
    (d <= (best.len().max(name.len()) / 2).max(2)).then_some(*best)
}

fn hint(name: &str, valid: &[&str]) -> String {
    nearest(name, valid).map_or(String::new(), |n| format!("; did you mean `{n}`?"))
}

impl de::Error for DeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        DeError::new(msg.to_string())
    }

    fn unknown_field(field: &str, expected: &'static [&'static str]) -> Self {
        DeError::key_issue(KeyIssue::Unknown { field: field.to_string(), valid: expected }, field)
    }

    fn unknown_variant(variant: &str, expected: &'static [&'static str]) -> Self {
        DeError::new(format!("unknown value \"{variant}\" (expected one of: {}){}", expected.join(", "), hint(variant, expected)))
    }

    fn missing_field(field: &'static str) -> Self {
        DeError::key_issue(KeyIssue::Missing, field)
    }

    fn invalid_type(unexp: de::Unexpected<'_>, exp: &dyn de::Expected) -> Self {
        DeError::new(format!("expected {exp}, got {}", describe_unexpected(&unexp)))
    }

    fn invalid_length(len: usize, exp: &dyn de::Expected) -> Self {
        DeError::new(format!("expected {exp}, got {len} entries"))
    }
}

fn describe_unexpected(u: &de::Unexpected<'_>) -> String {
    use de::Unexpected::*;
    match u {
        Bool(b) => format!("{b}"),
        Unsigned(x) => format!("{x}"),
        Signed(x) => format!("{x}"),
        Float(x) => format!("{x:?}"),
        Str(s) => format!("\"{s}\""),
        Seq => "a list".into(),
        Map => "a table".into(),
        other => format!("{other}"),
    }
}

/// What a value is, for "expected …, got …".
fn describe(v: &Value) -> String {
    match v {
        Value::String(s) => format!("\"{s}\""),
        Value::Integer(i) => format!("{i}"),
        Value::Float(f) => format!("{f:?}"),
        Value::Boolean(b) => format!("{b}"),
        Value::Datetime(d) => format!("the date {d}"),
        Value::Array(_) => "a list".into(),
        Value::Table(_) => "a table".into(),
    }
}

fn expected(what: &str, v: &Value) -> DeError {
    DeError::new(format!("expected {what}, got {}", describe(v)))
}

/// The tag key of a tagged-table enum, and whether a table without it takes
/// the first variant: the container is renamed to `kind` or `model` (a
/// documented default) or to `kind!` (the tag is required).
fn tagged(container: &str) -> Option<(&'static str, bool)> {
    match container {
        "kind" => Some(("kind", true)),
        "model" => Some(("model", true)),
        "kind!" => Some(("kind", false)),
        _ => None,
    }
}

/// Deserializes `T` from a TOML value; errors carry the key path.
pub fn from_value<T: de::DeserializeOwned>(v: Value) -> Result<T, ConfigError> {
    T::deserialize(ValueDe(v)).map_err(DeError::into_config_error)
}

/// A TOML value as a serde deserializer.
pub struct ValueDe(pub Value);

impl<'de> IntoDeserializer<'de, DeError> for ValueDe {
    type Deserializer = ValueDe;
    fn into_deserializer(self) -> ValueDe {
        self
    }
}

macro_rules! forward_to_any {
    ($($m:ident)*) => {
        $(fn $m<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> { self.deserialize_any(v) })*
    };
}

impl<'de> de::Deserializer<'de> for ValueDe {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::String(s) => v.visit_string(s),
            Value::Integer(i) => v.visit_i64(i),
            Value::Float(f) => v.visit_f64(f),
            Value::Boolean(b) => v.visit_bool(b),
            Value::Datetime(d) => v.visit_string(d.to_string()),
            Value::Array(a) => v.visit_seq(Seq { it: a.into_iter().enumerate() }),
            Value::Table(t) => v.visit_map(Map { it: t.into_iter(), key: None, value: None }),
        }
    }

    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Boolean(b) => v.visit_bool(b),
            other => Err(expected("true or false", &other)),
        }
    }

    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Float(f) => v.visit_f64(f),
            Value::Integer(i) => v.visit_f64(i as f64),
            other => Err(expected("a number", &other)),
        }
    }

    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.deserialize_f64(v)
    }

    fn deserialize_u64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Integer(i) if i >= 0 => v.visit_u64(i as u64),
            other => Err(expected("a whole number >= 0", &other)),
        }
    }

    fn deserialize_u32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Integer(i) if (0..=u32::MAX as i64).contains(&i) => v.visit_u64(i as u64),
            other => Err(expected(&format!("a whole number from 0 to {}", u32::MAX), &other)),
        }
    }

    fn deserialize_i64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Integer(i) => v.visit_i64(i),
            other => Err(expected("a whole number", &other)),
        }
    }

    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::String(s) => v.visit_string(s),
            other => Err(expected("a string", &other)),
        }
    }

    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.deserialize_string(v)
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.deserialize_string(v)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Array(a) => v.visit_seq(Seq { it: a.into_iter().enumerate() }),
            other => Err(expected("a list", &other)),
        }
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Array(a) if a.len() == len => v.visit_seq(Seq { it: a.into_iter().enumerate() }),
            Value::Array(a) => Err(DeError::new(format!("expected a list of {len} entries, got {}", a.len()))),
            other => Err(expected(&format!("a list of {len} entries"), &other)),
        }
    }

    fn deserialize_map<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::Table(t) => v.visit_map(Map { it: t.into_iter(), key: None, value: None }),
            other => Err(expected("a table", &other)),
        }
    }

    fn deserialize_struct<V: Visitor<'de>>(self, _name: &'static str, _fields: &'static [&'static str], v: V) -> Result<V::Value, DeError> {
        self.deserialize_map(v)
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        // TOML has no null: a key that is present is a value.
        v.visit_some(self)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, v: V) -> Result<V::Value, DeError> {
        v.visit_newtype_struct(self)
    }

    fn deserialize_enum<V: Visitor<'de>>(self, name: &'static str, variants: &'static [&'static str], v: V) -> Result<V::Value, DeError> {
        match (self.0, tagged(name)) {
            // A plain choice: `projection = "box"`.
            (Value::String(s), None) => v.visit_enum(s.into_deserializer()),
            // A tagged table: `[controller] kind = "pd"`.
            (Value::Table(mut t), Some((tag, has_default))) => {
                let variant = match t.remove(tag) {
                    Some(Value::String(s)) => s,
                    Some(other) => return Err(expected("a string", &other).at(Seg::Key(tag.into()))),
                    None if has_default => variants.first().copied().unwrap_or_default().to_string(),
                    None => {
                        let e = DeError::new(format!("required (one of: {})", variants.join(", ")));
                        return Err(e.at(Seg::Key(tag.into())));
                    }
                };
                v.visit_enum(Tagged { tag, variant, rest: t })
            }
            (other, Some((tag, _))) => {
                let first = variants.first().copied().unwrap_or_default();
                Err(expected(&format!("a table such as {{{tag} = \"{first}\"}}"), &other))
            }
            (other, None) => Err(expected(&format!("one of {}", variants.join(", ")), &other)),
        }
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        v.visit_unit()
    }

    forward_to_any! {
        deserialize_i8 deserialize_i16 deserialize_i32 deserialize_i128 deserialize_u8 deserialize_u16
        deserialize_u128 deserialize_char deserialize_bytes deserialize_byte_buf deserialize_unit
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(self, _name: &'static str, v: V) -> Result<V::Value, DeError> {
        self.deserialize_any(v)
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(self, _name: &'static str, len: usize, v: V) -> Result<V::Value, DeError> {
        self.deserialize_tuple(len, v)
    }
}

struct Seq {
    it: std::iter::Enumerate<std::vec::IntoIter<Value>>,
}

impl<'de> de::SeqAccess<'de> for Seq {
    type Error = DeError;
    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, DeError> {
        match self.it.next() {
            Some((i, v)) => seed.deserialize(ValueDe(v)).map(Some).map_err(|e| e.at(Seg::Index(i))),
            None => Ok(None),
        }
    }
}

struct Map {
    it: toml::map::IntoIter<String, Value>,
    key: Option<String>,
    value: Option<Value>,
}

impl<'de> de::MapAccess<'de> for Map {
    type Error = DeError;
    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, DeError> {
        match self.it.next() {
            Some((k, v)) => {
                self.value = Some(v);
                self.key = Some(k.clone());
                // An unknown key's error already names it (see `unknown_field`).
                seed.deserialize(ValueDe(Value::String(k))).map(Some)
            }
            None => Ok(None),
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        let v = self.value.take().ok_or_else(|| DeError::new("value requested before its key"))?;
        let key = self.key.take().unwrap_or_default();
        seed.deserialize(ValueDe(v)).map_err(|e| e.at(Seg::Key(key)))
    }
}

/// A tagged table: the variant named by its tag key, and the other keys.
struct Tagged {
    tag: &'static str,
    variant: String,
    rest: toml::Table,
}

impl<'de> de::EnumAccess<'de> for Tagged {
    type Error = DeError;
    type Variant = Self;
    fn variant_seed<V: DeserializeSeed<'de>>(self, seed: V) -> Result<(V::Value, Self), DeError> {
        let name: de::value::StringDeserializer<DeError> = self.variant.clone().into_deserializer();
        let v = seed.deserialize(name).map_err(|e| e.at(Seg::Key(self.tag.into())))?;
        Ok((v, self))
    }
}

impl<'de> de::VariantAccess<'de> for Tagged {
    type Error = DeError;
    fn unit_variant(self) -> Result<(), DeError> {
        match self.rest.keys().next() {
            None => Ok(()),
            Some(k) => Err(DeError::new(format!("unknown key `{k}` ({} = \"{}\" takes no other keys)", self.tag, self.variant)).at(Seg::Key(k.clone()))),
        }
    }
    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value, DeError> {
        let (tag, variant) = (self.tag, self.variant);
        seed.deserialize(ValueDe(Value::Table(self.rest))).map_err(|mut e| {
            if let Some(issue) = &e.key {
                e.message = issue.message(Some((tag, &variant)));
            }
            e
        })
    }
    fn tuple_variant<V: Visitor<'de>>(self, _len: usize, _v: V) -> Result<V::Value, DeError> {
        Err(DeError::new("tuple variants are not part of the schema"))
    }
    fn struct_variant<V: Visitor<'de>>(self, _fields: &'static [&'static str], v: V) -> Result<V::Value, DeError> {
        v.visit_map(Map { it: self.rest.into_iter(), key: None, value: None })
    }
}

/// A JSON value (the Python front end's dicts) as a TOML value; `null` is
/// refused with its key path (TOML has none: leave the key out).
pub fn json_to_toml(v: serde_json::Value, path: &str) -> Result<Value, ConfigError> {
    use serde_json::Value as J;
    Ok(match v {
        J::Null => return Err(ConfigError::new(path, "expected a value, got None/null (leave the key out for its default)")),
        J::Bool(b) => Value::Boolean(b),
        J::Number(n) => match n.as_i64() {
            Some(i) => Value::Integer(i),
            None => Value::Float(n.as_f64().unwrap_or(f64::NAN)),
        },
        J::String(s) => Value::String(s),
        J::Array(a) => Value::Array(
            a.into_iter().enumerate().map(|(i, x)| json_to_toml(x, &format!("{path}[{i}]"))).collect::<Result<_, _>>()?,
        ),
        J::Object(o) => {
            let mut t = toml::Table::new();
            for (k, x) in o {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                t.insert(k, json_to_toml(x, &p)?);
            }
            Value::Table(t)
        }
    })
}
