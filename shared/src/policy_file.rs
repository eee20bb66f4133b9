//! The two files a policy is read from, told apart by their first bytes,
//! behind one reader ([`load`], [`load_from_path`]) and one flag
//! (`--policy-file` of `run`, `experiment` and `robot`):
//!
//! - the robot's own file ([`Policy::save`]: magic `APPOLICY`, a checksummed
//!   postcard payload), a cache: planned and written when it is missing,
//!   planned again and replaced when it is empty or cut;
//! - `orchestrator solve`'s JSON ([`SolveJson`], written by
//!   [`SolveJson::encode`]), an input: read, never written here. A `.json`
//!   path that does not exist is refused ([`check_cache_path`]) rather than
//!   planned into.
//!
//! Either is checked against the model it is used with: the same number of
//! states and actions and the same [`Pomdp::fingerprint`]. Only the model
//! counts: the sources' readings change the belief, not the alpha vectors
//! (equation 3 over a belief equation 4 made), so one solved policy serves
//! every sources file of its model.

use std::path::Path;

use crate::pbvi::{AlphaVector, Policy, PolicyError, policy_from_alpha_vectors};
use crate::pomdp::Pomdp;

/// Which of the two formats a policy file is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyFormat {
    /// The robot's own file (a cache it plans into).
    Robot,
    /// `orchestrator solve`'s JSON (read only).
    Solve,
}

impl PolicyFormat {
    /// The format in words, for log lines and errors.
    pub fn describe(self) -> &'static str {
        match self {
            PolicyFormat::Robot => "the robot's policy file",
            PolicyFormat::Solve => "orchestrator solve's JSON policy",
        }
    }
}

/// `orchestrator solve`'s policy file: the alpha vectors with their actions,
/// the model's fingerprint, the bounds and why the solver stopped, as
/// compact JSON. Serialised as it is written: a large model's vectors are
/// never copied into a JSON tree.
#[derive(serde::Serialize)]
pub struct SolveJson<'a> {
    /// The model file as the user named it.
    pub model: String,
    /// [`Pomdp::fingerprint`] as 16 hexadecimal digits.
    pub model_fingerprint: String,
    /// |S|.
    pub states: usize,
    /// The actions' names (|A| of them).
    pub actions: &'a [String],
    /// γ.
    pub discount: f64,
    /// The lower bound at the start belief.
    pub lower_bound: f64,
    /// The upper bound at the start belief.
    pub upper_bound: f64,
    /// Upper minus lower.
    pub gap: f64,
    /// Why the solver stopped.
    pub stopped: &'static str,
    /// Trials run.
    pub trials: usize,
    /// Seconds spent.
    pub seconds: f64,
    /// `Γ`, in the policy's order.
    pub alpha_vectors: Vec<SolveVector<'a>>,
}

/// One alpha vector of [`SolveJson`] and its action.
#[derive(serde::Serialize)]
pub struct SolveVector<'a> {
    /// The action's number.
    pub action: usize,
    /// The action's name, if the model names it.
    pub action_name: Option<&'a str>,
    /// `α(s)` for every state.
    pub values: &'a [f64],
}

impl<'a> SolveVector<'a> {
    /// Each of `vectors`, named by `actions` (no name past its end).
    pub fn all(vectors: &'a [AlphaVector], actions: &'a [String]) -> Vec<SolveVector<'a>> {
        vectors
            .iter()
            .map(|alpha| SolveVector {
                action: alpha.action,
                action_name: actions.get(alpha.action).map(String::as_str),
                values: &alpha.values,
            })
            .collect()
    }
}

impl SolveJson<'_> {
    /// The file's bytes: one line of JSON.
    pub fn encode(&self) -> Result<Vec<u8>, serde_json::Error> {
        let mut json = serde_json::to_vec(self)?;
        json.push(b'\n');
        Ok(json)
    }
}

/// What the reader takes of [`SolveJson`] (other fields are ignored).
#[derive(serde::Deserialize)]
struct SolveJsonIn {
    #[serde(default)]
    model: String,
    model_fingerprint: String,
    states: u64,
    actions: Vec<serde::de::IgnoredAny>,
    alpha_vectors: Vec<SolveVectorIn>,
}

#[derive(serde::Deserialize)]
struct SolveVectorIn {
    action: u64,
    values: Vec<f64>,
}

/// Which format `bytes` are: the robot's magic, or JSON's `{` after white
/// space; `None` for anything else.
pub fn format_of(bytes: &[u8]) -> Option<PolicyFormat> {
    if bytes.starts_with(crate::pbvi::POLICY_MAGIC) {
        return Some(PolicyFormat::Robot);
    }
    match bytes.iter().find(|b| !b.is_ascii_whitespace()) {
        Some(b'{') => Some(PolicyFormat::Solve),
        _ => None,
    }
}

/// Reads a policy of either format and checks it against `model`.
///
/// # Errors
/// The robot's file as [`Policy::load`]; solve's JSON with
/// [`PolicyError::BadSolveJson`] when it does not parse or holds a vector
/// that does not fit its own sizes, [`PolicyError::WrongModel`] when it is of
/// another model; anything else is [`PolicyError::NotAPolicy`] (an empty
/// file or one cut in the magic is the robot's, cut: `Corrupt`).
pub fn load(bytes: &[u8], model: &Pomdp) -> Result<(Policy, PolicyFormat), PolicyError> {
    match format_of(bytes) {
        Some(PolicyFormat::Solve) => Ok((load_solve_json(bytes, model)?, PolicyFormat::Solve)),
        _ => Ok((Policy::load(bytes, model)?, PolicyFormat::Robot)),
    }
}

fn load_solve_json(bytes: &[u8], model: &Pomdp) -> Result<Policy, PolicyError> {
    let bad = |why: String| PolicyError::BadSolveJson(why);
    let file: SolveJsonIn = serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?;
    let fingerprint = u64::from_str_radix(&file.model_fingerprint, 16).map_err(|_| {
        bad(format!(
            "model_fingerprint '{}' is not 16 hexadecimal digits",
            crate::limits::echo(&file.model_fingerprint)
        ))
    })?;
    let differ = |what, policy: String, theirs: String| PolicyError::WrongModel {
        what,
        policy,
        model: theirs,
        policy_fingerprint: fingerprint,
        model_fingerprint: model.fingerprint(),
        solved_from: crate::limits::echo(&file.model),
    };
    if file.states != model.n_states() as u64 {
        return Err(differ(
            "states",
            file.states.to_string(),
            model.n_states().to_string(),
        ));
    }
    if file.actions.len() != model.n_actions() {
        return Err(differ(
            "actions",
            file.actions.len().to_string(),
            model.n_actions().to_string(),
        ));
    }
    if fingerprint != model.fingerprint() {
        return Err(differ(
            "fingerprint",
            format!("{fingerprint:016x}"),
            format!("{:016x}", model.fingerprint()),
        ));
    }
    let mut vectors = Vec::with_capacity(file.alpha_vectors.len());
    for (k, v) in file.alpha_vectors.into_iter().enumerate() {
        let action = usize::try_from(v.action)
            .ok()
            .filter(|&a| a < model.n_actions())
            .ok_or_else(|| {
                bad(format!(
                    "alpha vector {k} has action {}, and the model {} actions",
                    v.action,
                    model.n_actions()
                ))
            })?;
        if v.values.len() != model.n_states() {
            return Err(bad(format!(
                "alpha vector {k} has {} values, and the model {} states",
                v.values.len(),
                model.n_states()
            )));
        }
        vectors.push(AlphaVector {
            action,
            values: v.values,
        });
    }
    if vectors.is_empty() {
        return Err(bad("no alpha vectors".to_owned()));
    }
    policy_from_alpha_vectors(model, vectors)
}

/// A policy file's bytes (a regular file, at most
/// [`crate::limits::MAX_POLICY_FILE_BYTES`]); errors name the file.
pub fn read(path: &Path) -> Result<Vec<u8>, PolicyError> {
    let io = |source| PolicyError::Io {
        path: path.display().to_string(),
        source,
    };
    crate::limits::read_capped(path, crate::limits::MAX_POLICY_FILE_BYTES).map_err(|e| match e {
        crate::limits::CappedRead::Io(source) => io(source),
        crate::limits::CappedRead::TooLarge(size) => io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "{size} bytes, over the {} a policy file may have (limits::MAX_POLICY_FILE_BYTES)",
                crate::limits::MAX_POLICY_FILE_BYTES
            ),
        )),
    })
}

/// [`read`], then [`load`]; errors name the file.
pub fn load_from_path(path: &Path, model: &Pomdp) -> Result<(Policy, PolicyFormat), PolicyError> {
    let bytes = read(path)?;
    load(&bytes, model).map_err(|e| PolicyError::File {
        path: path.display().to_string(),
        source: Box::new(e),
    })
}

/// FNV-1a over a policy file's bytes: what a sharded study's key holds of
/// the policy its robots loaded.
pub fn digest(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// What a `--policy-file` holds for a problem ([`find`]).
#[derive(Debug)]
pub enum Found {
    /// A policy that fits the problem's model: nothing is planned.
    Policy(Given),
    /// No file: the robot plans and saves its policy there.
    Missing,
    /// The robot's file, empty or cut (a full disk's write, an interrupted
    /// copy): planned again and replaced.
    Unreadable(PolicyError),
}

/// A policy file that exists and fits the problem.
#[derive(Debug)]
pub struct Given {
    /// The file as the user named it.
    pub path: std::path::PathBuf,
    /// Which of the two formats it is.
    pub format: PolicyFormat,
    /// [`digest`] of its bytes, as read.
    pub digest: u64,
    /// The policy.
    pub policy: Policy,
}

impl Given {
    /// "orchestrator solve's JSON policy FILE (digest ..., N alpha
    /// vectors)", for log lines.
    pub fn describe(&self) -> String {
        format!(
            "{} {} (digest {:016x}, {} alpha vectors)",
            self.format.describe(),
            self.path.display(),
            self.digest,
            self.policy.alpha_vectors().len()
        )
    }
}

/// `--policy-file path` for `problem`, checked as every binary checks it
/// before it starts: [`check_cache_path`], then the file read and loaded
/// against the problem's model.
///
/// # Errors
/// A missing `.json`, a file that cannot be read, another program's file, a
/// broken JSON policy, a policy of another model (naming both
/// fingerprints; for a grid scenario given solve's policy, saying why it
/// cannot fit).
pub fn find(path: &Path, problem: &crate::problem::Problem) -> anyhow::Result<Found> {
    check_cache_path(path).map_err(anyhow::Error::msg)?;
    if !path.exists() {
        return Ok(Found::Missing);
    }
    let bytes = read(path)?;
    match load(&bytes, problem.task().pomdp()) {
        Ok((policy, format)) => Ok(Found::Policy(Given {
            path: path.to_path_buf(),
            format,
            digest: digest(&bytes),
            policy,
        })),
        Err(e) if e.is_unreadable() => Ok(Found::Unreadable(PolicyError::File {
            path: path.display().to_string(),
            source: Box::new(e),
        })),
        Err(e) => {
            let solve = format_of(&bytes) == Some(PolicyFormat::Solve);
            let err = anyhow::Error::new(PolicyError::File {
                path: path.display().to_string(),
                source: Box::new(e),
            });
            if solve && problem.grid().is_some() {
                return Err(err.context(
                    "orchestrator solve's policies are of .pomdp models (--pomdp with --sources), and this is a grid scenario, whose policy the robot plans with PBVI",
                ));
            }
            Err(err)
        }
    }
}

/// A `--policy-file` that does not exist is where the robot saves what it
/// plans, unless its name ends in `.json`: that is solve's format, which is
/// read and never written here, so the file is missing rather than a cache
/// to fill.
///
/// # Errors
/// A missing `.json` file, naming the command that writes it.
pub fn check_cache_path(path: &Path) -> Result<(), String> {
    let json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if json && !path.exists() {
        return Err(format!(
            "policy file {}: no such file; a .json policy is orchestrator solve's, read and never written here: write it first (orchestrator solve MODEL.pomdp --out {}), or name the robot's own policy file (e.g. policy.postcard), which is planned and saved when missing",
            path.display(),
            path.display()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::tiger;

    fn vector(action: usize, values: &[f64]) -> AlphaVector {
        AlphaVector {
            action,
            values: values.to_vec(),
        }
    }

    /// Solve's JSON of `vectors` for `model`, as `orchestrator solve` writes it.
    fn solve_json(model: &Pomdp, vectors: &[AlphaVector], fingerprint: u64) -> Vec<u8> {
        let actions: Vec<String> = (0..model.n_actions()).map(|a| format!("a{a}")).collect();
        SolveJson {
            model: "tiger.pomdp".into(),
            model_fingerprint: format!("{fingerprint:016x}"),
            states: model.n_states(),
            actions: &actions,
            discount: model.gamma(),
            lower_bound: 0.0,
            upper_bound: 1.0,
            gap: 1.0,
            stopped: "timeout",
            trials: 3,
            seconds: 0.5,
            alpha_vectors: SolveVector::all(vectors, &actions),
        }
        .encode()
        .unwrap()
    }

    #[test]
    fn solve_json_reads_back_bit_for_bit() {
        let model = tiger();
        // Values whose shortest decimal form needs all 17 digits.
        let vectors = vec![
            vector(0, &[0.1 + 0.2, -1.0 / 3.0]),
            vector(2, &[f64::MIN_POSITIVE, 1e300 / 7.0]),
        ];
        let bytes = solve_json(&model, &vectors, model.fingerprint());
        let (policy, format) = load(&bytes, &model).unwrap();
        assert_eq!(format, PolicyFormat::Solve);
        assert_eq!(policy.alpha_vectors(), &vectors[..]);
        assert_eq!(policy.model_fingerprint(), model.fingerprint());
    }

    #[test]
    fn the_robots_file_reads_as_before() {
        let model = tiger();
        let policy = policy_from_alpha_vectors(&model, vec![vector(1, &[2.0, 3.0])]).unwrap();
        let (read, format) = load(&policy.save(), &model).unwrap();
        assert_eq!((read, format), (policy, PolicyFormat::Robot));
    }

    #[test]
    fn solve_json_of_another_model_names_both_fingerprints() {
        let model = tiger();
        let bytes = solve_json(&model, &[vector(0, &[1.0, 2.0])], 0x0123_4567_89ab_cdef);
        let e = load(&bytes, &model).unwrap_err().to_string();
        assert!(
            e.contains("policy has 0123456789abcdef, solved from tiger.pomdp")
                && e.contains(&format!("model has {:016x}", model.fingerprint())),
            "{e}"
        );
        assert!(!load(&bytes, &model).unwrap_err().is_unreadable());
    }

    #[test]
    fn broken_solve_json_is_refused_and_never_a_cache() {
        let model = tiger();
        let whole = String::from_utf8(solve_json(
            &model,
            &[vector(0, &[1.0, 2.0])],
            model.fingerprint(),
        ))
        .unwrap();
        let fp = format!("{:016x}", model.fingerprint());
        let cases = [
            (whole[..whole.len() / 2].to_string(), "EOF"),
            (whole.replace("[1.0,2.0]", "[1.0]"), "has 1 values"),
            (
                whole.replace("\"action\":0", "\"action\":3"),
                "has action 3",
            ),
            (whole.replace(&fp, "zz"), "not 16 hexadecimal digits"),
            (
                whole.replace(
                    "[{\"action\":0,\"action_name\":\"a0\",\"values\":[1.0,2.0]}]",
                    "[]",
                ),
                "no alpha vectors",
            ),
            ("  {\"alpha_vectors\": []}".to_string(), "missing field"),
        ];
        for (text, want) in cases {
            let e = load(text.as_bytes(), &model).unwrap_err();
            assert!(!e.is_unreadable(), "{text}: {e}");
            let shown = e.to_string();
            assert!(
                shown.contains("orchestrator solve") && shown.contains(want),
                "{text}: {shown}"
            );
        }
    }

    #[test]
    fn other_files_are_not_policies() {
        let model = tiger();
        for bytes in [&b"\x89PNG\r\n"[..], b"[1, 2]", b"hello"] {
            assert!(matches!(load(bytes, &model), Err(PolicyError::NotAPolicy)));
        }
        // Empty or cut in the magic: the robot's file, cut (planned again).
        for bytes in [&b""[..], b"APPO"] {
            assert!(load(bytes, &model).unwrap_err().is_unreadable());
        }
    }

    #[test]
    fn a_missing_json_path_is_not_a_cache() {
        let dir = std::env::temp_dir().join(format!("policy-file-{}", std::process::id()));
        let e = check_cache_path(&dir.join("p.json")).unwrap_err();
        assert!(e.contains("orchestrator solve MODEL.pomdp --out"), "{e}");
        assert!(check_cache_path(&dir.join("p.JSON")).is_err());
        assert!(check_cache_path(&dir.join("policy.postcard")).is_ok());
    }
}
