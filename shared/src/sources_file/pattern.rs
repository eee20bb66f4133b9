//! State-name patterns, the keys of a likelihood table that give one row to
//! many states (`docs/sources.md`): `?` stands for any one character, `*`
//! for any run of characters, the empty one too; any other character for
//! itself. A pattern is matched by a bit-parallel automaton (bit `i` of one
//! `u64`: the pattern's first `i` characters other than `*` matched), one
//! step a character of the name, so a match costs the name's length
//! whatever the pattern.

/// Most characters other than `*` in a pattern (the automaton's positions
/// fit a `u64`).
pub(super) const MAX_PATTERN_CHARS: usize = 63;

/// Whether a likelihood table's key is a pattern (the key `"*"` alone is
/// the row of the states not given one, not a pattern).
pub(super) fn is_pattern(key: &str) -> bool {
    key != "*" && key.contains(['*', '?'])
}

/// A compiled pattern.
pub(super) struct Pattern {
    /// `step[c]`: the positions a character `c` moves on from (bit `i` set
    /// when the pattern's character `i + 1` is `c` or `?`); characters past
    /// ASCII move nothing on but a `?`.
    step: [u64; 128],
    /// What a character outside ASCII moves on: the `?` positions.
    any: u64,
    /// The positions a `*` follows: they stay on any character.
    stay: u64,
    /// The position of the whole pattern matched.
    accept: u64,
}

impl Pattern {
    /// `key` compiled; refused with the reason when it has more than
    /// [`MAX_PATTERN_CHARS`] characters other than `*`.
    pub(super) fn new(key: &str) -> Result<Pattern, String> {
        let mut step = [0u64; 128];
        let (mut any, mut stay) = (0u64, 0u64);
        let mut at = 0usize;
        for c in key.chars() {
            if c == '*' {
                stay |= 1 << at;
                continue;
            }
            if at == MAX_PATTERN_CHARS {
                return Err(format!(
                    "has more than {MAX_PATTERN_CHARS} characters other than '*' (a pattern's limit)"
                ));
            }
            let moved = 1u64 << at;
            match c {
                '?' => {
                    any |= moved;
                    for s in &mut step {
                        *s |= moved;
                    }
                }
                c if c.is_ascii() => step[c as usize] |= moved,
                // A character no ASCII name has: this position never moves on.
                _ => {}
            }
            at += 1;
        }
        Ok(Pattern {
            step,
            any,
            stay,
            accept: 1 << at,
        })
    }

    /// Whether `name` matches, as a whole.
    pub(super) fn matches(&self, name: &str) -> bool {
        let mut on = 1u64;
        for c in name.chars() {
            let moves = if c.is_ascii() {
                self.step[c as usize]
            } else {
                self.any
            };
            on = ((on & moves) << 1) | (on & self.stay);
            if on == 0 {
                return false;
            }
        }
        on & self.accept != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The reference: the definition of a match, by recursion on both
    /// strings.
    fn glob(p: &[char], s: &[char]) -> bool {
        match (p.first(), s.first()) {
            (None, None) => true,
            (None, Some(_)) => false,
            (Some('*'), _) => glob(&p[1..], s) || (!s.is_empty() && glob(p, &s[1..])),
            (Some(_), None) => false,
            (Some('?'), Some(_)) => glob(&p[1..], &s[1..]),
            (Some(a), Some(b)) => a == b && glob(&p[1..], &s[1..]),
        }
    }

    fn matches(p: &str, s: &str) -> bool {
        Pattern::new(p).unwrap().matches(s)
    }

    #[test]
    fn known_cases() {
        assert!(matches("x*-g??", "x0y0-gbg"));
        assert!(!matches("x*-g??", "x0y0-bbg"));
        assert!(matches("*-??g", "x3y1-bbg"));
        assert!(!matches("*-??g", "exit"));
        assert!(matches("a**b", "ab"));
        assert!(matches("?", "é"));
        assert!(!matches("??", "é"));
        assert!(!matches("é", "e"));
        assert!(matches("*", ""));
        assert!(!matches("?", ""));
        assert!(is_pattern("s?") && is_pattern("*x") && !is_pattern("*") && !is_pattern("s1"));
        let long = "?".repeat(MAX_PATTERN_CHARS);
        assert!(matches(&long, &"a".repeat(MAX_PATTERN_CHARS)));
        assert!(!matches(&long, &"a".repeat(MAX_PATTERN_CHARS + 1)));
        assert!(Pattern::new(&format!("{long}*")).is_ok());
        assert!(Pattern::new(&format!("{long}a")).is_err());
    }

    proptest! {
        #[test]
        fn matches_as_the_definition(p in "[ab?*]{0,8}", s in "[abc]{0,10}") {
            let (pc, sc): (Vec<char>, Vec<char>) = (p.chars().collect(), s.chars().collect());
            prop_assert_eq!(matches(&p, &s), glob(&pc, &sc), "{} {}", p, s);
        }
    }
}
