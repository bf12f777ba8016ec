//! `wire_enum!`: a `#[repr(u32)]` enum that travels as a `u32`, with `ALL`, `name()` and a
//! checked `TryFrom<u32>` that refuses 0 and every unknown value.

/// Declares the enum, its `ALL` (value order), `name()` (the variant's name), the checked
/// conversion from `u32` (an [`UnknownValue`](crate::UnknownValue) naming `$what`) and
/// `From<Self> for u32`.
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident : $what:literal {
            $(
                $(#[$variant_meta:meta])*
                $variant:ident = $value:literal,
            )+
        }
    ) => {
        $(#[$meta])*
        #[repr(u32)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        $vis enum $name {
            $(
                $(#[$variant_meta])*
                $variant = $value,
            )+
        }

        impl $name {
            /// Every value, in value order.
            pub const ALL: &'static [Self] = &[$(Self::$variant),+];

            /// The variant's name, as the documents write it.
            #[must_use]
            pub const fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => stringify!($variant),)+
                }
            }
        }

        impl TryFrom<u32> for $name {
            type Error = $crate::UnknownValue;

            /// Refuses 0 (an unwritten field) and every value this version does not define.
            fn try_from(value: u32) -> Result<Self, $crate::UnknownValue> {
                match value {
                    $($value => Ok(Self::$variant),)+
                    _ => Err($crate::UnknownValue { what: $what, value }),
                }
            }
        }

        impl From<$name> for u32 {
            fn from(v: $name) -> u32 {
                v as u32
            }
        }
    };
}

pub(crate) use wire_enum;
