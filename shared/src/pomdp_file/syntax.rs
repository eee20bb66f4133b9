//! The grammar of a `.pomdp` file, written with winnow: white space and `#`
//! comments, words, numbers, and one statement at a time ([`statement`]).
//!
//! Nothing here knows the model: a statement is its keyword, the elements
//! of an entry (`T: a : s : s'`) and the words of its data, each with its
//! byte offset. What they mean (counts, names, ranges) is checked by
//! `read.rs`, which knows the preamble, so that every error can say what was
//! expected.

use winnow::ascii::{digit0, digit1, multispace1, till_line_ending};
use winnow::combinator::{alt, cut_err, eof, not, opt, preceded, repeat};
use winnow::error::{ContextError, ErrMode, ModalResult, StrContext, StrContextValue};
use winnow::stream::{LocatingSlice, Location, Stream};
use winnow::token::{one_of, take_while};
use winnow::{Parser, Result};

use crate::limits::MAX_POMDP_ENTRY_NUMBERS;

/// The parser's input: the file's text, with offsets.
pub(super) type Input<'a> = LocatingSlice<&'a str>;

/// A word of the file (anything between white space, `:` and `#`) and the
/// byte offset where it starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Word<'a> {
    pub text: &'a str,
    pub at: usize,
}

/// Which table an entry sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Table {
    T,
    O,
    R,
}

impl Table {
    pub(super) fn letter(self) -> &'static str {
        match self {
            Table::T => "T",
            Table::O => "O",
            Table::R => "R",
        }
    }
}

/// A preamble keyword.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Keyword {
    Discount,
    Values,
    States,
    Actions,
    Observations,
    Start,
    StartInclude,
    StartExclude,
    /// ZMDP's `E:`: terminal states.
    Terminal,
}

impl Keyword {
    pub(super) fn text(self) -> &'static str {
        match self {
            Keyword::Discount => "discount:",
            Keyword::Values => "values:",
            Keyword::States => "states:",
            Keyword::Actions => "actions:",
            Keyword::Observations => "observations:",
            Keyword::Start => "start:",
            Keyword::StartInclude => "start include:",
            Keyword::StartExclude => "start exclude:",
            Keyword::Terminal => "E:",
        }
    }
}

/// One statement of the file.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Stmt<'a> {
    /// A preamble line: `keyword: args...`.
    Preamble {
        keyword: Keyword,
        at: usize,
        args: Vec<Word<'a>>,
        /// Where the next statement (or the end of the file) starts.
        next: usize,
    },
    /// `T`/`O`/`R`: elements separated by `:`, then the data words.
    Entry {
        table: Table,
        at: usize,
        elements: Vec<Word<'a>>,
        data: Vec<Word<'a>>,
        next: usize,
    },
}

/// The keywords a statement may start with, for error messages.
pub(super) const KEYWORDS: &str = "a keyword (discount:, values:, states:, actions:, observations:, start:, start include:, start exclude:, E:, T:, O: or R:)";

fn expected(what: &'static str) -> StrContext {
    StrContext::Expected(StrContextValue::Description(what))
}

/// A cut error (no backtracking) saying what was expected here.
fn fail<T>(what: &'static str) -> ModalResult<T> {
    let mut e = ContextError::new();
    e.push(expected(what));
    Err(ErrMode::Cut(e))
}

/// White space and `#` comments (to the end of the line); possibly nothing.
pub(super) fn ws(i: &mut Input<'_>) -> ModalResult<()> {
    repeat(
        0..,
        alt((multispace1.void(), ('#', till_line_ending).void())),
    )
    .parse_next(i)
}

/// A word: one or more characters other than white space, `:` and `#`.
fn word<'a>(i: &mut Input<'a>) -> ModalResult<Word<'a>> {
    take_while(1.., |c: char| !c.is_whitespace() && c != ':' && c != '#')
        .with_span()
        .map(|(text, span)| Word {
            text,
            at: span.start,
        })
        .parse_next(i)
}

/// A word of a statement's arguments or data: any word that does not start
/// the next statement (a word followed by `:`, or `start include:` /
/// `start exclude:`). Each word is read once; only what follows it is
/// looked ahead.
fn argument<'a>(i: &mut Input<'a>) -> ModalResult<Word<'a>> {
    let before = i.checkpoint();
    ws(i)?;
    let w = word(i)?;
    let after = i.checkpoint();
    let colon = opt((ws, ':')).parse_next(i)?.is_some();
    let starts = colon
        || (w.text == "start"
            && opt((ws, alt(("include", "exclude")), ws, ':'))
                .parse_next(i)?
                .is_some());
    if starts {
        i.reset(&before);
        return Err(ErrMode::Backtrack(ContextError::new()));
    }
    i.reset(&after);
    Ok(w)
}

/// The arguments or data of a statement, at most one more than
/// [`MAX_POMDP_ENTRY_NUMBERS`] (the reader refuses that many).
fn arguments<'a>(i: &mut Input<'a>) -> ModalResult<Vec<Word<'a>>> {
    repeat(0..=MAX_POMDP_ENTRY_NUMBERS + 1, argument).parse_next(i)
}

/// The offset of the next token (after white space and comments), without
/// consuming anything.
fn next_token(i: &mut Input<'_>) -> ModalResult<usize> {
    let checkpoint = i.checkpoint();
    ws(i)?;
    let at = i.current_token_start();
    i.reset(&checkpoint);
    Ok(at)
}

/// One statement; the input is at its first word (white space skipped).
pub(super) fn statement<'a>(i: &mut Input<'a>) -> ModalResult<Stmt<'a>> {
    let checkpoint = i.checkpoint();
    let first = match word(i) {
        Ok(w) => w,
        Err(_) => return fail(KEYWORDS),
    };
    let table = match first.text {
        "T" => Some(Table::T),
        "O" => Some(Table::O),
        "R" => Some(Table::R),
        _ => None,
    };
    let keyword = match first.text {
        "discount" => Some(Keyword::Discount),
        "values" => Some(Keyword::Values),
        "states" => Some(Keyword::States),
        "actions" => Some(Keyword::Actions),
        "observations" => Some(Keyword::Observations),
        "E" => Some(Keyword::Terminal),
        "start" => {
            let which = opt(preceded(
                ws,
                alt((
                    ("include", not(word)).value(Keyword::StartInclude),
                    ("exclude", not(word)).value(Keyword::StartExclude),
                )),
            ))
            .parse_next(i)?;
            Some(which.unwrap_or(Keyword::Start))
        }
        _ => None,
    };
    if table.is_none() && keyword.is_none() {
        i.reset(&checkpoint);
        return fail(KEYWORDS);
    }
    cut_err(preceded(ws, ':'))
        .context(expected("':'"))
        .parse_next(i)?;
    if let Some(keyword) = keyword {
        let args = arguments(i)?;
        let next = next_token(i)?;
        return Ok(Stmt::Preamble {
            keyword,
            at: first.at,
            args,
            next,
        });
    }
    let table = table.unwrap_or(Table::T);
    let element = || {
        cut_err(preceded(ws, word)).context(expected(
            "an element: a name, a number or '*' (T: action : start-state : end-state)",
        ))
    };
    let head = element().parse_next(i)?;
    let mut elements = vec![head];
    let rest: Vec<Word<'a>> = repeat(0..=4, preceded((ws, ':'), element())).parse_next(i)?;
    elements.extend(rest);
    let data = arguments(i)?;
    let next = next_token(i)?;
    Ok(Stmt::Entry {
        table,
        at: first.at,
        elements,
        data,
        next,
    })
}

/// The decimal number grammar: an optional sign, digits with an optional
/// fraction (or a fraction alone), an optional exponent. No `inf`, no `nan`.
fn decimal(i: &mut &str) -> Result<()> {
    (
        opt(one_of(['+', '-'])),
        alt(((digit1, opt(('.', digit0))).void(), ('.', digit1).void())),
        opt((one_of(['e', 'E']), opt(one_of(['+', '-'])), digit1)),
        eof,
    )
        .void()
        .parse_next(i)
}

/// `text` as a finite number, if it is one by [`decimal`]'s grammar.
pub(super) fn number(text: &str) -> Option<f64> {
    let mut input = text;
    decimal(&mut input).ok()?;
    text.parse::<f64>().ok().filter(|x| x.is_finite())
}

/// `text` as a non-negative integer (digits only).
pub(super) fn integer(text: &str) -> Option<usize> {
    let mut input = text;
    (digit1::<_, ContextError>, eof)
        .parse_next(&mut input)
        .ok()?;
    // Too many digits for usize: as large as it gets (over every cap).
    Some(text.parse::<usize>().unwrap_or(usize::MAX))
}

/// Whether `text` is a name: a letter, then letters, digits, `_` or `-`.
pub(super) fn is_name(text: &str) -> bool {
    let mut input = text;
    (
        one_of(|c: char| c.is_ascii_alphabetic()),
        take_while(0.., |c: char| {
            c.is_ascii_alphanumeric() || c == '_' || c == '-'
        }),
        eof,
    )
        .void()
        .parse_next(&mut input)
        .map_err(|_: ContextError| ())
        .is_ok()
}

/// The words "expected" in a winnow error, for a message.
pub(super) fn expected_text(error: &ContextError) -> String {
    let what: Vec<String> = error
        .context()
        .filter_map(|c| match c {
            StrContext::Expected(v) => Some(v.to_string()),
            _ => None,
        })
        .collect();
    if what.is_empty() {
        KEYWORDS.to_owned()
    } else {
        what.join(" or ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn statements(text: &str) -> Vec<Stmt<'_>> {
        let mut input = Input::new(text);
        let mut out = Vec::new();
        loop {
            ws(&mut input).unwrap();
            if input.is_empty() {
                return out;
            }
            out.push(statement(&mut input).unwrap());
        }
    }

    #[test]
    fn numbers_follow_the_decimal_grammar() {
        for (text, value) in [
            ("1", 1.0),
            ("-0.5", -0.5),
            ("+.25", 0.25),
            ("1.", 1.0),
            ("1e-3", 1e-3),
            ("2.5E+2", 250.0),
        ] {
            assert_eq!(number(text), Some(value), "{text}");
        }
        for text in [
            "abc", "1.2.3", "inf", "nan", "1e", "-", ".", "1e999", "0x10", "1,5",
        ] {
            assert_eq!(number(text), None, "{text}");
        }
        assert_eq!(integer("12"), Some(12));
        assert_eq!(integer("99999999999999999999999"), Some(usize::MAX));
        assert_eq!(integer("1.0"), None);
        assert!(is_name("tiger-left_2"));
        assert!(!is_name("2left") && !is_name("a.b") && !is_name(""));
    }

    #[test]
    fn statements_split_at_keywords_and_colons() {
        let text =
            "# a comment\nstates: a b # two\nstart include: a\nT: * : a:b 0.5\n1 # x\nO:a uniform";
        let stmts = statements(text);
        assert_eq!(stmts.len(), 4);
        let Stmt::Preamble { keyword, args, .. } = &stmts[0] else {
            panic!("{:?}", stmts[0]);
        };
        assert_eq!(*keyword, Keyword::States);
        assert_eq!(args.iter().map(|w| w.text).collect::<Vec<_>>(), ["a", "b"]);
        assert!(matches!(
            &stmts[1],
            Stmt::Preamble { keyword: Keyword::StartInclude, args, .. } if args.len() == 1
        ));
        let Stmt::Entry {
            table,
            elements,
            data,
            ..
        } = &stmts[2]
        else {
            panic!("{:?}", stmts[2]);
        };
        assert_eq!(*table, Table::T);
        assert_eq!(
            elements.iter().map(|w| w.text).collect::<Vec<_>>(),
            ["*", "a", "b"]
        );
        assert_eq!(
            data.iter().map(|w| w.text).collect::<Vec<_>>(),
            ["0.5", "1"]
        );
        assert_eq!(data[1].at, text.find("1 #").unwrap());
    }

    #[test]
    fn an_unknown_keyword_fails_at_its_start() {
        let text = "  reward: 3";
        let mut input = Input::new(text);
        ws(&mut input).unwrap();
        let err = statement(&mut input).unwrap_err();
        assert_eq!(input.current_token_start(), 2);
        let ErrMode::Cut(e) = err else { panic!() };
        assert_eq!(expected_text(&e), KEYWORDS);
    }
}
