//! Where things are in a TOML document: line and column of a byte offset, the dotted path of the
//! key at an offset, and the span of the value at a dotted path.
//!
//! serde errors carry a byte span but not the field's name, validation errors name the field but
//! not its line; these functions translate between the two so every scenario error can say
//! file, line and field.

use std::ops::Range;

use toml::de::{DeTable, DeValue};

/// 1-based line and column of byte `offset` in `src` (columns count characters).
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = src.get(..offset).unwrap_or(src);
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

/// One step of a dotted path: a table key or an array index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Segment {
    /// `key` in `a.key.b`.
    Key(String),
    /// `[i]` in `segments[2]`.
    Index(usize),
}

/// Parses `plant.friction.segments[2].fs` into segments. Keys may not be empty; an index must be
/// a non-negative integer in brackets directly after a key or another index.
pub fn parse_path(path: &str) -> Result<Vec<Segment>, String> {
    let mut out = Vec::new();
    if path.is_empty() {
        return Err("empty path".to_owned());
    }
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() {
            return Err(format!("empty key in `{path}`"));
        }
        out.push(Segment::Key(key.to_owned()));
        while !rest.is_empty() {
            let Some(close) = rest.find(']') else {
                return Err(format!("unclosed `[` in `{path}`"));
            };
            let idx = rest[1..close]
                .trim()
                .parse::<usize>()
                .map_err(|_| format!("`{}` is not an array index in `{path}`", &rest[..=close]))?;
            out.push(Segment::Index(idx));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(format!("unexpected `{rest}` after an index in `{path}`"));
            }
        }
    }
    Ok(out)
}

/// Formats segments back into the dotted form.
pub fn format_path(segments: &[Segment]) -> String {
    let mut s = String::new();
    for seg in segments {
        match seg {
            Segment::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Segment::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// The span of the value (or, for tables defined by a header, of the header) at `path`.
/// `None` when the document does not parse or the path is not in it (e.g. a defaulted field).
pub fn span_of_path(src: &str, path: &str) -> Option<Range<usize>> {
    let doc = DeTable::parse(src).ok()?;
    let segments = parse_path(path).ok()?;
    let mut table: &DeTable<'_> = doc.get_ref();
    let mut current: Option<&toml::Spanned<DeValue<'_>>> = None;
    for seg in &segments {
        let next = match (seg, current.map(|v| v.get_ref())) {
            (Segment::Key(k), None) => table.get(k.as_str())?,
            (Segment::Key(k), Some(DeValue::Table(t))) => {
                table = t;
                table.get(k.as_str())?
            }
            (Segment::Index(i), Some(DeValue::Array(a))) => a.get(*i)?,
            _ => return None,
        };
        current = Some(next);
    }
    current.map(|v| v.span())
}

/// The dotted path of the innermost key whose key or value contains byte `offset`.
pub fn path_at(src: &str, offset: usize) -> Option<String> {
    let doc = DeTable::parse(src).ok()?;
    let mut path = Vec::new();
    descend_table(doc.get_ref(), offset, &mut path);
    if path.is_empty() {
        None
    } else {
        Some(format_path(&path))
    }
}

fn descend_table(table: &DeTable<'_>, offset: usize, path: &mut Vec<Segment>) {
    for (k, v) in table.iter() {
        let ks = k.span();
        let vs = v.span();
        if ks.contains(&offset) || vs.contains(&offset) {
            path.push(Segment::Key(k.get_ref().to_string()));
            descend_value(v.get_ref(), offset, path);
            return;
        }
    }
    // Tables from `[header]` sections span only their header; their keys lie elsewhere.
    for (k, v) in table.iter() {
        if let DeValue::Table(t) = v.get_ref() {
            let mut sub = Vec::new();
            descend_table(t, offset, &mut sub);
            if !sub.is_empty() {
                path.push(Segment::Key(k.get_ref().to_string()));
                path.extend(sub);
                return;
            }
        }
        if let DeValue::Array(a) = v.get_ref() {
            for (i, item) in a.iter().enumerate() {
                if let DeValue::Table(t) = item.get_ref() {
                    let mut sub = Vec::new();
                    descend_table(t, offset, &mut sub);
                    if !sub.is_empty() {
                        path.push(Segment::Key(k.get_ref().to_string()));
                        path.push(Segment::Index(i));
                        path.extend(sub);
                        return;
                    }
                }
            }
        }
    }
}

fn descend_value(value: &DeValue<'_>, offset: usize, path: &mut Vec<Segment>) {
    match value {
        DeValue::Table(t) => descend_table(t, offset, path),
        DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                if item.span().contains(&offset) {
                    path.push(Segment::Index(i));
                    descend_value(item.get_ref(), offset, path);
                    return;
                }
            }
            // An array of tables: its items' spans are headers, the keys come after.
            for (i, item) in a.iter().enumerate() {
                if let DeValue::Table(t) = item.get_ref() {
                    let mut sub = Vec::new();
                    descend_table(t, offset, &mut sub);
                    if !sub.is_empty() {
                        path.push(Segment::Index(i));
                        path.extend(sub);
                        return;
                    }
                }
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "name = \"x\"\nts = 1e-4\n\n[plant.params]\neta = 950.0\n\n[[plant.friction.segments]]\nstart = 0.0\nfc = 25.0\n\n[[plant.friction.segments]]\nstart = 30.0\nfc = 30.0\n\n[metrics]\nwindows = [[0.0, 30.0], [30.0, 60.0]]\n";

    #[test]
    fn line_and_column() {
        assert_eq!(line_col(DOC, 0), (1, 1));
        let off = DOC.find("ts").unwrap();
        assert_eq!(line_col(DOC, off), (2, 1));
        let off = DOC.find("1e-4").unwrap();
        assert_eq!(line_col(DOC, off), (2, 6));
        assert_eq!(line_col(DOC, 10_000).0, DOC.matches('\n').count() + 1);
    }

    #[test]
    fn paths_round_trip() {
        let p = parse_path("plant.friction.segments[1].fc").unwrap();
        assert_eq!(p.len(), 5);
        assert_eq!(p[3], Segment::Index(1));
        assert_eq!(format_path(&p), "plant.friction.segments[1].fc");
        assert_eq!(format_path(&parse_path("a[0][2].b").unwrap()), "a[0][2].b");
        assert!(parse_path("").is_err());
        assert!(parse_path("a..b").is_err());
        assert!(parse_path("a[x]").is_err());
        assert!(parse_path("a[1").is_err());
        assert!(parse_path("a[1]b").is_err());
    }

    #[test]
    fn span_of_a_path_gives_its_line() {
        let line = |p: &str| span_of_path(DOC, p).map(|s| line_col(DOC, s.start).0);
        assert_eq!(line("ts"), Some(2));
        assert_eq!(line("plant.params.eta"), Some(5));
        assert_eq!(line("plant.friction.segments[1].fc"), Some(13));
        assert_eq!(line("metrics.windows[1]"), Some(16));
        assert_eq!(line("plant.params.k"), None);
        assert_eq!(line("ts.x"), None);
    }

    #[test]
    fn path_at_an_offset() {
        let at = |needle: &str| path_at(DOC, DOC.find(needle).unwrap());
        assert_eq!(at("1e-4").as_deref(), Some("ts"));
        assert_eq!(at("950.0").as_deref(), Some("plant.params.eta"));
        assert_eq!(
            at("fc = 30.0").as_deref(),
            Some("plant.friction.segments[1].fc")
        );
        assert_eq!(at("[30.0, 60.0]").as_deref(), Some("metrics.windows[1]"));
    }
}
