//! "Did you mean" suggestions by Levenshtein distance.

/// Edit distance (insertions, deletions, substitutions) between `a` and `b`, by characters.
pub(crate) fn levenshtein(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.iter().enumerate() {
        cur[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitute = prev[j] + usize::from(ca != cb);
            cur[j + 1] = substitute.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The candidate closest to `word`, if it is within max(2, len/3) edits of it.
pub(crate) fn closest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let limit = 2.max(word.chars().count() / 3);
    candidates
        .iter()
        .map(|&c| (levenshtein(word, c), c))
        .filter(|&(d, c)| d <= limit && c != word)
        .min_by_key(|&(d, _)| d)
        .map(|(_, c)| c)
}

/// "; did you mean `x`?" or "" — `quote` wraps the suggestion (`` ` `` for keys, `"` for values).
pub(crate) fn did_you_mean(word: &str, candidates: &[&str], quote: &str) -> String {
    match closest(word, candidates) {
        Some(c) => format!("; did you mean {quote}{c}{quote}?"),
        None => String::new(),
    }
}

/// `a, b, c` with each item wrapped in `quote`.
pub(crate) fn list(items: &[&str], quote: &str) -> String {
    items.iter().map(|i| format!("{quote}{i}{quote}")).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        assert_eq!(levenshtein("", ""), 0);
        assert_eq!(levenshtein("kitten", "sitting"), 3);
        assert_eq!(levenshtein("spead_m_s", "speed_m_s"), 1);
        assert_eq!(levenshtein("abc", ""), 3);
        assert_eq!(levenshtein("", "abc"), 3);
    }

    #[test]
    fn suggestions() {
        let keys = ["metal", "diameter_mm", "particles", "speed_m_s"];
        assert_eq!(closest("spead_m_s", &keys), Some("speed_m_s"));
        assert_eq!(closest("particle", &keys), Some("particles"));
        assert_eq!(closest("colour", &keys), None);
        assert_eq!(closest("Copper", &["aluminium", "copper"]), Some("copper"));
        assert_eq!(did_you_mean("xyz", &keys, "`"), "");
        assert_eq!(list(&["a", "b"], "\""), "\"a\", \"b\"");
    }
}
