//! `--set key.path=value` overrides, applied to the parsed tree before validation.
//!
//! The value is read as a TOML value (`1500`, `["energy"]`, `"shifted"`, `{ a = 1 }`); text
//! that is not a TOML value is taken as a string, so `model.potential=shifted` works.

use toml::de::DeValue;

use super::tree::{from_value, Node, Val};
use crate::SceneError;

/// The origin named by errors in overridden values.
pub(crate) const SET_ORIGIN: &str = "--set";

fn set_error(key: Option<String>, message: String) -> SceneError {
    SceneError { origin: SET_ORIGIN.to_string(), line_col: None, key, message }
}

/// Splits `key.path=value` into the key's parts and the parsed value.
pub(crate) fn parse(text: &str) -> Result<(Vec<String>, Node), SceneError> {
    let Some((key, value)) = text.split_once('=') else {
        return Err(set_error(
            None,
            format!("malformed override {text:?}: expected key.path=value, e.g. projectile.speed_m_s=1500"),
        ));
    };
    let key = key.trim();
    let parts: Vec<String> = key.split('.').map(|p| p.trim().to_string()).collect();
    if parts.iter().any(String::is_empty) {
        return Err(set_error(
            Some(key.to_string()),
            format!(
                "malformed override {text:?}: the key must be a dotted path of names, e.g. model.potential=shifted"
            ),
        ));
    }
    let value = value.trim();
    let mut node = match DeValue::parse(value) {
        Ok(v) => from_value(v.get_ref(), v.span(), None),
        Err(_) => Node { val: Val::Str(value.to_string()), key_span: None, span: None, from_set: true },
    };
    node.mark_set();
    Ok((parts, node))
}

/// Applies the overrides in order (a later one wins), creating tables as needed.
pub(crate) fn apply(root: &mut Node, overrides: &[String]) -> Result<(), SceneError> {
    for text in overrides {
        let (parts, value) = parse(text)?;
        set(root, &parts, value)?;
    }
    Ok(())
}

fn set(root: &mut Node, parts: &[String], value: Node) -> Result<(), SceneError> {
    let dotted = parts.join(".");
    let mut cur = root;
    for (depth, part) in parts.iter().enumerate() {
        let last = depth + 1 == parts.len();
        let type_name = cur.type_name();
        let Val::Table(entries) = &mut cur.val else {
            return Err(set_error(
                Some(dotted.clone()),
                format!("cannot set `{dotted}`: `{}` is {type_name}, not a table", parts[..depth].join(".")),
            ));
        };
        let pos = match entries.iter().position(|(k, _)| k == part) {
            Some(i) => i,
            None => {
                entries.push((part.clone(), Node::empty_table(true)));
                entries.len() - 1
            }
        };
        let slot = &mut entries[pos].1;
        if last {
            *slot = value;
            return Ok(());
        }
        cur = slot;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_as_toml_or_fall_back_to_strings() {
        let (k, v) = parse("projectile.speed_m_s=1500").expect("ok");
        assert_eq!(k, ["projectile", "speed_m_s"]);
        assert_eq!(v.val, Val::Int(1500));
        assert!(v.from_set);
        let (_, v) = parse("model.potential = shifted").expect("ok");
        assert_eq!(v.val, Val::Str("shifted".into()));
        let (_, v) = parse("model.potential=\"shifted\"").expect("ok");
        assert_eq!(v.val, Val::Str("shifted".into()));
        let (_, v) = parse("effects=[\"energy\"]").expect("ok");
        assert!(matches!(v.val, Val::Array(ref a) if a.len() == 1 && a[0].from_set));
        let (_, v) = parse("name=a=b").expect("ok");
        assert_eq!(v.val, Val::Str("a=b".into()));
    }

    #[test]
    fn malformed() {
        assert!(parse("projectile.speed_m_s").is_err());
        assert!(parse("projectile..speed=1").is_err());
        assert!(parse("=1").is_err());
    }

    #[test]
    fn set_creates_tables_and_refuses_non_tables() {
        let mut root = Node::empty_table(false);
        apply(&mut root, &["a.b.c=1".into(), "a.b.d=2".into()]).expect("ok");
        let a = &root.entries().expect("t")[0].1;
        let b = &a.entries().expect("t")[0].1;
        assert_eq!(b.entries().expect("t").len(), 2);
        let e = apply(&mut root, &["a.b.c.x=1".into()]).expect_err("c is a number");
        assert_eq!(e.origin, "--set");
        assert!(e.message.contains("`a.b.c` is an integer"), "{e}");
    }
}
