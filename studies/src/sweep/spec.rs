//! What a sweep is: axes of levels (each a set of assignments to dotted paths of the scenario
//! tree), the base tree and the seeds; and how `--vary PARAM=V1,V2,...` becomes an axis.

use sbw_sim::scenario::ControllerKind;
use sbw_sim::toml_loc::parse_path;
use thiserror::Error;

/// A bad `--vary` or path.
#[derive(Debug, Error, PartialEq)]
pub enum SweepError {
    /// `--vary` is not `PARAM=V1,V2,...`.
    #[error("--vary `{arg}`: {reason}")]
    Syntax {
        /// The argument.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// The path cannot be set in the scenario tree.
    #[error("parameter `{path}`: {reason}")]
    Path {
        /// The dotted path.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

/// One value of an axis: a label and the assignments it makes.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Shown in tables and plots.
    pub label: String,
    /// Numeric position for plots (the value, when it is a number).
    pub x: Option<f64>,
    /// `(dotted path, value)` pairs.
    pub assignments: Vec<(String, toml::Value)>,
}

/// One dimension of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Name (the parameter path for `--vary`).
    pub name: String,
    /// Its values.
    pub levels: Vec<Level>,
}

/// A whole study.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// Title.
    pub title: String,
    /// What the study asks (printed and written into the outputs).
    pub description: String,
    /// The scenario's (explicit) value tree.
    pub base: toml::Value,
    /// The grid.
    pub axes: Vec<Axis>,
    /// Monte Carlo seeds.
    pub seeds: Vec<u64>,
}

/// Splits `a,b,[1,2],"x,y"` at top-level commas.
pub(super) fn split_values(s: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let (mut depth, mut quote, mut start) = (0i32, None::<char>, 0);
    for (i, c) in s.char_indices() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                out.push(s[start..i].trim());
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(s[start..].trim());
    out
}

/// A TOML value from the command line; a bare word that is not TOML is a string.
pub fn parse_value(s: &str) -> toml::Value {
    let doc = format!("v = {s}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(s.to_owned())),
        Err(_) => toml::Value::String(s.to_owned()),
    }
}

fn numeric(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn label_of(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// `controller` alone means the controller to run.
fn canonical_path(path: &str) -> String {
    if path == "controller" {
        "controller.default".to_owned()
    } else {
        path.to_owned()
    }
}

/// Parses `PARAM=V1,V2,...` into an axis.
pub fn parse_vary(arg: &str) -> Result<Axis, SweepError> {
    let syntax = |reason: &str| SweepError::Syntax {
        arg: arg.to_owned(),
        reason: reason.to_owned(),
    };
    let (path, values) = arg
        .split_once('=')
        .ok_or_else(|| syntax("expected PARAM=V1,V2,..."))?;
    let path = canonical_path(path.trim());
    parse_path(&path).map_err(|e| SweepError::Path {
        path: path.clone(),
        reason: e,
    })?;
    let parts = split_values(values);
    if parts.iter().any(|p| p.is_empty()) {
        return Err(syntax("empty value"));
    }
    let levels = parts
        .into_iter()
        .map(|p| {
            let v = parse_value(p);
            Level {
                label: label_of(&v),
                x: numeric(&v),
                assignments: vec![(path.clone(), v)],
            }
        })
        .collect();
    Ok(Axis { name: path, levels })
}

/// The controller named by a level, for presets.
pub fn controller_level(kind: ControllerKind) -> Level {
    Level {
        label: kind.name().to_owned(),
        x: None,
        assignments: vec![(
            "controller.default".into(),
            toml::Value::String(kind.name().into()),
        )],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_split_at_top_level_commas() {
        assert_eq!(split_values("1e-4, 2e-4"), ["1e-4", "2e-4"]);
        assert_eq!(split_values("[1,2],[3,4]"), ["[1,2]", "[3,4]"]);
        assert_eq!(split_values("\"a,b\",c"), ["\"a,b\"", "c"]);
        assert_eq!(
            parse_value("ait2fls"),
            toml::Value::String("ait2fls".into())
        );
        assert_eq!(parse_value("3"), toml::Value::Integer(3));
        assert_eq!(parse_value("2.5e-4"), toml::Value::Float(2.5e-4));
        assert!(matches!(parse_value("[1, 2]"), toml::Value::Array(a) if a.len() == 2));
    }

    #[test]
    fn vary_parses_and_rejects() {
        let a = parse_vary("plant.params.eta=500,950").unwrap();
        assert_eq!(a.name, "plant.params.eta");
        assert_eq!(a.levels.len(), 2);
        assert_eq!(a.levels[1].x, Some(950.0));
        assert_eq!(
            parse_vary("controller=pid,nastsm").unwrap().name,
            "controller.default"
        );
        assert!(matches!(parse_vary("eta"), Err(SweepError::Syntax { .. })));
        assert!(matches!(
            parse_vary("eta=1,,2"),
            Err(SweepError::Syntax { .. })
        ));
        assert!(matches!(parse_vary("a..b=1"), Err(SweepError::Path { .. })));
    }
}
