//! An owned TOML tree that remembers where each key and value came from: byte spans in the
//! scene file, or a `--set` override. Built from `toml::de::DeTable` so that every error can
//! name a line and column.

use std::ops::Range;

use toml::de::{DeTable, DeValue};

/// A TOML value.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Val {
    Str(String),
    /// Integers wider than i64 still parse; they fail the range checks later.
    Int(i128),
    Float(f64),
    Bool(bool),
    Datetime(String),
    Array(Vec<Node>),
    /// Entries in file order (overridden keys that are new come last).
    Table(Vec<(String, Node)>),
}

/// A value with its provenance.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Node {
    pub val: Val,
    /// Byte span of the key that names this value in the file.
    pub key_span: Option<Range<usize>>,
    /// Byte span of the value in the file (for tables: the header or the inline table).
    pub span: Option<Range<usize>>,
    /// The value was given by a `--set` override, not the file.
    pub from_set: bool,
}

impl Node {
    /// An empty table with no position, used for the root and for tables an override creates.
    pub fn empty_table(from_set: bool) -> Node {
        Node { val: Val::Table(Vec::new()), key_span: None, span: None, from_set }
    }

    /// The entries when this is a table.
    pub fn entries(&self) -> Option<&[(String, Node)]> {
        match &self.val {
            Val::Table(t) => Some(t),
            _ => None,
        }
    }

    /// The number when this is an integer or a float.
    pub fn as_f64(&self) -> Option<f64> {
        match self.val {
            Val::Int(i) => Some(i as f64),
            Val::Float(x) => Some(x),
            _ => None,
        }
    }

    /// "a string", "an integer", ... for type errors.
    pub fn type_name(&self) -> &'static str {
        match self.val {
            Val::Str(_) => "a string",
            Val::Int(_) => "an integer",
            Val::Float(_) => "a float",
            Val::Bool(_) => "a boolean",
            Val::Datetime(_) => "a date-time",
            Val::Array(_) => "an array",
            Val::Table(_) => "a table",
        }
    }

    /// The value, short, as TOML would write it, for messages.
    pub fn show(&self) -> String {
        match &self.val {
            Val::Str(s) => {
                let short: String = s.chars().take(40).collect();
                if short.len() < s.len() {
                    format!("{short:?}…")
                } else {
                    format!("{s:?}")
                }
            }
            Val::Int(i) => i.to_string(),
            Val::Float(x) => super::schema::fmt_num(*x),
            Val::Bool(b) => b.to_string(),
            Val::Datetime(d) => d.clone(),
            Val::Array(_) => "[…]".to_string(),
            Val::Table(_) => "{…}".to_string(),
        }
    }

    /// Marks this value and everything inside it as coming from `--set`, without positions.
    pub fn mark_set(&mut self) {
        self.from_set = true;
        self.key_span = None;
        self.span = None;
        match &mut self.val {
            Val::Array(items) => items.iter_mut().for_each(Node::mark_set),
            Val::Table(entries) => entries.iter_mut().for_each(|(_, n)| n.mark_set()),
            _ => {}
        }
    }
}

/// Converts a parsed document into a `Node` table.
pub(crate) fn from_document(doc: &DeTable<'_>) -> Node {
    Node { val: table_val(doc), key_span: None, span: None, from_set: false }
}

/// Converts one parsed value (with its span) into a `Node`.
pub(crate) fn from_value(value: &DeValue<'_>, span: Range<usize>, key_span: Option<Range<usize>>) -> Node {
    let val = match value {
        DeValue::String(s) => Val::Str(s.to_string()),
        DeValue::Integer(i) => match i128::from_str_radix(i.as_str(), i.radix()) {
            Ok(n) => Val::Int(n),
            // Too wide even for i128: keep the magnitude so range checks reject it.
            Err(_) => Val::Float(if i.as_str().starts_with('-') { f64::NEG_INFINITY } else { f64::INFINITY }),
        },
        DeValue::Float(x) => Val::Float(parse_float(x.as_str())),
        DeValue::Boolean(b) => Val::Bool(*b),
        DeValue::Datetime(d) => Val::Datetime(d.to_string()),
        DeValue::Array(items) => {
            Val::Array(items.iter().map(|item| from_value(item.get_ref(), item.span(), None)).collect())
        }
        DeValue::Table(t) => table_val(t),
    };
    Node { val, key_span, span: Some(span), from_set: false }
}

fn table_val(t: &DeTable<'_>) -> Val {
    let mut entries: Vec<(String, Node)> = t
        .iter()
        .map(|(k, v)| {
            let node = from_value(v.get_ref(), v.span(), Some(k.span()));
            (k.get_ref().to_string(), node)
        })
        .collect();
    // The map is sorted by name; report problems in the order a reader meets them.
    entries.sort_by_key(|(_, n)| n.key_span.as_ref().map_or(usize::MAX, |s| s.start));
    Val::Table(entries)
}

/// TOML floats as the parser stores them (underscores removed; `inf`, `nan` with a sign).
fn parse_float(text: &str) -> f64 {
    let t: String = text.chars().filter(|&c| c != '_').collect();
    match t.as_str() {
        "inf" | "+inf" => f64::INFINITY,
        "-inf" => f64::NEG_INFINITY,
        "nan" | "+nan" | "-nan" => f64::NAN,
        other => other.parse().unwrap_or(f64::NAN),
    }
}

/// 1-based line and column (in characters) of byte `offset` in `text`.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut line = 1;
    let mut col = 1;
    for (i, c) in text.char_indices() {
        if i >= offset {
            break;
        }
        if c == '\n' {
            line += 1;
            col = 1;
        } else {
            col += 1;
        }
    }
    (line, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        let t = "a = 1\nbé = 2\n";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 6), (2, 1));
        // 'é' is two bytes but one column.
        assert_eq!(line_col(t, 10), (2, 4));
        assert_eq!(line_col(t, 1000), (3, 1));
    }

    #[test]
    fn spans_point_at_keys_and_values() {
        let text = "[projectile]\nspeed_m_s = 1_046\nd = 1.5e3\n";
        let doc = DeTable::parse(text).expect("valid TOML");
        let root = from_document(doc.get_ref());
        let proj = &root.entries().expect("table")[0].1;
        let entries = proj.entries().expect("table");
        assert_eq!(entries[0].0, "speed_m_s");
        let n = &entries[0].1;
        assert_eq!(n.val, Val::Int(1046));
        assert_eq!(line_col(text, n.key_span.clone().expect("key").start), (2, 1));
        assert_eq!(line_col(text, n.span.clone().expect("value").start), (2, 13));
        assert_eq!(entries[1].1.val, Val::Float(1500.0));
    }

    #[test]
    fn special_floats() {
        assert_eq!(parse_float("-inf"), f64::NEG_INFINITY);
        assert!(parse_float("nan").is_nan());
        assert_eq!(parse_float("1_0.5"), 10.5);
    }
}
