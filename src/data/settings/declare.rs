//! `section!`: a scene section declared once. Each key is written one time, with its doc line,
//! its command-line flag's attributes, its type, its default and its own check; from that one
//! declaration come
//!
//! - the layer (`XSection`): every key optional, the TOML table (serde) and the command-line
//!   flags (clap, flattened into each command), one layer laid over another key by key
//!   (`overlay`);
//! - the resolved section (`XSettings`): every key with its value, `Default` from the declared
//!   defaults, a layer laid over it key by key (`XSection::apply`), each key's check with an
//!   error that names the key (`check_keys`);
//! - the key table (`XSettings::keys`): name, doc comment, default and value as the flag
//!   writes it, for `--help`'s defaults and `examples/scenes/reference.toml`
//!   (`SceneSettings::reference_toml`, which `frameless keys` prints).
//!
//! Keys under `optional` have no default: their resolved value is an `Option`.

use std::fmt::Display;

/// One key of a resolved section: `section.name`, its doc comment (its lines joined by `\n`),
/// and its value as a flag writes it and as TOML holds it (`None`: a key without a value, an
/// optional one unset).
#[derive(Clone, Debug, PartialEq)]
pub struct Key {
    /// `section.name`.
    pub name: &'static str,
    /// Its doc comment, lines joined by newlines.
    pub doc: &'static str,
    /// Its value as a flag writes it.
    pub text: Option<String>,
    /// Its value as TOML holds it.
    pub toml: Option<toml::Value>,
}

impl Key {
    /// The key `name` holding `value`.
    pub fn of<T: Display + serde::Serialize>(name: &'static str, doc: &'static str, value: Option<&T>) -> Key {
        Key { name, doc, text: value.map(|v| v.to_string()), toml: value.and_then(|v| toml::Value::try_from(v).ok()) }
    }

    /// The key's name within its section (`ratio` for `sampler.ratio`): its flag's id.
    pub fn field(&self) -> &'static str {
        self.name.rsplit('.').next().unwrap_or(self.name)
    }
}


/// Declares a scene section once (see the module's documentation).
macro_rules! section {
    (
        $(#[$meta:meta])*
        $layer:ident => $resolved:ident, $section:literal {
            $(
                $(#[doc = $doc:literal])*
                $(#[arg($($arg:tt)*)])?
                $key:ident : $ty:ty = $default:expr $(, check $check:expr)? ;
            )*
        }
        $(optional {
            $(
                $(#[doc = $odoc:literal])*
                $(#[arg($($oarg:tt)*)])?
                $okey:ident : $oty:ty $(, check $ocheck:expr)? ;
            )*
        })?
    ) => {
        $(#[$meta])*
        ///
        /// The layer: every key optional, as a TOML table and as command-line flags.
        #[derive(Clone, Debug, Default, PartialEq, clap::Args, serde::Serialize, serde::Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct $layer {
            $(
                $(#[doc = $doc])*
                #[arg(long $(, $($arg)*)?)]
                #[serde(skip_serializing_if = "Option::is_none")]
                pub $key: Option<$ty>,
            )*
            $($(
                $(#[doc = $odoc])*
                #[arg(long $(, $($oarg)*)?)]
                #[serde(skip_serializing_if = "Option::is_none")]
                pub $okey: Option<$oty>,
            )*)?
        }

        $(#[$meta])*
        ///
        /// Resolved: every key with its value (the declared default where no layer sets it).
        #[derive(Clone, Debug, PartialEq, serde::Serialize)]
        pub struct $resolved {
            $(
                $(#[doc = $doc])*
                pub $key: $ty,
            )*
            $($(
                $(#[doc = $odoc])*
                pub $okey: Option<$oty>,
            )*)?
        }

        impl Default for $resolved {
            fn default() -> Self {
                $resolved {
                    $($key: $default,)*
                    $($($okey: None,)*)?
                }
            }
        }

        impl $layer {
            /// `over`'s keys replace this layer's, key by key.
            pub fn overlay(&mut self, over: &$layer) {
                $(if over.$key.is_some() { self.$key = over.$key.clone(); })*
                $($(if over.$okey.is_some() { self.$okey = over.$okey.clone(); })*)?
            }

            /// The keys this layer sets replace `base`'s.
            pub fn apply(&self, base: &mut $resolved) {
                $(if let Some(value) = &self.$key { base.$key = value.clone(); })*
                $($(if let Some(value) = &self.$okey { base.$okey = Some(value.clone()); })*)?
            }

            /// This layer over the defaults, each key checked.
            pub fn resolve(&self) -> Result<$resolved, crate::SettingError> {
                let mut resolved = $resolved::default();
                self.apply(&mut resolved);
                resolved.check_keys()?;
                Ok(resolved)
            }
        }

        impl $resolved {
            /// The section's name in a scene file.
            pub const SECTION: &'static str = $section;

            /// Each key's own check (what one key's value must be, whatever the others say);
            /// the error names the key.
            pub fn check_keys(&self) -> Result<(), crate::SettingError> {
                $($(
                    let check: fn(&$ty) -> Result<(), String> = $check;
                    check(&self.$key).map_err(|message| crate::SettingError::new(concat!($section, ".", stringify!($key)), message))?;
                )?)*
                $($($(
                    if let Some(value) = &self.$okey {
                        let check: fn(&$oty) -> Result<(), String> = $ocheck;
                        check(value).map_err(|message| crate::SettingError::new(concat!($section, ".", stringify!($okey)), message))?;
                    }
                )?)*)?
                Ok(())
            }

            /// These settings with `change` made to them.
            pub fn with(&self, change: impl FnOnce(&mut $resolved)) -> $resolved {
                let mut changed = self.clone();
                change(&mut changed);
                changed
            }

            /// Every key with its value here, in declaration order.
            pub fn keys(&self) -> Vec<$crate::data::settings::Key> {
                vec![
                    $($crate::data::settings::Key::of(
                        concat!($section, ".", stringify!($key)),
                        concat!($($doc, "\n"),*),
                        Some(&self.$key),
                    ),)*
                    $($($crate::data::settings::Key::of(
                        concat!($section, ".", stringify!($okey)),
                        concat!($($odoc, "\n"),*),
                        self.$okey.as_ref(),
                    ),)*)?
                ]
            }
        }
    };
}

pub(crate) use section;
