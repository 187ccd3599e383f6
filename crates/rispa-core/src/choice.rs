//! Closed choices: enums whose every variant has one name, one table each.
//!
//! A front end never spells a choice's names itself: the CLI's parser
//! (clap's possible values) and Python's conversion both read
//! [`Choice::VARIANTS`] and parse with [`Choice::parse`], so a new variant
//! is one line in one table.
//!
//! # Examples
//! ```
//! use rispa_core::choice::Choice;
//! use rispa_core::simulate::Integrator;
//!
//! assert_eq!(Integrator::parse("rk4").unwrap(), Integrator::Rk4);
//! assert_eq!(Integrator::Rk4.name(), "rk4");
//! let err = Integrator::parse("euler").unwrap_err().to_string();
//! assert_eq!(err, "unknown integrator 'euler': allowed are auto, exact, rk4");
//! ```

/// A closed choice: every variant, its name and a one-line description.
pub trait Choice: Copy + PartialEq + Sized + 'static {
    /// What the choice is called in messages (`controller`, `integrator`).
    const WHAT: &'static str;
    /// Every variant with its name and what it does, in the order of the docs.
    const VARIANTS: &'static [(Self, &'static str, &'static str)];
    /// Other names a variant is also known by (none by default).
    const ALIASES: &'static [(&'static str, Self)] = &[];

    /// The variant's name.
    fn name(self) -> &'static str {
        Self::VARIANTS
            .iter()
            .find(|(variant, ..)| *variant == self)
            .map_or("", |(_, name, _)| name)
    }

    /// The variant's one-line description.
    fn help(self) -> &'static str {
        Self::VARIANTS
            .iter()
            .find(|(variant, ..)| *variant == self)
            .map_or("", |(.., help)| help)
    }

    /// Every name, in the order of the docs.
    fn names() -> Vec<&'static str> {
        Self::VARIANTS.iter().map(|(_, name, _)| *name).collect()
    }

    /// The variant named `text`.
    ///
    /// # Errors
    /// [`UnknownChoice`] naming the choice, the text and every allowed name.
    fn parse(text: &str) -> Result<Self, UnknownChoice> {
        Self::VARIANTS
            .iter()
            .find(|(_, name, _)| *name == text)
            .map(|(variant, ..)| *variant)
            .or_else(|| {
                Self::ALIASES
                    .iter()
                    .find(|(alias, _)| *alias == text)
                    .map(|(_, variant)| *variant)
            })
            .ok_or_else(|| UnknownChoice {
                what: Self::WHAT,
                given: text.to_string(),
                allowed: Self::names(),
            })
    }
}

/// A name that is not one of a choice's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{given}': allowed are {}", allowed.join(", "))]
pub struct UnknownChoice {
    /// What the choice is called.
    pub what: &'static str,
    /// The text given.
    pub given: String,
    /// Every allowed name.
    pub allowed: Vec<&'static str>,
}

/// `FromStr` and `Display` for a [`Choice`], from its table.
#[macro_export]
macro_rules! choice_traits {
    ($choice:ty) => {
        impl ::std::str::FromStr for $choice {
            type Err = $crate::choice::UnknownChoice;

            fn from_str(text: &str) -> ::std::result::Result<Self, Self::Err> {
                <$choice as $crate::choice::Choice>::parse(text)
            }
        }

        impl ::std::fmt::Display for $choice {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str($crate::choice::Choice::name(*self))
            }
        }
    };
}

/// Whether a choice's table is sound: every name and alias appears once,
/// every variant once, and each name and alias parses back to its variant.
/// For the tests of the crates that define choices.
///
/// # Errors
/// The first problem, in one line.
pub fn check_table<T: Choice + std::fmt::Debug>() -> Result<(), String> {
    let mut seen: Vec<&str> = Vec::new();
    for (k, (variant, name, help)) in T::VARIANTS.iter().enumerate() {
        if T::VARIANTS[..k].iter().any(|(v, ..)| v == variant) {
            return Err(format!("{}: {variant:?} is listed twice", T::WHAT));
        }
        if name.is_empty() || help.is_empty() {
            return Err(format!(
                "{}: {variant:?} needs a name and a help line",
                T::WHAT
            ));
        }
        seen.push(name);
    }
    seen.extend(T::ALIASES.iter().map(|(alias, _)| *alias));
    for (k, name) in seen.iter().enumerate() {
        if seen[..k].contains(name) {
            return Err(format!("{}: the name '{name}' appears twice", T::WHAT));
        }
    }
    for &(variant, name, _) in T::VARIANTS {
        if T::parse(name) != Ok(variant) || variant.name() != name {
            return Err(format!(
                "{}: '{name}' does not parse back to {variant:?}",
                T::WHAT
            ));
        }
    }
    for &(alias, variant) in T::ALIASES {
        if T::parse(alias) != Ok(variant) {
            return Err(format!(
                "{}: alias '{alias}' does not parse to {variant:?}",
                T::WHAT
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::ControllerKind;
    use crate::simulate::Integrator;

    #[test]
    fn the_cores_choices_have_sound_tables() {
        check_table::<Integrator>().unwrap();
        check_table::<ControllerKind>().unwrap();
    }

    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Twice {
        A,
        B,
    }

    impl Choice for Twice {
        const WHAT: &'static str = "twice";
        const VARIANTS: &'static [(Self, &'static str, &'static str)] =
            &[(Twice::A, "a", "the first"), (Twice::B, "a", "the second")];
    }

    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Aliased {
        A,
        B,
    }

    impl Choice for Aliased {
        const WHAT: &'static str = "aliased";
        const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[
            (Aliased::A, "a", "the first"),
            (Aliased::B, "b", "the second"),
        ];
        const ALIASES: &'static [(&'static str, Self)] = &[("first", Aliased::A)];
    }

    #[test]
    fn a_table_with_a_name_twice_is_refused_and_aliases_parse() {
        assert_eq!(
            check_table::<Twice>().unwrap_err(),
            "twice: the name 'a' appears twice"
        );
        assert!(Twice::parse("b").is_err());
        check_table::<Aliased>().unwrap();
        assert_eq!(Aliased::parse("first"), Ok(Aliased::A));
        assert_eq!(Aliased::A.name(), "a");
        assert_eq!(Aliased::B.help(), "the second");
        let err = Aliased::parse("c").unwrap_err();
        assert_eq!(err.to_string(), "unknown aliased 'c': allowed are a, b");
    }
}
