//! The reference documentation kept honest against the program.
//!
//! - `docs/configuration.md` documents exactly the keys of the configuration
//!   schema ([`Config::keys`]), each in one row of the fixed form
//!   ``| `section.key` | `DEFAULT` | …``, with the default the schema has.
//! - `docs/commands.md` documents exactly the subcommands that
//!   `spheroid --help` lists, each under a heading ``## `spheroid CMD` ``,
//!   and under it exactly the flags and arguments that `spheroid CMD --help`
//!   prints: a flag in a table row starting ``| `--flag``, an argument in one
//!   starting ``| `NAME` |``. Exempt are clap's own `help` subcommand and
//!   `--help`/`--version` flags (documented once, at the top) and flags clap
//!   hides (`--run-one`, internal), which `--help` does not print.

use spheroid::io::config::Config;
use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

fn doc(name: &str) -> String {
    let path = format!("{}/docs/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The first cell of a table row, if it is one code span: ``| `X` | …`` → `X`.
fn first_code_cell(line: &str) -> Option<&str> {
    let rest = line.strip_prefix("| `")?;
    let end = rest.find('`')?;
    rest[end + 1..]
        .trim_start()
        .starts_with('|')
        .then(|| &rest[..end])
}

/// The rows of `docs/configuration.md` that document a key: `(line, key,
/// default as written)`. A row documents a key when it starts with
/// ``| `KEY` |``; its second cell is the default, one code span.
fn documented_keys(text: &str) -> Vec<(usize, String, String)> {
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let Some(key) = first_code_cell(line) else {
            continue;
        };
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // ["", "`key`", "`default`", …]
        let default = cells
            .get(2)
            .and_then(|c| c.strip_prefix('`'))
            .and_then(|c| c.strip_suffix('`'))
            .unwrap_or_else(|| {
                panic!(
                    "docs/configuration.md:{}: the default of `{key}` is not one code span",
                    i + 1
                )
            });
        rows.push((i + 1, key.to_string(), default.to_string()));
    }
    rows
}

/// A TOML value as the documentation writes it.
fn toml_value(text: &str) -> Option<toml::Value> {
    format!("v = {text}")
        .parse::<toml::Table>()
        .ok()?
        .remove("v")
}

/// `1` and `1.0` are the same default for a number key.
fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value::{Array, Float, Integer};
    match (a, b) {
        (Float(x), Integer(i)) | (Integer(i), Float(x)) => *x == *i as f64,
        (Array(x), Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same_value(a, b))
        }
        _ => a == b,
    }
}

#[test]
fn the_configuration_doc_names_every_key_of_the_schema_and_no_other() {
    let schema: BTreeSet<String> = Config::keys().into_iter().collect();
    assert!(schema.len() >= 30, "the schema has only {schema:?}");
    let rows = documented_keys(&doc("configuration.md"));
    let mut problems = Vec::new();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let defaults = Config::default();
    for (line, key, default) in &rows {
        if let Some(first) = seen.insert(key.clone(), *line) {
            problems.push(format!(
                "docs/configuration.md:{line}: `{key}` is documented again (first on line {first})"
            ));
        }
        if !schema.contains(key) {
            problems.push(format!(
                "docs/configuration.md:{line}: `{key}` is not a key of the configuration schema (configs/default.toml)"
            ));
            continue;
        }
        let want = defaults.value(key).expect("a schema key has a value");
        match toml_value(default) {
            Some(got) if same_value(&got, &want) => {}
            Some(got) => problems.push(format!(
                "docs/configuration.md:{line}: `{key}` documents the default {got}, the schema's is {want}"
            )),
            None => problems.push(format!(
                "docs/configuration.md:{line}: the default of `{key}`, `{default}`, is not a TOML value"
            )),
        }
    }
    for key in schema.iter().filter(|k| !seen.contains_key(*k)) {
        problems.push(format!(
            "docs/configuration.md has no row ``| `{key}` | …`` for the schema key `{key}`"
        ));
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

/// `spheroid ARGS` must succeed; its standard output.
fn help(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_spheroid"))
        .args(args)
        .output()
        .expect("spawn spheroid");
    assert!(
        o.status.success(),
        "spheroid {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("help is UTF-8")
}

/// The entry lines of a help section (`Commands:`, `Arguments:`, `Options:`),
/// up to the next section's title: the lines indented by less than 8 (an
/// entry's description, when clap puts it on lines of its own, is indented
/// by 10).
fn section<'a>(help: &'a str, title: &str) -> Vec<&'a str> {
    help.lines()
        .skip_while(|l| l.trim_end() != title)
        .skip(1)
        .take_while(|l| l.trim().is_empty() || l.starts_with(' '))
        .filter(|l| {
            let indent = l.len() - l.trim_start().len();
            !l.trim().is_empty() && indent < 8
        })
        .collect()
}

/// The subcommands `spheroid --help` lists (clap's own `help` left out).
fn subcommands() -> Vec<String> {
    let h = help(&["--help"]);
    let names: Vec<String> = section(&h, "Commands:")
        .iter()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|n| *n != "help")
        .map(str::to_string)
        .collect();
    assert!(names.len() >= 10, "{names:?} from\n{h}");
    names
}

/// The flags and arguments that `spheroid CMD --help` prints (`--help`
/// left out): `--out`, `--set`, …, and `CONFIG`, `DIR`, ….
fn help_items(cmd: &str) -> (BTreeSet<String>, BTreeSet<String>) {
    let h = help(&[cmd, "--help"]);
    let flags = section(&h, "Options:")
        .iter()
        .filter_map(|l| {
            // `  -h, --help  …` or `      --out <OUT>  …`
            let l = l.trim_start();
            let l = match l.strip_prefix('-') {
                Some(rest) if !rest.starts_with('-') => rest.split_once(", ")?.1,
                _ => l,
            };
            let name = l.strip_prefix("--")?.split([' ', '=', '[', '<']).next()?;
            Some(format!("--{name}"))
        })
        .filter(|f| f != "--help" && f != "--version")
        .collect();
    let args = section(&h, "Arguments:")
        .iter()
        .filter_map(|l| {
            let w = l.split_whitespace().next()?;
            let name = w.trim_matches(['<', '>', '[', ']', '.']);
            (!name.is_empty() && w != name).then(|| name.to_string())
        })
        .collect();
    (flags, args)
}

/// A command's section of `docs/commands.md`: the line of its heading and
/// its lines with their numbers.
struct Section<'a> {
    heading: usize,
    lines: Vec<(usize, &'a str)>,
}

/// The sections of `docs/commands.md` under ``## `spheroid CMD` `` headings,
/// by command.
fn documented_commands(text: &str) -> BTreeMap<String, Section<'_>> {
    let mut out: BTreeMap<String, Section> = BTreeMap::new();
    let mut current: Option<String> = None;
    for (i, line) in text.lines().enumerate() {
        if line.starts_with("## ") {
            current = line
                .strip_prefix("## `spheroid ")
                .and_then(|r| r.split_once('`'))
                .map(|(cmd, _)| cmd.to_string());
            if let Some(cmd) = &current {
                assert!(
                    !out.contains_key(cmd),
                    "docs/commands.md:{}: `spheroid {cmd}` has a second heading",
                    i + 1
                );
                let section = Section {
                    heading: i + 1,
                    lines: Vec::new(),
                };
                out.insert(cmd.clone(), section);
            }
        } else if let Some(cmd) = &current {
            out.get_mut(cmd)
                .expect("inserted")
                .lines
                .push((i + 1, line));
        }
    }
    out
}

/// The flags and arguments a command's section documents: table rows that
/// start with ``| `--flag`` (the cell may go on with a value name:
/// ``| `--out DIR` |``) and rows ``| `NAME` |`` with an upper-case `NAME`.
fn documented_items(lines: &[(usize, &str)]) -> (BTreeMap<String, usize>, BTreeMap<String, usize>) {
    let (mut flags, mut args) = (BTreeMap::new(), BTreeMap::new());
    for &(no, line) in lines {
        if let Some(rest) = line.strip_prefix("| `--") {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            flags.insert(format!("--{name}"), no);
        } else if let Some(cell) = first_code_cell(line) {
            let upper = |c: char| c.is_ascii_uppercase() || c == '_';
            if !cell.is_empty() && cell.chars().all(upper) {
                args.insert(cell.to_string(), no);
            }
        }
    }
    (flags, args)
}

#[test]
fn the_commands_doc_names_every_subcommand_and_flag_of_the_help_and_no_other() {
    let text = doc("commands.md");
    let documented = documented_commands(&text);
    let commands = subcommands();
    let mut problems = Vec::new();
    for (cmd, section) in &documented {
        if !commands.contains(cmd) {
            problems.push(format!(
                "docs/commands.md:{}: `spheroid {cmd}` is not a subcommand of `spheroid --help`",
                section.heading
            ));
        }
    }
    let mut flags_seen = 0;
    for cmd in &commands {
        let Some(section) = documented.get(cmd) else {
            problems.push(format!(
                "docs/commands.md has no heading ``## `spheroid {cmd}` ``"
            ));
            continue;
        };
        let (help_flags, help_args) = help_items(cmd);
        flags_seen += help_flags.len();
        let (doc_flags, doc_args) = documented_items(&section.lines);
        for (kind, in_help, in_doc) in [
            ("flag", &help_flags, &doc_flags),
            ("argument", &help_args, &doc_args),
        ] {
            for item in in_help.iter().filter(|f| !in_doc.contains_key(*f)) {
                problems.push(format!(
                    "docs/commands.md: `spheroid {cmd} --help` prints the {kind} {item}, which the section of `spheroid {cmd}` does not document"
                ));
            }
            for (item, line) in in_doc.iter().filter(|(f, _)| !in_help.contains(*f)) {
                problems.push(format!(
                    "docs/commands.md:{line}: the {kind} {item} of `spheroid {cmd}` is not in `spheroid {cmd} --help`"
                ));
            }
        }
    }
    assert!(
        flags_seen >= 40,
        "only {flags_seen} flags found in the help texts"
    );
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}
