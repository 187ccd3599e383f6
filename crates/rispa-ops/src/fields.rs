//! Field names in messages, as each front end names them.
//!
//! A library message names the request field it is about in backticks:
//! `` `repeats` = 0 is not allowed: give 1 … 10000 ``. The CLI shows the
//! field as its flag (`--repeats 0 is not allowed: …`), Python as its
//! keyword argument (`repeats = 0 is not allowed: …`), so that neither
//! front end's spelling leaks into the other's messages.

/// The request fields library messages name (in backticks); other
/// backticked words (a TOML key such as `` `topology` ``) stay as they are.
pub const FIELDS: &[&str] = &[
    "allow_overlap",
    "allow_unprepared_dac",
    "calibration",
    "closed_loop",
    "duration_secs",
    "fault",
    "final_window_secs",
    "horizon_secs",
    "max_step_secs",
    "output",
    "plateau_secs",
    "rate_hz",
    "realtime",
    "realtime_cpu",
    "realtime_priority",
    "repeats",
    "rest_secs",
    "rig",
    "rig_config",
    "sample_at_secs",
    "seed",
    "settle_secs",
    "sim",
    "spas",
    "speed",
    "step_secs",
    "terminal_weight",
];

/// `message` with every `` `field` `` of [`FIELDS`] replaced by `name(field)`, and every
/// `` `field` = `` by `name(field)` followed by `assign` (`" "` for a flag
/// and its value, `" = "` for a keyword).
///
/// # Examples
/// ```
/// use rispa_ops::fields::render;
///
/// let message = "`repeats` = 0 is not allowed: give 1 … 10000";
/// let flag = |field: &str| format!("--{}", field.replace('_', "-"));
/// assert_eq!(render(message, flag, " "), "--repeats 0 is not allowed: give 1 … 10000");
/// assert_eq!(render(message, |f: &str| f.to_string(), " = "), "repeats = 0 is not allowed: give 1 … 10000");
/// ```
pub fn render(message: &str, name: impl Fn(&str) -> String, assign: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(start) = rest.find('`') {
        let Some(length) = rest[start + 1..].find('`') else {
            break;
        };
        let field = &rest[start + 1..start + 1 + length];
        if !FIELDS.contains(&field) {
            // Not a field name: the backticks are the message's own.
            out.push_str(&rest[..start + 1]);
            rest = &rest[start + 1..];
            continue;
        }
        out.push_str(&rest[..start]);
        out.push_str(&name(field));
        rest = &rest[start + 2 + length..];
        if let Some(after) = rest.strip_prefix(" = ") {
            out.push_str(assign);
            rest = after;
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flag(field: &str) -> String {
        match field {
            "output" => "-o".into(),
            other => format!("--{}", other.replace('_', "-")),
        }
    }

    #[test]
    fn fields_become_flags_or_keywords_and_other_backticks_stay() {
        let message = "`output` x.mcap is the trajectory itself; `rest_secs` = -1 is not allowed";
        assert_eq!(
            render(message, flag, " "),
            "-o x.mcap is the trajectory itself; --rest-secs -1 is not allowed"
        );
        assert_eq!(
            render(message, |f: &str| f.to_string(), " = "),
            "output x.mcap is the trajectory itself; rest_secs = -1 is not allowed"
        );
        assert_eq!(
            render("run `rispa recover X`", flag, " "),
            "run `rispa recover X`"
        );
        assert_eq!(render("an odd ` here", flag, " "), "an odd ` here");
        assert_eq!(render("``", flag, " "), "``");
        assert_eq!(
            render("missing key `topology`: give `rig_config` = x", flag, " "),
            "missing key `topology`: give --rig-config x"
        );
    }
}
