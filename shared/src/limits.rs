//! The documented caps of the simulator, in one place.
//!
//! Messages between the processes have fixed layouts (`#[repr(C)]` payloads
//! in shared memory), so the sizes they carry are bounded. A scenario that
//! exceeds a cap is rejected when it is loaded, with an error naming the cap.

/// Largest map side (width or height), in cells.
pub const MAX_MAP_SIDE: usize = 64;
/// Largest number of cells (states) of a map.
pub const MAX_CELLS: usize = 1024;
/// Largest number of UAVs in a swarm (scenario UAVs plus attached ones).
pub const MAX_UAVS: usize = 1024;
/// Largest number of patrol rings of a scenario.
pub const MAX_RINGS: usize = 64;
/// Longest patrol ring, in cells.
pub const MAX_RING_LEN: usize = 256;
/// Most UAVs one perception request may name.
pub const MAX_UAVS_PER_REQUEST: usize = 16;
/// Most episodes in flight in one run (`--batch`): the longest slice a
/// control or observe message carries.
pub const MAX_BATCH: usize = 256;
/// Largest UAV field of view (side of the square block, odd).
pub const MAX_FOV: usize = 15;
/// Longest episode horizon, in steps.
pub const MAX_HORIZON: usize = 100_000;

/// Largest joint-readings table of one selection, in entries (`f64`s):
/// `|S| × Π_{j ∈ A ∪ {k}} |classes(j)|` for every set `A ∪ {k}` a selection
/// evaluates (`|S|` the cells, `|classes(j)|` a UAV's reading classes, at
/// most `fov² + 1`). 2^26 entries are 512 MiB of `f64`: on the paper's map
/// (64 cells, UAVs of 10 classes) sets of up to 6 UAVs. Greedy and lazy
/// greedy stop growing a set before it would pass the cap; optimal selection
/// refuses such a set ([`crate::select::SelectError::TooManyReadings`]).
/// [`crate::scenario::Scenario::validate`] (and
/// [`crate::scenario::Scenario::check_selection`] for a policy and a budget
/// given on a command line) rejects a budget that affords such a set, so
/// that a valid run never reaches the cap.
pub const MAX_JOINT_ENTRIES: usize = 1 << 26;

/// The largest UAV (source) id: `u32::MAX` is reserved, for every UAV of a
/// scenario, a sources file and `uav-swarm --id`.
pub const MAX_UAV_ID: u32 = u32::MAX - 1;

/// Most runs (episodes) per arm of a study (`experiment --runs`).
pub const MAX_RUNS: u64 = 1_000_000;

/// Most episodes of a study in all, arms times runs: every episode's steps
/// are kept in memory until the report is written.
pub const MAX_STUDY_EPISODES: u64 = 1_000_000;
/// Largest per-step budget.
pub const MAX_BUDGET: f64 = 1e6;
/// Smallest cost of a UAV (far above the budget's absolute tolerance of
/// `1e-9`, so that a cost always counts).
pub const MIN_COST: f64 = 1e-6;
/// Largest cost of a UAV.
pub const MAX_COST: f64 = 1e6;
/// Largest cost exponent `β` of the generalized greedy (with costs in
/// `[MIN_COST, MAX_COST]`, `c^β` stays within `[1e-60, 1e60]`).
pub const MAX_BETA: f64 = 10.0;
/// Most PBVI backup iterations.
pub const MAX_PBVI_ITERATIONS: usize = 10_000;
/// Smallest PBVI stopping threshold `ε` (the relative L1 change of the
/// values; below about `1e-15` it is rounding noise and never reached).
pub const MIN_PBVI_EPSILON: f64 = 1e-12;
/// Most planning work: `max_iterations × points² × cells`, a measure of
/// what PBVI may do (each iteration backs up every belief point against up
/// to one alpha vector per point, each over the cells). The paper's
/// planning (64 one-hot points, 100 iterations) is 2.6e7 (well under a
/// second); 500 uniform points on the paper's map for 100 iterations,
/// 1.6e9, take about 260 s on a 2-core VM when they never converge. The cap
/// bounds a plan to well under an hour.
pub const MAX_PLANNING_WORK: f64 = 1e10;
/// Largest scenario file, in bytes (checked before it is parsed).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;
/// Largest `.pomdp` model file, in bytes (checked before it is read by
/// [`crate::pomdp_file::load`]; [`crate::pomdp_file::parse`] checks the text's
/// length). 256 MiB: Smith and Simmons' RockSample(7,8) as generated here
/// is about 10 MB, RockSample(10,10) 98 MB.
pub const MAX_POMDP_FILE_BYTES: u64 = 1 << 28;
/// Most states of a `.pomdp` model (2^20; state indices are `u32`).
pub const MAX_POMDP_STATES: usize = 1 << 20;
/// Most actions of a `.pomdp` model.
pub const MAX_POMDP_ACTIONS: usize = 1 << 12;
/// Most observations of a `.pomdp` model.
pub const MAX_POMDP_OBSERVATIONS: usize = 1 << 16;
/// Largest `|S| × |A|` of a `.pomdp` model (2^22, 25 times RockSample(7,8)'s
/// 163085, 2.7 times RockSample(10,10)'s 1536015): `R(s, a)` is dense (32 MiB of `f64`), and the reader keeps a
/// slot per row of `T` and `O` of every action (about 60 bytes each).
pub const MAX_POMDP_STATE_ACTIONS: usize = 1 << 22;
/// Most numbers in one `T`/`O`/`R` entry or `start:` (a matrix of 2048 × 2048):
/// a larger table is given row by row or by single entries.
pub const MAX_POMDP_ENTRY_NUMBERS: usize = 1 << 22;
/// Most entries a `.pomdp` model may store while it is read (every cell a
/// `T`, `O` or `R` entry sets, wildcards expanded over the rows they cover),
/// and most non-zero entries of its `T` and `O` together once built (2^25,
/// about 400 MiB of sparse rows at 12 bytes an entry).
pub const MAX_POMDP_ENTRIES: usize = 1 << 25;
/// Most terms of the expected immediate reward `R(s, a) = Σ_{s'} T Σ_o O R`
/// when the file's rewards depend on `s'` or `o` (the sum over the non-zero
/// `T(s, a, s') O(s', a, o)` of every `(s, a)`).
pub const MAX_POMDP_REWARD_TERMS: usize = 1 << 28;
/// Largest information sources file ([`crate::sources_file`]), in bytes (checked
/// before it is read by [`crate::sources_file::load`]; [`crate::sources_file::parse`]
/// checks the text's length). 16 MiB: RockSample(4, 4)'s sensors file is
/// about 58 kB.
pub const MAX_SOURCES_FILE_BYTES: u64 = 1 << 24;
/// Most readings of one information source of a sources file.
pub const MAX_SOURCE_READINGS: usize = 1024;
/// Most probabilities the tables of a sources file stand for once every
/// row is resolved (`"*"` rows expanded): the sum over the sources of
/// `tables × states × readings` (2^24, 128 MiB of `f64`). Checked before
/// any table is built.
pub const MAX_SOURCES_NUMBERS: usize = 1 << 24;
/// Most matches of a state name against a pattern key in a sources file:
/// the sum over its tables of `patterns × states not named` (2^24; each
/// match costs the name's length, so the check stays well under a second).
pub const MAX_PATTERN_MATCHES: usize = 1 << 24;
/// Longest ring name, in bytes (what a UAV's announcement carries).
pub const MAX_RING_NAME: usize = 32;
/// Most characters of a user's value that an error message repeats
/// ([`echo`]).
pub const MAX_ECHO: usize = 64;

/// `value` for an error message: as it is if it has at most [`MAX_ECHO`]
/// characters, else its first [`MAX_ECHO`] characters, an ellipsis and its
/// length in bytes, so that a huge input never makes a huge message.
pub fn echo(value: &str) -> String {
    match value.char_indices().nth(MAX_ECHO) {
        None => value.to_owned(),
        Some((end, _)) => format!("{}... ({} bytes)", &value[..end], value.len()),
    }
}

/// A bad command line's message, for `<binary>: error: <message>`: the
/// parser's rendered error (`rendered`, clap's) without its leading
/// `error: ` and trailing white space, with the offending value
/// (`invalid_value`, when the parser names one) cut to [`echo`] if it is
/// longer than [`MAX_ECHO`] bytes.
pub fn flag_error(rendered: &str, invalid_value: Option<&str>) -> String {
    let mut text = rendered.to_owned();
    if let Some(value) = invalid_value
        && value.len() > MAX_ECHO
    {
        text = text.replace(value, &echo(value));
    }
    let text = text.trim_end();
    text.strip_prefix("error: ").unwrap_or(text).to_owned()
}

/// What a binary does with a bad command line: prints `<binary>: error:
/// <message>` ([`flag_error`]) on stderr and returns exit code 2. (`--help`
/// and `--version` are no errors: the caller prints them and exits with 0.)
pub fn bad_command_line(
    binary: &str,
    rendered: &str,
    invalid_value: Option<&str>,
) -> std::process::ExitCode {
    log::error!("{binary}: error: {}", flag_error(rendered, invalid_value));
    std::process::ExitCode::from(2)
}

/// The largest policy file read (`--policy-file`, a study's
/// `policy.postcard`): 1 GiB, several times the largest grid policy
/// (`MAX_CELLS` states, PBVI's beliefs) a run can plan.
pub const MAX_POLICY_FILE_BYTES: u64 = 1 << 30;

/// A number for an error message: as Rust prints it (`2.5`, `1000000`,
/// `NaN`, `inf`) when that is short, else in scientific notation (`1e-300`,
/// `1e308`), never hundreds of digits.
pub fn echo_number(x: f64) -> String {
    let plain = x.to_string();
    if plain.len() <= 20 {
        plain
    } else {
        format!("{x:e}")
    }
}

/// Why [`read_capped`] or [`read_text_capped`] gave nothing.
#[derive(Debug)]
pub enum CappedRead {
    /// The file could not be opened or read, is not a regular file, or (for
    /// text) is not UTF-8.
    Io(std::io::Error),
    /// It holds more than the cap: its size (or the bytes read, one past
    /// the cap, when the metadata does not tell).
    TooLarge(u64),
}

/// The bytes of the file at `path`, at most `cap`: refused unless it is a
/// regular file (a FIFO would block the reader until a writer came, a
/// device like `/dev/zero` never ends), refused by its metadata's size
/// before reading, and read no further than one byte past the cap whatever
/// the metadata says (files whose size it does not tell: `/proc`; files
/// that grow). Every reader of a file argument shares it: scenarios,
/// `.pomdp` models, sources files, policy and shard files, Zenoh's
/// configuration.
pub fn read_capped(path: &std::path::Path, cap: u64) -> Result<Vec<u8>, CappedRead> {
    use std::io::Read;
    // The type before opening (opening a FIFO blocks), and again of what
    // was opened, in case the path changed in between.
    not_regular(&std::fs::metadata(path).map_err(CappedRead::Io)?)?;
    let file = std::fs::File::open(path).map_err(CappedRead::Io)?;
    let meta = file.metadata().map_err(CappedRead::Io)?;
    not_regular(&meta)?;
    if meta.len() > cap {
        return Err(CappedRead::TooLarge(meta.len()));
    }
    let mut bytes = Vec::new();
    file.take(cap.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(CappedRead::Io)?;
    if bytes.len() as u64 > cap {
        return Err(CappedRead::TooLarge(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_capped`] as UTF-8 text; the readers of scenarios, `.pomdp`
/// models and sources files share it.
pub fn read_text_capped(path: &std::path::Path, cap: u64) -> Result<String, CappedRead> {
    String::from_utf8(read_capped(path, cap)?).map_err(|e| {
        let bytes = e.as_bytes();
        let at = e.utf8_error().valid_up_to();
        // The bytes before `at` are UTF-8: lines and columns in characters.
        let before = std::str::from_utf8(&bytes[..at]).unwrap_or_default();
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        CappedRead::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "line {line}, column {column}: byte 0x{:02x} is not UTF-8 (the file must be UTF-8 text)",
                bytes[at]
            ),
        ))
    })
}

/// An error unless `meta` is a regular file's, naming what it is instead.
fn not_regular(meta: &std::fs::Metadata) -> Result<(), CappedRead> {
    match crate::files::not_a_regular_file(&meta.file_type()) {
        None => Ok(()),
        Some(what) => Err(CappedRead::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("it is {what}: give a regular file"),
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn echo_number_is_short() {
        assert_eq!(echo_number(2.5), "2.5");
        assert_eq!(echo_number(1e6), "1000000");
        assert_eq!(echo_number(1e-300), "1e-300");
        assert_eq!(echo_number(1e308), "1e308");
        assert_eq!(echo_number(f64::NAN), "NaN");
        assert_eq!(echo_number(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn flag_errors_lose_their_prefix_and_cut_a_long_value() {
        let rendered =
            "error: invalid value 'x' for '--id <N>'\n\nFor more information, try '--help'.\n";
        assert_eq!(
            flag_error(rendered, Some("x")),
            "invalid value 'x' for '--id <N>'\n\nFor more information, try '--help'."
        );
        assert_eq!(
            flag_error("unexpected argument\n", None),
            "unexpected argument"
        );
        let long = "r".repeat(100_000);
        let rendered = format!(
            "error: invalid value '{long}' for '--ring <NAME>': '{long}' must have 1 to 32 bytes\n"
        );
        let shown = flag_error(&rendered, Some(&long));
        let cut = format!("{}... (100000 bytes)", "r".repeat(MAX_ECHO));
        assert_eq!(
            shown,
            format!("invalid value '{cut}' for '--ring <NAME>': '{cut}' must have 1 to 32 bytes")
        );
        // A value of at most MAX_ECHO bytes stays whole.
        let short = "r".repeat(MAX_ECHO);
        let rendered = format!("error: invalid value '{short}'");
        assert_eq!(
            flag_error(&rendered, Some(&short)),
            format!("invalid value '{short}'")
        );
    }

    #[test]
    fn echo_truncates_long_values_only() {
        assert_eq!(echo("outer"), "outer");
        let exact = "x".repeat(MAX_ECHO);
        assert_eq!(echo(&exact), exact);
        let long = "é".repeat(50_000_000 / 2);
        let shown = echo(&long);
        assert_eq!(
            shown,
            format!("{}... (50000000 bytes)", "é".repeat(MAX_ECHO))
        );
    }

    fn refusal(path: &std::path::Path) -> String {
        match read_capped(path, 1 << 20) {
            Err(CappedRead::Io(e)) => e.to_string(),
            other => panic!("{}: {other:?}", path.display()),
        }
    }

    #[test]
    fn only_regular_files_are_read() {
        assert!(refusal(std::path::Path::new("/dev/zero")).contains("a character device"));
        assert!(refusal(std::path::Path::new("/")).contains("a directory"));
        let dir = std::env::temp_dir().join(format!("ap-capped-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("a scratch folder");
        let link = dir.join("zero");
        std::os::unix::fs::symlink("/dev/zero", &link).expect("a link");
        assert!(refusal(&link).contains("a character device"), "followed");
        // A FIFO with no writer: opening it would block forever.
        let fifo = dir.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            assert!(refusal(&fifo).contains("a FIFO"));
        } else {
            eprintln!("skipped the FIFO case: mkfifo is not available here");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_cap_counts_the_bytes_read_not_the_metadata() {
        // /proc files say 0 bytes in their metadata and hold more.
        let path = std::path::Path::new("/proc/self/status");
        match read_capped(path, 16) {
            Err(CappedRead::TooLarge(n)) => assert_eq!(n, 17, "one byte past the cap"),
            other => panic!("{other:?}"),
        }
        let text = read_text_capped(path, 1 << 20).expect("under the cap");
        assert!(text.contains("Name:"), "{text}");
    }

    #[test]
    fn a_byte_that_is_not_utf8_is_located_by_line_and_column() {
        let dir = std::env::temp_dir().join(format!("utf8-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a folder");
        let path = dir.join("model.pomdp");
        std::fs::write(&path, b"states: 2\n# caf\xc3\xa9 \xff\n").expect("written");
        match read_text_capped(&path, 1 << 20) {
            Err(CappedRead::Io(e)) => {
                assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
                assert_eq!(
                    e.to_string(),
                    "line 2, column 8: byte 0xff is not UTF-8 (the file must be UTF-8 text)"
                );
            }
            other => panic!("{other:?}"),
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
