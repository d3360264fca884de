//! The user guide's commands run: every fenced ```sh block in `docs/*.md` preceded by the
//! line `<!-- ci: run -->` is read, and each of its lines that starts with `gaitreach ` is
//! run with this build's binary (the rest of the line as arguments, split on whitespace, no
//! shell) and must exit with status 0. Every subcommand of `gaitreach --help` must have its
//! `--help` among them, and the README's library example is compiled and run here too.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

const MARKER: &str = "<!-- ci: run -->";

/// A command found in the guide: the file, its line number and its arguments.
struct DocCommand {
    file: PathBuf,
    line: usize,
    args: Vec<String>,
}

fn docs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("docs")
}

/// The marked commands of one Markdown text. A marker not followed by a ```sh block, or a
/// block that never closes, is an error: it would otherwise be skipped silently.
fn marked_commands(file: &Path, text: &str) -> Vec<DocCommand> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        if lines[i].trim() != MARKER {
            i += 1;
            continue;
        }
        let fence = i + 1;
        assert!(
            lines.get(fence).map(|l| l.trim()) == Some("```sh"),
            "{}:{}: `{MARKER}` must be followed by a ```sh block",
            file.display(),
            i + 1
        );
        let mut j = fence + 1;
        loop {
            let Some(line) = lines.get(j) else {
                panic!("{}:{}: unclosed ```sh block", file.display(), fence + 1);
            };
            let line = line.trim();
            if line.starts_with("```") {
                break;
            }
            if let Some(rest) = line.strip_prefix("gaitreach ") {
                out.push(DocCommand {
                    file: file.to_path_buf(),
                    line: j + 1,
                    args: rest.split_whitespace().map(str::to_string).collect(),
                });
            }
            j += 1;
        }
        i = j + 1;
    }
    out
}

fn all_marked_commands() -> Vec<DocCommand> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(docs_dir())
        .expect("docs/ exists")
        .map(|e| e.expect("a readable entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    files.sort();
    files
        .iter()
        .flat_map(|f| {
            let text = std::fs::read_to_string(f).expect("a readable Markdown file");
            marked_commands(f, &text)
        })
        .collect()
}

/// The subcommands `gaitreach --help` lists (without `help`).
fn subcommands() -> Vec<String> {
    let out = Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .arg("--help")
        .output()
        .expect("the binary runs");
    assert!(out.status.success(), "gaitreach --help failed");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|name| name != "help")
        .collect()
}

#[test]
fn the_guides_marked_commands_exit_with_status_0() {
    let commands = all_marked_commands();
    assert!(
        commands.len() >= 10,
        "only {} marked commands found in docs/*.md: the markers `{MARKER}` are gone?",
        commands.len()
    );

    // Every subcommand's --help is among them, so a new subcommand gets a page.
    for sub in subcommands() {
        assert!(
            commands
                .iter()
                .any(|c| c.args.len() == 2 && c.args[0] == sub && c.args[1] == "--help"),
            "no marked `gaitreach {sub} --help` in docs/*.md"
        );
    }

    let mut failures = Vec::new();
    for c in &commands {
        let start = Instant::now();
        let out = Command::new(env!("CARGO_BIN_EXE_gaitreach"))
            .args(&c.args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdin(Stdio::null())
            .output()
            .expect("the binary runs");
        let took = start.elapsed().as_secs_f64();
        let where_ = format!("{}:{}", c.file.display(), c.line);
        eprintln!(
            "{took:6.2} s  {}  gaitreach {}",
            out.status,
            c.args.join(" ")
        );
        if !out.status.success() {
            failures.push(format!(
                "{where_}: `gaitreach {}` exited with {}\nstdout:\n{}\nstderr:\n{}",
                c.args.join(" "),
                out.status,
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn a_marker_without_a_sh_block_is_an_error() {
    let text = format!("{MARKER}\n```text\ngaitreach simulate\n```\n");
    let r = std::panic::catch_unwind(|| marked_commands(Path::new("x.md"), &text));
    assert!(r.is_err());
    let text = format!("{MARKER}\n```sh\ngaitreach brt --help\n# a comment\n```\n");
    let found = marked_commands(Path::new("x.md"), &text);
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].args, ["brt", "--help"]);
    assert_eq!(found[0].line, 3);
}

/// The README's "Use it as a library" example, line for line: its names exist and it runs.
#[test]
fn the_readmes_library_example_runs() -> Result<(), Box<dyn std::error::Error>> {
    use gaitreach::control::Calibration;
    use gaitreach::reach::ValueFunction;
    use gaitreach::reach::learned::LearnedValue;

    let value = LearnedValue::embedded()?; // the shipped V(t, x; β)
    let calibration = Calibration::embedded()?; // the certified levels δ(β)
    let (beta, horizon) = (0.13, value.horizon()); // T = 0.5 s
    let x: [f64; 4] = value.target().library().gait(beta)?.fixed_point.into();
    let v = value.value(horizon, &x, beta); // V(T, x; β)
    let certified = v <= calibration.delta(beta);
    println!(
        "V(T) = {v:+.3}: in the BRT {}, certified {certified}",
        v <= 0.0
    );
    if let Some(t) = value.time_to_reach(&x, beta, 1e-4) {
        println!("enters the target within {t:.3} s");
    }
    // The gait's own fixed point lies in its certified set.
    assert!(v.is_finite() && certified);
    Ok(())
}
