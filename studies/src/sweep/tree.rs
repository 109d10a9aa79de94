//! The scenario as a TOML value tree, and setting one dotted path in it.

use anyhow::{Context, Result};
use sbw_sim::scenario::Scenario;
use sbw_sim::toml_loc::{Segment, format_path, parse_path};

use super::spec::SweepError;

fn kind_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Sets `path` in `root` to `value`. Missing tables on the way are created (the scenario's
/// `deny_unknown_fields` then rejects a misspelt key by name); descending into a non-table,
/// indexing a non-array or an index out of range is an error naming the path.
pub fn set_path(root: &mut toml::Value, path: &str, value: toml::Value) -> Result<(), SweepError> {
    let segments = parse_path(path).map_err(|reason| SweepError::Path {
        path: path.to_owned(),
        reason,
    })?;
    let err = |upto: usize, reason: String| SweepError::Path {
        path: path.to_owned(),
        reason: if upto == 0 {
            reason
        } else {
            format!("{} {reason}", format_path(&segments[..upto]))
        },
    };
    let mut node = root;
    let last = segments.len() - 1;
    for (i, seg) in segments.iter().enumerate() {
        match seg {
            Segment::Key(k) => {
                let kind = kind_name(node);
                let toml::Value::Table(t) = node else {
                    return Err(err(
                        i,
                        format!("is {kind}, not a table: it has no field `{k}`"),
                    ));
                };
                if i == last {
                    t.insert(k.clone(), value);
                    return Ok(());
                }
                node = t
                    .entry(k.clone())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            }
            Segment::Index(idx) => {
                let kind = kind_name(node);
                let toml::Value::Array(a) = node else {
                    return Err(err(
                        i,
                        format!("is {kind}, not an array: it has no index [{idx}]"),
                    ));
                };
                let len = a.len();
                let Some(slot) = a.get_mut(*idx) else {
                    return Err(err(
                        i,
                        format!("has {len} entries: index [{idx}] is out of range"),
                    ));
                };
                if i == last {
                    *slot = value;
                    return Ok(());
                }
                node = slot;
            }
        }
    }
    Ok(())
}

/// The explicit value tree of a scenario (every default written out).
pub fn scenario_tree(s: &Scenario) -> Result<toml::Value> {
    toml::Value::try_from(s).context("serialising the scenario for the sweep")
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "name = \"t\"\nts = 1e-4\nduration = 0.01\n";

    fn base_tree() -> toml::Value {
        scenario_tree(&Scenario::from_toml_str(BASE, "t.toml").unwrap()).unwrap()
    }

    #[test]
    fn set_path_on_the_explicit_tree() {
        let mut t = base_tree();
        set_path(&mut t, "plant.params.eta", toml::Value::Float(500.0)).unwrap();
        set_path(
            &mut t,
            "plant.friction.segments[2].fc",
            toml::Value::Float(31.0),
        )
        .unwrap();
        let s = Scenario::from_value(t.clone(), "v").unwrap();
        assert_eq!(s.plant.params.eta, 500.0);
        let e = set_path(
            &mut t,
            "plant.friction.segments[9].fc",
            toml::Value::Float(1.0),
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `plant.friction.segments[9].fc`: plant.friction.segments has 6 entries: index [9] is out of range"
        );
        let e = set_path(&mut t, "ts.x", toml::Value::Float(1.0)).unwrap_err();
        assert!(e.to_string().contains("ts is a number, not a table"), "{e}");
        let e = set_path(&mut t, "plant[0]", toml::Value::Float(1.0)).unwrap_err();
        assert!(e.to_string().contains("not an array"), "{e}");
    }
}
