//! Reading YAML with positions, collecting every problem instead of stopping at the first.
//!
//! serde stops at the first error and forgets where a value was; a user fixing a config wants
//! every problem at once, each with its field path and line. So configs are read from saphyr's
//! marked tree with small typed accessors that record a [`Problem`] and carry on.

use crate::settings::{AtLeast, Check, Flag};
use saphyr::{LoadableYamlNode, MarkedYaml, Scalar, YamlData};
use std::fmt;

/// One thing wrong with a config.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The file (or preset) the value came from.
    pub file: String,
    /// Field path, e.g. `shifts[1].schedule.period`; empty for the whole document.
    pub path: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was found and what was expected.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = if self.path.is_empty() {
            "(document)"
        } else {
            &self.path
        };
        write!(
            f,
            "{}:{}:{}: {}: {}",
            self.file, self.line, self.column, path, self.message
        )
    }
}

/// Where problems are collected while one document is read.
#[derive(Debug)]
pub struct Ctx {
    file: String,
    problems: Vec<Problem>,
}

impl Ctx {
    /// A context for `file`.
    pub fn new(file: impl Into<String>) -> Self {
        Ctx {
            file: file.into(),
            problems: Vec::new(),
        }
    }

    /// Records a problem at `node`.
    pub fn problem(&mut self, node: &Node<'_>, message: impl Into<String>) {
        let start = node.yaml.span.start;
        self.problems.push(Problem {
            file: self.file.clone(),
            path: node.path.clone(),
            line: start.line(),
            column: start.col() + 1,
            message: message.into(),
        });
    }

    /// Takes in the problems of another context (a preset read on the way).
    pub fn absorb(&mut self, other: Ctx) {
        self.problems.extend(other.problems);
    }

    /// The problems so far.
    pub fn problems(&self) -> &[Problem] {
        &self.problems
    }

    /// All problems, in the order found.
    pub fn into_problems(self) -> Vec<Problem> {
        self.problems
    }
}

/// Parses one YAML document. A syntax error is a problem with its line.
pub fn parse_document(text: &str, ctx: &mut Ctx) -> Option<MarkedYaml<'static>> {
    match MarkedYaml::load_from_str(text) {
        Ok(docs) => match docs.len() {
            0 => {
                ctx.problems.push(Problem {
                    file: ctx.file.clone(),
                    path: String::new(),
                    line: 1,
                    column: 1,
                    message:
                        "the file is empty: expected a mapping with name, world, algorithm, ..."
                            .into(),
                });
                None
            }
            1 => docs.into_iter().next(),
            n => {
                ctx.problems.push(Problem {
                    file: ctx.file.clone(),
                    path: String::new(),
                    line: 1,
                    column: 1,
                    message: format!("the file holds {n} YAML documents: expected one"),
                });
                None
            }
        },
        Err(e) => {
            ctx.problems.push(Problem {
                file: ctx.file.clone(),
                path: String::new(),
                line: e.marker().line(),
                column: e.marker().col() + 1,
                message: format!("not valid YAML: {}", e.info()),
            });
            None
        }
    }
}

/// A value and its field path.
#[derive(Clone)]
pub struct Node<'a> {
    yaml: &'a MarkedYaml<'a>,
    path: String,
}

/// The root of a document.
pub fn root<'a>(yaml: &'a MarkedYaml<'a>) -> Node<'a> {
    Node {
        yaml,
        path: String::new(),
    }
}

impl<'a> Node<'a> {
    /// The field path.
    pub fn path(&self) -> &str {
        &self.path
    }

    fn scalar(&self) -> Option<&Scalar<'a>> {
        match &self.yaml.data {
            YamlData::Value(s) => Some(s),
            _ => None,
        }
    }

    /// How the value reads to a person: `the string "abc"`, `a list`, `the number 1.5`.
    pub fn describe(&self) -> String {
        match &self.yaml.data {
            YamlData::Value(Scalar::Null) => "nothing (null)".into(),
            YamlData::Value(Scalar::Boolean(b)) => format!("the boolean {b}"),
            YamlData::Value(Scalar::Integer(i)) => format!("the integer {i}"),
            YamlData::Value(Scalar::FloatingPoint(f)) => format!("the number {}", f.into_inner()),
            YamlData::Value(Scalar::String(s)) => format!("the string {s:?}"),
            YamlData::Sequence(_) => "a list".into(),
            YamlData::Mapping(_) => "a mapping".into(),
            YamlData::Tagged(tag, _) => format!("a value tagged {tag}"),
            YamlData::Alias(_) => "an alias".into(),
            YamlData::Representation(s, ..) => format!("{s:?}"),
            YamlData::BadValue => "an unreadable value".into(),
        }
    }

    fn wrong(&self, ctx: &mut Ctx, expected: &str) {
        ctx.problem(
            self,
            format!("found {}: expected {expected}", self.describe()),
        );
    }

    /// A whole number >= 0. Floats with an exact integer value (`1e6`, `5.0e5`) count, since
    /// step counts are usually written that way.
    pub fn u64(&self, ctx: &mut Ctx) -> Option<u64> {
        self.u64_expecting(ctx, "a whole number >= 0")
    }

    /// A whole number >= 0, or a problem saying `expected` (a check's own range, so a negative
    /// number is told what the field takes).
    pub fn u64_expecting(&self, ctx: &mut Ctx, expected: &str) -> Option<u64> {
        match self.scalar() {
            Some(Scalar::Integer(i)) if *i >= 0 => Some(*i as u64),
            Some(Scalar::FloatingPoint(f)) => {
                let f = f.into_inner();
                if f >= 0.0 && f.fract() == 0.0 && f < 1.8e19 {
                    Some(f as u64)
                } else {
                    self.wrong(ctx, expected);
                    None
                }
            }
            _ => {
                self.wrong(ctx, expected);
                None
            }
        }
    }

    /// A whole number (negative allowed).
    pub fn i64(&self, ctx: &mut Ctx) -> Option<i64> {
        match self.scalar() {
            Some(Scalar::Integer(i)) => Some(*i),
            Some(Scalar::FloatingPoint(f))
                if f.into_inner().fract() == 0.0 && f.into_inner().abs() < 9e18 =>
            {
                Some(f.into_inner() as i64)
            }
            _ => {
                self.wrong(ctx, "a whole number");
                None
            }
        }
    }

    /// A finite number.
    pub fn f64(&self, ctx: &mut Ctx) -> Option<f64> {
        match self.scalar() {
            Some(Scalar::Integer(i)) => Some(*i as f64),
            Some(Scalar::FloatingPoint(f)) if f.into_inner().is_finite() => Some(f.into_inner()),
            _ => {
                self.wrong(ctx, "a finite number");
                None
            }
        }
    }

    /// true or false.
    pub fn bool(&self, ctx: &mut Ctx) -> Option<bool> {
        match self.scalar() {
            Some(Scalar::Boolean(b)) => Some(*b),
            _ => {
                self.wrong(ctx, "true or false");
                None
            }
        }
    }

    /// A string.
    pub fn str(&self, ctx: &mut Ctx) -> Option<String> {
        match self.scalar() {
            Some(Scalar::String(s)) => Some(s.to_string()),
            _ => {
                self.wrong(ctx, "a string");
                None
            }
        }
    }

    /// Whether the value is a string (without recording anything).
    pub fn is_str(&self) -> bool {
        matches!(self.scalar(), Some(Scalar::String(_)))
    }

    /// Whether the value is a mapping (without recording anything).
    pub fn is_map(&self) -> bool {
        matches!(self.yaml.data, YamlData::Mapping(_))
    }

    /// One of `choices`.
    pub fn choice(&self, ctx: &mut Ctx, choices: &[&str]) -> Option<String> {
        let s = self.str(ctx)?;
        if choices.contains(&s.as_str()) {
            Some(s)
        } else {
            let hint = suggestion(&s, choices.iter().copied());
            ctx.problem(
                self,
                format!(
                    "found {:?}: expected one of {}{hint}",
                    s,
                    choices.join(", ")
                ),
            );
            None
        }
    }

    /// The items of a list, with paths `path[i]`.
    pub fn seq(&self, ctx: &mut Ctx) -> Option<Vec<Node<'a>>> {
        match &self.yaml.data {
            YamlData::Sequence(items) => Some(
                items
                    .iter()
                    .enumerate()
                    .map(|(i, y)| Node {
                        yaml: y,
                        path: format!("{}[{i}]", self.path),
                    })
                    .collect(),
            ),
            _ => {
                self.wrong(ctx, "a list");
                None
            }
        }
    }

    /// A mapping with string keys, read key by key with [`Map::take`].
    pub fn map(&self, ctx: &mut Ctx) -> Option<Map<'a>> {
        let YamlData::Mapping(entries) = &self.yaml.data else {
            self.wrong(ctx, "a mapping");
            return None;
        };
        let mut out = Vec::with_capacity(entries.len());
        for (k, v) in entries {
            match &k.data {
                YamlData::Value(Scalar::String(key)) => {
                    let path = if self.path.is_empty() {
                        key.to_string()
                    } else {
                        format!("{}.{key}", self.path)
                    };
                    out.push((key.to_string(), Node { yaml: v, path }, k));
                }
                _ => {
                    let key = Node {
                        yaml: k,
                        path: self.path.clone(),
                    };
                    ctx.problem(
                        &key,
                        format!("a key is {}: expected a string key", key.describe()),
                    );
                }
            }
        }
        let used = vec![false; out.len()];
        Some(Map {
            entries: out,
            used,
            known: Vec::new(),
            path: self.path.clone(),
        })
    }
}

/// A mapping being read: keys are taken one by one; what is left at the end is unknown.
pub struct Map<'a> {
    entries: Vec<(String, Node<'a>, &'a MarkedYaml<'a>)>,
    used: Vec<bool>,
    known: Vec<&'static str>,
    path: String,
}

impl<'a> Map<'a> {
    /// The value of `key`, if present. Every key asked for counts as known.
    pub fn take(&mut self, key: &'static str) -> Option<Node<'a>> {
        self.known.push(key);
        let i = self.entries.iter().position(|(k, ..)| k == key)?;
        self.used[i] = true;
        Some(self.entries[i].1.clone())
    }

    /// Whether `key` is present (without taking it).
    pub fn has(&self, key: &str) -> bool {
        self.entries.iter().any(|(k, ..)| k == key)
    }

    /// Marks `keys` as known without reading them (keys handled elsewhere).
    pub fn allow(&mut self, keys: &[&'static str]) {
        for key in keys {
            self.known.push(key);
            if let Some(i) = self.entries.iter().position(|(k, ..)| k == key) {
                self.used[i] = true;
            }
        }
    }

    /// Reports every key that was not taken, with the keys this mapping knows.
    pub fn finish(self, ctx: &mut Ctx) {
        for ((key, _, key_node), used) in self.entries.iter().zip(&self.used) {
            if *used {
                continue;
            }
            let path = if self.path.is_empty() {
                key.clone()
            } else {
                format!("{}.{key}", self.path)
            };
            let hint = suggestion(key, self.known.iter().copied());
            let mut known: Vec<&str> = self.known.clone();
            known.sort_unstable();
            known.dedup();
            ctx.problem(
                &Node {
                    yaml: key_node,
                    path,
                },
                format!(
                    "unknown key {key:?}{hint}: expected one of {}",
                    known.join(", ")
                ),
            );
        }
    }
}

/// A number as a person reads it in a message: `1e308`, not three hundred digits.
pub use lifelong_env::cartpole::compact;

/// The range a number must lie in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// Any finite number.
    Any,
    /// > 0.
    Positive,
    /// >= 0.
    NonNegative,
    /// In [0, 1].
    Probability,
    /// In (0, 1].
    UnitOpenClosed,
    /// In (0, 1).
    UnitOpen,
    /// In [lo, hi]: a quantity that has a plausible size (a coefficient, a physical quantity
    /// within orders of magnitude of the reference's), so that a finite but absurd value such as
    /// 1e308 is refused before it turns a run's losses into NaN.
    Between(f64, f64),
}

impl Range {
    /// Whether `v` lies in the range (never for a non-finite `v`).
    pub fn contains(self, v: f64) -> bool {
        if !v.is_finite() {
            return false;
        }
        match self {
            Range::Any => true,
            Range::Positive => v > 0.0,
            Range::NonNegative => v >= 0.0,
            Range::Probability => (0.0..=1.0).contains(&v),
            Range::UnitOpenClosed => v > 0.0 && v <= 1.0,
            Range::UnitOpen => v > 0.0 && v < 1.0,
            Range::Between(lo, hi) => (lo..=hi).contains(&v),
        }
    }

    /// What the range expects, for an error message.
    pub fn expected(self) -> String {
        match self {
            Range::Any => "a finite number".into(),
            Range::Positive => "a number > 0".into(),
            Range::NonNegative => "a number >= 0".into(),
            Range::Probability => "a number in [0, 1]".into(),
            Range::UnitOpenClosed => "a number in (0, 1]".into(),
            Range::UnitOpen => "a number in (0, 1)".into(),
            Range::Between(lo, hi) => format!("a number in [{}, {}]", compact(lo), compact(hi)),
        }
    }
}

/// Typed fields for the sections read by hand: each reads `key` if present with the check of
/// [`crate::settings!`] and stores it in `target`; a bad value is recorded and `target` keeps its
/// default.
impl Map<'_> {
    /// A whole number >= `min`.
    pub fn u64_into(&mut self, ctx: &mut Ctx, key: &'static str, target: &mut u64, min: u64) {
        if let Some(node) = self.take(key) {
            AtLeast(min).read(&node, ctx, target);
        }
    }

    /// A number in `range`.
    pub fn f64_into(&mut self, ctx: &mut Ctx, key: &'static str, target: &mut f64, range: Range) {
        if let Some(node) = self.take(key) {
            range.read(&node, ctx, target);
        }
    }

    /// true or false.
    pub fn bool_into(&mut self, ctx: &mut Ctx, key: &'static str, target: &mut bool) {
        if let Some(node) = self.take(key) {
            Flag.read(&node, ctx, target);
        }
    }

    /// One of the names in `table`.
    pub fn choice_into<T: Copy>(
        &mut self,
        ctx: &mut Ctx,
        key: &'static str,
        target: &mut T,
        table: &[(&str, T)],
    ) {
        if let Some(node) = self.take(key) {
            let names: Vec<&str> = table.iter().map(|(n, _)| *n).collect();
            if let Some(name) = node.choice(ctx, &names) {
                *target = table
                    .iter()
                    .find(|(n, _)| *n == name)
                    .expect("checked by choice")
                    .1;
            }
        }
    }
}

/// ` (did you mean "x"?)` for the closest candidate that looks like a typo of `given`, else nothing.
pub fn suggestion<'c>(given: &str, candidates: impl Iterator<Item = &'c str>) -> String {
    candidates
        .map(|c| (edit_distance(given, c), c))
        // Close enough to be a typo: at most 2 edits, and few against the words' length.
        .filter(|(d, c)| *d <= 2 && 3 * d <= given.chars().count().max(c.chars().count()))
        .min()
        .map(|(_, c)| format!(" (did you mean {c:?}?)"))
        .unwrap_or_default()
}

/// Optimal string alignment distance: insertions, deletions, substitutions and swaps of
/// neighbours each cost 1 (so "wrold" is one edit from "world").
fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = (a[i - 1] != b[j - 1]) as usize;
            d[i][j] = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d[i][j] = d[i][j].min(d[i - 2][j - 2] + 1);
            }
        }
    }
    d[a.len()][b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn problems_carry_path_line_and_column() {
        let text = "a:\n  b: -3\n  c: 1.5\n  d: [1, x]\n  e: yes_please\n";
        let mut ctx = Ctx::new("t.yaml");
        let doc = parse_document(text, &mut ctx).unwrap();
        let mut top = root(&doc).map(&mut ctx).unwrap();
        let mut a = top.take("a").unwrap().map(&mut ctx).unwrap();
        assert_eq!(a.take("b").unwrap().u64(&mut ctx), None);
        assert_eq!(a.take("c").unwrap().u64(&mut ctx), None);
        let d = a.take("d").unwrap().seq(&mut ctx).unwrap();
        assert_eq!(d[0].u64(&mut ctx), Some(1));
        assert_eq!(d[1].u64(&mut ctx), None);
        a.finish(&mut ctx);
        top.finish(&mut ctx);
        let got: Vec<String> = ctx.problems().iter().map(|p| p.to_string()).collect();
        assert_eq!(
            got,
            [
                "t.yaml:2:6: a.b: found the integer -3: expected a whole number >= 0",
                "t.yaml:3:6: a.c: found the number 1.5: expected a whole number >= 0",
                "t.yaml:4:10: a.d[1]: found the string \"x\": expected a whole number >= 0",
                "t.yaml:5:3: a.e: unknown key \"e\": expected one of b, c, d",
            ]
        );
    }

    #[test]
    fn step_counts_written_as_floats_are_whole_numbers() {
        let mut ctx = Ctx::new("t");
        let doc = parse_document("[1e6, 5.0e5, 2000000]", &mut ctx).unwrap();
        let items = root(&doc).seq(&mut ctx).unwrap();
        let v: Vec<_> = items.iter().map(|n| n.u64(&mut ctx)).collect();
        assert_eq!(v, [Some(1_000_000), Some(500_000), Some(2_000_000)]);
    }

    #[test]
    fn syntax_errors_and_suggestions() {
        let mut ctx = Ctx::new("bad.yaml");
        assert!(parse_document("a: [1, 2\nb: 3\n", &mut ctx).is_none());
        assert!(ctx.problems()[0].message.starts_with("not valid YAML"));
        assert_eq!(
            suggestion("n_step", ["n_steps", "batch_size"].into_iter()),
            " (did you mean \"n_steps\"?)"
        );
        assert_eq!(suggestion("zzz", ["n_steps"].into_iter()), "");
    }
}
