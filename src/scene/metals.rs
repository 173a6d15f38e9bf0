//! The built-in metals (the paper's table) and name lookup.

use super::Metal;

/// One kgf/mm² in pascals (g_n = 9.80665 m/s² on 1 kg over 1 mm²).
pub const KGF_MM2_TO_PA: f64 = 9.80665e6;

/// Built-in metals: (name, density kg/m³, Vickers hardness kgf/mm²).
const BUILTIN: &[(&str, f64, f64)] =
    &[("aluminium", 2700.0, 26.0), ("copper", 8900.0, 65.0), ("steel", 7850.0, 167.0), ("duralumin", 2800.0, 67.0)];

/// Other accepted names for built-in metals: (alias, canonical name).
pub(crate) const ALIASES: &[(&str, &str)] = &[("mild_steel", "steel")];

/// The paper's metals, with hardness converted to pascals. Aliases (`mild_steel` for `steel`)
/// are accepted in scene files but not listed here.
pub fn builtin_metals() -> Vec<Metal> {
    BUILTIN
        .iter()
        .map(|&(name, density, hv)| Metal { name: name.to_string(), density, hardness_pa: hv * KGF_MM2_TO_PA })
        .collect()
}

/// Every name a scene file may use for a built-in metal, aliases included, in table order.
pub(crate) fn builtin_names() -> Vec<&'static str> {
    let mut names: Vec<&'static str> = BUILTIN.iter().map(|b| b.0).collect();
    names.extend(ALIASES.iter().map(|a| a.0));
    names
}

/// The chemical symbols of the built-in metals' main element, for the tools that read dumps
/// (ASE, OVITO): duralumin is an aluminium alloy and steel an iron one.
const SYMBOLS: &[(&str, &str)] = &[("aluminium", "Al"), ("copper", "Cu"), ("steel", "Fe"), ("duralumin", "Al")];

/// The chemical symbol a dump writes for `metal`: its main element for a built-in metal, `X`
/// (the placeholder element the tools accept) for a user-defined one.
pub fn symbol(metal: &Metal) -> &'static str {
    SYMBOLS.iter().find(|s| s.0 == metal.name).map_or("X", |s| s.1)
}

/// The built-in metal called `name` (or one of its aliases).
pub(crate) fn builtin(name: &str) -> Option<Metal> {
    let canonical = ALIASES.iter().find(|a| a.0 == name).map(|a| a.1).unwrap_or(name);
    builtin_metals().into_iter().find(|m| m.name == canonical)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_values() {
        let cu = builtin("copper").expect("copper is built in");
        assert_eq!(cu.density, 8900.0);
        assert!((cu.hardness_pa - 65.0 * 9.80665e6).abs() < 1.0);
        let st = builtin("mild_steel").expect("alias");
        assert_eq!(st.name, "steel");
        assert_eq!(st.density, 7850.0);
        assert!(builtin("unobtainium").is_none());
        assert_eq!(builtin_metals().len(), 4);
        assert!(builtin_names().contains(&"mild_steel"));
        assert_eq!(symbol(&cu), "Cu");
        assert_eq!(symbol(&st), "Fe");
        assert_eq!(symbol(&builtin("duralumin").unwrap()), "Al");
        assert_eq!(symbol(&Metal { name: "lead".into(), density: 11340.0, hardness_pa: 4e7 }), "X");
        assert!(BUILTIN.iter().all(|b| SYMBOLS.iter().any(|s| s.0 == b.0)), "every built-in metal has a symbol");
    }
}
