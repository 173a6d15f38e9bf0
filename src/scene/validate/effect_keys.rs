//! The `effects` list and each named effect's `[effect_params.NAME]` table.

use super::*;

pub(super) fn effects(root: &Sec<'_>) -> Result<Vec<Effect>, SceneError> {
    let Some(node) = root.get("effects") else {
        return Ok(Vec::new());
    };
    let known: Vec<&str> = crate::sim::effects::known().iter().map(|e| e.name()).collect();
    let Val::Array(items) = &node.val else {
        return Err(root.ctx.at(
            node,
            "effects",
            format!(
                "expected a list of effect names like [\"energy\"], found {} {} (known: {})",
                node.type_name(),
                node.show(),
                list(&known, "\"")
            ),
        ));
    };
    let mut out: Vec<Effect> = Vec::new();
    for item in items {
        let Val::Str(name) = &item.val else {
            return Err(root.ctx.at(
                item,
                "effects",
                format!(
                    "expected an effect name (a string), found {} {} (known: {})",
                    item.type_name(),
                    item.show(),
                    list(&known, "\"")
                ),
            ));
        };
        let Some(effect) = crate::sim::effects::named(name) else {
            let dym = match closest(name, &known) {
                Some(c) => format!("; did you mean \"{c}\"?"),
                None => String::new(),
            };
            return Err(root.ctx.at(
                item,
                "effects",
                format!("unknown effect {name:?}{dym} (known: {})", list(&known, "\"")),
            ));
        };
        if out.contains(&effect) {
            return Err(root.ctx.at(item, "effects", format!("effect {name:?} is listed twice")));
        }
        out.push(effect);
    }
    Ok(out)
}

/// The `effects` list item naming `e`, if any.
pub(super) fn effect_item<'a>(root: &Sec<'a>, e: Effect) -> Option<&'a Node> {
    let Val::Array(items) = &root.get("effects")?.val else { return None };
    items.iter().find(|i| matches!(&i.val, Val::Str(n) if n == e.name()))
}

pub(super) fn effect_params(root: &Sec<'_>, effects: &[Effect]) -> Result<EffectParams, SceneError> {
    let t = root.sub("effect_params")?;
    let mut p = EffectParams::default();
    for (name, node) in t.entries {
        let path = t.full(name);
        let Some(effect) = crate::sim::effects::named(name) else {
            let known: Vec<&str> = crate::sim::effects::known().iter().map(|e| e.name()).collect();
            return Err(t.ctx.at_key(
                node,
                &path,
                format!(
                    "unknown effect `{name}` in [effect_params]{} (known: {})",
                    did_you_mean(name, &known, "`"),
                    list(&known, "`")
                ),
            ));
        };
        if !effects.contains(&effect) {
            return Err(t.ctx.at_key(
                node,
                &path,
                format!("[effect_params.{name}] is given but \"{name}\" is not in `effects`; add it there or drop the table"),
            ));
        }
        let sec = t.sub(name)?;
        let keys = effect.descriptor().param_keys();
        if keys.is_empty() {
            if let Some((key, n)) = sec.entries.first() {
                return Err(t.ctx.at_key(n, &sec.full(key), format!("effect \"{name}\" takes no parameters")));
            }
        }
        sec.check_keys(keys)?;
        effect.descriptor().read_params(&ParamTable(sec), &mut p)?;
    }
    Ok(p)
}

/// One effect's `[effect_params.NAME]` table, its keys already checked against the effect's
/// own list: what [`crate::sim::effects::Descriptor::read_params`] reads its values from.
pub struct ParamTable<'a>(Sec<'a>);

impl ParamTable<'_> {
    /// The number at `key` if given, checked against `range`.
    pub fn num(&self, key: &str, range: &s::Range) -> Result<Option<f64>, SceneError> {
        self.0.num(key, range)
    }

    /// The whole number at `key` if given, checked against `range`.
    pub fn int(&self, key: &str, range: &s::Range) -> Result<Option<u64>, SceneError> {
        self.0.int(key, range)
    }

    /// Refuses `key` if given, saying `why`.
    pub fn forbid(&self, key: &str, why: &str) -> Result<(), SceneError> {
        self.0.forbid(key, why)
    }
}
