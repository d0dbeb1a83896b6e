//! Finding where a key path is written in a scenario file.
//!
//! Every error about a scenario names a key path (`robots[0].links[2].alpha`); this module maps
//! such a path back to a byte span of the parsed document, and a byte offset to line:column.

use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Segment {
    Key(String),
    Index(usize),
}

/// Splits `a.b[2]."c.d".e` into segments. Keys may be bare or double-quoted (with `\"` and
/// `\\` escapes); anything unparsable ends the path, which then resolves as far as it goes.
fn segments(path: &str) -> Vec<Segment> {
    let mut out = Vec::new();
    let mut chars = path.chars().peekable();
    while let Some(&c) = chars.peek() {
        match c {
            '.' => {
                chars.next();
            }
            '[' => {
                chars.next();
                let digits: String =
                    std::iter::from_fn(|| chars.next_if(|c| c.is_ascii_digit())).collect();
                match (digits.parse(), chars.next()) {
                    (Ok(i), Some(']')) => out.push(Segment::Index(i)),
                    _ => break,
                }
            }
            '"' => {
                chars.next();
                let mut key = String::new();
                let mut closed = false;
                while let Some(c) = chars.next() {
                    match c {
                        '\\' => key.extend(chars.next()),
                        '"' => {
                            closed = true;
                            break;
                        }
                        c => key.push(c),
                    }
                }
                if !closed {
                    break;
                }
                out.push(Segment::Key(key));
            }
            _ => {
                let key: String =
                    std::iter::from_fn(|| chars.next_if(|c| *c != '.' && *c != '[')).collect();
                out.push(Segment::Key(key));
            }
        }
    }
    out
}

/// A key as written in a key path: bare if TOML would allow it bare, quoted otherwise
/// (frame names such as `active.base` contain dots).
pub(crate) fn quote_key(key: &str) -> String {
    let bare = !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        key.to_string()
    } else {
        format!("{key:?}")
    }
}

/// The parsed document, kept for locating keys.
pub(crate) struct SpanIndex<'i> {
    text: &'i str,
    root: Spanned<DeTable<'i>>,
}

/// How far a key path resolved.
pub(crate) struct Resolved {
    /// The span of the deepest key or array element found.
    pub span: Range<usize>,
    /// How many segments were found.
    pub matched: usize,
    /// Whether every segment was found.
    pub complete: bool,
    /// The path as written canonically: keys found in the file are split where the file
    /// splits them and quoted where they contain dots (`simulation.truth."active.base"`).
    pub canonical: String,
}

impl<'i> SpanIndex<'i> {
    pub(crate) fn new(text: &'i str, root: Spanned<DeTable<'i>>) -> Self {
        SpanIndex { text, root }
    }

    /// The parsed document.
    pub(crate) fn root(&self) -> &Spanned<DeTable<'i>> {
        &self.root
    }

    /// Resolves a key path as far as the document allows. Keys containing dots may appear
    /// unquoted (serde's paths do not quote them), so several splits are tried.
    pub(crate) fn resolve(&self, path: &str) -> Resolved {
        let segs = segments(path);
        let mut found = Vec::new();
        let (matched, span) =
            resolve_table(self.root.get_ref(), &segs, self.root.span(), &mut found);
        let rest = segs[matched..].iter().map(|s| match s {
            Segment::Key(k) => Segment::Key(k.clone()),
            Segment::Index(i) => Segment::Index(*i),
        });
        let canonical = render(&found.into_iter().chain(rest).collect::<Vec<_>>());
        Resolved {
            span,
            matched,
            complete: matched == segs.len(),
            canonical,
        }
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub(crate) fn line_col(&self, offset: usize) -> (usize, usize) {
        line_col(self.text, offset)
    }
}

/// 1-based line and column (in characters) of a byte offset into `text`.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

fn render(segs: &[Segment]) -> String {
    let mut out = String::new();
    for s in segs {
        match s {
            Segment::Key(k) => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(&quote_key(k));
            }
            Segment::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    out
}

/// Returns how many segments matched and the span of the deepest match (`own` if none);
/// `found` receives the matched path as the file's keys.
fn resolve_table(
    table: &DeTable<'_>,
    segs: &[Segment],
    own: Range<usize>,
    found: &mut Vec<Segment>,
) -> (usize, Range<usize>) {
    let mut best = (0, own);
    let mut best_found = Vec::new();
    // Try `a`, then `a.b`, … as one key: a bare path cannot tell a dot inside a key from a
    // separator.
    let keys = segs
        .iter()
        .take_while(|s| matches!(s, Segment::Key(_)))
        .count();
    for j in 1..=keys {
        let joined: Vec<&str> = segs[..j]
            .iter()
            .filter_map(|s| match s {
                Segment::Key(k) => Some(k.as_str()),
                Segment::Index(_) => None,
            })
            .collect();
        let key_name = joined.join(".");
        if let Some((key, value)) = table.get_key_value(key_name.as_str()) {
            let mut sub = vec![Segment::Key(key_name)];
            let (m, span) = resolve_value(value, &segs[j..], key.span(), &mut sub);
            if j + m > best.0 {
                best = (j + m, span);
                best_found = sub;
            }
            if j + m == segs.len() {
                break;
            }
        }
    }
    found.extend(best_found);
    best
}

fn resolve_value(
    value: &Spanned<DeValue<'_>>,
    segs: &[Segment],
    own: Range<usize>,
    found: &mut Vec<Segment>,
) -> (usize, Range<usize>) {
    match (value.get_ref(), segs.first()) {
        (_, None) => (0, own),
        (DeValue::Table(t), Some(Segment::Key(_))) => resolve_table(t, segs, own, found),
        (DeValue::Array(a), Some(Segment::Index(i))) => match a.get(*i) {
            Some(element) => {
                found.push(Segment::Index(*i));
                let (m, span) = resolve_value(element, &segs[1..], element.span(), found);
                (m + 1, span)
            }
            None => (0, own),
        },
        _ => (0, own),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_split_into_keys_and_indices() {
        assert_eq!(
            segments(r#"robots[0].links[12]."a.b".c"#),
            vec![
                Segment::Key("robots".into()),
                Segment::Index(0),
                Segment::Key("links".into()),
                Segment::Index(12),
                Segment::Key("a.b".into()),
                Segment::Key("c".into()),
            ]
        );
        assert_eq!(quote_key("active.base"), "\"active.base\"");
        assert_eq!(quote_key("camera"), "camera");
    }

    #[test]
    fn keys_resolve_to_their_lines() {
        let text = "a = 1\n[[r]]\nx = { y = [1, 2] }\n[s.t.\"p.q\"]\nz = 3\n";
        let idx = SpanIndex::new(text, DeTable::parse(text).unwrap());
        let at = |p: &str| {
            let r = idx.resolve(p);
            (idx.line_col(r.span.start), r.complete)
        };
        assert_eq!(at("a"), ((1, 1), true));
        assert_eq!(at("r[0].x.y[1]"), ((3, 15), true));
        assert_eq!(at("s.t.\"p.q\".z"), ((5, 1), true));
        assert_eq!(at("s.t.p.q.z"), ((5, 1), true));
        assert_eq!(idx.resolve("s.t.p.q.z").canonical, "s.t.\"p.q\".z");
        assert_eq!(idx.resolve("r[0].x.nope").canonical, "r[0].x.nope");
        assert!(!at("r[0].missing").1);
        assert_eq!(at("r[0].missing").0.0, 2);
    }

    #[test]
    fn columns_count_characters() {
        assert_eq!(line_col("é = 1\nab", 8), (2, 2));
        assert_eq!(line_col("x", 99), (1, 2));
    }
}
