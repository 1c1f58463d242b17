//! Enums whose variants have names: on the command line, in files and in error messages.
//!
//! [`named_enum!`](crate::named_enum) writes such an enum once: the variants with their names,
//! and from them `ALL`, `name()`, [`Display`](std::fmt::Display), [`FromStr`](std::str::FromStr)
//! (an [`UnknownName`] listing the valid names; it converts into the crate's
//! [`Error`](crate::error::Error)) and the [`Named`] trait that generic code (the command
//! line's parsers) reads them through. This file depends on nothing else of the crate, so
//! any module may define a named enum.

/// A name that is none of an enum's names.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{name}' (expected one of: {expected})")]
pub struct UnknownName {
    /// What kind of name.
    pub what: &'static str,
    /// The name given.
    pub name: String,
    /// The accepted names, comma-separated.
    pub expected: String,
}

/// An enum whose every variant has a name.
pub trait Named: Copy + Sized + 'static {
    /// What the names name, for error messages ("kernel", "solver", ...).
    const WHAT: &'static str;

    /// Every variant, in declaration order.
    fn all() -> &'static [Self];

    /// The variant's name.
    fn name(self) -> &'static str;

    /// The variant called `s`, or an [`UnknownName`] listing the valid names.
    fn from_name(s: &str) -> Result<Self, UnknownName> {
        let all = Self::all();
        all.iter()
            .copied()
            .find(|&k| k.name() == s)
            .ok_or_else(|| UnknownName {
                what: Self::WHAT,
                name: s.to_string(),
                expected: names::<Self>().join(", "),
            })
    }
}

/// Serialises a named variant as its name (for `#[serde(serialize_with = ...)]`).
pub fn serialize_name<T: Named, S: serde::Serializer>(
    t: &T,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(t.name())
}

/// The names of every variant of `T`, in declaration order.
pub fn names<T: Named>() -> Vec<&'static str> {
    T::all().iter().map(|&k| k.name()).collect()
}

/// Defines a fieldless enum whose variants have names, with `ALL`, `name()`, `Display`,
/// `FromStr` and [`Named`](crate::named::Named):
///
/// ```
/// lmc_sph::named_enum! {
///     /// A colour.
///     #[derive(Clone, Copy, Debug, PartialEq, Eq)]
///     pub enum Colour("colour") {
///         /// Red.
///         Red = "red",
///         /// Dark blue.
///         DarkBlue = "dark-blue",
///     }
/// }
/// assert_eq!(Colour::ALL, [Colour::Red, Colour::DarkBlue]);
/// assert_eq!("dark-blue".parse::<Colour>().unwrap(), Colour::DarkBlue);
/// assert_eq!(Colour::Red.to_string(), "red");
/// let e = "green".parse::<Colour>().unwrap_err().to_string();
/// assert!(e.contains("red, dark-blue"));
/// ```
#[macro_export]
macro_rules! named_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident ($what:literal) {
            $( $(#[$vmeta:meta])* $variant:ident = $text:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis enum $name {
            $( $(#[$vmeta])* $variant ),+
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: [$name; [$($text),+].len()] = [$($name::$variant),+];

            /// The name used on the command line and in files.
            pub fn name(self) -> &'static str {
                match self {
                    $( $name::$variant => $text ),+
                }
            }
        }

        impl $crate::named::Named for $name {
            const WHAT: &'static str = $what;
            fn all() -> &'static [Self] {
                &$name::ALL
            }
            fn name(self) -> &'static str {
                $name::name(self)
            }
        }

        impl ::std::fmt::Display for $name {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.pad(self.name())
            }
        }

        impl ::std::str::FromStr for $name {
            type Err = $crate::named::UnknownName;
            fn from_str(s: &str) -> ::std::result::Result<Self, Self::Err> {
                <$name as $crate::named::Named>::from_name(s)
            }
        }
    };
}
