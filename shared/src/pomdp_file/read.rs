//! The meaning of a `.pomdp` file's statements: the preamble (discount,
//! values, the sets, start), each `T`/`O`/`R` entry checked against it and
//! stored in the sparse tables, and at the end the [`Pomdp`] with the
//! expected rewards, rows renormalised within the tolerance and every
//! refusal located.

use std::collections::HashMap;
use std::rc::Rc;

use super::error::{Located, found_at};
use super::syntax::{self, Keyword, Stmt, Table, Word};
use super::tables::{ANY, Fill, Layered, Rewards, Sel};
use super::{ModelFile, RENORMALISE_TOLERANCE, Renormalised, Values};
use crate::limits::{
    MAX_POMDP_ACTIONS, MAX_POMDP_ENTRIES, MAX_POMDP_ENTRY_NUMBERS, MAX_POMDP_OBSERVATIONS,
    MAX_POMDP_REWARD_TERMS, MAX_POMDP_STATE_ACTIONS, MAX_POMDP_STATES, echo, echo_number,
};
use crate::pomdp::{ModelError, PomdpBuilder, ROW_SUM_TOLERANCE, Table as ModelTable};

mod entries;
mod finish;

/// One of the three sets of the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Set {
    States = 0,
    Actions = 1,
    Observations = 2,
}

impl Set {
    fn singular(self) -> &'static str {
        match self {
            Set::States => "state",
            Set::Actions => "action",
            Set::Observations => "observation",
        }
    }

    /// "a state", "an action", "an observation".
    fn a(self) -> &'static str {
        match self {
            Set::States => "a state",
            Set::Actions => "an action",
            Set::Observations => "an observation",
        }
    }

    fn plural(self) -> &'static str {
        match self {
            Set::States => "states",
            Set::Actions => "actions",
            Set::Observations => "observations",
        }
    }

    fn cap(self) -> (usize, &'static str) {
        match self {
            Set::States => (MAX_POMDP_STATES, "MAX_POMDP_STATES"),
            Set::Actions => (MAX_POMDP_ACTIONS, "MAX_POMDP_ACTIONS"),
            Set::Observations => (MAX_POMDP_OBSERVATIONS, "MAX_POMDP_OBSERVATIONS"),
        }
    }
}

/// A declared set: its names (numbers as strings when given by count).
#[derive(Debug)]
struct Names {
    names: Vec<String>,
    index: HashMap<String, u32>,
    by_count: bool,
}

impl Names {
    fn len(&self) -> usize {
        self.names.len()
    }
}

#[derive(Debug)]
enum Start {
    Uniform,
    Distribution(Vec<f64>),
    /// Uniform over the states marked `true`.
    Support(Vec<bool>),
}

struct Tables {
    t: Layered,
    o: Layered,
    r: Rewards,
}

/// The state of a file being read, statement after statement.
pub(super) struct Reader<'a> {
    text: &'a str,
    discount: Option<(f64, usize)>,
    values: Option<(Values, usize)>,
    sets: [Option<(Names, usize)>; 3],
    start: Option<(Start, usize)>,
    /// The terminal states of `E:` lines (ZMDP's extension), marked.
    terminal: Option<Vec<bool>>,
    tables: Option<Tables>,
    first_entry: Option<usize>,
}

/// What an entry's data is, once checked.
enum Data {
    Numbers(Vec<f64>),
    Uniform,
    Identity,
}

impl<'a> Reader<'a> {
    pub(super) fn new(text: &'a str) -> Self {
        Reader {
            text,
            discount: None,
            values: None,
            sets: [None, None, None],
            start: None,
            terminal: None,
            tables: None,
            first_entry: None,
        }
    }

    fn place(&self, at: usize) -> String {
        let (line, column) = super::error::line_column(self.text, at);
        format!("line {line}, column {column}")
    }

    fn set(&self, set: Set) -> Option<&Names> {
        self.sets[set as usize].as_ref().map(|(n, _)| n)
    }

    fn size(&self, set: Set) -> usize {
        self.set(set).map_or(0, Names::len)
    }

    /// `'name'` (or the number, for sets given by count) of element `i`.
    fn name(&self, set: Set, i: usize) -> String {
        match self.set(set) {
            Some(n) if !n.by_count => format!("'{}'", n.names[i]),
            _ => i.to_string(),
        }
    }

    pub(super) fn apply(&mut self, stmt: Stmt<'a>) -> Result<(), Located> {
        match stmt {
            Stmt::Preamble {
                keyword,
                at,
                args,
                next,
            } => {
                if let Some(first) = self.first_entry
                    && keyword != Keyword::Terminal
                {
                    return Err(Located::new(
                        at,
                        format!(
                            "{} after the first T/O/R entry ({}): the preamble (discount, values, states, actions, observations, start) comes first",
                            keyword.text(),
                            self.place(first)
                        ),
                    ));
                }
                self.preamble(keyword, at, &args, next)
            }
            Stmt::Entry {
                table,
                at,
                elements,
                data,
                next,
            } => self.entry(table, at, &elements, &data, next),
        }
    }

    fn once<T>(
        &self,
        slot: &Option<(T, usize)>,
        keyword: Keyword,
        at: usize,
    ) -> Result<(), Located> {
        match slot {
            Some((_, first)) => Err(Located::new(
                at,
                format!(
                    "{} given twice (first at {})",
                    keyword.text(),
                    self.place(*first)
                ),
            )),
            None => Ok(()),
        }
    }

    /// Exactly one argument, or an error saying what was expected.
    fn one_arg<'w>(
        &self,
        args: &'w [Word<'a>],
        next: usize,
        what: &str,
    ) -> Result<&'w Word<'a>, Located> {
        match args {
            [] => Err(Located::new(
                next,
                format!("expected {what}, found {}", found_at(self.text, next)),
            )),
            [one] => Ok(one),
            [_, extra, ..] => Err(Located::new(
                extra.at,
                format!(
                    "expected one value ({what}), found another: '{}'",
                    echo(extra.text)
                ),
            )),
        }
    }

    fn preamble(
        &mut self,
        keyword: Keyword,
        at: usize,
        args: &[Word<'a>],
        next: usize,
    ) -> Result<(), Located> {
        match keyword {
            Keyword::Discount => {
                self.once(&self.discount, keyword, at)?;
                const WHAT: &str = "the discount (a number in [0, 1))";
                let w = self.one_arg(args, next, WHAT)?;
                let gamma = syntax::number(w.text).ok_or_else(|| {
                    Located::new(w.at, format!("expected {WHAT}, found '{}'", echo(w.text)))
                })?;
                if !(0.0..1.0).contains(&gamma) {
                    return Err(Located::new(
                        w.at,
                        format!(
                            "expected {WHAT}, found '{}' (undiscounted or invalid discounts are not supported)",
                            echo(w.text)
                        ),
                    ));
                }
                self.discount = Some((gamma, at));
            }
            Keyword::Values => {
                self.once(&self.values, keyword, at)?;
                const WHAT: &str = "'reward' or 'cost'";
                let w = self.one_arg(args, next, WHAT)?;
                let values = match w.text {
                    "reward" => Values::Reward,
                    "cost" => Values::Cost,
                    other => {
                        return Err(Located::new(
                            w.at,
                            format!("expected {WHAT}, found '{}'", echo(other)),
                        ));
                    }
                };
                self.values = Some((values, at));
            }
            Keyword::States => self.declare(Set::States, keyword, at, args, next)?,
            Keyword::Actions => self.declare(Set::Actions, keyword, at, args, next)?,
            Keyword::Observations => self.declare(Set::Observations, keyword, at, args, next)?,
            Keyword::Start | Keyword::StartInclude | Keyword::StartExclude => {
                self.once(&self.start, keyword, at)?;
                if self.set(Set::States).is_none() {
                    return Err(Located::new(
                        at,
                        format!(
                            "{} before states: (declare the states first)",
                            keyword.text()
                        ),
                    ));
                }
                let start = self.start_spec(keyword, args, next)?;
                self.start = Some((start, at));
            }
            Keyword::Terminal => self.terminal_states(at, args, next)?,
        }
        Ok(())
    }

    /// `E: s...` (ZMDP's terminal states; any number of lines, anywhere
    /// after `states:`): the states are marked.
    fn terminal_states(
        &mut self,
        at: usize,
        args: &[Word<'a>],
        next: usize,
    ) -> Result<(), Located> {
        if self.set(Set::States).is_none() {
            return Err(Located::new(
                at,
                "E: before states: (declare the states first)",
            ));
        }
        if args.is_empty() {
            return Err(Located::new(
                next,
                format!(
                    "expected the terminal states after E: (names or numbers), found {}",
                    found_at(self.text, next)
                ),
            ));
        }
        let mut marked = self
            .terminal
            .take()
            .unwrap_or_else(|| vec![false; self.size(Set::States)]);
        for w in args {
            let Sel::One(s) = self.element(Set::States, w, false)? else {
                unreachable!("no '*' allowed here")
            };
            marked[s as usize] = true;
        }
        self.terminal = Some(marked);
        Ok(())
    }

    // Long: one declaration's forms (a count, a list of names, the values of
    // `values:`) with their caps and messages, in the grammar's order.
    fn declare(
        &mut self,
        set: Set,
        keyword: Keyword,
        at: usize,
        args: &[Word<'a>],
        next: usize,
    ) -> Result<(), Located> {
        self.once(&self.sets[set as usize], keyword, at)?;
        let (cap, cap_name) = set.cap();
        let over_cap = |n: usize, w: usize| {
            Located::new(
                w,
                format!(
                    "{} {} is over the cap of {cap} (limits::{cap_name})",
                    if n == usize::MAX {
                        "so many".to_owned()
                    } else {
                        n.to_string()
                    },
                    set.plural()
                ),
            )
        };
        let names = match args {
            [] => {
                return Err(Located::new(
                    next,
                    format!(
                        "expected a number of {} or a list of {} names, found {}",
                        set.plural(),
                        set.singular(),
                        found_at(self.text, next)
                    ),
                ));
            }
            [w] if syntax::integer(w.text).is_some() => {
                let n = syntax::integer(w.text).unwrap_or(0);
                if n == 0 {
                    return Err(Located::new(
                        w.at,
                        format!("expected at least 1 {}, found '0'", set.singular()),
                    ));
                }
                if n > cap {
                    return Err(over_cap(n, w.at));
                }
                Names {
                    names: (0..n).map(|i| i.to_string()).collect(),
                    index: HashMap::new(),
                    by_count: true,
                }
            }
            list => {
                if list.len() > cap {
                    return Err(over_cap(list.len(), list[cap].at));
                }
                let mut names = Vec::with_capacity(list.len());
                let mut index: HashMap<String, u32> = HashMap::with_capacity(list.len());
                let mut first_at: HashMap<&str, usize> = HashMap::with_capacity(list.len());
                for w in list {
                    if !syntax::is_name(w.text) {
                        return Err(Located::new(
                            w.at,
                            format!(
                                "expected {} name (a letter, then letters, digits, '_' or '-'), found '{}'",
                                set.a(),
                                echo(w.text)
                            ),
                        ));
                    }
                    if let Some(first) = first_at.get(w.text) {
                        return Err(Located::new(
                            w.at,
                            format!(
                                "duplicate {} name '{}' (first at {})",
                                set.singular(),
                                echo(w.text),
                                self.place(*first)
                            ),
                        ));
                    }
                    first_at.insert(w.text, w.at);
                    index.insert(w.text.to_owned(), names.len() as u32);
                    names.push(w.text.to_owned());
                }
                Names {
                    names,
                    index,
                    by_count: false,
                }
            }
        };
        self.sets[set as usize] = Some((names, at));
        Ok(())
    }

    /// Resolves one element: `*` (if allowed), a number or a name of `set`.
    fn element(&self, set: Set, w: &Word<'a>, star: bool) -> Result<Sel, Located> {
        let n = self.size(set);
        if w.text == "*" && star {
            return Ok(Sel::All);
        }
        let names = self.set(set);
        let unknown = |what: String| {
            let allowed = match names {
                Some(names) if !names.by_count => {
                    let shown: Vec<String> = names
                        .names
                        .iter()
                        .take(5)
                        .map(|n| format!("'{n}'"))
                        .collect();
                    let more = if names.len() > 5 {
                        format!(", ... ({} in all)", names.len())
                    } else {
                        String::new()
                    };
                    format!(
                        "{} name ({}{more}), a number from 0 to {}{}",
                        set.a(),
                        shown.join(", "),
                        n - 1,
                        if star { " or '*'" } else { "" }
                    )
                }
                _ => format!(
                    "{} number from 0 to {}{}",
                    set.a(),
                    n.saturating_sub(1),
                    if star { " or '*'" } else { "" }
                ),
            };
            Located::new(w.at, format!("expected {allowed}, found {what}"))
        };
        if let Some(i) = syntax::integer(w.text) {
            return if i < n {
                Ok(Sel::One(i as u32))
            } else {
                Err(unknown(format!("'{}' (out of range)", echo(w.text))))
            };
        }
        match names.and_then(|names| names.index.get(w.text)) {
            Some(&i) => Ok(Sel::One(i)),
            None if syntax::is_name(w.text) => {
                Err(unknown(format!("'{}', which is not one", echo(w.text))))
            }
            None => Err(unknown(format!("'{}'", echo(w.text)))),
        }
    }

    fn start_spec(
        &self,
        keyword: Keyword,
        args: &[Word<'a>],
        next: usize,
    ) -> Result<Start, Located> {
        let n = self.size(Set::States);
        if args.is_empty() {
            return Err(Located::new(
                next,
                format!(
                    "expected {} after {}, found {}",
                    if keyword == Keyword::Start {
                        "a start distribution (one probability per state), 'uniform' or a state"
                    } else {
                        "a list of states"
                    },
                    keyword.text(),
                    found_at(self.text, next)
                ),
            ));
        }
        if keyword != Keyword::Start {
            let mut marked = vec![false; n];
            for w in args {
                let Sel::One(s) = self.element(Set::States, w, false)? else {
                    unreachable!("no '*' allowed here")
                };
                marked[s as usize] = true;
            }
            if keyword == Keyword::StartExclude {
                marked.iter_mut().for_each(|m| *m = !*m);
                if !marked.contains(&true) {
                    return Err(Located::new(
                        args[0].at,
                        "start exclude: leaves no state to start in",
                    ));
                }
            }
            return Ok(Start::Support(marked));
        }
        if let [w] = args {
            if w.text == "uniform" {
                return Ok(Start::Uniform);
            }
            // A single state: a name, or a number when |S| > 1 (with one
            // state, `start: 1` is the distribution).
            let single_number = syntax::integer(w.text).is_some() && n > 1;
            if single_number || (syntax::number(w.text).is_none() && w.text != "*") {
                let Sel::One(s) = self.element(Set::States, w, false)? else {
                    unreachable!("no '*' allowed here")
                };
                let mut marked = vec![false; n];
                marked[s as usize] = true;
                return Ok(Start::Support(marked));
            }
        }
        let values = self.numbers(
            args,
            next,
            n,
            "probabilities of the start distribution (one per state)",
            true,
        )?;
        Ok(Start::Distribution(values))
    }

    /// `count` numbers from `args` (probabilities in [0, 1] if
    /// `probabilities`), or an error naming what was expected.
    fn numbers(
        &self,
        args: &[Word<'a>],
        next: usize,
        count: usize,
        what: &str,
        probabilities: bool,
    ) -> Result<Vec<f64>, Located> {
        if args.len() > MAX_POMDP_ENTRY_NUMBERS {
            return Err(Located::new(
                args[MAX_POMDP_ENTRY_NUMBERS].at,
                format!(
                    "more than {MAX_POMDP_ENTRY_NUMBERS} numbers in one statement, over the cap (limits::MAX_POMDP_ENTRY_NUMBERS)"
                ),
            ));
        }
        let kind = if probabilities {
            "a probability (a number in [0, 1])"
        } else {
            "a number"
        };
        let mut values = Vec::with_capacity(args.len().min(count));
        for (i, w) in args.iter().enumerate() {
            if i == count {
                return Err(Located::new(
                    w.at,
                    format!(
                        "expected {count} {what}, found more: '{}' is number {}",
                        echo(w.text),
                        i + 1
                    ),
                ));
            }
            let value = syntax::number(w.text)
                .filter(|x| !probabilities || (0.0..=1.0).contains(x))
                .ok_or_else(|| {
                    Located::new(w.at, format!("expected {kind}, found '{}'", echo(w.text)))
                })?;
            values.push(value);
        }
        if values.len() < count {
            return Err(Located::new(
                next,
                format!(
                    "expected {count} {what}, found {}, then {}",
                    values.len(),
                    found_at(self.text, next)
                ),
            ));
        }
        Ok(values)
    }
}
